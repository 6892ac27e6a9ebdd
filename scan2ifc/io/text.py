"""Text point clouds: XYZ, TXT, CSV, PTS, ASC as CloudCompare and other tools write them.

* separators: space/tab, comma, semicolon (then a decimal comma is accepted);
* an optional header line: the first line that is not all numbers
  (CloudCompare writes ``//X,Y,Z,R,G,B,...``); ``#`` and ``//`` comment lines
  before the data are skipped;
* an optional leading point-count line (PTS always has one; PTS files with
  several scans repeat it before every block);
* columns ``X Y Z [R G B] [more]`` when there is no header (PTS:
  ``X Y Z [intensity] [R G B]``), or any layout through ``columns=``, e.g.
  ``columns="x,y,z,_,intensity,r,g,b"`` (``_`` skips a column).

The data rows go through pandas' C parser; a non-numeric row is reported with
its line number.
"""

from __future__ import annotations

import io
import logging
import os
import re
from dataclasses import dataclass

import numpy as np

from ..errors import ReadError
from ..types import PointCloud
from . import _common

log = logging.getLogger(__name__)

EXTENSIONS = (".xyz", ".txt", ".csv", ".pts", ".asc")
DELIMITERS = {"space": None, "whitespace": None, "tab": None, "comma": ",", "semicolon": ";", ",": ",", ";": ";", " ": None, "\t": None}
_SKIP = ("_", "skip", "-", "")
_SNIFF_BYTES = 1 << 16
_NUM = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.IGNORECASE)


def _is_number(tok: str, decimal: str = ".") -> bool:
    if decimal == ",":
        tok = tok.replace(",", ".")
    return bool(_NUM.match(tok))


def _split(line: str, sep: str | None) -> list[str]:
    if sep is None:
        return line.split()
    parts = [p.strip() for p in line.strip().split(sep)]
    if parts and parts[-1] == "":  # a trailing separator
        parts.pop()
    return parts


def _sniff_sep(line: str) -> str | None:
    if ";" in line:
        return ";"
    if "," in line:
        return ","
    return None


@dataclass
class _Layout:
    sep: str | None
    decimal: str
    skip_lines: int  # lines before the first data row
    names: list  # one per column in the file (None for skipped ones)
    ncols: int
    count: int | None  # declared point count (PTS / count line)
    header: list | None
    sample_rows: int
    bytes_per_row: float


def _default_names(ncols: int, sample: np.ndarray, pts: bool) -> list:
    """Column names of a headerless file, guessed from the column count and values."""
    names = ["x", "y", "z"]
    rest = ncols - 3
    if pts:
        if rest in (1, 4):
            names.append("intensity")
            rest -= 1
        if rest >= 3:
            names += ["red", "green", "blue"]
            rest -= 3
    else:
        if rest >= 3 and len(sample):
            cols = sample[:, 3:6]
            colourish = np.all(np.isfinite(cols)) and np.all(cols == np.round(cols)) and cols.min() >= 0 and cols.max() <= 65535
            unit = np.all(np.isfinite(cols)) and np.allclose(np.linalg.norm(cols, axis=1), 1.0, atol=1e-3)
            if colourish and not unit:
                names += ["red", "green", "blue"]
                rest -= 3
            elif unit:
                names += ["nx", "ny", "nz"]
                rest -= 3
        if rest >= 3 and len(names) == 6 and len(sample):
            cols = sample[:, 6:9]
            if np.all(np.isfinite(cols)) and np.allclose(np.linalg.norm(cols, axis=1), 1.0, atol=1e-3):
                names += ["nx", "ny", "nz"]
                rest -= 3
        if rest == 1:
            names.append("intensity")
            rest = 0
    start = len(names)
    names += [f"field_{i + 1}" for i in range(start, ncols)]
    return names


def _parse_columns(columns) -> list:
    if isinstance(columns, str):
        columns = re.split(r"[,\s;]+", columns.strip())
    out = []
    for c in columns:
        c = str(c).strip()
        low = c.lower()
        out.append(None if low in _SKIP else {"r": "red", "g": "green", "b": "blue", "i": "intensity"}.get(low, c))
    return out


