"""PLY (Stanford polygon file): ascii, binary little and big endian.

The vertex element is the point cloud; faces and other elements are ignored.
Binary vertices are read in chunks straight into the output arrays (no copy of
the whole file in memory); ascii vertices with pandas' C parser. Custom scalar
fields keep their name (CloudCompare's ``scalar_<name>`` spelling is accepted
and the prefix stripped).

Written files are ``binary_little_endian`` by default, with ``x y z`` as
double, colour as ``red green blue`` uchar, normals as ``nx ny nz`` float and
``label`` as an int property.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import ReadError
from ..progress import progress
from ..types import PointCloud
from . import _common

EXTENSIONS = (".ply",)
FORMATS = ("binary_little_endian", "binary_big_endian", "ascii")

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int", "u4": "uint", "f4": "float", "f8": "double"}
_MAX_HEADER = 1 << 20


@dataclass
class _Element:
    name: str
    count: int
    props: list  # (name, type) or (name, "list", count_type, item_type)

    @property
    def has_list(self) -> bool:
        return any(len(p) > 2 for p in self.props)

    def dtype(self, endian: str) -> np.dtype:
        return np.dtype([(p[0], endian + _TYPES[p[1]]) for p in self.props])


@dataclass
class _Header:
    format: str
    elements: list
    length: int  # bytes
    lines: int
    comments: list


def _read_header(path) -> _Header:
    with open(path, "rb") as f:
        head = f.read(_MAX_HEADER)
    if not head.startswith(b"ply"):
        raise ReadError(f"{path}: not a PLY file (it does not start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise ReadError(f"{path}: truncated or corrupt PLY header (no 'end_header' line)")
    nl = head.find(b"\n", end)
    if nl < 0:
        raise ReadError(f"{path}: truncated PLY file (nothing after 'end_header')")
    text = head[: nl + 1].decode("ascii", errors="replace")
    lines = text.splitlines()
    fmt, elements, comments = None, [], []
    for i, line in enumerate(lines[1:-1], start=2):
        tok = line.split()
        if not tok:
            continue
        try:
            if tok[0] == "format":
                fmt = tok[1]
                if fmt not in FORMATS:
                    raise ValueError
            elif tok[0] == "element":
                elements.append(_Element(tok[1], int(tok[2]), []))
                if elements[-1].count < 0:
                    raise ValueError
            elif tok[0] == "property":
                if not elements:
                    raise ValueError
                if tok[1] == "list":
                    if tok[2] not in _TYPES or tok[3] not in _TYPES:
                        raise ValueError
                    elements[-1].props.append((tok[4], "list", tok[2], tok[3]))
                else:
                    if tok[1] not in _TYPES:
                        raise ValueError
                    elements[-1].props.append((tok[2], tok[1]))
            elif tok[0] in ("comment", "obj_info"):
                comments.append(line[len(tok[0]) :].strip())
            else:
                raise ValueError
        except (ValueError, IndexError):
            raise ReadError(f"{path}: corrupt PLY header, line {i}: {line.strip()!r}") from None
    if fmt is None:
        raise ReadError(f"{path}: corrupt PLY header (no 'format' line)")
    return _Header(fmt, elements, nl + 1, len(lines), comments)


def _vertex(path, header: _Header) -> tuple[_Element, int, int]:
    """The vertex element, its byte offset (binary) and line offset (ascii) after the header."""
    byte_off, line_off = header.length, header.lines
    for el in header.elements:
        if el.name == "vertex":
            return el, byte_off, line_off
        line_off += el.count  # ascii: one line per item, lists included
        if byte_off >= 0 and el.has_list:
            byte_off = -1  # binary offset unknown without parsing the lists: plyfile fallback
        elif byte_off >= 0:
            byte_off += el.count * el.dtype("<").itemsize
    raise ReadError(f"{path}: the PLY file has no 'vertex' element")


class _Layout:
    """What is needed to pull vertices out of a PLY file."""

    def __init__(self, path):
        self.path = path
        self.header = _read_header(path)
        self.vertex, self.byte_offset, self.line_offset = _vertex(path, self.header)
        self.n = self.vertex.count
        names = [p[0] for p in self.vertex.props if len(p) == 2]
        self.plan = _common.plan_fields(names, path)
        self.binary = self.header.format != "ascii"
        self.endian = "<" if self.header.format == "binary_little_endian" else ">"
        self.simple = self.binary and not self.vertex.has_list and self.byte_offset >= 0
        if self.simple:
            self.dtype = self.vertex.dtype(self.endian)
            need = self.byte_offset + self.n * self.dtype.itemsize
            size = os.path.getsize(path)
            if size < need:
                raise ReadError(
                    f"{path}: truncated PLY file: the header declares {self.n:,} vertices "
                    f"({need:,} bytes) but the file holds {size:,} bytes"
                )

    def binary_chunks(self, chunk=_common.CHUNK_POINTS):
        """Structured arrays of up to ``chunk`` vertices, in file order."""
        with open(self.path, "rb") as f:
            f.seek(self.byte_offset)
            left = self.n
            while left > 0:
                k = min(chunk, left)
                block = np.fromfile(f, dtype=self.dtype, count=k)
                if len(block) < k:
                    raise ReadError(f"{self.path}: truncated PLY file (vertex data ends early)")
                left -= k
                yield block

    def ascii_chunks(self, chunk=_common.CHUNK_POINTS):
        """DataFrames of up to ``chunk`` vertex lines (columns by property position)."""
        import pandas as pd

        from .text import numeric_error_line

        props = [p[0] for p in self.vertex.props]
        if self.vertex.has_list:
            raise _NeedPlyfile
        try:
            reader = pd.read_csv(
                self.path, sep=r"\s+", header=None, skiprows=self.line_offset, nrows=self.n,
                names=list(range(len(props))), index_col=False, dtype=np.float64, engine="c", chunksize=chunk,
            )
            got = 0
            for df in reader:
                got += len(df)
                df.columns = [props[c] for c in df.columns]
                yield df
        except (ValueError, pd.errors.ParserError):
            line = numeric_error_line(self.path, self.line_offset, sep=None, ncols=len(props), max_rows=self.n)
            raise ReadError(f"{self.path}: line {line}: not a row of {len(props)} numbers") from None
        except pd.errors.EmptyDataError:
            got = 0
        if got < self.n:
            raise ReadError(f"{self.path}: truncated PLY file: the header declares {self.n:,} vertices, found {got:,}")


class _NeedPlyfile(Exception):
    pass


def _read_plyfile(path, plan):
    """Fallback for unusual layouts (list properties in or before the vertex element)."""
    import plyfile

    try:
        data = plyfile.PlyData.read(str(path))
        v = data["vertex"].data
    except Exception as exc:
        raise ReadError(f"{path}: corrupt PLY file ({exc})") from None
    return _common.assemble(plan, lambda name: v[name])


def read(path, max_memory_bytes=None) -> PointCloud:
    """Read the vertices of a PLY file.

    Parameters
    ----------
    path : str or Path
    max_memory_bytes : int, optional
        Memory budget; the default is 60 % of the available memory.

    Returns
    -------
    PointCloud
    """
    lay = _Layout(path)
    _common.check_memory(path, lay.n, _common.attribute_bytes(lay.plan), max_memory_bytes)
    if lay.n == 0:
        return _common.finish(path, np.empty((0, 3)), {})
    if lay.simple:
        xyz = np.empty((lay.n, 3))
        attrs: dict = {}
        start = 0
        coords = lay.plan.coords
        rest = _common.FieldPlan(coords, lay.plan.attributes)
        stage = f"reading {os.path.basename(str(path))}"
        for block in progress(lay.binary_chunks(), stage, total=-(-lay.n // _common.CHUNK_POINTS)):
            stop = start + len(block)
            for i, c in enumerate(coords):  # field to column, no intermediate (k, 3) array
                xyz[start:stop, i] = block[c]
            a = _common.assemble_attributes(rest, lambda name: block[name])
            for k, v in a.items():
                if k not in attrs:
                    attrs[k] = np.empty((lay.n,) + v.shape[1:], dtype=v.dtype)
                attrs[k][start:stop] = v
            start = stop
        return _common.finish(path, xyz, attrs)
    if lay.binary:
        xyz, attrs = _read_plyfile(path, lay.plan)
        return _common.finish(path, xyz, attrs)
    try:
        frames = list(lay.ascii_chunks())
    except _NeedPlyfile:
        xyz, attrs = _read_plyfile(path, lay.plan)
        return _common.finish(path, xyz, attrs)
    import pandas as pd

    df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    types = {p[0]: _TYPES[p[1]] for p in lay.vertex.props if len(p) == 2}

    def get(name):
        col = df[name].to_numpy()
        # the declared type (pandas parsed everything as float64)
        return col.astype(types[name]) if types[name].startswith("f") else np.nan_to_num(col).astype(types[name])

    xyz, attrs = _common.assemble(lay.plan, get)
    return _common.finish(path, xyz, attrs)


def stream(path, **_) -> _common.Stream:
    """Coordinates in chunks, for :func:`scan2ifc.io.info.info`."""
    lay = _Layout(path)
    cx, cy, cz = lay.plan.coords

    def chunks():
        if lay.n == 0:
            return
        if lay.simple:
            for block in lay.binary_chunks():
                xyz = np.empty((len(block), 3))
                xyz[:, 0], xyz[:, 1], xyz[:, 2] = block[cx], block[cy], block[cz]
                yield xyz
        elif lay.binary:
            xyz, _ = _read_plyfile(path, lay.plan)
            yield xyz
        else:
            try:
                for df in lay.ascii_chunks():
                    yield df[[cx, cy, cz]].to_numpy(np.float64)
            except _NeedPlyfile:
                yield _read_plyfile(path, lay.plan)[0]

    return _common.Stream(
        format=f"PLY {lay.header.format}", point_count=lay.n, fields=lay.plan.names, chunks=chunks(),
        details={"elements": {e.name: e.count for e in lay.header.elements}},
    )


def _ply_type(values: np.ndarray, name: str) -> str:
    """The PLY property type (numpy code) a column is written as."""
    dt = values.dtype
    if name == "label" or name in ("instance", "scan_index"):
        return "i4"
    if dt.kind == "f":
        return "f8" if dt.itemsize > 4 else "f4"
    if dt.kind in "ib" or dt.kind == "u":
        code = f"{'u' if dt.kind in 'ub' else 'i'}{min(dt.itemsize, 4)}"
        if dt.itemsize > 4:  # PLY has no 64-bit integers
            lo, hi = (values.min(), values.max()) if len(values) else (0, 0)
            if np.iinfo(np.int32).min <= lo and hi <= np.iinfo(np.int32).max:
                return "i4"
            return "f8"
        return code
    raise ValueError(f"attribute {name!r} has dtype {dt}, which PLY cannot store")


def write(cloud: PointCloud, path, format: str = "binary_little_endian", comments=()) -> None:
    """Write a cloud as PLY (``path`` is the final file; the caller handles atomicity).

    Parameters
    ----------
    format : {"binary_little_endian", "binary_big_endian", "ascii"}
    comments : extra header comment lines
    """
    if format not in FORMATS:
        raise ValueError(f"unknown PLY format {format!r}; use one of {', '.join(FORMATS)}")
    cols = [("x", cloud.xyz[:, 0]), ("y", cloud.xyz[:, 1]), ("z", cloud.xyz[:, 2])]
    cols += _common.flat_columns(cloud)
    types = ["f8", "f8", "f8"] + [_ply_type(v, n) for n, v in cols[3:]]
    names = [n.replace(" ", "_") for n, _ in cols]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate field names: {names}")
    endian = ">" if format == "binary_big_endian" else "<"
    dtype = np.dtype([(n, endian + t) for n, t in zip(names, types)])
    lines = ["ply", f"format {format} 1.0", "comment written by scan2ifc"]
    lines += [f"comment {c}" for c in comments]
    lines.append(f"element vertex {len(cloud)}")
    lines += [f"property {_NAMES[t]} {n}" for n, t in zip(names, types)]
    lines.append("end_header")
    n = len(cloud)
    with open(path, "wb") as f:
        f.write(("\n".join(lines) + "\n").encode("ascii"))
        for start in range(0, n, _common.CHUNK_POINTS):
            stop = min(n, start + _common.CHUNK_POINTS)
            if format == "ascii":
                fmt = ["%.17g" if t == "f8" else "%.9g" if t == "f4" else "%d" for t in types]
                block = np.column_stack([v[start:stop].astype(np.float64) for _, v in cols])
                np.savetxt(f, block, fmt=fmt, delimiter=" ")
            else:
                rec = np.empty(stop - start, dtype=dtype)
                for nm, (_, v) in zip(names, cols):
                    rec[nm] = v[start:stop]
                rec.tofile(f)
