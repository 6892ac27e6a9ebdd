"""Classify a scan bigger than memory tile by tile, and keep only its stairwells.

A building scan of 200 M points does not fit in memory as a :class:`PointCloud`
(24 bytes of coordinates a point, several times that while features are
computed), but its staircases are a few per cent of it. :func:`classify_tiled`
streams the file once, cuts it into square plan tiles, classifies each tile on
its own and keeps, from every tile, only the stair and railing points and the
points around them: a small cloud that :func:`scan2ifc.stairs.extract_stairs`
measures exactly as it would the whole scan.

Three steps (see ``docs/tiling.md`` for the reasoning and the figures):

1. **split**: one streaming pass over the file (:func:`scan2ifc.io.stream`)
   writes each point's float64 coordinates to the temporary file of every tile
   whose *grown* square (``tile_size`` plus ``overlap`` on each side) holds it,
   and keeps a decimated sample for the up direction. Memory: one chunk.
2. **classify**: the up direction is estimated once from the sample
   (:func:`scan2ifc.stairs.level_cloud`), so every tile is rotated alike; each
   grown tile is classified (:func:`scan2ifc.classify.classify_cloud`) and the
   labels of its *core* (the tile itself; the cores partition the plane, so no
   point is counted twice) are spilled too. Features reach at most the model's
   radius plus its floor/ceiling columns beyond a point, so with ``overlap`` at
   least that far a core point gets the label it would get in the whole cloud.
   The plan cells of the core's stair candidates (labels Stair, Railing) are
   collected. Memory: one grown tile.
3. **select**: every tile's core is read back and its candidates plus the
   points of any label within ``buffer`` (plan) of *any* tile's candidates are
   kept, so a stair that crosses a tile edge keeps its floors on both sides.

Example
-------
>>> from scan2ifc.tiling import classify_tiled, extract_stairs_tiled   # doctest: +SKIP
>>> tiled = classify_tiled("building.laz", tile_size=20.0)
>>> stairs = extract_stairs_tiled("building.laz")                    # the same, then extract_stairs
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .constants import Label
from .errors import ReadError, check_param
from .progress import progress, report
from .types import PointCloud, StairParameters

log = logging.getLogger(__name__)

_FUNC = "classify_tiled"

#: plan cell (m) of the stair-candidate footprint; a kept point is within
#: ``buffer`` of a cell centre, so the footprint is exact to half a diagonal (3.5 cm)
CANDIDATE_CELL = 0.05


_CANDIDATES = (int(Label.STAIR), int(Label.RAILING))
_UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}


@dataclass(frozen=True)
class TiledClassification:
    """What :func:`classify_tiled` kept of a scan.

    cloud : PointCloud
        The kept points (stair candidates and their context), levelled, in
        metres, with the whole scan's local origin as ``offset``.
    labels : (n,) uint8
        The class code of every kept point.
    rotation : (3, 3) float64
        The levelling applied: ``cloud.local = rotation @ (scan.local)``.
    point_count : int
        Valid points of the whole scan.
    tiles : int
        Tiles that held points.
    max_tile_points : int
        The most points one grown tile held: what was in memory at once.
    scale : float
        Factor that turned the file's units into metres.
    timings : {stage: seconds}
    """

    cloud: PointCloud
    labels: np.ndarray
    rotation: np.ndarray
    point_count: int
    tiles: int
    max_tile_points: int
    scale: float = 1.0
    timings: Mapping[str, float] = field(default_factory=dict)


def feature_reach(model) -> float:
    """How far (m, in plan) a point's features look: the overlap a tile needs.

    The largest neighbourhood radius (plus the coarser voxel grid it is
    computed on, twice when that scale is described at its own voxels and
    copied to the representatives inside them), and the floor/ceiling and gap
    columns, whose 3 x 3 block around a point reaches two column widths away;
    then the model's smoothing radius, over which neighbours' votes are averaged.
    """
    from .classify import model_feature_config

    cfg = model_feature_config(model)
    radii = tuple(cfg.get("radii", (0.5,)))
    rmax = max(float(r) for r in radii)
    vpr = cfg.get("voxels_per_radius")
    grid = rmax / float(vpr) if vpr else 0.0
    base = cfg.get("voxel_size") or (min(radii) / float(vpr) if vpr else 0.0)
    coarse = cfg.get("coarse_radius")
    if coarse is not None and rmax >= float(coarse) * 0.999:
        grid *= 2.0
    columns = 2.0 * max(float(cfg.get("column_size", 0.5)), float(cfg.get("gap_column_size", 0.15)))
    smooth = float((getattr(model, "metadata_", None) or {}).get("smooth_radius") or 0.0)
    return max(rmax + grid, columns) + float(base) + smooth


# --------------------------------------------------------------------------- sources
def _chunks_of(source, read_options) -> tuple[Iterator[np.ndarray], int | None, bool, str]:
    """(chunks of (k, 3) float64, declared point count, organised, source name)."""
    if isinstance(source, PointCloud):
        from .io._common import CHUNK_POINTS

        xyz = source.xyz

        def it():
            for i in range(0, len(xyz), CHUNK_POINTS):
                yield xyz[i : i + CHUNK_POINTS]

        return it(), len(xyz), False, source.source or "cloud"
    from .io import stream

    s = stream(source, **dict(read_options or {}))
    return s.chunks, s.point_count, s.organised, str(source)


def _auto_scale(source, read_options) -> float:
    """The unit scale ``convert_units(units="auto")`` would pick, from the scan's extent.

    LAS headers state the bounds; other formats cost one extra pass over the coordinates.
    """
    from .io.units import UNIT_SCALE, convert_units

    lo = hi = None
    if not isinstance(source, PointCloud):
        from .io import stream

        s = stream(source, **dict(read_options or {}))
        mins, maxs = s.details.get("header_mins"), s.details.get("header_maxs")
        if mins is not None and maxs is not None and np.isfinite(mins).all() and np.isfinite(maxs).all():
            lo, hi = np.asarray(mins, float), np.asarray(maxs, float)
        del s
    if lo is None:
        chunks, _, organised, _ = _chunks_of(source, read_options)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for c in chunks:
            c = _valid(c, organised)
            if len(c):
                lo = np.minimum(lo, c.min(axis=0))
                hi = np.maximum(hi, c.max(axis=0))
    if not np.all(np.isfinite(lo)):
        return 1.0
    probe = PointCloud(np.vstack([lo, hi]), source=str(getattr(source, "source", source)))
    _, scale = convert_units(probe, "auto")
    return scale if scale in UNIT_SCALE.values() else 1.0


def _valid(xyz: np.ndarray, organised: bool) -> np.ndarray:
    from .io._common import valid_mask

    ok = valid_mask(xyz, organised)
    return xyz if ok is None else xyz[ok]


# --------------------------------------------------------------------------- tiles
class _Tiles:
    """The temporary files of the tiles: raw coordinates (float64) and core labels (uint8)."""

    def __init__(self, folder: Path, tile_size: float, overlap: float):
        self.folder = folder
        self.size = tile_size
        self.overlap = overlap
        self.counts: dict[tuple[int, int], int] = {}

    def path(self, key, kind="xyz") -> Path:
        return self.folder / f"tile_{key[0]}_{key[1]}.{kind}"

    def add(self, xyz: np.ndarray) -> None:
        """Append a chunk of (scaled, unrotated) points to every grown tile holding them."""
        T, o = self.size, self.overlap
        reach = int(math.ceil(o / T))
        ij = np.floor(xyz[:, :2] / T).astype(np.int64)
        rows, keys_i, keys_j = [], [], []
        for di in range(-reach, reach + 1):
            ti = ij[:, 0] + di
            inx = (xyz[:, 0] >= ti * T - o) & (xyz[:, 0] < (ti + 1) * T + o)
            for dj in range(-reach, reach + 1):
                tj = ij[:, 1] + dj
                sel = inx & (xyz[:, 1] >= tj * T - o) & (xyz[:, 1] < (tj + 1) * T + o)
                idx = np.flatnonzero(sel)
                rows.append(idx)
                keys_i.append(ti[idx])
                keys_j.append(tj[idx])
        rows_a = np.concatenate(rows)
        ki, kj = np.concatenate(keys_i), np.concatenate(keys_j)
        order = np.lexsort((rows_a, kj, ki))  # file order inside a tile
        rows_a, ki, kj = rows_a[order], ki[order], kj[order]
        cut = np.flatnonzero((np.diff(ki) != 0) | (np.diff(kj) != 0)) + 1
        starts = np.r_[0, cut]
        stops = np.r_[cut, len(rows_a)]
        for a, b in zip(starts, stops):
            key = (int(ki[a]), int(kj[a]))
            with open(self.path(key), "ab") as f:
                np.ascontiguousarray(xyz[rows_a[a:b]]).tofile(f)
            self.counts[key] = self.counts.get(key, 0) + int(b - a)

    def load(self, key) -> tuple[np.ndarray, np.ndarray]:
        """The grown tile's raw coordinates and the mask of its core."""
        xyz = np.fromfile(self.path(key), dtype=np.float64).reshape(-1, 3)
        # the same arithmetic as add(): the cores partition the points exactly
        ij = np.floor(xyz[:, :2] / self.size).astype(np.int64)
        core = (ij[:, 0] == key[0]) & (ij[:, 1] == key[1])
        return xyz, core


