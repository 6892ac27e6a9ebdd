"""Helpers every point-cloud format module shares.

* field names: one mapping from what files call their fields (``red``,
  ``scalar_Intensity``, ``normal_x``, ...) to the conventional attribute names
  of :class:`scan2ifc.types.PointCloud` (``rgb``, ``intensity``, ``normals``);
* the memory budget checked before a big read;
* the local origin (``offset``) that keeps float32 work at millimetres;
* the final clean-up of a read: drop non-finite coordinates, refuse empty files.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import ReadError
from ..types import PointCloud

log = logging.getLogger(__name__)

#: points per chunk when streaming; bounds the transient memory of a read
CHUNK_POINTS = 1_000_000

#: share of the available memory a read may use when no budget is given
DEFAULT_MEMORY_FRACTION = 0.6

#: coordinates beyond this (metres) get a local origin in ``offset``: float32
#: has a step of 6e-5 m at 1e3 m but 0.06 m at 1e6 m
LARGE_COORDINATE = 1.0e3


# --------------------------------------------------------------------------- names
_RGB_TRIPLETS = (
    ("red", "green", "blue"),
    ("r", "g", "b"),
    ("diffuse_red", "diffuse_green", "diffuse_blue"),
    ("colorred", "colorgreen", "colorblue"),
)
_NORMAL_TRIPLETS = (
    ("nx", "ny", "nz"),
    ("normal_x", "normal_y", "normal_z"),
    ("normalx", "normaly", "normalz"),
)
#: scalar fields with a conventional name and dtype (key: lower-case spelling)
_SCALARS = {
    "intensity": ("intensity", np.float32),
    "label": ("label", np.int32),
    "instance": ("instance", np.int32),
    "scan_index": ("scan_index", np.int32),
    "classification": ("classification", None),
}
_COORDS = (("x", "y", "z"),)


def bare_name(name: str) -> str:
    """The field name without CloudCompare's ``scalar_`` prefix."""
    return name[7:] if name.lower().startswith("scalar_") and len(name) > 7 else name


@dataclass(frozen=True)
class FieldPlan:
    """Which file fields become which attribute.

    coords : the three field names holding x, y, z.
    attributes : ``[(attribute name, (field names...), kind)]``; kind is one of
        ``rgb``, ``packed`` (one packed colour field), ``normals``, ``scalar``.
    """

    coords: tuple[str, str, str]
    attributes: tuple[tuple[str, tuple[str, ...], str], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a for a, _, _ in self.attributes)


def plan_fields(names: Sequence[str], path="", skip: Sequence[str] = ()) -> FieldPlan:
    """Map the field names of a file to coordinates and attributes.

    Matching is case-insensitive and ignores a ``scalar_`` prefix. Fields in
    ``skip`` (already handled by the format module) are left out.

    Raises
    ------
    ReadError
        When no x, y, z fields are found.
    """
    names = [n for n in names if n not in skip]
    low = {}
    for n in names:
        low.setdefault(bare_name(n).lower(), n)
    used: set[str] = set()

    coords = None
    for trip in _COORDS:
        if all(t in low for t in trip):
            coords = tuple(low[t] for t in trip)
    if coords is None:
        raise ReadError(f"{path}: no x, y, z fields (the file has: {', '.join(names) or 'none'})")
    used.update(coords)

    attrs: list[tuple[str, tuple[str, ...], str]] = []
    taken: set[str] = set()
    for attr, triplets in (("rgb", _RGB_TRIPLETS), ("normals", _NORMAL_TRIPLETS)):
        for trip in triplets:
            if all(t in low and low[t] not in used for t in trip):
                src = tuple(low[t] for t in trip)
                attrs.append((attr, src, attr))
                used.update(src)
                taken.add(attr)
                break
    if "rgb" not in taken:  # PCL's (and some PLY writers') packed colour: one 0xAARRGGBB field
        for key in ("rgb", "rgba"):
            if key in low:
                attrs.append(("rgb", (low[key],), "packed"))
                used.add(low[key])
                taken.add("rgb")
                break
    for n in names:
        if n in used:
            continue
        key = bare_name(n).lower()
        if key in _SCALARS and _SCALARS[key][0] not in taken:
            attr = _SCALARS[key][0]
        else:
            attr = bare_name(n)
            if attr in taken or attr in ("rgb", "normals"):
                attr = n  # a clash after stripping the prefix: keep the file's spelling
        if attr in taken:
            continue
        attrs.append((attr, (n,), "scalar"))
        used.add(n)
        taken.add(attr)
    return FieldPlan(coords, tuple(attrs))  # type: ignore[arg-type]


