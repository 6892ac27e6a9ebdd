"""Atomic file writing: never leave a half-written output file, nor a temporary one.

Every writer of the package goes through :func:`atomic_path`: the file is
written under a temporary name beside its target and renamed over it once
complete. Inside a :func:`staged` block the renames wait until the block ends,
so a command's outputs appear all together or none of them: a failure on the
third output leaves the first two where they were.

Temporary files are tracked in one process-wide set, so that whatever ends the
process (an exception, Ctrl-C, SIGTERM / SIGHUP, which the CLI turns into
exceptions) removes them: :func:`remove_temporaries` is the last resort.
"""

from __future__ import annotations

import glob
import os
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

from .errors import Scan2IfcError, WriteError

#: temporary files alive in this process (removed on failure, renamed on success)
_TEMPORARIES: set[str] = set()
#: per thread (two pipelines may run in one process, e.g. a threaded Dask worker): the staging block
#: in progress, its (temporary, target) pairs to rename at its end, or None
_LOCAL = threading.local()


def _staged_list() -> list[tuple[str, Path]] | None:
    return getattr(_LOCAL, "staged", None)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _siblings(tmp: str) -> list[str]:
    """Files a writer made from the temporary's name: ifcopenshell writes ``<tmp>.<random>.tmp`` and renames it."""
    return glob.glob(glob.escape(tmp) + ".*")


def _unlink(tmp: str) -> None:
    for name in [tmp, *_siblings(tmp)]:
        try:
            os.unlink(name)
        except FileNotFoundError:
            pass
        except OSError:  # pragma: no cover - nothing better to do while failing
            pass
    _TEMPORARIES.discard(tmp)


def write_failure(path, exc: BaseException, tmp: str | None = None) -> WriteError | None:
    """The :class:`WriteError` an exception raised while writing ``path`` means, or None if it is not a write failure.

    An ``OSError`` is one (its ``strerror`` names the cause). Libraries that
    write from C++ (ifcopenshell) report a full disk as ``RuntimeError: An
    unknown error occurred``: the cause is found by trying to extend the
    partial file by one byte, which fails the same way (``ENOSPC``, ``EFBIG``).
    """
    if isinstance(exc, Scan2IfcError):
        return None
    if isinstance(exc, OSError):
        reason = exc.strerror or str(exc) or type(exc).__name__
        return WriteError(f"{path}: cannot write: {reason}")
    if isinstance(exc, RuntimeError) and tmp is not None:
        # the partial file is the largest of the temporary and its writer's own temporaries
        partial = max([tmp, *_siblings(tmp)], key=lambda f: os.path.getsize(f) if os.path.exists(f) else -1)
        try:
            with open(partial, "ab") as fh:
                fh.write(b"\0")
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as probe:
            return WriteError(f"{path}: cannot write: {probe.strerror or probe}")
    return None


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success.

    On any exception (or signal turned into one) the temporary file is removed
    and ``path`` is untouched; an OS error of the write becomes a
    :class:`WriteError` ``"<path>: cannot write: <reason>"``. The temporary
    name keeps the extension (some writers dispatch on it). Inside
    :func:`staged` the rename waits for the end of the block.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise WriteError(f"{path}: cannot write: the folder {parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or "".join(path.suffixes[-1:]), dir=parent)
    except OSError as exc:
        raise WriteError(f"{path}: cannot write: {exc.strerror or exc}") from None
    _TEMPORARIES.add(tmp)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates 0600; an output file should get the usual permissions (umask)
        os.chmod(tmp, 0o666 & ~_umask())
        pending = _staged_list()
        if pending is not None:
            pending.append((tmp, path))
        else:
            os.replace(tmp, path)
            _TEMPORARIES.discard(tmp)
    except BaseException as exc:
        failure = write_failure(path, exc, tmp)
        _unlink(tmp)
        if failure is not None:
            raise failure from None
        raise


@contextmanager
def staged():
    """Hold every :func:`atomic_path` rename of the block until it ends; then rename them all, or remove them all.

    Nested blocks join the outermost one. While staged, :func:`staged_file`
    gives the temporary that will become a target (a writer that reads another
    output back, like the Dynamo graph reading its Excel sheet).
    """
    if _staged_list() is not None:
        yield
        return
    _LOCAL.staged = []
    try:
        yield
        for tmp, target in list(_LOCAL.staged):
            try:
                os.replace(tmp, target)
            except OSError as exc:
                raise WriteError(f"{target}: cannot write: {exc.strerror or exc}") from None
            _TEMPORARIES.discard(tmp)
    except BaseException:
        for tmp, _ in _LOCAL.staged:
            _unlink(tmp)
        raise
    finally:
        _LOCAL.staged = None


def staged_file(path: str | os.PathLike) -> Path:
    """The file that holds ``path``'s content now: its staged temporary if one waits, else ``path``."""
    pending = _staged_list()
    if pending:
        want = os.path.abspath(path)
        for tmp, target in reversed(pending):
            if os.path.abspath(target) == want:
                return Path(tmp)
    return Path(path)


def remove_temporaries() -> int:
    """Remove every temporary file this process still holds; return how many (the CLI's last resort)."""
    n = 0
    for tmp in list(_TEMPORARIES):
        if os.path.exists(tmp):
            n += 1
        _unlink(tmp)
    return n


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


__all__ = ["atomic_path", "staged", "staged_file", "remove_temporaries", "write_text", "write_bytes",
           "write_failure"]
