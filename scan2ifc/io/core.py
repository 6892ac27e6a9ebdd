"""The point-cloud format registry, ``read``, ``stream`` and ``write`` (re-exported by :mod:`scan2ifc.io`)."""


from __future__ import annotations

import importlib
import logging
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import ParameterError, ReadError, WriteError, check_param
from ..types import PointCloud
from .units import UNIT_CHOICES, UNIT_SCALE, convert_units

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class Format:
    """A point-cloud format: its module (imported on first use) and the options it takes.

    The module defines ``read(path, **read_options)``, ``write(cloud, path,
    **write_options)`` and ``stream(path, **read_options) -> Stream``.
    """

    name: str
    module: str
    extensions: tuple[str, ...]
    read_options: tuple[str, ...] = ("max_memory_bytes",)
    write_options: tuple[str, ...] = ()
    #: attributes the format can store (None: every numeric one)
    keeps: tuple[str, ...] | None = None

    def load(self):
        return importlib.import_module(self.module)


_REGISTRY: dict[str, Format] = {}


def register(fmt: Format) -> None:
    """Add a format (or replace the one registered for its extensions)."""
    for ext in fmt.extensions:
        _REGISTRY[ext.lower()] = fmt


def formats() -> dict[str, Format]:
    """The registered formats by extension (lower case, with the dot)."""
    return dict(_REGISTRY)


def supported_extensions() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


register(Format("PLY", f"{__package__}.ply", (".ply",), write_options=("format", "comments")))
_TEXT_READ = ("columns", "delimiter", "skip_rows", "max_memory_bytes")
register(
    Format(
        "text", f"{__package__}.text", (".xyz", ".txt", ".csv", ".asc"),
        read_options=_TEXT_READ, write_options=("delimiter", "header", "precision"),
    )
)
register(
    Format(
        "PTS", f"{__package__}.text", (".pts",), read_options=_TEXT_READ,
        write_options=("delimiter", "precision"), keeps=("intensity", "rgb"),
    )
)
register(Format("LAS", f"{__package__}.las", (".las", ".laz"), write_options=("scale", "offset")))
register(Format("E57", f"{__package__}.e57", (".e57",), keeps=("intensity", "rgb", "scan_index")))
register(Format("PCD", f"{__package__}.pcd", (".pcd",), write_options=("encoding",)))

_ALL_READ_OPTIONS = {"columns", "delimiter", "skip_rows", "max_memory_bytes"}


def _format_for(path: Path, error) -> Format:
    ext = path.suffix.lower()
    fmt = _REGISTRY.get(ext)
    if fmt is None:
        what = f"unknown point-cloud extension {ext!r}" if ext else "no file extension to tell the format"
        raise error(f"{path}: {what} (supported: {' '.join(supported_extensions())})")
    return fmt


def _check_readable(path) -> Path:
    path = Path(os.fspath(path))
    if not path.exists():
        raise ReadError(f"{path}: no such file")
    if path.is_dir():
        raise ReadError(f"{path}: is a directory, not a point-cloud file")
    if not os.access(path, os.R_OK):
        raise ReadError(f"{path}: cannot read it (permission denied)")
    return path


def _check_options(opts: dict, func: str) -> None:
    unknown = set(opts) - _ALL_READ_OPTIONS
    if unknown:
        name = sorted(unknown)[0]
        raise ParameterError(f"{func}() got an unknown option {name!r} (options: {', '.join(sorted(_ALL_READ_OPTIONS))})")


def _options(fmt: Format, opts: dict, func: str) -> dict:
    _check_options(opts, func)
    kw = {}
    for k, v in opts.items():
        if v is None:
            continue
        if k not in fmt.read_options:
            log.warning("the %r option does not apply to %s files; ignored", k, fmt.name)
            continue
        kw[k] = v
    return kw


def _validated(columns, delimiter, skip_rows, max_memory_bytes) -> dict:
    """The read settings checked once at the public boundary (they may come from a pipeline.toml)."""
    from ..errors import check_param
    from ._common import parse_bytes
    from .text import DELIMITERS

    check_param(
        columns is None or isinstance(columns, str) or (isinstance(columns, (list, tuple)) and all(isinstance(c, str) for c in columns)),
        "columns", "read", "a string like 'x,y,z,r,g,b' or a list of column names", columns,
    )
    check_param(
        delimiter is None or delimiter in DELIMITERS, "delimiter", "read",
        "one of " + ", ".join(repr(d) for d in DELIMITERS if d.strip()), delimiter,
    )
    check_param(
        skip_rows is None or (isinstance(skip_rows, int) and not isinstance(skip_rows, bool) and skip_rows >= 0),
        "skip_rows", "read", "an int in [0, inf)", skip_rows,
    )
    if max_memory_bytes is not None:
        try:
            max_memory_bytes = parse_bytes(max_memory_bytes)
        except (ValueError, TypeError):
            check_param(False, "max_memory_bytes", "read", "a positive number of bytes or a size like '8G'", max_memory_bytes)
    return {"columns": columns, "delimiter": delimiter, "skip_rows": skip_rows, "max_memory_bytes": max_memory_bytes}


def _as_read_error(path, fmt: Format, exc: Exception) -> ReadError:
    reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return ReadError(f"{path}: corrupt {fmt.name} file ({reason})")


_CORRUPT = (ValueError, struct.error, EOFError, UnicodeError, IndexError, KeyError)


