"""The command line: a thin layer over the library.

Subcommands live one per module in :mod:`scan2ifc.commands`; each module
defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
``scan2ifc SCAN -o OUT.ifc`` (no subcommand) means ``scan2ifc run SCAN -o OUT.ifc``.

Only this module prints errors and chooses exit codes:

- 0 success;
- 1 a requested check failed (a stair-code rule, ``evaluate --max-error``);
- 2 bad input, bad usage, or an unusable output location (an output that is an
  input, a missing or read-only folder, a full disk): one line naming the path;
- 3 no staircase found (with a hint on the units where the scale looks wrong);
- 4 an internal error, i.e. a bug: one line, rerun with ``--debug`` for the traceback;
- 130 / 143 / 129 interrupted by Ctrl-C / SIGTERM / SIGHUP (temporary files removed).

``-v``, ``-q`` and ``--debug`` work anywhere on the command line.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import signal
import sys
import threading
import traceback
import warnings

from ._version import __version__
from .errors import ParameterError, Scan2IfcError, Terminated

DEFAULT_COMMAND = "run"
#: exit code of an internal error (a bug)
EXIT_INTERNAL = 4
BUG_HINT = "this is a bug: rerun with --debug for the traceback and report it with that output"


def _command_modules():
    from . import commands

    mods = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{commands.__name__}.{info.name}"))
    return mods


def _common(defaults: bool = True) -> argparse.ArgumentParser:
    """The output-control options. The subcommands' copies have no defaults (argparse would let a
    subcommand's default overwrite a value given before the subcommand, e.g. ``scan2ifc --debug run``)."""
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("output control")
    kw = {} if defaults else {"default": argparse.SUPPRESS}
    g.add_argument("-v", "--verbose", action="count", help="more log output (-vv for debug logs)",
                   **(kw or {"default": 0}))
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar, warnings and errors only", **kw)
    g.add_argument("--debug", action="store_true", help="show the full traceback on errors", **kw)
    return common


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = argparse.ArgumentParser(
        prog="scan2ifc",
        description="Turn a laser scan of a building interior into a parametric IFC staircase.",
        epilog="Without a subcommand, 'scan2ifc SCAN -o OUT.ifc' runs the whole pipeline (see 'scan2ifc run -h'). "
               "Exit codes: 0 success, 1 a check failed, 2 bad input or output location, 3 no staircase, "
               "4 internal error.",
        parents=[_common()],
    )
    common = _common(defaults=False)
    parser.add_argument("--version", action="version", version=f"scan2ifc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    handlers = {}
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP, parents=[common])
        mod.add_arguments(p)
        handlers[mod.NAME] = mod.run
    return parser, handlers


def _setup_logging(args) -> None:
    level = logging.WARNING
    if getattr(args, "verbose", 0) >= 2:
        level = logging.DEBUG
    elif getattr(args, "verbose", 0) == 1:
        level = logging.INFO
    if getattr(args, "quiet", False):
        level = logging.WARNING
    root = logging.getLogger("scan2ifc")
    root.setLevel(level)
    for h in list(root.handlers):
        if getattr(h, "_scan2ifc_cli", False):
            root.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("scan2ifc: %(levelname)s: %(message)s"))
    handler._scan2ifc_cli = True  # type: ignore[attr-defined]
    root.addHandler(handler)


def _remove_log_handler() -> None:
    """Take the CLI's handler off again: it holds this run's stderr (a caller may log after main returns)."""
    root = logging.getLogger("scan2ifc")
    for h in list(root.handlers):
        if getattr(h, "_scan2ifc_cli", False):
            root.removeHandler(h)


