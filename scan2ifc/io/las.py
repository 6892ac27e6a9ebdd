"""LAS 1.2-1.4 and LAZ (through laspy, with the lazrs backend for LAZ).

Coordinates come scaled and offset as the header says (float64); the header
offset becomes the cloud's local origin when it lies near the points.
Classification is always kept as ``classification`` (no mapping to
``label``: the ASPRS codes are not our class codes); 16-bit colour is scaled
to 8 bits; extra-bytes dimensions keep their names; intensity and the other
standard dimensions (gps_time, return_number, ...) are kept unless all zero
(a writer that left them empty).

Files are written as LAS 1.4, point format 6 (7 with colour), scale 0.1 mm and
an offset at the rounded minimum of the points; ``label``, normals and other
attributes go into extra-bytes dimensions.
"""

from __future__ import annotations

import logging
import os
import struct

import numpy as np

from ..errors import ReadError
from ..types import PointCloud
from . import _common

log = logging.getLogger(__name__)

EXTENSIONS = (".las", ".laz")

_SKIP = {"X", "Y", "Z", "red", "green", "blue", "intensity", "classification"}
#: a header offset farther than this from the points is no use as a local origin (float32 keeps 0.1 mm at 2 km)
_NEAR = 2.0e3


#: bytes of a VLR's own header: a file cannot hold more VLRs than fit between the header and the points
_VLR_HEADER = 54


def _check_header(path) -> None:
    """Refuse a public header whose counts cannot be true, before laspy loops over them (a flipped
    byte in the VLR count made it read for tens of seconds)."""

    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(104)
    if len(head) < 104 or head[:4] != b"LASF":
        return  # laspy says what is wrong with it
    header_size, point_offset, n_vlrs = struct.unpack_from("<HII", head, 94)
    if point_offset > size:
        raise ReadError(f"{path}: truncated or corrupt LAS/LAZ file (its points start at byte {point_offset:,}, "
                        f"the file has {size:,})")
    room = max(0, point_offset - header_size)
    if n_vlrs * _VLR_HEADER > room:
        raise ReadError(f"{path}: corrupt LAS/LAZ header (it declares {n_vlrs:,} VLRs in {room:,} bytes)")


def _open(path):
    import laspy

    _check_header(path)
    try:
        return laspy.open(str(path))
    except Exception as exc:  # laspy raises LaspyException, ValueError, struct errors
        raise ReadError(f"{path}: corrupt LAS/LAZ header ({_reason(exc)})") from None


def _reason(exc) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _kept_dims(points) -> list:
    """Dimensions worth an attribute: extra bytes always, standard ones when not all zero
    (return numbers, GPS time, scan angle, ... that a writer left empty carry nothing)."""
    extra = set(points.point_format.extra_dimension_names)
    names = []
    for dim in points.point_format.dimension_names:
        if dim in _SKIP:
            continue
        if dim not in extra and not np.any(np.asarray(points[dim])):
            continue
        names.append(dim)
    return names


def read(path, max_memory_bytes=None) -> PointCloud:
    """Read a LAS or LAZ file.

    Parameters
    ----------
    path : str or Path
    max_memory_bytes : int, optional
        Memory budget; the default is 60 % of the available memory.
    """
    with _open(path) as reader:
        header = reader.header
        n = int(header.point_count)
        _common.check_memory(path, n, 24 + 3 + 4 + 1 + header.point_format.size * 2, max_memory_bytes)
        if n == 0:
            raise ReadError(f"{path}: the file holds no points")
        try:
            las = reader.read()
        except Exception as exc:
            raise ReadError(f"{path}: corrupt or truncated LAS/LAZ data ({_reason(exc)})") from None
    if len(las.points) < n:
        raise ReadError(f"{path}: truncated LAS/LAZ file: the header declares {n:,} points, found {len(las.points):,}")
    xyz = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1).astype(np.float64)
    dims = set(las.point_format.dimension_names)
    attrs: dict = {}
    if {"red", "green", "blue"} <= dims:
        attrs["rgb"] = _common.to_rgb8([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)])
    if "intensity" in dims and np.any(np.asarray(las.intensity)):  # all zero: not recorded
        attrs["intensity"] = np.asarray(las.intensity).astype(np.float32)
    if "classification" in dims:
        attrs["classification"] = np.asarray(las.classification).astype(np.uint8)
    extra = {d: np.asarray(las[d]) for d in _kept_dims(las)}
    if {"nx", "ny", "nz"} <= set(extra):
        attrs["normals"] = np.stack([extra.pop(c) for c in ("nx", "ny", "nz")], axis=1).astype(np.float32)
    for name, values in extra.items():
        attrs[name] = _common.convert_scalar(name, values) if name in ("label", "instance", "scan_index") else values
    offset = np.asarray(header.offsets, dtype=np.float64)
    finite = xyz[np.isfinite(xyz).all(axis=1)]
    if len(finite) and np.max(np.abs(finite - offset)) > _NEAR:
        offset = None  # not near the points: use the rounded minimum
    elif not np.any(np.abs(offset) > 0):
        offset = None
    return _common.finish(path, xyz, attrs, offset=offset)