def to_rgb8(channels: Sequence[np.ndarray]) -> np.ndarray:
    """(n, 3) uint8 colour from three channels of any type.

    16-bit colour (as LAS and some PLY store it) is scaled down; floats in
    [0, 1] are scaled up; anything else is clipped to [0, 255].
    """
    rgb = np.stack([np.asarray(c) for c in channels], axis=1)
    if rgb.dtype == np.uint8:
        return rgb
    if len(rgb) == 0:
        return rgb.astype(np.uint8)
    top = float(np.nanmax(rgb))
    if np.issubdtype(rgb.dtype, np.floating):
        if top <= 1.0:
            rgb = rgb * 255.0
        return np.clip(np.nan_to_num(np.rint(rgb)), 0, 255).astype(np.uint8)
    if top > 255:  # 16-bit colour
        return (rgb.astype(np.uint32) >> 8).astype(np.uint8)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def unpack_rgb(values: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 from packed colour (a float32 or uint32 holding the bits 0xAARRGGBB)."""
    v = np.ascontiguousarray(values)
    if v.dtype.kind == "f":
        v = v.astype(np.float32).view(np.uint32)
    v = v.astype(np.uint32)
    return np.stack([(v >> 16) & 255, (v >> 8) & 255, v & 255], axis=1).astype(np.uint8)


def convert_scalar(attr: str, values: np.ndarray) -> np.ndarray:
    """A scalar field in its conventional dtype (``intensity`` float32, ``label`` int32, ...)."""
    key = attr.lower()
    values = np.asarray(values)
    if key in _SCALARS:
        dtype = _SCALARS[key][1]
        if dtype is None:  # classification: keep small codes small
            if np.issubdtype(values.dtype, np.floating):
                values = np.rint(np.nan_to_num(values))
            if len(values) and (values.min() < 0 or values.max() > 255):
                return values.astype(np.int32)
            return values.astype(np.uint8)
        if np.issubdtype(dtype, np.integer) and np.issubdtype(values.dtype, np.floating):
            values = np.rint(np.nan_to_num(values))
        return values.astype(dtype)
    if values.dtype.byteorder not in ("=", "|"):
        values = values.astype(values.dtype.newbyteorder("="))
    return values


def assemble(plan: FieldPlan, get: Callable[[str], np.ndarray]) -> tuple[np.ndarray, dict]:
    """xyz and attributes from a plan and a ``get(field name) -> (n,) array`` function."""
    xyz = np.stack([np.asarray(get(c), dtype=np.float64) for c in plan.coords], axis=1)
    return xyz, assemble_attributes(plan, get)


def assemble_attributes(plan: FieldPlan, get: Callable[[str], np.ndarray]) -> dict:
    """The attributes of :func:`assemble` alone."""
    attrs = {}
    for attr, src, kind in plan.attributes:
        if kind == "rgb":
            attrs[attr] = to_rgb8([get(s) for s in src])
        elif kind == "packed":
            attrs[attr] = unpack_rgb(get(src[0]))
        elif kind == "normals":
            attrs[attr] = np.stack([np.asarray(get(s), dtype=np.float32) for s in src], axis=1)
        else:
            attrs[attr] = convert_scalar(attr, get(src[0]))
    return attrs


def flat_columns(cloud: PointCloud) -> list[tuple[str, np.ndarray]]:
    """The cloud's attributes as (name, (n,) array) columns for writers of flat formats.

    ``rgb`` becomes red/green/blue, ``normals`` nx/ny/nz; any other (n, k)
    attribute becomes ``name_0 .. name_{k-1}``.
    """
    cols: list[tuple[str, np.ndarray]] = []
    for name, values in cloud.attributes.items():
        values = np.asarray(values)
        if values.dtype.kind not in "biuf":
            raise ValueError(f"attribute {name!r} has dtype {values.dtype}, which no point-cloud format stores")
        if name == "rgb" and values.ndim == 2 and values.shape[1] in (3, 4):
            rgb = to_rgb8([values[:, i] for i in range(3)])
            cols += [("red", rgb[:, 0]), ("green", rgb[:, 1]), ("blue", rgb[:, 2])]
        elif name == "normals" and values.ndim == 2 and values.shape[1] == 3:
            cols += [("nx", values[:, 0]), ("ny", values[:, 1]), ("nz", values[:, 2])]
        elif values.ndim == 1:
            if values.dtype == bool:
                values = values.astype(np.uint8)
            cols.append((name, values))
        else:
            flat = values.reshape(len(values), -1)
            cols += [(f"{name}_{i}", flat[:, i]) for i in range(flat.shape[1])]
    return cols


# --------------------------------------------------------------------------- memory
def available_memory() -> int:
    """Bytes of memory available to a new allocation (MemAvailable on Linux)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def memory_budget(max_memory_bytes: int | float | None) -> int:
    """The budget in bytes: the given one, or 60 % of the available memory."""
    if max_memory_bytes is None:
        return int(DEFAULT_MEMORY_FRACTION * available_memory())
    return int(max_memory_bytes)


def check_memory(path, n_points: int, bytes_per_point: float, max_memory_bytes=None) -> None:
    """Refuse a read whose arrays would not fit the memory budget.

    Raises
    ------
    ReadError
        ``"<path>: reading its 500,000,000 points needs about 20.0 GB, over the
        memory budget of 9.6 GB; ..."``.
    """
    need = float(n_points) * float(bytes_per_point)
    budget = memory_budget(max_memory_bytes)
    if need > budget:
        raise ReadError(
            f"{path}: reading its {n_points:,} points needs about {human_bytes(need)}, over the memory "
            f"budget of {human_bytes(budget)}; subsample or tile the scan first, or raise max_memory_bytes"
        )


def human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"


def parse_bytes(text: str | int | float) -> int:
    """``"8G"``, ``"512M"``, ``"2e9"`` or a number -> bytes (powers of 1024 for K/M/G/T)."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        if not math.isfinite(text) or text <= 0:
            raise ValueError(f"not a size: {text!r} (must be positive)")
        return int(text)
    if not isinstance(text, str):
        raise TypeError(f"not a size: {text!r}")
    s = str(text).strip().upper().rstrip("B").rstrip("I")
    mult = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}.get(s[-1:], 1)
    if mult != 1:
        s = s[:-1]
    try:
        value = float(s) * mult
    except ValueError:
        raise ValueError(f"not a size: {text!r} (use e.g. 8G, 512M or a number of bytes)") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"not a size: {text!r} (must be positive)")
    return int(value)


def attribute_bytes(plan: FieldPlan) -> int:
    """Bytes per point of the arrays :func:`assemble` makes (xyz included)."""
    per = 24
    for _, _src, kind in plan.attributes:
        per += 3 if kind in ("rgb", "packed") else 12 if kind == "normals" else 8
    return per


# --------------------------------------------------------------------------- origin
def local_origin(xyz: np.ndarray) -> np.ndarray:
    """A rounded local origin near the points, for float32 work.

    Zero when every coordinate is within 1 km of 0 (float32 keeps 0.06 mm
    there); else the floor of the minimum to 1 m on every axis, so local
    coordinates span only the cloud's extent.
    """
    if len(xyz) == 0:
        return np.zeros(3)
    # column by column: a reduction along axis 0 of an (n, 3) array is several times slower
    lo = np.array([np.nanmin(xyz[:, i]) for i in range(3)])
    hi = np.array([np.nanmax(xyz[:, i]) for i in range(3)])
    if np.max(np.maximum(np.abs(lo), np.abs(hi))) <= LARGE_COORDINATE:
        return np.zeros(3)
    return np.floor(lo)


# --------------------------------------------------------------------------- finish
def valid_mask(xyz: np.ndarray, organised: bool = False) -> np.ndarray | None:
    """Finite points (and, in an organised cloud, not the 0, 0, 0 placeholder).

    Returns None when every point is valid (the common case, checked fast).
    """
    if not organised and np.isfinite(xyz).all():
        return None
    ok = np.isfinite(xyz[:, 0]) & np.isfinite(xyz[:, 1]) & np.isfinite(xyz[:, 2])
    if organised:
        ok &= (xyz[:, 0] != 0.0) | (xyz[:, 1] != 0.0) | (xyz[:, 2] != 0.0)
    return ok


def finish(
    path,
    xyz: np.ndarray,
    attrs: Mapping[str, np.ndarray],
    *,
    offset: np.ndarray | None = None,
    organised: bool = False,
) -> PointCloud:
    """The :class:`PointCloud` of a read: invalid points dropped, offset set.

    Non-finite coordinates are dropped with a warning that counts them. In an
    organised cloud (a depth camera's image grid) invalid pixels are NaN or
    0, 0, 0 by design, so they are dropped with an info message only.

    Raises
    ------
    ReadError
        When the file holds no points, or no valid ones.
    """
    n = len(xyz)
    if n == 0:
        raise ReadError(f"{path}: the file holds no points")
    ok = valid_mask(xyz, organised)
    bad = 0 if ok is None else n - int(ok.sum())
    if bad == n:
        what = "NaN, infinite or 0, 0, 0 (organised cloud)" if organised else "NaN or infinite"
        raise ReadError(f"{path}: none of its {n:,} points is valid (all are {what})")
    if bad:
        if organised:
            log.info("%s: dropped %d invalid points of the organised cloud (NaN or 0,0,0)", path, bad)
        else:
            log.warning("%s: dropped %d of %d points with NaN or infinite coordinates", path, bad, n)
        xyz = xyz[ok]
        attrs = {k: v[ok] for k, v in attrs.items()}
    if offset is None:
        offset = local_origin(xyz)
    return PointCloud(xyz, attrs, offset, str(path))


# --------------------------------------------------------------------------- streaming
@dataclass
class Stream:
    """A cheap pass over a file's coordinates, for :func:`scan2ifc.io.info.info`.

    format : human-readable format name; point_count : points the header
    declares (None if it does not say); fields : attribute names a read gives;
    chunks : iterator of (k, 3) float64 coordinates, invalid points included;
    organised : 0, 0, 0 counts as invalid; details : format-specific facts.
    """

    format: str
    point_count: int | None
    fields: tuple[str, ...]
    chunks: Iterator[np.ndarray]
    organised: bool = False
    details: dict = field(default_factory=dict)