def _setup_progress(args) -> None:
    from . import progress

    if not getattr(args, "quiet", False) and sys.stderr.isatty():
        progress.set_reporter(progress.TerminalBar())
    else:
        progress.set_reporter(None)


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def _install_signals() -> dict:
    """SIGTERM and SIGHUP end the run like Ctrl-C (an exception: every temporary file is removed on the
    way out); SIGXFSZ is ignored so that a file-size limit makes the write fail (EFBIG) instead of
    killing the process. Returns the previous handlers (only the main thread may set them)."""

    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    wanted = {"SIGTERM": _raise_terminated, "SIGHUP": _raise_terminated, "SIGXFSZ": signal.SIG_IGN}
    for name, handler in wanted.items():
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        try:
            if handler is not signal.SIG_IGN and signal.getsignal(sig) is signal.SIG_IGN:
                continue  # ignored on purpose by whoever started us (nohup): keep running
            previous[sig] = signal.signal(sig, handler)
        except (OSError, ValueError):  # pragma: no cover
            pass
    return previous


def _restore_signals(previous: dict) -> None:
    for sig, handler in previous.items():
        try:
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        except (OSError, ValueError, TypeError):  # pragma: no cover
            pass


def _subject(args) -> str:
    """The file a run is about, for messages that have no path of their own."""
    for name in ("scan", "file", "result"):
        value = getattr(args, name, None)
        if value:
            return str(value)
    for name in ("clouds", "inputs"):
        value = getattr(args, name, None)
        if value:
            return str(value[0])
    return "scan2ifc"


def _located(exc: Exception, args) -> str:
    """The error's message, led by the file it concerns when the library did not name one
    (a parameter check deep in a stage knows the value, not the scan)."""
    text = str(exc)
    if not isinstance(exc, ParameterError):  # the other errors lead with their own path
        return text
    subject = None
    for name in ("scan", "file", "result"):
        if getattr(args, name, None):
            subject = str(getattr(args, name))
            break
    if subject is None or subject in text or os.path.basename(subject) in text:
        return text
    return f"{subject}: {text}"


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser, handlers = build_parser()
    first = next((a for a in argv if not a.startswith("-")), None)
    if first is not None and first not in handlers and not any(a in ("-h", "--help", "--version") for a in argv[: argv.index(first)]):
        argv.insert(argv.index(first), DEFAULT_COMMAND)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors exit 2, --help/--version exit 0
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return 2
    for name, default in (("verbose", 0), ("quiet", False), ("debug", False)):
        if getattr(args, name, None) is None:
            setattr(args, name, default)
    _setup_logging(args)
    _setup_progress(args)
    previous = _install_signals()
    quiet_warnings = warnings.catch_warnings()
    quiet_warnings.__enter__()
    if not args.debug and args.verbose < 2:
        # numpy / scipy warnings on odd data ("invalid value encountered in divide") are no message to
        # the user: errors stay one line; -vv or --debug shows them
        warnings.simplefilter("ignore")
    try:
        return int(handlers[args.command](args) or 0)
    except Scan2IfcError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"scan2ifc: error: {_located(exc, args)}", file=sys.stderr)
        return exc.exit_code
    except MemoryError:
        if args.debug:
            traceback.print_exc()
        print(f"scan2ifc: error: {_subject(args)}: out of memory; downsample the scan (--voxel), lower "
              "[pipeline] tile_above to process it in tiles, or set --max-memory", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except Terminated as exc:
        print(f"scan2ifc: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print("scan2ifc: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        if args.debug:
            traceback.print_exc()
        if exc.filename is None:
            print(f"scan2ifc: internal error: {type(exc).__name__}: {exc} ({BUG_HINT})", file=sys.stderr)
            return EXIT_INTERNAL
        # a file the library opened without its own check: the user's input or location, not a bug
        print(f"scan2ifc: error: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: still one line unless --debug
        if args.debug:
            traceback.print_exc()
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        print(f"scan2ifc: internal error: {type(exc).__name__}{': ' + text if text else ''} ({BUG_HINT})",
              file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        from . import progress
        from .atomic import remove_temporaries

        remove_temporaries()
        quiet_warnings.__exit__(None, None, None)
        _restore_signals(previous)
        progress.set_reporter(None)
        _remove_log_handler()


def entry() -> None:  # console-script entry point
    sys.exit(main())