def stream(path, **_) -> _common.Stream:
    """Coordinates in chunks (laspy's chunk iterator), for :func:`scan2ifc.io.info.info`."""
    reader = _open(path)
    header = reader.header
    dims = list(header.point_format.dimension_names)
    it = reader.chunk_iterator(_common.CHUNK_POINTS)
    try:
        first = next(it, None)
    except Exception as exc:
        reader.close()
        raise ReadError(f"{path}: corrupt or truncated LAS/LAZ data ({_reason(exc)})") from None
    fields = []
    if {"red", "green", "blue"} <= set(dims):
        fields.append("rgb")
    if "intensity" in dims and first is not None and np.any(np.asarray(first.intensity)):
        fields.append("intensity")
    fields.append("classification")
    # judged on the first chunk: a standard dimension that is all zero there is taken as empty
    fields += _kept_dims(first) if first is not None else []
    if {"nx", "ny", "nz"} <= set(fields):
        fields = [f for f in fields if f not in ("nx", "ny", "nz")] + ["normals"]

    def chunks():
        try:
            pts, got = first, 0
            while pts is not None:
                got += len(pts)
                yield np.stack([np.asarray(pts.x), np.asarray(pts.y), np.asarray(pts.z)], axis=1).astype(np.float64)
                pts = next(it, None)
            if got < header.point_count:
                raise ReadError(
                    f"{path}: truncated LAS/LAZ file: the header declares {header.point_count:,} points, found {got:,}"
                )
        except ReadError:
            raise
        except Exception as exc:
            raise ReadError(f"{path}: corrupt or truncated LAS/LAZ data ({_reason(exc)})") from None
        finally:
            reader.close()

    return _common.Stream(
        format=f"LAS {header.version} point format {header.point_format.id}"
        + (" (LAZ)" if str(path).lower().endswith(".laz") else ""),
        point_count=int(header.point_count),
        fields=tuple(fields),
        chunks=chunks(),
        details={
            "scales": [float(s) for s in header.scales],
            "offsets": [float(o) for o in header.offsets],
            "header_mins": [float(v) for v in header.mins],
            "header_maxs": [float(v) for v in header.maxs],
        },
    )


def _scale_for(extent: float) -> float:
    """0.1 mm, coarser only when the extent would overflow the int32 coordinates."""
    scale = 1e-4
    while extent / scale > 2.0e9:
        scale *= 10
    return scale


def write(cloud: PointCloud, path, scale: float | None = None, offset=None) -> None:
    """Write LAS (``.las``) or LAZ (``.laz``, compressed by lazrs).

    Parameters
    ----------
    scale : float, optional
        Coordinate resolution in metres (default 0.0001).
    offset : (3,) float, optional
        LAS header offset (default: the cloud's offset, or the floor of its minimum).
    """
    import laspy

    xyz = cloud.xyz
    lo = xyz.min(axis=0) if len(xyz) else np.zeros(3)
    hi = xyz.max(axis=0) if len(xyz) else np.zeros(3)
    if scale is None:
        scale = _scale_for(float(np.max(hi - lo)) if len(xyz) else 1.0)
    if offset is None:
        offset = cloud.offset if np.any(cloud.offset) and np.all(np.abs(xyz - cloud.offset).max(axis=0, initial=0) < 2.0e5) else np.floor(lo)
    offset = np.asarray(offset, dtype=np.float64)
    if np.abs((xyz - offset) / scale).max(initial=0) > 2.1e9:
        raise ValueError(f"the coordinates do not fit LAS integers at scale {scale} around offset {offset}")
    has_rgb = cloud.rgb is not None
    header = laspy.LasHeader(point_format=7 if has_rgb else 6, version="1.4")
    header.scales = np.array([scale] * 3)
    header.offsets = offset
    standard = set(header.point_format.dimension_names)
    extra = []
    cols = []
    for name, values in _common.flat_columns(cloud):
        if name in ("red", "green", "blue", "intensity", "classification"):
            continue
        if name in standard:  # gps_time, return_number, ... read from a LAS file
            cols.append((name, values))
            continue
        if values.dtype.kind == "f":
            dt = np.float64 if values.dtype.itemsize > 4 else np.float32
        elif name in ("label", "instance", "scan_index"):
            dt = np.int32
        else:
            dt = values.dtype
        extra.append(laspy.ExtraBytesParams(name=name, type=np.dtype(dt)))
        cols.append((name, values.astype(dt)))
    if extra:
        header.add_extra_dims(extra)
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    if has_rgb:
        rgb = _common.to_rgb8([cloud.rgb[:, i] for i in range(3)]).astype(np.uint16) * 257
        las.red, las.green, las.blue = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    if cloud.intensity is not None:
        las.intensity = np.clip(np.rint(cloud.intensity), 0, 65535).astype(np.uint16)
    if "classification" in cloud.attributes:
        las.classification = np.clip(cloud.attributes["classification"], 0, 255).astype(np.uint8)
    for name, values in cols:
        las[name] = values.astype(las[name].dtype) if name in standard else values
    try:
        las.write(str(path))
    except laspy.errors.LaspyException as exc:  # e.g. no LAZ backend installed
        raise ValueError(f"laspy could not write it: {exc} (LAZ needs: pip install lazrs)") from None
