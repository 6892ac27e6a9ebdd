"""The outputs a command will write, checked before any work.

Every command lists what it reads and what it will write and calls
:func:`check_outputs` first: no output may be one of the inputs (by resolved
path, through symbolic links, or the same file through a hard link), no two
outputs may be one file, and every output's folder must exist and take a new
file. A command that gains an output adds one ``(option, path)`` pair to its
list; nothing else changes.

    >>> check_outputs(["scan.laz"], [("-o", "scan.laz")])      # doctest: +SKIP
    WriteError: scan.laz: -o names the input scan.laz; refusing to overwrite it
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .errors import WriteError


def _identity(path) -> tuple[str, tuple[int, int] | None]:
    """The file's resolved path and, when it exists, its (device, inode): hard links share the latter."""
    real = os.path.realpath(os.fspath(path))
    try:
        st = os.stat(path)
        return real, (st.st_dev, st.st_ino)
    except OSError:
        return real, None


def _same(a, b) -> bool:
    return a[0] == b[0] or (a[1] is not None and a[1] == b[1])


def check_location(path, option: str = "output", _probed: set | None = None) -> None:
    """Raise :class:`WriteError` unless a new file can be put at ``path``.

    The folder must exist, be a folder, take a new file (tried with a
    temporary file: permission bits alone do not tell, e.g. for root or a
    read-only mount) and have free space; ``path`` itself must not be a folder.
    """
    p = Path(os.fspath(path))
    if str(path).endswith(os.sep) or p.is_dir():
        raise WriteError(f"{path}: cannot write: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise WriteError(f"{path}: cannot write: the folder {parent} does not exist")
    if not parent.is_dir():
        raise WriteError(f"{path}: cannot write: {parent} is not a folder")
    if _probed is not None:
        key = os.path.realpath(parent)
        if key in _probed:
            return
        _probed.add(key)
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".probe", dir=parent)
    except OSError as exc:
        raise WriteError(f"{path}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)
    try:
        st = os.statvfs(parent)
    except (OSError, AttributeError):
        return
    if st.f_blocks and st.f_bavail == 0:
        raise WriteError(f"{path}: cannot write: {os.strerror(errno.ENOSPC)}")


def check_outputs(inputs: Iterable, outputs: Iterable[tuple[str, object]]) -> list[tuple[str, Path]]:
    """Check a command's outputs against its inputs and each other, before any work.

    Parameters
    ----------
    inputs : paths the command reads (``None`` entries are skipped; missing files are fine)
    outputs : ``(option, path)`` pairs, e.g. ``[("-o", "stair.ifc"), ("--json", None)]``;
        ``None`` paths (options not given) are skipped

    Returns
    -------
    list of (option, Path)
        the outputs that will be written.

    Raises
    ------
    WriteError
        (exit 2) an output is an input, two outputs are one file, or an
        output's location is unusable; one line naming the path.
    """
    ins = [(str(p), _identity(p)) for p in inputs if p is not None and str(p) != ""]
    outs = [(opt, Path(os.fspath(p))) for opt, p in outputs if p is not None and str(p) != ""]
    seen: list[tuple[str, Path, tuple]] = []
    for opt, path in outs:
        ident = _identity(path)
        for name, other in ins:
            if _same(ident, other):
                raise WriteError(f"{path}: {opt} names the input {name}; refusing to overwrite it")
        for opt2, path2, other in seen:
            if _same(ident, other):
                raise WriteError(f"{path}: {opt2} and {opt} name the same file ({path2})")
        seen.append((opt, path, ident))
    probed: set = set()  # one probe file per folder (a batch names thousands of outputs in one)
    for opt, path in outs:
        check_location(path, opt, probed)
    return outs