def _layout(path, columns=None, delimiter=None, skip_rows=0) -> _Layout:
    pts = str(path).lower().endswith(".pts")
    with open(path, "rb") as f:
        head = f.read(_SNIFF_BYTES)
    if not head.strip():
        raise ReadError(f"{path}: the file holds no points (it is empty)")
    if b"\0" in head:
        raise ReadError(f"{path}: not a text point cloud (it contains binary data)")
    text = head.decode("utf-8", errors="replace")
    lines = text.splitlines()
    if re.match(r"\s*(ncols|nrows)\s+\d+", text, re.IGNORECASE):
        raise ReadError(f"{path}: an ESRI ASCII raster grid (ncols/nrows header), not a point cloud")
    if len(head) == _SNIFF_BYTES and len(lines) > 1:
        lines = lines[:-1]  # the last one may be cut off
    i = int(skip_rows)
    count = None
    header = None
    sep = DELIMITERS.get(delimiter, delimiter) if delimiter is not None else None
    sniffed = delimiter is None
    # leading blank, comment, header and count lines
    while i < len(lines):
        line = lines[i].strip()
        if not line:
            i += 1
            continue
        if sniffed:
            sep = _sniff_sep(line.lstrip("/#"))
        toks = _split(line.lstrip("/#").strip(), sep)
        decimal = "," if sep == ";" and any("," in t for t in toks) else "."
        if len(toks) == 1 and re.fullmatch(r"\d+", toks[0]):
            count = (count or 0) + int(toks[0])
            i += 1
            continue
        if all(_is_number(t, decimal) for t in toks) and not line.startswith(("#", "//")):
            break
        if line.startswith(("#", "//")) and not header_like(toks):
            i += 1
            continue
        header = [t.strip().strip('"').strip("'") for t in toks]
        i += 1
    else:
        if count == 0:
            raise ReadError(f"{path}: the file holds no points (its point count line says 0)")
        raise ReadError(f"{path}: the file holds no points (no numeric data rows)")
    first = lines[i].strip()
    if sniffed:
        sep = _sniff_sep(first)
    toks = _split(first, sep)
    decimal = "," if sep == ";" and any("," in t for t in toks) else "."
    ncols = len(toks)
    bad = [t for t in toks if not _is_number(t, decimal)]
    if bad:
        raise ReadError(f"{path}: line {i + 1}: not a number: {bad[0]!r}")
    # a sample of data rows for the column guess and the memory estimate
    sample_lines = [ln for ln in lines[i : i + 200] if ln.strip() and not ln.lstrip().startswith(("#", "//"))]
    rows = []
    for ln in sample_lines:
        t = _split(ln, sep)
        if len(t) == ncols and all(_is_number(v, decimal) for v in t):
            rows.append([float(v.replace(",", ".")) if decimal == "," else float(v) for v in t])
    sample = np.array(rows, dtype=np.float64).reshape(-1, ncols)
    bytes_per_row = max(1.0, sum(len(ln) + 1 for ln in sample_lines) / max(1, len(sample_lines)))

    if columns is not None:
        names = _parse_columns(columns)
        if len(names) > ncols:
            raise ReadError(f"{path}: columns names {len(names)} columns but line {i + 1} has {ncols} values")
        names += [None] * (ncols - len(names))
    elif header is not None:
        if len(header) != ncols:
            raise ReadError(
                f"{path}: the header names {len(header)} columns but line {i + 1} has {ncols} values "
                f"(use columns= / --columns to name them)"
            )
        names = list(header)
    else:
        if ncols < 3:
            raise ReadError(f"{path}: line {i + 1}: {ncols} values, a point needs at least x y z")
        names = _default_names(ncols, sample, pts)
    return _Layout(sep, decimal, i, names, ncols, count, header, len(sample), bytes_per_row)


def header_like(toks) -> bool:
    """A comment line that names columns (has x, y and z among its words)."""
    low = {t.strip().lower().lstrip("/#") for t in toks}
    return {"x", "y", "z"} <= low


