"""The points a staircase is measured on: :class:`Scene`.

The stair's points (less the railing's) and the Floor points about it (its
storey context) in a local frame, thinned to a voxel grid, with normals; the
raw points behind each thinned point; and the whole scan about the stair,
sorted into thin elevation layers for the walking-surface queries.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ...constants import Label
from ...errors import ExtractionError
from ...types import PointCloud
from ..geometry import cell_keys, estimate_normals, voxel_thin
from .settings import ExtractionSettings

#: fewer stair points than this cannot be measured
MIN_STAIR_POINTS = 10
#: Floor points this far below the stair's lowest point or above its highest are no storey of it
FLOOR_REACH_Z = 0.6
#: voxel of the stair points the Floor points' plan distance is taken to
FLOOR_REACH_VOXEL = 0.05
#: a point whose normal's vertical component is below this is on a vertical surface (riser faces)
VERTICAL_NORMAL_Z = 0.35
#: thickness of the elevation layers the scan about the stair is sorted into (metres)
LAYER = 0.01
#: the queries reach this many plan cells and this far (metres) beyond the stair's points
BAND_PAD_CELLS, BAND_PAD = 2.0, 0.05
#: how far below the stair's points and above them the walking-surface queries reach (metres)
BAND_BELOW, BAND_ABOVE = 0.05, 0.35


@dataclass(frozen=True, eq=False)
class SceneBand:
    """The scan's points (every label) about a stair, local frame, sorted by 1 cm layers.

    local : (n, 3) float64, keys : (n,) int64 plan cells, layer : (n,) int16/int32, z0 : elevation of layer 0.
    """

    local: np.ndarray
    keys: np.ndarray
    layer: np.ndarray
    z0: float

    def between(self, z_lo: float, z_hi: float) -> tuple[np.ndarray, np.ndarray]:
        """The points with ``z_lo <= z <= z_hi`` (and a few beyond, up to a
        centimetre: whole layers, which every caller tests again) and their plan cells."""
        layer = self.layer
        top = np.iinfo(layer.dtype).max
        # (keys of the layers' own type: a float key would convert every layer)
        k_lo, k_hi = (layer.dtype.type(min(max(np.floor((z - self.z0) / LAYER), -1), top)) for z in (z_lo, z_hi))
        a = np.searchsorted(layer, k_lo, side="left")
        b = np.searchsorted(layer, k_hi, side="right")
        return self.local[a:b], self.keys[a:b]


@dataclass(frozen=True, eq=False)
class Scene:
    """The working points of one extraction, in a local frame (``world = local + origin``).

    pts : (m, 3) thinned stair points, then the thinned Floor points of its storey context.
    normals : (m, 3) their normals; vertical : (m,) bool, on vertical surfaces; is_floor : (m,) bool.
    raw : (r, 3) the raw points behind them (stair, then floor); raw_is_floor : (r,) bool;
    raw_cells : (r,) plan cell keys; raw_order, raw_starts : the raw points of thinned point i are
    ``raw[raw_order[raw_starts[i]:raw_starts[i + 1]]]``.
    railing : (k, 3) the Railing points (local frame).
    labelled : whether labels were given; strict : unlabelled, a chain must also look like a stair.
    """

    cloud: PointCloud
    source: str
    origin: np.ndarray
    pts: np.ndarray
    normals: np.ndarray
    vertical: np.ndarray
    is_floor: np.ndarray
    raw: np.ndarray
    raw_is_floor: np.ndarray
    raw_cells: np.ndarray
    raw_order: np.ndarray
    raw_starts: np.ndarray
    railing: np.ndarray
    point_count: int
    cell: float
    labelled: bool
    strict: bool

    def raw_xy(self, thin_index: np.ndarray) -> np.ndarray:
        """Plan coordinates of the raw points behind thinned points ``thin_index``."""
        lo = self.raw_starts[thin_index]
        counts = self.raw_starts[thin_index + 1] - lo
        total = int(counts.sum())
        shift = np.repeat(lo - np.r_[0, np.cumsum(counts)[:-1]], counts)
        return self.raw[self.raw_order[shift + np.arange(total)], :2]

    @functools.cached_property
    def band(self) -> SceneBand:
        """The scan about the stair by elevation layers (built on first use)."""
        # the queries reach a plan cell beyond the stair's points and 0.3 m
        # above its top (walking surfaces, what stands above a point)
        pad = BAND_PAD_CELLS * self.cell + BAND_PAD
        lo = self.pts.min(axis=0) + self.origin - [pad, pad, BAND_BELOW]
        hi = self.pts.max(axis=0) + self.origin + [pad, pad, BAND_ABOVE]
        xyz = self.cloud.xyz
        m = (xyz[:, 0] >= lo[0]) & (xyz[:, 0] <= hi[0])
        m &= (xyz[:, 1] >= lo[1]) & (xyz[:, 1] <= hi[1])
        m &= (xyz[:, 2] >= lo[2]) & (xyz[:, 2] <= hi[2])
        local = xyz[m] - self.origin
        # sorted once into 1 cm layers (a radix sort of small ints): every
        # query is a thin horizontal band
        z0 = float(local[:, 2].min()) if len(local) else 0.0
        layer = np.floor((local[:, 2] - z0) / LAYER)
        # int16 where it fits: numpy sorts 16-bit keys by radix
        layer = layer.astype(np.int16 if len(layer) == 0 or layer.max() < 2**15 - 1 else np.int32)
        order = np.argsort(layer, kind="stable")
        local, layer = local[order], layer[order]
        return SceneBand(local, cell_keys(local[:, :2], self.cell), layer, z0)


def _storey_context(cloud: PointCloud, lab: np.ndarray, stair_local: np.ndarray, origin: np.ndarray,
                    floor_buffer: float) -> np.ndarray:
    """The Floor points (local frame) within ``floor_buffer`` in plan of the stair and near its elevations."""
    floor_idx = np.flatnonzero(lab == int(Label.FLOOR))
    if not len(floor_idx):
        return np.zeros((0, 3))
    fl = cloud.xyz[floor_idx] - origin
    zlo, zhi = stair_local[:, 2].min() - FLOOR_REACH_Z, stair_local[:, 2].max() + FLOOR_REACH_Z
    fl = fl[(fl[:, 2] >= zlo) & (fl[:, 2] <= zhi)]
    if not len(fl):
        return np.zeros((0, 3))
    thin, _ = voxel_thin(stair_local, FLOOR_REACH_VOXEL)
    d, _ = cKDTree(thin[:, :2]).query(fl[:, :2], k=1, distance_upper_bound=floor_buffer)
    return fl[np.isfinite(d)]


def build_scene(cloud: PointCloud, labels: np.ndarray | None, index: np.ndarray, settings: ExtractionSettings,
                strict: bool = False) -> Scene:
    """The :class:`Scene` of the points ``index`` of ``cloud`` (with ``labels``, or None)."""
    source = cloud.source or "cloud"
    xyz = cloud.xyz[index]
    # local origin: the cloud's offset plus a whole-metre shift near the points,
    # so that nothing below works with survey-sized numbers
    origin = cloud.offset + np.round(np.median(xyz - cloud.offset, axis=0))
    railing = np.zeros(len(index), dtype=bool)
    floor_pts = np.zeros((0, 3))
    if labels is not None:
        lab = np.asarray(labels)
        railing = lab[index] == int(Label.RAILING)
    stair_local = xyz[~railing] - origin
    if len(stair_local) < MIN_STAIR_POINTS:
        raise ExtractionError(f"{source}: only {len(stair_local)} stair points")
    if labels is not None:
        floor_pts = _storey_context(cloud, lab, stair_local, origin, settings.floor_buffer)
    stair_pts, inv_s = voxel_thin(stair_local, settings.voxel)
    floor_thin, inv_f = voxel_thin(floor_pts, settings.voxel) if len(floor_pts) else (floor_pts, np.zeros(0, np.int64))
    pts = np.vstack([stair_pts, floor_thin])
    # the raw points behind each thinned point: extents come from them, because
    # voxel centroids sit up to half a voxel inside a surface's true edge
    raw = np.vstack([stair_local, floor_pts])
    inverse = np.r_[inv_s, inv_f + len(stair_pts)]
    raw_order = np.argsort(inverse, kind="stable")
    normals, _ = estimate_normals(pts, k=settings.k_normals)
    return Scene(
        cloud=cloud, source=source, origin=origin, pts=pts, normals=normals,
        vertical=np.abs(normals[:, 2]) < VERTICAL_NORMAL_Z,
        is_floor=np.r_[np.zeros(len(stair_pts), bool), np.ones(len(floor_thin), bool)],
        raw=raw, raw_is_floor=np.r_[np.zeros(len(stair_local), bool), np.ones(len(floor_pts), bool)],
        raw_cells=cell_keys(raw[:, :2], settings.cell), raw_order=raw_order,
        raw_starts=np.searchsorted(inverse[raw_order], np.arange(len(pts) + 1)),
        railing=xyz[railing] - origin, point_count=len(index), cell=settings.cell,
        labelled=labels is not None, strict=strict,
    )
