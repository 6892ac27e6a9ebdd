"""The command line: a thin layer over the library.

Subcommands live one per module in :mod:`scan2ifc.commands`; each module
defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
``scan2ifc SCAN -o OUT.ifc`` (no subcommand) means ``scan2ifc run SCAN -o OUT.ifc``.

Only this module prints errors and chooses exit codes: 0 success, 1 a check
failed, 2 bad input or usage, 3 no staircase found.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
import traceback

from ._version import __version__
from .errors import Scan2IfcError

DEFAULT_COMMAND = "run"


def _command_modules():
    from . import commands

    mods = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{commands.__name__}.{info.name}"))
    return mods


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("output control")
    g.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug logs)")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar, warnings and errors only")
    g.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    return common


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    common = _common()
    parser = argparse.ArgumentParser(
        prog="scan2ifc",
        description="Turn a laser scan of a building interior into a parametric IFC staircase.",
        epilog="Without a subcommand, 'scan2ifc SCAN -o OUT.ifc' runs the whole pipeline (see 'scan2ifc run -h').",
        parents=[common],
    )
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


def _setup_progress(args) -> None:
    from . import progress

    if not getattr(args, "quiet", False) and sys.stderr.isatty():
        progress.set_reporter(progress.TerminalBar())
    else:
        progress.set_reporter(None)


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
    _setup_logging(args)
    _setup_progress(args)
    try:
        return int(handlers[args.command](args) or 0)
    except Scan2IfcError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"scan2ifc: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except MemoryError:
        if args.debug:
            traceback.print_exc()
        print("scan2ifc: error: out of memory; downsample the scan (--voxel) or process it in tiles", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except KeyboardInterrupt:
        print("scan2ifc: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line unless --debug
        if args.debug:
            traceback.print_exc()
        print(f"scan2ifc: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", file=sys.stderr)
        return 1
    finally:
        from . import progress

        progress.set_reporter(None)


def entry() -> None:  # console-script entry point
    sys.exit(main())
