"""PCD v0.7 (Point Cloud Library): ascii, binary and binary_compressed.

The header is parsed here and the data read with numpy (binary data in
chunks, ascii with pandas); binary_compressed needs LZF, from the ``python-neo-lzf``
package that pypcd4 depends on. Packed ``rgb``/``rgba`` fields (a float or
uint32 holding 0xAARRGGBB) become ``rgb``; ``normal_x/y/z`` become
``normals``. Organised clouds (HEIGHT > 1, a depth camera's pixel grid) mark
invalid pixels as NaN or 0, 0, 0: those are dropped. VIEWPOINT is reported by
:func:`stream` but not applied, as PCL does.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import numpy as np

from ..errors import ReadError
from ..types import PointCloud
from . import _common

EXTENSIONS = (".pcd",)
ENCODINGS = ("binary", "ascii", "binary_compressed")
_TYPE = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8",
         ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8"}
_MAX_HEADER = 1 << 16


@dataclass
class _Header:
    fields: list
    sizes: list
    types: list
    counts: list
    width: int
    height: int
    viewpoint: list
    points: int
    data: str
    length: int  # bytes up to the data
    lines: int

    def dtype(self) -> np.dtype:
        parts = []
        for i, (f, s, t, c) in enumerate(zip(self.fields, self.sizes, self.types, self.counts)):
            name = f if f != "_" else f"_pad{i}"
            parts.append((name, "<" + _TYPE[(t, s)], (c,)) if c > 1 else (name, "<" + _TYPE[(t, s)]))
        return np.dtype(parts)


def _read_header(path) -> _Header:
    with open(path, "rb") as f:
        head = f.read(_MAX_HEADER)
    pos, lineno = 0, 0
    meta: dict = {}
    while True:
        nl = head.find(b"\n", pos)
        if nl < 0:
            raise ReadError(f"{path}: truncated or corrupt PCD header (no DATA line)")
        line = head[pos:nl].decode("ascii", errors="replace").strip()
        pos, lineno = nl + 1, lineno + 1
        if not line or line.startswith("#"):
            continue
        key, _, rest = line.partition(" ")
        meta[key.upper()] = rest.split()
        if key.upper() == "DATA":
            break
    try:
        fields = meta["FIELDS"]
        n = len(fields)
        sizes = [int(v) for v in meta["SIZE"]]
        types = [v.upper() for v in meta["TYPE"]]
        counts = [int(v) for v in meta.get("COUNT", ["1"] * n)]
        width = int(meta["WIDTH"][0])
        height = int(meta.get("HEIGHT", ["1"])[0])
        points = int(meta.get("POINTS", [str(width * height)])[0])
        viewpoint = [float(v) for v in meta.get("VIEWPOINT", ["0", "0", "0", "1", "0", "0", "0"])]
        data = meta["DATA"][0].lower()
    except (KeyError, IndexError, ValueError) as exc:
        raise ReadError(f"{path}: corrupt PCD header ({'no ' + str(exc) if isinstance(exc, KeyError) else exc})") from None
    if not (len(sizes) == len(types) == len(counts) == n):
        raise ReadError(f"{path}: corrupt PCD header (FIELDS, SIZE, TYPE and COUNT differ in length)")
    for s, t in zip(sizes, types):
        if (t, s) not in _TYPE:
            raise ReadError(f"{path}: corrupt PCD header (unknown field type {t}{s})")
    if data not in ENCODINGS:
        raise ReadError(f"{path}: unsupported PCD DATA encoding {data!r} (use {', '.join(ENCODINGS)})")
    if points != width * height:
        raise ReadError(f"{path}: corrupt PCD header (POINTS {points} != WIDTH {width} x HEIGHT {height})")
    return _Header(fields=fields, sizes=sizes, types=types, counts=counts, width=width, height=height,
        viewpoint=viewpoint, points=points, data=data, length=pos, lines=lineno)


class _Layout:
    def __init__(self, path):
        self.path = path
        self.h = _read_header(path)
        self.dtype = self.h.dtype()
        self.n = self.h.points
        self.plan = _common.plan_fields(self.h.fields, path, skip=["_"])
        self.organised = self.h.height > 1
        if self.h.data == "binary":
            need = self.h.length + self.n * self.dtype.itemsize
            size = os.path.getsize(path)
            if size < need:
                raise ReadError(
                    f"{path}: truncated PCD file: the header declares {self.n:,} points "
                    f"({need:,} bytes) but the file holds {size:,} bytes"
                )

    @property
    def names(self) -> tuple:
        return self.plan.names

    def blocks(self, chunk=_common.CHUNK_POINTS):
        """Structured arrays of points (binary: in chunks; compressed and ascii: all at once)."""
        h = self.h
        if h.data == "binary":
            with open(self.path, "rb") as f:
                f.seek(h.length)
                left = self.n
                while left > 0:
                    k = min(chunk, left)
                    block = np.fromfile(f, dtype=self.dtype, count=k)
                    if len(block) < k:
                        raise ReadError(f"{self.path}: truncated PCD file (point data ends early)")
                    left -= k
                    yield block
        elif h.data == "binary_compressed":
            yield self._decompress()
        else:
            yield self._ascii()

    def _decompress(self) -> np.ndarray:
        try:
            import lzf
        except ImportError:
            raise ReadError(
                f"{self.path}: binary_compressed PCD needs the lzf module (pip install python-neo-lzf)"
            ) from None
        with open(self.path, "rb") as f:
            f.seek(self.h.length)
            sizes = f.read(8)
            if len(sizes) < 8:
                raise ReadError(f"{self.path}: truncated PCD file (no compressed data)")
            csize, usize = struct.unpack("<II", sizes)
            comp = f.read(csize)
        if len(comp) < csize:
            raise ReadError(f"{self.path}: truncated PCD file (compressed data ends early)")
        if usize != self.n * self.dtype.itemsize:
            raise ReadError(f"{self.path}: corrupt PCD file (uncompressed size {usize} does not match the header)")
        raw = lzf.decompress(comp, usize) if usize else b""
        if raw is None or len(raw) != usize:
            raise ReadError(f"{self.path}: corrupt PCD file (LZF data does not decompress)")
        # binary_compressed stores each field's values contiguously (column-major)
        out = np.empty(self.n, dtype=self.dtype)
        pos = 0
        for name in self.dtype.names:
            ft = self.dtype.fields[name][0]
            nbytes = ft.itemsize * self.n
            out[name] = np.frombuffer(raw, dtype=ft.base, count=self.n * max(1, int(np.prod(ft.shape))), offset=pos).reshape((self.n,) + ft.shape)
            pos += nbytes
        return out

    def _ascii(self) -> np.ndarray:
        import pandas as pd

        from .text import numeric_error_line

        ncols = sum(self.h.counts)
        try:
            df = pd.read_csv(
                self.path, sep=r"\s+", header=None, skiprows=self.h.lines, nrows=self.n,
                dtype=np.float64, engine="c", names=list(range(ncols)), index_col=False,
            )
        except (ValueError, pd.errors.ParserError):
            line = numeric_error_line(self.path, self.h.lines, None, ncols, max_rows=self.n)
            raise ReadError(f"{self.path}: line {line}: not a row of {ncols} numbers") from None
        except pd.errors.EmptyDataError:
            df = pd.DataFrame(np.empty((0, ncols)))
        if len(df) < self.n:
            raise ReadError(f"{self.path}: truncated PCD file: the header declares {self.n:,} points, found {len(df):,}")
        vals = df.to_numpy()
        out = np.empty(self.n, dtype=self.dtype)
        col = 0
        for name, c in zip(self.dtype.names, self.h.counts):
            ft = self.dtype.fields[name][0]
            block = vals[:, col : col + c]
            col += c
            if name.lower() in ("rgb", "rgba") and ft.base.kind == "f":
                # PCL writes packed float colour in ascii as the float value
                out[name] = block[:, 0].astype(np.float32)
            elif ft.base.kind in "iu":
                out[name] = np.nan_to_num(block.reshape((self.n,) + ft.shape)).astype(ft.base)
            else:
                out[name] = block.reshape((self.n,) + ft.shape)
        return out

    def convert(self, block) -> tuple[np.ndarray, dict]:
        return _common.assemble(self.plan, lambda name: block[name])


def read(path, max_memory_bytes=None) -> PointCloud:
    """Read a PCD file (organised clouds lose their invalid pixels).

    Parameters
    ----------
    path : str or Path
    max_memory_bytes : int, optional
        Memory budget; the default is 60 % of the available memory.
    """
    lay = _Layout(path)
    per = _common.attribute_bytes(lay.plan) + 3 + (lay.dtype.itemsize if lay.h.data != "binary" else 0)
    _common.check_memory(path, lay.n, per, max_memory_bytes)
    if lay.n == 0:
        raise ReadError(f"{path}: the file holds no points")
    parts = [lay.convert(b) for b in lay.blocks()]
    xyz = np.concatenate([p[0] for p in parts]) if len(parts) > 1 else parts[0][0]
    attrs = {k: (np.concatenate([p[1][k] for p in parts]) if len(parts) > 1 else parts[0][1][k]) for k in parts[0][1]}
    return _common.finish(path, xyz, attrs, organised=lay.organised)


def stream(path, **_) -> _common.Stream:
    """Coordinates in chunks, for :func:`scan2ifc.io.info.info`."""
    lay = _Layout(path)
    cx, cy, cz = lay.plan.coords

    def chunks():
        if lay.n == 0:
            return
        for b in lay.blocks():
            yield np.stack([b[cx], b[cy], b[cz]], axis=1).astype(np.float64)

    return _common.Stream(
        format=f"PCD {lay.h.data}", point_count=lay.n, fields=lay.names, chunks=chunks(),
        organised=lay.organised,
        details={"width": lay.h.width, "height": lay.h.height, "viewpoint": lay.h.viewpoint},
    )


def _pcd_type(values: np.ndarray) -> tuple[str, int]:
    dt = values.dtype
    if dt.kind == "b":
        return "U", 1
    if dt.kind == "f":
        return "F", 8 if dt.itemsize > 4 else 4
    if dt.kind in "iu":
        return ("I" if dt.kind == "i" else "U"), dt.itemsize
    raise ValueError(f"dtype {dt} cannot be stored in PCD")


def write(cloud: PointCloud, path, encoding: str = "binary") -> None:
    """Write PCD v0.7.

    PCD has no offset field: ``x y z`` are float32 (as PCL expects) unless a
    coordinate exceeds 1 km, then float64 so survey coordinates keep their
    millimetres. Colour is PCL's packed float ``rgb``, normals ``normal_x/y/z``.

    Parameters
    ----------
    encoding : {"binary", "ascii", "binary_compressed"}
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown PCD encoding {encoding!r}; use one of {', '.join(ENCODINGS)}")
    big = len(cloud) and np.abs(cloud.xyz).max() > _common.LARGE_COORDINATE
    cols: list = [(c, cloud.xyz[:, i].astype(np.float64 if big else np.float32)) for i, c in enumerate("xyz")]
    for name, values in _common.flat_columns(cloud):
        if name in ("red", "green", "blue"):
            continue
        pcl = {"nx": "normal_x", "ny": "normal_y", "nz": "normal_z"}.get(name, name)
        if name == "label":
            values = values.astype(np.uint32) if values.min(initial=0) >= 0 else values.astype(np.int32)
        cols.append((pcl, values))
    if cloud.rgb is not None:
        rgb = _common.to_rgb8([cloud.rgb[:, i] for i in range(3)]).astype(np.uint32)
        packed = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
        cols.insert(3, ("rgb", packed.view(np.float32)))  # PCL's packed float colour
    types = [_pcd_type(v) for _, v in cols]
    n = len(cloud)
    head = [
        "# .PCD v0.7 - Point Cloud Data file format (written by scan2ifc)",
        "VERSION 0.7",
        "FIELDS " + " ".join(c for c, _ in cols),
        "SIZE " + " ".join(str(s) for _, s in types),
        "TYPE " + " ".join(t for t, _ in types),
        "COUNT " + " ".join("1" for _ in cols),
        f"WIDTH {n}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {n}",
        f"DATA {encoding}",
    ]
    dtype = np.dtype([(c, "<" + _TYPE[t]) for (c, _), t in zip(cols, types)])
    with open(path, "wb") as f:
        f.write(("\n".join(head) + "\n").encode("ascii"))
        if encoding == "ascii":
            fmts = []
            for (c, _), (t, s) in zip(cols, types):
                fmts.append("%.9g" if c == "rgb" else "%.17g" if (t, s) == ("F", 8) else "%.9g" if t == "F" else "%d")
            block = np.column_stack([v.astype(np.float64) for _, v in cols])
            np.savetxt(f, block, fmt=fmts, delimiter=" ")
        elif encoding == "binary":
            for start in range(0, n, _common.CHUNK_POINTS):
                stop = min(n, start + _common.CHUNK_POINTS)
                rec = np.empty(stop - start, dtype=dtype)
                for c, v in cols:
                    rec[c] = v[start:stop]
                rec.tofile(f)
        else:
            try:
                import lzf
            except ImportError:
                raise ValueError("binary_compressed PCD needs the lzf module (pip install python-neo-lzf)") from None

            # column-major, as PCL reads it
            raw = b"".join(np.ascontiguousarray(v.astype(dtype.fields[c][0])).tobytes() for c, v in cols)
            # room for LZF's worst case (incompressible data grows by about 1/32)
            comp = lzf.compress(raw, len(raw) + len(raw) // 16 + 64) if raw else b""
            if comp is None:
                raise ValueError("LZF could not compress the data; write binary instead")
            f.write(struct.pack("<II", len(comp), len(raw)))
            f.write(comp)