def numeric_error_line(path, skip_lines: int, sep, ncols: int, max_rows: int | None = None, decimal: str = ".") -> int:
    """1-based number of the first data line that is not ``ncols`` numbers (0 if none)."""
    rows = 0
    with open(path, encoding="utf-8", errors="replace") as f:
        for lineno, line in enumerate(f, start=1):
            if lineno <= skip_lines:
                continue
            s = line.strip()
            if not s:
                continue
            toks = _split(s, sep)
            if len(toks) == 1 and re.fullmatch(r"\d+", toks[0]):
                continue  # a PTS block's count line
            if len(toks) != ncols or not all(_is_number(t, decimal) for t in toks):
                return lineno
            rows += 1
            if max_rows is not None and rows >= max_rows:
                break
    return 0


def _reader(path, lay: _Layout, chunksize=None):
    import pandas as pd

    # every column is parsed: with usecols pandas would silently cut rows that
    # have too many values; index_col=False accepts a trailing separator

    return pd.read_csv(
        path,
        sep=lay.sep if lay.sep is not None else r"\s+",
        header=None,
        skiprows=lay.skip_lines,
        names=list(range(lay.ncols)),
        index_col=False,
        dtype=np.float64,
        decimal=lay.decimal,
        skipinitialspace=True,
        skip_blank_lines=True,
        comment=None,
        engine="c",
        chunksize=chunksize,
    )


def _frames(path, lay: _Layout, chunksize=None):
    """DataFrames of the data rows; parse errors become one-line ReadErrors."""
    import pandas as pd

    try:
        reader = _reader(path, lay, chunksize)
        frames = [reader] if chunksize is None else reader
        for df in frames:
            # PTS files with several scans repeat a count line before each block
            if lay.ncols > 1:
                others = [c for c in df.columns if c != 0]
                if others:
                    sep_rows = df[others].isna().all(axis=1).to_numpy()
                    if sep_rows.any():
                        df = df[~sep_rows]
            yield df
    except (ValueError, pd.errors.ParserError):
        line = numeric_error_line(path, lay.skip_lines, lay.sep, lay.ncols, decimal=lay.decimal)
        if line:
            raise ReadError(f"{path}: line {line}: not a row of {lay.ncols} numbers") from None
        raise ReadError(f"{path}: unreadable text point cloud") from None


def _plan(path, lay: _Layout):
    named = [(j, n) for j, n in enumerate(lay.names) if n is not None]
    if len({n for _, n in named}) != len(named):
        raise ReadError(f"{path}: duplicate column names: {[n for _, n in named]}")
    plan = _common.plan_fields([n for _, n in named], path)
    index = {n: j for j, n in named}
    return plan, index


def read(path, columns=None, delimiter=None, skip_rows: int = 0, max_memory_bytes=None) -> PointCloud:
    """Read a text point cloud.

    Parameters
    ----------
    path : str or Path
    columns : str or list of str, optional
        Name of every column in file order, e.g. ``"x,y,z,r,g,b,intensity,label"``;
        ``_`` skips a column. Overrides the header.
    delimiter : {None, "space", "tab", "comma", "semicolon", ",", ";"}
        None detects it from the first data line.
    skip_rows : int
        Lines to skip before anything else (e.g. a foreign preamble).
    max_memory_bytes : int, optional
        Memory budget; the default is 60 % of the available memory.
    """
    lay = _layout(path, columns, delimiter, skip_rows)
    plan, index = _plan(path, lay)
    n_est = lay.count or int(os.path.getsize(path) / lay.bytes_per_row) + 1
    # pandas parses every column to float64 first, then the conventional arrays are made
    _common.check_memory(path, n_est, 8 * lay.ncols + _common.attribute_bytes(plan), max_memory_bytes)
    frames = list(_frames(path, lay))
    import pandas as pd

    df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    if len(df) == 0:
        raise ReadError(f"{path}: the file holds no points")
    if lay.count is not None and len(df) < lay.count:
        # fewer rows than the count line declares: the file ends early (a cut copy, a full disk)
        raise ReadError(f"{path}: truncated: its point count line says {lay.count:,} points, the file holds "
                        f"{len(df):,}")
    if lay.count is not None and lay.count != len(df):
        log.warning("%s: its point count line says %d, the file holds %d points", path, lay.count, len(df))
    xyz, attrs = _common.assemble(plan, lambda name: df[index[name]].to_numpy())
    return _common.finish(path, xyz, attrs)


