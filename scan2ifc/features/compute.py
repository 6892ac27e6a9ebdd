"""Per-point geometric features: voxel pyramid, radius / k-nearest neighbourhoods, column heights.

See the package docstring (:mod:`scan2ifc.features`) for the definition of every feature.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, check_param
from ..progress import progress
from ..types import FeatureTable, PointCloud
from . import _kernels as K
from .context import (
    RUN_FEATURES,
    SURFACE_FEATURES,
    VERTICAL,
    surface_sandwich,
    vertical_runs,
)

log = logging.getLogger(__name__)

#: per-scale descriptors, in kernel order
SCALE_FEATURES = K.RAW_NAMES
#: descriptors computed once per point from its xy column
COLUMN_FEATURES = ("height_above_floor", "height_below_ceiling", "gap_above", "gap_below") + RUN_FEATURES + SURFACE_FEATURES
#: every feature name (without the scale suffix)
ALL_FEATURES = SCALE_FEATURES + COLUMN_FEATURES
#: the default selection: everything except the x and y components of the normal,
#: which change when the scene is rotated about z (scans come at any azimuth),
#: and the point density, which measures the scanner (range, resolution,
#: overlap of stations) rather than the geometry
DEFAULT_FEATURES = tuple(f for f in ALL_FEATURES if f not in ("normal_x", "normal_y", "density"))
#: default neighbourhood radii in metres: a step's tread (0.1), a step with its
#: riser (0.25) and several steps of a flight (0.5)
DEFAULT_RADII = (0.1, 0.25, 0.5)

_FUNC = "compute_features"
#: references the normals can be oriented away from (see the package docstring)
ORIENTS = ("space", "open", "column", "cloud")
#: a representative is on a horizontal surface (for the gaps) when, at the
#: smallest scale, its verticality is below this ...
HORIZONTAL_VERTICALITY = 0.25
#: ... and its planarity above this (a sparse stray point has planarity 0)
HORIZONTAL_PLANARITY = 0.3


def scale_suffix(radius: float) -> str:
    """Suffix of a per-scale feature name: ``_r100mm`` for a 0.1 m radius."""
    return f"_r{int(round(radius * 1000))}mm"


def feature_names(radii=DEFAULT_RADII, features=DEFAULT_FEATURES) -> tuple[str, ...]:
    """The column names :func:`compute_features` produces for these settings, in order."""
    names = []
    for r in radii:
        names += [f + scale_suffix(r) for f in SCALE_FEATURES if f in features]
    names += [f for f in COLUMN_FEATURES if f in features]
    return tuple(names)


@dataclass(frozen=True)
class Voxels:
    """A voxel grid over a cloud: one representative (the centroid) per occupied voxel.

    centroids : (m, 3) float32, metres relative to ``origin``
    inverse : (n,) int64, the voxel of every input point
    counts : (m,) int64, points per voxel
    origin : (3,) float64, the grid's corner (the input's minimum)
    """

    centroids: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray
    origin: np.ndarray


def voxelize(xyz: np.ndarray, voxel_size: float, *, origin=None) -> Voxels:
    """Group points into cubic voxels of ``voxel_size`` metres.

    The grid is anchored at ``origin`` (default: the per-axis minimum of
    ``xyz``), so shifting a scene shifts its grid with it. Sums run in float64
    relative to the origin, so coordinates of 1e6 m lose nothing.

    Parameters
    ----------
    xyz : (n, 3) float array
    voxel_size : float, metres

    Returns
    -------
    Voxels
    """
    check_param(np.isfinite(voxel_size) and voxel_size > 0, "voxel_size", "voxelize", "a float in (0, inf)", voxel_size)
    xyz = np.asarray(xyz)
    n = len(xyz)
    if origin is None:
        origin = _bounds(xyz)[0] if n else np.zeros(3)
    origin = np.asarray(origin, np.float64)
    if n == 0:
        return Voxels(np.zeros((0, 3), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64), origin)
    keys = _cell_keys(xyz, origin, voxel_size)
    order = _stable_order(keys)
    bounds = K.run_bounds(keys[order])
    del keys
    centroids = K.group_centroids(xyz, order, bounds, origin)
    inverse = K.scatter_inverse(order, bounds, n)
    return Voxels(centroids, inverse, np.diff(bounds), origin)


def _stable_order(keys):
    """``np.argsort(keys, kind="stable")``: by runs of equal keys where the
    points come in runs already (a finer spatial sort), else a radix sort
    (measured 1.5x numpy's on 2 M Morton keys of 29 bits)."""
    return K.stable_argsort(keys)


def _cell_keys(xyz, origin, cell, hi=None):
    """Morton keys of the cells of side ``cell`` (linear keys for huge extents);
    ``hi``: the per-axis maximum of ``xyz``, if known."""
    ext = ((_bounds(xyz)[1] if hi is None else hi) - origin) / cell
    if ext.max() < 2**21 - 2:
        return K.morton_keys(xyz, origin, 1.0 / cell)
    nx, ny = int(ext[0]) + 2, int(ext[1]) + 2
    check_param(float(nx) * ny * (ext[2] + 2) < 2**62, "voxel_size", "voxelize", "large enough to index the cloud's extent", cell)
    return K.grid_keys(xyz, origin, 1.0 / cell, nx, nx * ny)


def spatial_order(xyz, cell, origin=None, hi=None) -> np.ndarray:
    """Permutation that sorts points along a Morton curve over cells of side ``cell``
    (``origin``, ``hi``: the per-axis minimum and maximum of ``xyz``, if known)."""
    if origin is None:
        origin = _bounds(xyz)[0]
    return _stable_order(_cell_keys(xyz, np.asarray(origin, np.float64), cell, hi))


@dataclass(frozen=True)
class VoxelFeatures:
    """Features of the representatives of a cloud, and which representative each point has.

    features : FeatureTable with one row per representative (m rows)
    points : (m, 3) float32, the representatives, metres relative to ``origin``
    inverse : (n,) int64 or None, the representative of every input point
        (None: the representatives are the points themselves)
    origin : (3,) float64, world coordinates of the local frame's origin
    config : the feature settings, as keyword arguments of :func:`compute_features`
    """

    features: FeatureTable
    points: np.ndarray
    inverse: np.ndarray | None
    origin: np.ndarray
    config: dict = field(default_factory=dict)

    def per_point(self) -> FeatureTable:
        """The features of every input point (each gets its representative's row)."""
        if self.inverse is None:
            return self.features
        # np.take gathers rows faster than fancy indexing
        return FeatureTable(np.take(self.features.values, self.inverse, axis=0), self.features.names)


def _validate(radii, k, voxel_size, voxels_per_radius, column_size, column_quantile, flag_tolerance, orient, features):
    check_param(isinstance(radii, (tuple, list)) and len(radii) > 0, "radii", _FUNC, "a non-empty sequence of floats in (0, inf)", radii)
    for r in radii:
        check_param(isinstance(r, (int, float)) and math.isfinite(r) and r > 0, "radii", _FUNC, "a non-empty sequence of floats in (0, inf)", radii)
    check_param(len(set(scale_suffix(r) for r in radii)) == len(radii), "radii", _FUNC, "distinct to the millimetre", radii)
    check_param(k is None or (isinstance(k, int) and k >= 3), "k", _FUNC, "None or an int >= 3", k)
    check_param(voxel_size is None or (isinstance(voxel_size, (int, float)) and voxel_size > 0), "voxel_size", _FUNC, "None or a float in (0, inf)", voxel_size)
    check_param(voxels_per_radius is None or (isinstance(voxels_per_radius, (int, float)) and voxels_per_radius >= 1),
                "voxels_per_radius", _FUNC, "None or a float in [1, inf)", voxels_per_radius)
    check_param(isinstance(column_size, (int, float)) and column_size > 0, "column_size", _FUNC, "a float in (0, inf)", column_size)
    check_param(isinstance(column_quantile, (int, float)) and 0 <= column_quantile < 0.5, "column_quantile", _FUNC, "a float in [0, 0.5)", column_quantile)
    check_param(isinstance(flag_tolerance, (int, float)) and flag_tolerance >= 0, "flag_tolerance", _FUNC, "a float in [0, inf)", flag_tolerance)
    check_param(orient in ORIENTS, "orient", _FUNC, "'space', 'open', 'column' or 'cloud'", orient)
    unknown = [f for f in features if f not in ALL_FEATURES]
    check_param(not unknown and len(features) > 0, "features", _FUNC, f"a non-empty selection of {ALL_FEATURES}", tuple(features))
    check_param("normal_z" in features or not any(f in features for f in SURFACE_FEATURES), "features", _FUNC,
                f"a selection with normal_z when it has {SURFACE_FEATURES} (they tell up from down by it)", tuple(features))


def _column_bounds(pts: np.ndarray, column_size: float, quantile: float):
    """Robust floor below and ceiling above every point, from its 3 x 3 block of xy columns.

    Each column's floor is its ``quantile`` lowest z (so a few stray points
    below a floor do not count), its ceiling the ``1 - quantile`` highest; the
    point's floor is the lowest of the nine columns around it and its ceiling
    the highest, which bridges floor hidden under a stair or furniture.
    """
    key, nx, ny = K.column_keys(pts, 1.0 / column_size)
    order = K.stable_argsort(key)
    bounds = K.run_bounds(key[order])
    lo, hi = K.column_quantiles(pts[:, 2], order, bounds, float(quantile))
    ukey = key[order[bounds[:-1]]]
    floor = np.full(nx * ny, np.inf, np.float32)
    ceil = np.full(nx * ny, -np.inf, np.float32)
    floor[ukey] = lo
    ceil[ukey] = hi
    floor = floor.reshape(ny, nx)
    ceil = ceil.reshape(ny, nx)
    f3 = floor.copy()
    c3 = ceil.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            # the grid has an empty ring around it, so rolling never wraps data
            np.minimum(f3, np.roll(floor, (dy, dx), axis=(0, 1)), out=f3)
            np.maximum(c3, np.roll(ceil, (dy, dx), axis=(0, 1)), out=c3)
    f3 = f3.reshape(-1)[key]
    c3 = c3.reshape(-1)[key]
    return f3, c3


def _column_gaps(pts: np.ndarray, surface: np.ndarray, column_size: float, tol: float, cap: float):
    """Empty height above and below every point up to the nearest horizontal
    surface point (``surface``) in its 3 x 3 block of thin xy columns; see the
    package docstring."""
    key, nx, _ = K.column_keys(pts, 1.0 / column_size)
    z = np.ascontiguousarray(pts[:, 2])
    # one radix sort by (column, z) instead of a sort of every column's z in the kernel
    order = K.column_z_order(key, z.view(np.uint32))
    zsorted = len(order) == len(key)
    if not zsorted:
        order = K.stable_argsort(key)
    bounds = K.run_bounds(key[order])
    ukeys = key[order[bounds[:-1]]]
    return K.column_gaps(z, order, bounds, ukeys, nx, surface, np.float32(tol), np.float32(cap), zsorted)


def _radius_scale(L, LW, Q, radius, ref_z, flag_tol, out, cols, aux, aux_cols):
    # one cell per radius: with half-radius cells the candidates hug the
    # sphere closer, but each cell has ~8x fewer queries to share its lookups
    # and gathering, which measured slower even at 225 neighbours per point
    sub = 1
    inv = sub / radius
    hi = _bounds(L)[1]
    ext = (hi if Q is L else np.maximum(hi, _bounds(Q)[1])) * inv
    nx, ny, nz = (int(e) + 2 * sub + 1 for e in ext)
    origin = np.full(3, -radius)
    lkeys = K.grid_keys(L, origin, inv, nx, nx * ny)
    # the points are in spatial order already: a run sort (same permutation as a stable argsort)
    lorder = K.stable_argsort(lkeys)
    lkeys = lkeys[lorder]
    Ls = np.ascontiguousarray(L[lorder])
    Ws = np.ascontiguousarray(LW[lorder])
    lb = K.run_bounds(lkeys)
    ukeys = lkeys[lb[:-1]]
    del lkeys
    # where each x-row of cells starts in ukeys (row keys are multiples of nx)
    if ny * nz <= 4 * len(ukeys) + 1_000_000:
        rowstart = np.searchsorted(ukeys, np.arange(ny * nz + 1, dtype=np.int64) * nx)
    else:  # a huge sparse grid: search all cells instead
        rowstart = np.zeros(0, np.int64)
    if Q is L:  # queries are the neighbours themselves: one sort serves both
        Qs, qorder, qb, qgk = Ls, lorder, lb, ukeys
    else:
        qkeys = K.grid_keys(Q, origin, inv, nx, nx * ny)
        qorder = K.stable_argsort(qkeys)
        qs = qkeys[qorder]
        qb = K.run_bounds(qs)
        qgk = qs[qb[:-1]]
        del qkeys, qs
        Qs = np.ascontiguousarray(Q[qorder])
    volume = 4.0 / 3.0 * math.pi * radius**3
    unit_w = bool(np.all(Ws == 1.0))  # full resolution: the kernel skips the mass sums
    K.radius_kernel(P=Ls, W=Ws, ukeys=ukeys, starts=lb, rowstart=rowstart, Q=Qs, qrows=qorder, qgroups=qb,
        qkeys=qgk, nx=nx, nxy=nx * ny, sub=sub, radius=radius, volume=volume, ref_z=ref_z,
        flag_tol=flag_tol, out=out, cols=cols, aux=aux, aux_cols=aux_cols, unit_w=unit_w)


def _bounds(X):
    """Per-axis minimum and maximum of an (n, 3) array, as float64 (one pass;
    numpy's ``min(axis=0)`` over a tall narrow array is many times slower)."""
    lo, hi, _ = K.bounds3(X)
    return lo, hi


def _knn_cell(L, k, lo, hi):
    """A grid cell about as wide as the distance to a point's k-th nearest
    neighbour on a surface: the typical point's cell count on a trial grid
    gives the surface density (``lo``, ``hi``: L's bounds). Only speed depends
    on it (the search is exact)."""
    t = max(float(np.prod(np.maximum(hi - lo, 1e-3)) / max(len(L), 1)) ** (1 / 3), 1e-4)
    nx, ny = (int(e / t) + 3 for e in (hi - lo)[:2])
    keys = K.grid_keys(L, lo - t, 1.0 / t, nx, nx * ny)
    counts = np.diff(K.run_bounds(keys[K.stable_argsort(keys)]))
    typical = float(np.quantile(np.repeat(counts, counts), 0.5)) if len(counts) else 1.0
    return 2.0 * t * math.sqrt(k / (math.pi * max(typical, 1.0)))


def knn_neighbours(L: np.ndarray, Q: np.ndarray, k: int, chunk_size: int = 1_000_000):
    """The ``k`` nearest points of ``L`` to each query of ``Q``, exactly, over a
    voxel grid (a numba kernel; scipy's cKDTree answers the same, slower).

    Yields ``(a, b, dist, nbr)`` per chunk of queries ``Q[a:b]``: ``dist``
    (b - a, k) float64 ascending Euclidean distances, ``nbr`` (b - a, k) int64
    indices into ``L`` (-1 where ``L`` holds fewer than ``k`` points).
    """
    l_lo, l_hi = _bounds(L)
    q_lo, q_hi = (l_lo, l_hi) if Q is L else _bounds(Q)
    cell = _knn_cell(L, k, l_lo, l_hi)
    lo = np.minimum(l_lo, q_lo) - cell
    hi = np.maximum(l_hi, q_hi)
    inv = 1.0 / cell
    nx, ny, nz = (int(e) + 2 for e in (hi - lo) * inv)
    lkeys = K.grid_keys(L, lo, inv, nx, nx * ny)
    lorder = K.stable_argsort(lkeys)
    lkeys = lkeys[lorder]
    Ls = np.ascontiguousarray(L[lorder])
    lb = K.run_bounds(lkeys)
    ukeys = lkeys[lb[:-1]]
    del lkeys
    if ny * nz <= 4 * len(ukeys) + 1_000_000:  # where each x-row of cells starts in ukeys
        rowstart = np.searchsorted(ukeys, np.arange(ny * nz + 1, dtype=np.int64) * nx)
    else:  # a huge sparse grid: search all cells instead
        rowstart = np.zeros(0, np.int64)
    tree = None
    for a in range(0, len(Q), chunk_size):
        b = min(a + chunk_size, len(Q))
        qcell = np.floor((Q[a:b].astype(np.float64) - lo) * inv).astype(np.int64)
        # (queries in grid order: neighbouring queries read the same cells)
        qkeys = qcell[:, 0] + nx * qcell[:, 1] + nx * ny * qcell[:, 2]
        qorder = K.stable_argsort(qkeys)
        dist = np.empty((b - a, k))
        nbr = np.empty((b - a, k), np.int64)
        K.knn_grid(P=Ls, ukeys=ukeys, starts=lb, rowstart=rowstart, Q=np.ascontiguousarray(Q[a:b][qorder]),
            qcell=np.ascontiguousarray(qcell[qorder]), qrows=qorder,
            qgroups=K.run_bounds(qkeys[qorder]), origin=lo, nx=nx, ny=ny, nz=nz, cell=cell, k=k,
            max_ring=4, dist=dist, nbr=nbr)
        far = np.flatnonzero(nbr[:, 0] == -2)
        nbr = np.where(nbr >= 0, lorder[np.maximum(nbr, 0)], -1)
        if len(far):
            from scipy.spatial import cKDTree

            tree = tree if tree is not None else cKDTree(L)
            d, j = tree.query(Q[a:b][far], k=k, workers=1)
            dist[far], nbr[far] = d.reshape(len(far), k), np.where(j < len(L), j, -1).reshape(len(far), k)
        yield a, b, dist, nbr


def _knn_scale(L, LW, Q, k, ref_z, flag_tol, out, cols, chunk_size, aux, aux_cols):
    for a, b, dist, nbr in knn_neighbours(L, Q, min(k, len(L)), chunk_size):
        K.knn_kernel(P=L, W=LW, Q=Q[a:b], nbr=nbr, dist=dist, ref_z=ref_z[a:b], flag_tol=flag_tol, out=out,
            cols=cols, row0=a, aux=aux, aux_cols=aux_cols)


def _reorient_to_free_space(out, names, z, ref_z, floor_z, ceil_z, above, below, cap=None):
    """Re-orient the normals away from the middle of the free vertical space
    around each point (``orient="space"``), in place.

    The column's mid-height is the wrong reference in a multi-storey column:
    the slab between two storeys sits near it, so the upper storey's floor and
    the lower storey's ceiling get normals as if they were the other class.
    The free space is bounded by the nearest horizontal surfaces above and
    below (the gaps), clipped to the column's floor and ceiling (so the
    bottom floor, with nothing below it, still has its room above). A floor
    then always has its free space above it, a ceiling below it, whatever the
    storey. The kernels oriented every normal so that ``n_z (z - ref_z) >= 0``;
    flipping where the new reference lies on the other side gives the same as
    orienting against the new reference directly.

    With ``cap`` (``orient="open"``) a point with no horizontal surface at all
    below it in its thin columns (``below == cap``) is the lowest surface there,
    so it can only have been seen from above: its free space starts at the
    point itself rather than at the 3 x 3 coarse columns' floor, which the
    lower storey seen through a stairwell or past a slab edge pulls far below
    an upper floor whose underside was never scanned (and the same, upside
    down, for a point with nothing above it).
    """
    ncols = np.array([j for j, name in enumerate(names) if name.startswith(("normal_x_", "normal_y_", "normal_z_"))], np.int64)
    if len(ncols) == 0:
        return
    K.free_space_flip(out, ncols, z, ref_z, floor_z, ceil_z, above, below, cap is not None,
                      np.float32(cap if cap is not None else 0.0))


def compute_voxel_features(
    cloud: PointCloud,
    *,
    radii=DEFAULT_RADII,
    k: int | None = None,
    voxel_size: float | None = None,
    voxels_per_radius: float | None = 4.0,
    column_size: float = 0.5,
    column_quantile: float = 0.005,
    flag_tolerance: float = 0.02,
    orient: str = "space",
    gap_column_size: float = 0.15,
    gap_tolerance: float = 0.05,
    gap_cap: float = 6.0,
    coarse_radius: float | None = None,
    features=DEFAULT_FEATURES,
    chunk_size: int = 1_000_000,
) -> VoxelFeatures:
    """Features of a cloud's representatives (voxel centroids, or the points themselves).

    Same parameters as :func:`compute_features`; the rows are per representative
    and ``inverse`` maps every input point to its row. The classifier predicts
    on these rows and spreads the labels back, which is much cheaper than
    predicting every point of a dense scan.
    """
    radii = tuple(float(r) for r in radii) if isinstance(radii, (tuple, list)) else radii
    features = tuple(features)
    _validate(radii, k, voxel_size, voxels_per_radius, column_size, column_quantile, flag_tolerance, orient, features)
    _validate_voxel_settings(chunk_size, gap_column_size, gap_tolerance, gap_cap, coarse_radius)
    config = dict(
        radii=radii, k=k, voxel_size=voxel_size, voxels_per_radius=voxels_per_radius,
        column_size=float(column_size), column_quantile=float(column_quantile),
        flag_tolerance=float(flag_tolerance), orient=orient, gap_column_size=float(gap_column_size),
        gap_tolerance=float(gap_tolerance), gap_cap=float(gap_cap), features=features,
    )
    if coarse_radius is not None:  # only when set, so older models' settings read the same
        config["coarse_radius"] = float(coarse_radius)
    names = feature_names(radii, features)
    n = len(cloud)
    if n == 0:
        return VoxelFeatures(FeatureTable(np.zeros((0, len(names)), np.float32), names), np.zeros((0, 3), np.float32), None, np.zeros(3), config)
    xyz = cloud.xyz
    origin, top, finite = K.bounds3(xyz)
    if not finite:
        raise ParameterError(f"{cloud.source or 'cloud'}: has non-finite coordinates; drop them before computing features")
    reps = _representatives(xyz, origin, top, radii, voxel_size, voxels_per_radius)
    B = reps.points
    m = len(B)
    out = np.zeros((m, len(names)), np.float32)
    if orient in ("column", "space", "open") or "height_above_floor" in features or "height_below_ceiling" in features:
        floor_z, ceil_z = _column_bounds(B, column_size, column_quantile)
    else:  # nothing reads them: skip the columns' sort
        floor_z = ceil_z = None
    if orient in ("column", "space", "open"):
        ref_z = (0.5 * (floor_z.astype(np.float64) + ceil_z)).astype(np.float32)
    else:
        ref_z = np.full(m, B[:, 2].astype(np.float64).mean(), np.float32)
    wants = _ColumnWants.of(features, orient)
    # the smallest scale's verticality and planarity tell which representatives
    # lie on horizontal surfaces (for the gaps and the sandwich) and on vertical
    # ones (for the runs)
    aux = np.zeros((m if wants.aux else 1, 2), np.float32)
    col = _scale_features(reps, ref_z, out, aux, wants.aux, radii=radii, k=k, voxels_per_radius=voxels_per_radius,
                          flag_tolerance=flag_tolerance, coarse_radius=coarse_radius, features=features,
                          chunk_size=chunk_size)
    columns = _Columns(floor_z, ceil_z, ref_z)
    _column_features(B, out, col, names, columns, aux, wants, orient=orient, features=features, radii=radii,
                     gap_column_size=gap_column_size, gap_tolerance=gap_tolerance, gap_cap=gap_cap)
    return VoxelFeatures(FeatureTable(out, names), B, reps.inverse, origin, config)


def _validate_voxel_settings(chunk_size, gap_column_size, gap_tolerance, gap_cap, coarse_radius) -> None:
    check_param(isinstance(chunk_size, int) and chunk_size > 0, "chunk_size", _FUNC, "an int in [1, inf)", chunk_size)
    check_param(isinstance(gap_column_size, (int, float)) and gap_column_size > 0, "gap_column_size", _FUNC, "a float in (0, inf)", gap_column_size)
    check_param(isinstance(gap_tolerance, (int, float)) and gap_tolerance >= 0, "gap_tolerance", _FUNC, "a float in [0, inf)", gap_tolerance)
    check_param(isinstance(gap_cap, (int, float)) and gap_cap > 0, "gap_cap", _FUNC, "a float in (0, inf)", gap_cap)
    check_param(coarse_radius is None or (isinstance(coarse_radius, (int, float)) and coarse_radius > 0),
                "coarse_radius", _FUNC, "None or a float in (0, inf)", coarse_radius)


@dataclass(frozen=True)
class _Representatives:
    """The points features are computed at.

    points : (m, 3) float32, metres from the cloud's lowest corner
    inverse : (n,) int64, the representative of every input point
    weights : (m,) float32, original points per representative
    base : float or None, the voxel side (None: the points themselves, in spatial order)
    """

    points: np.ndarray
    inverse: np.ndarray
    weights: np.ndarray
    base: float | None


def _representatives(xyz, origin, top, radii, voxel_size, voxels_per_radius) -> _Representatives:
    n = len(xyz)
    base = voxel_size
    if base is None and voxels_per_radius is not None:
        base = min(radii) / voxels_per_radius
    if base is not None:
        vox = voxelize(xyz, base, origin=origin)
        B, inverse = vox.centroids, vox.inverse
        BW = vox.counts.astype(np.float32)  # original points per representative
        del vox
        log.debug("voxelised %d points into %d voxels of %.3f m", n, len(B), base)
    else:
        # full resolution: still sort the points along a Morton curve so that
        # neighbours are close in memory; ``inverse`` undoes the sort
        order = spatial_order(xyz, min(radii) / 2.0, origin, top)
        B = K.gather_local(xyz, order, origin)
        inverse = np.empty(n, np.int64)
        inverse[order] = np.arange(n)
        del order
        BW = np.ones(n, np.float32)
    return _Representatives(B, inverse, BW, base)


@dataclass(frozen=True)
class _ColumnWants:
    """Which of the column descriptors a selection needs (and so whether the smallest scale's flags are kept)."""

    gaps: bool
    runs: bool
    sandwich: bool

    @classmethod
    def of(cls, features, orient: str) -> _ColumnWants:
        # "space" needs the gaps to find the free space around each point
        return cls(gaps="gap_above" in features or "gap_below" in features or orient in ("space", "open"),
                   runs=any(f in features for f in RUN_FEATURES),
                   sandwich=any(f in features for f in SURFACE_FEATURES))

    @property
    def aux(self) -> bool:
        return self.gaps or self.runs or self.sandwich


@dataclass(frozen=True)
class _Columns:
    """Per representative: the robust floor below and ceiling above (or None), and the reference height of the normals."""

    floor_z: np.ndarray | None
    ceil_z: np.ndarray | None
    ref_z: np.ndarray


def _scale_features(reps: _Representatives, ref_z, out, aux, want_aux: bool, *, radii, k, voxels_per_radius, flag_tolerance,
                    coarse_radius, features, chunk_size) -> int:
    """The per-scale descriptors into ``out`` (and the smallest scale's flags into ``aux``); the next free column."""

    B, BW, base = reps.points, reps.weights, reps.base
    col = 0
    for _i, r in enumerate(progress(radii, "features")):
        cols = np.full(K.N_RAW, -1, np.int64)
        for j, f in enumerate(SCALE_FEATURES):
            if f in features:
                cols[j] = col
                col += 1
        aux_cols = np.full(K.N_RAW, -1, np.int64)
        if want_aux and r == min(radii):
            aux_cols[SCALE_FEATURES.index("verticality")] = 0
            aux_cols[SCALE_FEATURES.index("planarity")] = 1
        level, level_w, level_inv = B, BW, None
        if voxels_per_radius is not None and r / voxels_per_radius > 1.001 * (base or 0.0):
            lv = voxelize(B, r / voxels_per_radius, origin=np.zeros(3))
            level, level_inv = lv.centroids, lv.inverse
            level_w = np.bincount(lv.inverse, weights=BW, minlength=len(level)).astype(np.float32)
            del lv
        if coarse_radius is not None and r >= coarse_radius * 0.999 and level_inv is not None and aux_cols.max() < 0:
            _coarse_scale(level, level_w, level_inv, BW, r, ref_z, out, cols, aux, aux_cols, k=k,
                          flag_tolerance=flag_tolerance, chunk_size=chunk_size)
        elif k is None:
            _radius_scale(level, level_w, B, r, ref_z, flag_tolerance, out, cols, aux, aux_cols)
        else:
            _knn_scale(L=level, LW=level_w, Q=B, k=k, ref_z=ref_z, flag_tol=flag_tolerance, out=out,
                cols=cols, chunk_size=chunk_size, aux=aux, aux_cols=aux_cols)
    return col


def _coarse_scale(level, level_w, level_inv, BW, r, ref_z, out, cols, aux, aux_cols, *, k, flag_tolerance, chunk_size) -> None:
    # a wide scale changes little between neighbouring representatives:
    # describe the scale's own voxel centroids (about
    # (r / v / base)^2 times fewer on a surface) and give every
    # representative its voxel's row (its normal is oriented against
    # the voxel's mean reference; the free-space flip below then acts
    # per representative, which differs only within a voxel of the
    # reference height, where the normals are horizontal anyway)
    sel = cols >= 0
    lcols = np.where(sel, np.cumsum(sel) - 1, -1).astype(np.int64)
    lref = (np.bincount(level_inv, weights=ref_z.astype(np.float64) * BW, minlength=len(level))
            / np.maximum(level_w, 1e-12)).astype(np.float32)
    lout = np.zeros((len(level), int(sel.sum())), np.float32)
    if k is None:
        _radius_scale(level, level_w, level, r, lref, flag_tolerance, lout, lcols, aux, aux_cols)
    else:
        _knn_scale(L=level, LW=level_w, Q=level, k=k, ref_z=lref, flag_tol=flag_tolerance, out=lout,
            cols=lcols, chunk_size=chunk_size, aux=aux, aux_cols=aux_cols)
    out[:, cols[sel]] = np.take(lout, level_inv, axis=0)
    del lout, lref


def _column_features(B, out, col: int, names, columns: _Columns, aux, wants: _ColumnWants, *, orient, features, radii,
                     gap_column_size, gap_tolerance, gap_cap) -> None:
    """The descriptors of every representative's xy column into ``out`` from column ``col`` on (and the free-space flip)."""
    floor_z, ceil_z = columns.floor_z, columns.ceil_z
    if "height_above_floor" in features:
        out[:, col] = B[:, 2] - floor_z
        col += 1
    if "height_below_ceiling" in features:
        out[:, col] = ceil_z - B[:, 2]
        col += 1
    surface = (aux[:, 0] < HORIZONTAL_VERTICALITY) & (aux[:, 1] > HORIZONTAL_PLANARITY) if wants.aux else None
    if wants.gaps:
        above, below = _column_gaps(B, surface, gap_column_size, gap_tolerance, gap_cap)
        if orient in ("space", "open"):
            _reorient_to_free_space(out, names, B[:, 2], columns.ref_z, floor_z, ceil_z, above, below,
                                    cap=np.float32(gap_cap) if orient == "open" else None)
        if "gap_above" in features:
            out[:, col] = above
            col += 1
        if "gap_below" in features:
            out[:, col] = below
            col += 1
    if wants.runs:
        runs = vertical_runs(B, aux[:, 0] > VERTICAL)
        for j, f in enumerate(RUN_FEATURES):
            if f in features:
                out[:, col] = runs[:, j]
                col += 1
        del runs
    if wants.sandwich:
        # the normals point away from the free space: a floor's down, a ceiling's up
        nz = out[:, names.index("normal_z" + scale_suffix(min(radii)))]
        share = surface_sandwich(B, surface & (nz < 0), surface & (nz > 0))
        for j, f in enumerate(SURFACE_FEATURES):
            if f in features:
                out[:, col] = share[:, j]
                col += 1
        del share


def compute_features(
    cloud: PointCloud, *, radii=DEFAULT_RADII, k: int | None = None, voxel_size: float | None = None, voxels_per_radius: float | None = 4.0,
    column_size: float = 0.5, column_quantile: float = 0.005, flag_tolerance: float = 0.02, orient: str = "space",
    gap_column_size: float = 0.15, gap_tolerance: float = 0.05, gap_cap: float = 6.0, coarse_radius: float | None = None,
    features=DEFAULT_FEATURES, chunk_size: int = 1_000_000,
) -> FeatureTable:
    """Geometric features of every point of ``cloud`` at one or more scales.

    Parameters
    ----------
    cloud : PointCloud
        Any size; only coordinates are used (never colour or intensity).
    radii : sequence of float, metres
        Neighbourhood radius of each scale; every per-scale feature gets the
        suffix of its radius (``planarity_r100mm``).
    k : int or None
        If set, each scale uses the ``k`` nearest representatives instead of
        all within the radius (the radius still sets that scale's voxel size).
    voxel_size : float or None, metres
        Downsample the cloud to one centroid per voxel first; every point gets
        the features of its voxel. None: ``min(radii) / voxels_per_radius``.
    voxels_per_radius : float or None
        Scale pyramid: the neighbours at radius ``r`` are voxel centroids of
        side ``r / voxels_per_radius`` (about ``pi * voxels_per_radius**2``
        neighbours on a surface whatever the scan density). None: every scale
        searches the full-resolution points (and with ``voxel_size=None`` no
        downsampling at all).
    column_size : float, metres
        Side of the xy columns whose robust lowest and highest z give the floor
        below and the ceiling above a point.
    column_quantile : float
        Fraction of a column's lowest (highest) points ignored as strays.
    flag_tolerance : float, metres
        A point is on a floor (ceiling) when no neighbour is more than this
        below (above) it.
    gap_column_size, gap_tolerance, gap_cap : float, metres
        Thin columns for ``gap_above`` / ``gap_below``: side, the z band
        counted as the point's own surface, and the value where nothing lies
        above / below.
    coarse_radius : float or None, metres
        Scales with a radius of at least this are described at their own
        pyramid level's voxel centroids (side ``r / voxels_per_radius``) and
        every representative takes its voxel's values: a wide neighbourhood
        hardly changes from one representative to the next, and describing
        one centroid instead of many makes a 1 m scale nearly free. None:
        every scale at every representative. Needs ``voxels_per_radius``.
    orient : "space", "open", "column" or "cloud"
        Reference the normals are oriented away from: the middle of the free
        vertical space around the point, between the nearest horizontal
        surfaces above and below it (default: right on every storey of a
        multi-storey scan); the same, except that a point with no horizontal
        surface below (above) it in its thin columns has its free space above
        (below) it (``"open"``: an upper floor whose underside was never
        scanned stays a floor); the mid-height of the point's xy column; or the
        cloud's barycenter (the thesis).
    features : sequence of str
        Which features to compute (names of :data:`ALL_FEATURES`).
    chunk_size : int
        Queries per chunk of the k-nearest search (bounds its memory).

    Returns
    -------
    FeatureTable
        ``values`` (n, k) float32 and the column names.

    Examples
    --------
    >>> import numpy as np
    >>> from scan2ifc.types import PointCloud
    >>> g = np.mgrid[0:1:0.02, 0:1:0.02].reshape(2, -1).T
    >>> plane = PointCloud(np.c_[g, np.zeros(len(g))])
    >>> t = compute_features(plane, radii=(0.1,), voxels_per_radius=None)
    >>> round(float(np.median(t.column("planarity_r100mm"))), 2)
    1.0
    """
    vf = compute_voxel_features(
        cloud, radii=radii, k=k, voxel_size=voxel_size, voxels_per_radius=voxels_per_radius, column_size=column_size,
        column_quantile=column_quantile, flag_tolerance=flag_tolerance, orient=orient, gap_column_size=gap_column_size,
        gap_tolerance=gap_tolerance, gap_cap=gap_cap, coarse_radius=coarse_radius, features=features, chunk_size=chunk_size)
    return _rows_per_point(vf, full_resolution=voxel_size is None and voxels_per_radius is None)


def _rows_per_point(vf: VoxelFeatures, *, full_resolution: bool) -> FeatureTable:
    """The features of every input point, in input order."""
    if vf.inverse is not None and full_resolution:
        # full resolution: the rows are the points in spatial order, and putting
        # them back in input order in place spares a second copy of the table
        values = vf.features.values
        K.permute_rows_inplace(values, vf.inverse)
        return FeatureTable(values, vf.features.names)
    return vf.per_point()