def read(
    path,
    *,
    columns: str | None = None,
    delimiter: str | None = None,
    skip_rows: int | None = None,
    max_memory_bytes: int | str | None = None,
    units: str | None = None,
) -> PointCloud:
    """Read a point-cloud file; the format comes from the extension.

    The keyword arguments are the ``[read]`` section of ``pipeline.toml``;
    options that do not apply to the file's format are ignored with a warning.

    Parameters
    ----------
    path : str or Path
    columns : str or list, optional (text formats)
        Name of every column, e.g. ``"x,y,z,r,g,b,intensity,label"``; ``_`` skips one.
    delimiter : str, optional (text formats)
        ``space``, ``tab``, ``comma``, ``semicolon`` (or the character); detected by default.
    skip_rows : int, optional (text formats)
        Lines to skip at the start of the file.
    max_memory_bytes : int or str, optional
        Refuse files whose arrays would need more (bytes, or a size like ``"8G"``);
        default 60 % of the available memory.
    units : {"auto", "m", "cm", "mm", "ft", "in"}, optional
        Scale the coordinates to metres (:func:`scan2ifc.io.units.convert_units`;
        ``auto`` reads a scan over 1000 units across as mm or cm, with a warning);
        default: as stored.

    Returns
    -------
    PointCloud
        ``xyz`` (n, 3) float64 world coordinates, ``offset`` a rounded local
        origin, attributes ``rgb`` (n, 3) uint8, ``intensity`` float32,
        ``normals`` (n, 3) float32, ``label``/``instance``/``scan_index``
        int32, ``classification`` and every other field by name.

    Raises
    ------
    ReadError
        Missing file, directory, unknown extension, corrupt or truncated
        file, no points, non-numeric rows, over the memory budget.
    """
    opts = _validated(columns=columns, delimiter=delimiter, skip_rows=skip_rows, max_memory_bytes=max_memory_bytes)
    if units is not None and units != "auto" and units not in UNIT_SCALE:
        check_param(False, "units", "read", "one of " + ", ".join(UNIT_CHOICES), units)
    path = _check_readable(path)
    fmt = _format_for(path, ReadError)
    kw = _options(fmt, opts, "read")
    try:
        cloud = fmt.load().read(path, **kw)
        return cloud if units is None else convert_units(cloud, units)[0]
    except ReadError:
        raise
    except MemoryError:
        raise ReadError(f"{path}: out of memory while reading; subsample or tile the scan first") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    except _CORRUPT as exc:
        raise _as_read_error(path, fmt, exc) from None


def stream(path, **opts):
    """A cheap pass over the file's coordinates (see :class:`scan2ifc.io._common.Stream`)."""
    _check_options(opts, "stream")
    path = _check_readable(path)
    fmt = _format_for(path, ReadError)
    kw = _options(fmt, opts, "stream")
    kw.pop("max_memory_bytes", None)
    try:
        return fmt.load().stream(path, **kw)
    except ReadError:
        raise
    except OSError as exc:
        raise ReadError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    except _CORRUPT as exc:
        raise _as_read_error(path, fmt, exc) from None


def write(cloud: PointCloud, path, **opts) -> None:
    """Write a point cloud; the format comes from the extension.

    The file appears only once it is complete (temporary file + rename).

    Parameters
    ----------
    cloud : PointCloud
    path : str or Path
    format : {"binary_little_endian", "binary_big_endian", "ascii"} (PLY)
    encoding : {"binary", "ascii", "binary_compressed"} (PCD)
    scale, offset : LAS/LAZ coordinate resolution (m, default 0.0001) and origin
    delimiter, header, precision : text formats

    Raises
    ------
    WriteError
        Unknown extension, an invalid cloud, an unwritable target.
    """
    path = Path(os.fspath(path))
    fmt = _format_for(path, WriteError)
    if not isinstance(cloud, PointCloud):
        raise WriteError(f"{path}: not a PointCloud: {type(cloud).__name__}")
    unknown = set(opts) - set(fmt.write_options)
    if unknown:
        raise ParameterError(
            f"write() got an option {sorted(unknown)[0]!r} that {fmt.name} files do not take "
            f"(they take: {', '.join(fmt.write_options) or 'none'})"
        )
    if path.is_dir():
        raise WriteError(f"{path}: is a directory")
    bad = int((~np.isfinite(cloud.xyz).all(axis=1)).sum())
    if bad:
        raise WriteError(f"{path}: the cloud has {bad} points with NaN or infinite coordinates; drop them first")
    for name, values in cloud.attributes.items():
        if np.asarray(values).dtype.kind not in "biuf":
            raise WriteError(f"{path}: attribute {name!r} has dtype {values.dtype}; point-cloud files store numbers only")
    if fmt.keeps is not None:
        lost = sorted(set(cloud.attributes) - set(fmt.keeps))
        if lost:
            log.warning("%s: %s files keep only %s; left out: %s", path, fmt.name, ", ".join(fmt.keeps), ", ".join(lost))
    module = fmt.load()
    try:
        with atomic_path(path) as tmp:
            module.write(cloud, tmp, **{k: v for k, v in opts.items() if v is not None})
    except WriteError:
        raise
    except OSError as exc:
        raise WriteError(f"{path}: cannot write it ({exc.strerror or exc})") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise WriteError(f"{path}: {str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}") from None