def stream(path, columns=None, delimiter=None, skip_rows: int = 0, **_) -> _common.Stream:
    """Coordinates in chunks, for :func:`scan2ifc.io.info.info`."""
    lay = _layout(path, columns, delimiter, skip_rows)
    plan, index = _plan(path, lay)
    cols = [index[c] for c in plan.coords]

    def chunks():
        for df in _frames(path, lay, chunksize=_common.CHUNK_POINTS):
            yield df[cols].to_numpy(np.float64)

    sep = {None: "space", ",": "comma", ";": "semicolon"}[lay.sep]
    return _common.Stream(
        format=f"{'PTS' if str(path).lower().endswith('.pts') else 'text'} "
        f"({sep}-separated{', with header' if lay.header else ''})",
        point_count=lay.count,
        fields=plan.names,
        chunks=chunks(),
        details={"columns": [n or "_" for n in lay.names]},
    )


def write(cloud: PointCloud, path, delimiter=None, header: bool | None = None, precision: int = 6) -> None:
    """Write a text point cloud.

    ``.csv`` gets a comma-separated file with a plain header line
    (``x,y,z,red,green,blue,...``); ``.xyz``/``.txt``/``.asc`` a
    space-separated one with a CloudCompare-style ``//X Y Z ...`` header;
    ``.pts`` a point count line then ``x y z [intensity] [r g b]`` (PTS
    holds nothing else; :func:`scan2ifc.io.write` warns about what is left out).

    Parameters
    ----------
    delimiter : str, optional
        Overrides the separator (``","``, ``";"``, ``" "``, ``"\\t"``).
    header : bool, optional
        Write the header line (default: yes, except for PTS).
    precision : int
        Decimals of the coordinates (6: micrometres).
    """
    ext = os.path.splitext(str(path))[1].lower()
    pts = ext == ".pts"
    n = len(cloud)
    xyz = cloud.xyz
    if pts:
        cols = []
        if cloud.intensity is not None:
            cols.append(("intensity", np.asarray(cloud.intensity)))
        if cloud.rgb is not None:
            rgb = _common.to_rgb8([cloud.rgb[:, i] for i in range(3)])
            cols += [("red", rgb[:, 0]), ("green", rgb[:, 1]), ("blue", rgb[:, 2])]
        header = False if header is None else header
    else:
        cols = _common.flat_columns(cloud)
        header = True if header is None else header
    sep = DELIMITERS.get(delimiter, delimiter) if delimiter is not None else ("," if ext == ".csv" else " ")
    sep = sep or " "
    fmts = [f"%.{precision}f"] * 3
    for _, v in cols:
        # shortest formats that give the same float back: 9 digits for float32, 17 for float64
        fmts.append(("%.9g" if v.dtype.itemsize <= 4 else "%.17g") if v.dtype.kind == "f" else "%d")
    names = ["x", "y", "z"] + [nm for nm, _ in cols]
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        if pts:
            f.write(f"{n}\n")
        if header:
            if ext == ".csv":
                f.write(sep.join(names) + "\n")
            else:
                f.write("//" + sep.join(nm.upper() if nm in ("x", "y", "z") else nm for nm in names) + "\n")
        for start in range(0, n, _common.CHUNK_POINTS):
            stop = min(n, start + _common.CHUNK_POINTS)
            block = np.column_stack([xyz[start:stop]] + [v[start:stop].astype(np.float64) for _, v in cols])
            buf = io.StringIO()
            np.savetxt(buf, block, fmt=fmts, delimiter=sep)
            f.write(buf.getvalue())