class _Sample:
    """A deterministic decimated sample of a stream: every ``stride``-th point,
    the stride doubling whenever the sample outgrows twice its target."""

    def __init__(self, target: int):
        self.target = target
        self.stride = 1
        self.seen = 0
        self.parts: list[np.ndarray] = []
        self.size = 0

    def add(self, xyz: np.ndarray) -> None:
        first = (-self.seen) % self.stride
        part = xyz[first :: self.stride]
        self.seen += len(xyz)
        self.parts.append(part.copy())
        self.size += len(part)
        if self.size > 2 * self.target:
            whole = np.concatenate(self.parts)[::2]
            self.parts, self.size, self.stride = [whole], len(whole), self.stride * 2

    def points(self) -> np.ndarray:
        return np.concatenate(self.parts) if self.parts else np.zeros((0, 3))


def _local_origin(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    # the rule of scan2ifc.io._common.local_origin, from running bounds: a tiled
    # scan gets the offset (and so the levelling pivot) a whole read would give
    from .io._common import LARGE_COORDINATE

    if np.max(np.maximum(np.abs(lo), np.abs(hi))) <= LARGE_COORDINATE:
        return np.zeros(3)
    return np.floor(lo)


def _check_options(tile_size, overlap, buffer, units, level, chunk_points, temp_dir):
    num = (int, float)
    check_param(isinstance(tile_size, num) and not isinstance(tile_size, bool) and math.isfinite(tile_size) and tile_size > 0,
                "tile_size", _FUNC, "a float in (0, inf), metres", tile_size)
    check_param(isinstance(overlap, num) and not isinstance(overlap, bool) and math.isfinite(overlap) and 0 <= overlap <= tile_size,
                "overlap", _FUNC, f"a float in [0, tile_size={tile_size}], metres", overlap)
    check_param(isinstance(buffer, num) and not isinstance(buffer, bool) and math.isfinite(buffer) and buffer >= 0,
                "buffer", _FUNC, "a float in [0, inf), metres", buffer)
    check_param(units == "auto" or units in _UNIT_SCALE, "units", _FUNC, "one of auto, " + ", ".join(_UNIT_SCALE), units)
    check_param(isinstance(level, bool), "level", _FUNC, "a bool", level)
    check_param(chunk_points is None or (isinstance(chunk_points, int) and not isinstance(chunk_points, bool) and chunk_points > 0),
                "chunk_points", _FUNC, "None or an int in [1, inf)", chunk_points)
    check_param(temp_dir is None or Path(temp_dir).is_dir(), "temp_dir", _FUNC, "None or an existing folder", temp_dir)


# --------------------------------------------------------------------------- public
def classify_tiled(
    scan, model=None, *, tile_size: float = 20.0, overlap: float = 2.0, buffer: float = 1.5, units: str = "auto",
    level: bool = True, level_sample: int = 200_000, level_options: Mapping[str, Any] | None = None,
    classify_options: Mapping[str, Any] | None = None, read_options: Mapping[str, Any] | None = None,
    chunk_points: int | None = None, temp_dir: str | os.PathLike | None = None,
) -> TiledClassification:
    """Classify a scan tile by tile and keep its stair candidates with their context.

    Parameters
    ----------
    scan : path of a point cloud in any format :func:`scan2ifc.io.stream` reads, or a PointCloud
    model : PointClassifier, a model file, or None for the shipped default
    tile_size : float, metres
        Side of the square plan tiles. Memory grows with the points of one
        grown tile, ``(tile_size + 2 overlap)**2`` times the plan density.
    overlap : float, metres
        Context classified around each tile; at least :func:`feature_reach` of
        the model (1.03 m for the default), else core points near a tile edge
        see a truncated neighbourhood. In ``[0, tile_size]``.
    buffer : float, metres
        Points of any label within this plan distance of a stair candidate are
        kept (the floors that give the storey levels); at least the
        ``floor_buffer`` of :func:`scan2ifc.stairs.extract_stairs` (0.8 m).
    units : auto, m, cm, mm, ft or in
        The file's coordinate unit, as in :func:`scan2ifc.pipeline.convert_units`;
        ``auto`` costs one extra pass unless the header gives the bounds (LAS).
    level : bool
        Estimate the up direction once from a decimated sample and rotate every tile by it.
    level_sample : int
        Points of the decimated sample (every k-th point, between this and
        twice this many) the up direction is estimated from;
        :func:`scan2ifc.stairs.level.estimate_up` draws 200 k of them anyway.
    level_options : keyword arguments of :func:`scan2ifc.stairs.level_cloud`
    classify_options : keyword arguments of :func:`scan2ifc.classify.classify_cloud`
    read_options : keyword arguments of :func:`scan2ifc.io.stream` (text columns, ...)
    chunk_points : int, optional
        Split the reader's chunks further (bounds the memory of the split pass).
    temp_dir : folder for the tiles' temporary files (default: the system's);
        they take 25 bytes a point times the overlap's duplication and are
        removed afterwards, also on error.

    Returns
    -------
    TiledClassification

    Raises
    ------
    ParameterError
        A setting out of range, or ``overlap`` under the model's feature reach.
    ReadError
        The scan cannot be read or holds no valid points.
    """
    _check_options(tile_size, overlap, buffer, units, level, chunk_points, temp_dir)
    check_param(isinstance(level_sample, int) and not isinstance(level_sample, bool) and level_sample >= 100,
                "level_sample", _FUNC, "an int in [100, inf)", level_sample)
    model, reach, classify_options = _checked_model(model, overlap, classify_options)
    timings: dict[str, float] = {}
    scale = _auto_scale(scan, read_options) if units == "auto" else _UNIT_SCALE[units]
    with tempfile.TemporaryDirectory(prefix="scan2ifc-tiles-", dir=temp_dir) as folder:
        tiles = _Tiles(Path(folder), float(tile_size), float(overlap))
        split = _timed(timings, "split", lambda: _split_into_tiles(
            scan, tiles, read_options=read_options, scale=scale, chunk_points=chunk_points, level_sample=level_sample))
        rotation = _timed(timings, "level", lambda: _up_rotation(split, level_options, overlap, reach) if level else np.eye(3))
        frame = _Levelling(rotation, split.offset)
        keys = sorted(tiles.counts)
        cand_cells = _timed(timings, "classify", lambda: _classify_tiles(tiles, keys, frame, split.source, model, classify_options))
        kept_xyz, kept_lab = _timed(timings, "select", lambda: _select_stairwells(tiles, keys, frame, cand_cells, buffer)
                                    if cand_cells else ([], []))
    xyz = np.concatenate(kept_xyz) if kept_xyz else np.zeros((0, 3))
    labels = np.concatenate(kept_lab) if kept_lab else np.zeros(0, np.uint8)
    log.info(
        "%s: %d points in %d tiles of %.1f m (+%.1f m overlap, at most %d points at once); kept %d near stairs",
        split.source, split.total, len(tiles.counts), tile_size, overlap, max(tiles.counts.values()), len(xyz),
    )
    return TiledClassification(
        cloud=PointCloud(xyz, {"label": labels}, split.offset, split.source), labels=labels, rotation=frame.rotation,
        point_count=split.total, tiles=len(tiles.counts), max_tile_points=max(tiles.counts.values()), scale=scale,
        timings=timings,
    )


def _timed(timings: dict[str, float], stage: str, step):
    """``step()``, its run time recorded as ``timings[stage]``."""
    t0 = time.perf_counter()
    result = step()
    timings[stage] = time.perf_counter() - t0
    return result


def _checked_model(model, overlap: float, classify_options):
    """The classifier (the default for None, read from a path), its feature reach, and the classify options,
    checked: ``overlap`` reaches as far as the features, ``proba`` is not asked for."""
    from .classify import load_default_model, load_model

    if model is None:
        model = load_default_model()
    elif isinstance(model, (str, os.PathLike)):
        model = load_model(model)
    reach = feature_reach(model)
    check_param(overlap >= reach, "overlap", _FUNC,
                f"at least the model's feature reach ({reach:.3f} m) so that tile edges do not change labels", overlap)
    classify_options = dict(classify_options or {})
    check_param("proba" not in classify_options, "classify_options", _FUNC, "keyword arguments of classify_cloud other than proba", classify_options)
    return model, reach, classify_options


@dataclass(frozen=True)
class _Split:
    """What the split pass learnt of the scan.

    total : valid points; lo, hi : (3,) their bounds (metres, raw frame)
    offset : (3,) the scan's local origin; source : its name
    sample : (k, 3) the decimated sample the up direction is estimated from
    """

    total: int
    lo: np.ndarray
    hi: np.ndarray
    offset: np.ndarray
    source: str
    sample: np.ndarray


def _split_into_tiles(scan, tiles: _Tiles, *, read_options, scale: float, chunk_points: int | None,
                      level_sample: int) -> _Split:
    """Step 1: stream the scan once into the tiles' files, keeping a decimated sample and the bounds."""
    chunks, declared, organised, source = _chunks_of(scan, read_options)
    sample = _Sample(level_sample)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    total = 0
    for chunk in chunks:
        step = chunk_points or len(chunk) or 1
        for i in range(0, len(chunk), step):
            part = _valid(np.asarray(chunk[i : i + step], dtype=np.float64), organised)
            if not len(part):
                continue
            if scale != 1.0:
                part = part * scale
            lo, hi = np.minimum(lo, part.min(axis=0)), np.maximum(hi, part.max(axis=0))
            tiles.add(part)
            sample.add(part)
            total += len(part)
            report("split into tiles", total, declared)
        del chunk
    if total == 0:
        raise ReadError(f"{source}: no valid points to tile")
    return _Split(total, lo, hi, _local_origin(lo, hi), source, sample.points())


def _up_rotation(split: _Split, level_options, overlap: float, reach: float) -> np.ndarray:
    """The levelling, once for all tiles, from the sample; a warning when the lean carries columns out of their tile."""
    from .stairs.level import level_cloud

    probe = PointCloud(split.sample, offset=split.offset, source=split.source)
    _, rotation = level_cloud(probe, None, **dict(level_options or {}))
    del probe
    lean = float(np.arccos(np.clip(rotation[2, 2], -1.0, 1.0)))
    lo, hi = split.lo, split.hi
    # a plumb column of the levelled frame leans out of its raw-frame tile by H tan(tilt)
    spill = float(hi[2] - lo[2]) * math.tan(lean)
    if overlap < reach + spill:
        log.warning(
            "%s: the scan leans %.2f degrees; over its %.1f m height a plumb column leaves its tile by "
            "%.2f m: raise overlap to %.2f m for labels identical to an untiled run",
            split.source, math.degrees(lean), hi[2] - lo[2], spill, reach + spill,
        )
    return rotation


@dataclass(frozen=True)
class _Levelling:
    """The rotation about the scan's local origin that levels every tile alike."""

    rotation: np.ndarray
    offset: np.ndarray

    def apply(self, raw: np.ndarray) -> np.ndarray:
        if self.rotation is None or np.array_equal(self.rotation, np.eye(3)):
            return raw
        return (raw - self.offset) @ self.rotation.T + self.offset


def _classify_tiles(tiles: _Tiles, keys, frame: _Levelling, source: str, model, classify_options) -> list[np.ndarray]:
    """Step 2: classify every grown tile, spill its core's labels; the plan cells of the stair candidates."""
    from .classify import classify_cloud

    cand_cells: list[np.ndarray] = []
    for key in progress(keys, "classify tiles"):
        raw, core = tiles.load(key)
        if not core.any():
            continue
        cloud = PointCloud(frame.apply(raw), offset=frame.offset, source=source)
        del raw
        labels = classify_cloud(cloud, model, **classify_options).labels[core]
        labels.astype(np.uint8).tofile(tiles.path(key, "lab"))
        is_cand = np.isin(labels, _CANDIDATES)
        if is_cand.any():
            xy = cloud.xyz[core][is_cand, :2]
            cand_cells.append(np.unique(np.floor(xy / CANDIDATE_CELL).astype(np.int64), axis=0))
        del cloud, labels
    return cand_cells


def _select_stairwells(tiles: _Tiles, keys, frame: _Levelling, cand_cells: list[np.ndarray],
                       buffer: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Step 3: every core's candidates and its points within ``buffer`` (plan) of any candidate."""
    from scipy.spatial import cKDTree

    kept_xyz: list[np.ndarray] = []
    kept_lab: list[np.ndarray] = []
    cells = np.unique(np.concatenate(cand_cells), axis=0)
    tree = cKDTree((cells + 0.5) * CANDIDATE_CELL)
    coarse = max(float(buffer), CANDIDATE_CELL)
    near_coarse = _dilated_keys(cells, CANDIDATE_CELL, coarse)
    for key in progress(keys, "select stairwells"):
        lab_path = tiles.path(key, "lab")
        if not lab_path.exists():
            continue
        raw, core = tiles.load(key)
        xyz = frame.apply(raw[core])
        del raw, core
        labels = np.fromfile(lab_path, dtype=np.uint8)
        keep = np.isin(labels, _CANDIDATES)
        c = _coarse_keys(xyz[:, :2], coarse)
        maybe = np.flatnonzero(~keep & np.isin(c, near_coarse))
        if len(maybe) and buffer > 0:
            d, _ = tree.query(xyz[maybe, :2], k=1, distance_upper_bound=buffer)
            keep[maybe[np.isfinite(d)]] = True
        kept_xyz.append(xyz[keep])
        kept_lab.append(labels[keep])
    return kept_xyz, kept_lab


def _coarse_keys(xy: np.ndarray, cell: float) -> np.ndarray:
    ij = np.floor(xy / cell).astype(np.int64)
    return ij[:, 0] * np.int64(1 << 32) + ij[:, 1]


def _dilated_keys(cells: np.ndarray, cell: float, coarse: float) -> np.ndarray:
    """Keys of the coarse cells (side ``coarse`` >= buffer) next to any candidate cell:
    a point within ``buffer`` of a candidate lies in one of them."""
    centres = (cells + 0.5) * cell
    base = np.unique(np.floor(centres / coarse).astype(np.int64), axis=0)
    out = [(base[:, 0] + di) * np.int64(1 << 32) + (base[:, 1] + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]
    return np.unique(np.concatenate(out))


def extract_stairs_tiled(
    scan,
    model=None,
    *,
    extract_options: Mapping[str, Any] | None = None,
    **tiling,
) -> tuple[list[StairParameters], TiledClassification]:
    """:func:`classify_tiled`, then one :func:`scan2ifc.stairs.extract_stairs` on the kept points.

    ``tiling`` are the keyword arguments of :func:`classify_tiled`. Returns the
    staircases (in the levelled frame, like an untiled run) and what was kept.
    """
    from .stairs import extract_stairs

    tiled = classify_tiled(scan, model, **tiling)
    if not len(tiled.cloud):
        return [], tiled
    stairs = extract_stairs(tiled.cloud, tiled.labels, **dict(extract_options or {}))
    return stairs, tiled
