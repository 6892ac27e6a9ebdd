"""Geometry helpers of the stair stages: voxel thinning, normals, robust extents,
horizontal planar patches and their plan relations.

Everything here works on local float64 coordinates (world minus a local origin)
and is pure numpy/scipy: no Open3D on this path.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- thinning and normals
def voxel_thin(xyz: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Average the points of each voxel.

    Parameters
    ----------
    xyz : (n, 3) float64
    voxel : float
        Edge of the cubic voxel in metres; ``<= 0`` keeps every point.

    Returns
    -------
    centres : (m, 3) float64
        The mean of the points in each occupied voxel.
    inverse : (n,) int64
        For each input point, the row of its voxel in ``centres``.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if voxel <= 0 or len(xyz) == 0:
        return xyz.copy(), np.arange(len(xyz))
    keys = np.floor((xyz - xyz.min(axis=0)) / voxel).astype(np.int64)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    centres = np.empty((len(counts), 3))
    for axis in range(3):
        centres[:, axis] = np.bincount(inverse, weights=xyz[:, axis], minlength=len(counts)) / counts
    return centres, inverse


def estimate_normals(xyz: np.ndarray, k: int = 12, workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and planarity from the covariance of the ``k`` nearest neighbours.

    Returns
    -------
    normals : (n, 3) float64
        Eigenvector of the smallest covariance eigenvalue, oriented ``n_z >= 0``.
    flatness : (n,) float64
        ``1 - 3 * lambda_min / sum(lambda)``: 1 on a plane, 0 for isotropic scatter.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if n < 3:
        return np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros(n)
    k = int(min(k, n))
    tree = cKDTree(xyz)
    _, idx = tree.query(xyz, k=k, workers=workers)
    normals = np.empty((n, 3))
    flatness = np.empty(n)
    step = 200_000  # bound the (step, k, 3) temporaries
    for lo in range(0, n, step):
        nb = xyz[idx[lo : lo + step]]
        nb = nb - nb.mean(axis=1, keepdims=True)
        cov = np.einsum("nki,nkj->nij", nb, nb) / k
        w, v = np.linalg.eigh(cov)
        normals[lo : lo + step] = v[:, :, 0]
        total = np.maximum(w.sum(axis=1), 1e-18)
        flatness[lo : lo + step] = 1.0 - 3.0 * np.maximum(w[:, 0], 0) / total
    normals *= np.where(normals[:, 2:3] < 0, -1.0, 1.0)
    return normals, flatness


# --------------------------------------------------------------------------- robust 1-D statistics
def robust_extent(values: np.ndarray, q: float = 0.02) -> tuple[float, float]:
    """Edges of a uniformly covered interval from its inner quantiles.

    The ``q`` and ``1 - q`` quantiles of points spread evenly over ``[a, b]``
    sit ``q (b - a)`` inside the edges; extrapolating them back gives the edges
    without trusting the extreme points (stray returns, noise tails).
    """
    values = np.asarray(values, dtype=np.float64)
    if len(values) == 0:
        return float("nan"), float("nan")
    lo, hi = np.quantile(values, [q, 1.0 - q])
    ext = (hi - lo) / (1.0 - 2.0 * q)
    return float(lo - q * ext), float(hi + q * ext)


def robust_centre(values: np.ndarray, clip: float = 3.0, iterations: int = 3) -> tuple[float, float, int]:
    """Mean after iterative clipping at ``clip`` robust sigmas.

    Returns ``(centre, sigma, support)`` where sigma is the spread of the kept
    values (the residual of the fit) and support their count.
    """
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return float("nan"), float("nan"), 0
    keep = np.ones(len(v), dtype=bool)
    centre = float(np.median(v))
    for _ in range(iterations):
        sigma = 1.4826 * float(np.median(np.abs(v[keep] - centre))) if keep.any() else 0.0
        sigma = max(sigma, 1e-4)
        keep = np.abs(v - centre) <= clip * sigma
        if not keep.any():
            keep = np.ones(len(v), dtype=bool)
        centre = float(v[keep].mean())
    sigma = float(v[keep].std()) if keep.sum() > 1 else 0.0
    return centre, sigma, int(keep.sum())


def spread_uncertainty(values, floor: float = 0.0) -> float:
    """Standard uncertainty of the mean of ``values``: sample std / sqrt(n), at least ``floor``."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) < 2:
        return float(floor)
    return float(max(v.std(ddof=1) / np.sqrt(len(v)), floor))


# --------------------------------------------------------------------------- horizontal patches
@dataclass(frozen=True, eq=False)
class Patch:
    """A horizontal planar patch (tread, landing or floor) of a point set.

    index : (m,) int64 rows of the point set on the patch (plane inliers).
    elevation : mean z of the inliers (metres, local frame).
    sigma : RMS residual of the inliers about the fitted plane.
    cells : (c,) int64 keys of the occupied plan grid cells (see :func:`cell_keys`).
    centroid : (2,) plan centroid.
    axes : (2, 2) plan principal axes, rows major then minor.
    major, minor : robust extents along the axes (metres).
    area : occupied plan area (metres squared).
    floor : whether its points are labelled floor (a storey level, not part of the stair).
    """

    index: np.ndarray
    elevation: float
    sigma: float
    cells: np.ndarray
    centroid: np.ndarray
    axes: np.ndarray
    major: float
    minor: float
    area: float
    floor: bool = False

    @property
    def support(self) -> int:
        return len(self.index)


_CELL_SPAN = np.int64(1 << 31)


def cell_keys(xy: np.ndarray, cell: float) -> np.ndarray:
    """Integer keys of the plan grid cells (edge ``cell``, origin at 0) of points ``xy``."""
    ij = np.floor(np.asarray(xy) / cell).astype(np.int64)
    return ij[:, 0] * _CELL_SPAN + ij[:, 1]


def _keys_ij(keys: np.ndarray) -> np.ndarray:
    i = np.floor_divide(keys + _CELL_SPAN // 2, _CELL_SPAN)
    j = keys - i * _CELL_SPAN
    return np.stack([i, j], axis=1)


def fit_patch(xyz: np.ndarray, index: np.ndarray, cell: float, floor: bool) -> Patch | None:
    """A robust horizontal plane through the points ``xyz[index]``, as a :class:`Patch`.

    ``None`` when fewer than three points survive the outlier clipping.
    """
    pts = xyz[index]
    # least-squares plane z = a + b x + c y, then clip outliers twice: nosing
    # roundings, clutter and the tops of risers should not pull the elevation
    keep = np.ones(len(pts), dtype=bool)
    cxy = pts[:, :2].mean(axis=0)
    coef = np.array([np.median(pts[:, 2]), 0.0, 0.0])
    for _ in range(3):
        A = np.column_stack([np.ones(keep.sum()), pts[keep, 0] - cxy[0], pts[keep, 1] - cxy[1]])
        if keep.sum() >= 10:
            coef, *_ = np.linalg.lstsq(A, pts[keep, 2], rcond=None)
            # a genuine tread is level once the cloud is; a steep fit means the
            # patch is a mix of levels, so fall back to a flat plane
            if np.hypot(coef[1], coef[2]) > 0.05:
                coef = np.array([np.median(pts[keep, 2]), 0.0, 0.0])
        res = pts[:, 2] - (coef[0] + coef[1] * (pts[:, 0] - cxy[0]) + coef[2] * (pts[:, 1] - cxy[1]))
        sigma = max(1.4826 * float(np.median(np.abs(res[keep]))), 1e-3)
        keep = np.abs(res) <= 3.0 * sigma
        if keep.sum() < 3:
            return None
    index = index[keep]
    pts = pts[keep]
    res = res[keep]
    centroid = pts[:, :2].mean(axis=0)
    elevation = float(coef[0] + coef[1] * (centroid[0] - cxy[0]) + coef[2] * (centroid[1] - cxy[1]))
    d = pts[:, :2] - centroid
    w, v = np.linalg.eigh(d.T @ d / len(d))
    axes = np.array([v[:, 1], v[:, 0]])
    lo_m, hi_m = robust_extent(d @ axes[0])
    lo_n, hi_n = robust_extent(d @ axes[1])
    cells = np.unique(cell_keys(pts[:, :2], cell))
    return Patch(
        index=index,
        elevation=elevation,
        sigma=float(np.sqrt(np.mean(res**2))),
        cells=cells,
        centroid=centroid,
        axes=axes,
        major=hi_m - lo_m,
        minor=hi_n - lo_n,
        area=len(cells) * cell * cell,
        floor=floor,
    )


def horizontal_patches(
    xyz: np.ndarray,
    normals: np.ndarray,
    *,
    floor_mask: np.ndarray | None = None,
    horizontal_angle: float = 0.26,
    level_bin: float = 0.004,
    level_band: float = 0.012,
    min_level_separation: float = 0.03,
    cell: float = 0.03,
    min_patch_points: int = 30,
    min_patch_area: float = 0.01,
) -> list[Patch]:
    """Find the horizontal planar patches of a levelled point set.

    Points whose normal is within ``horizontal_angle`` (radians) of vertical are
    binned by elevation; every peak of that histogram is a level. The points of
    a level within ``level_band`` are split into plan-connected components on a
    grid of ``cell`` metres, and each component gets a robust plane fit.

    Parameters
    ----------
    xyz : (n, 3) float64 local coordinates, z up.
    normals : (n, 3) unit normals.
    floor_mask : (n,) bool, optional
        Points labelled floor; patches made of them are flagged ``floor`` and
        are never merged with stair points.

    Returns
    -------
    list of Patch, sorted by elevation.
    """
    from scipy.signal import find_peaks

    xyz = np.asarray(xyz, dtype=np.float64)
    horiz = np.abs(normals[:, 2]) >= np.cos(horizontal_angle)
    groups = [(np.flatnonzero(horiz & ~floor_mask), False), (np.flatnonzero(horiz & floor_mask), True)] \
        if floor_mask is not None else [(np.flatnonzero(horiz), False)]
    patches: list[Patch] = []
    for cand, is_floor in groups:
        if len(cand) < min_patch_points:
            continue
        z = xyz[cand, 2]
        lo = z.min() - 2 * level_bin
        nb = int(np.ceil((z.max() - lo) / level_bin)) + 3
        hist = np.bincount(((z - lo) / level_bin).astype(np.int64), minlength=nb).astype(float)
        smooth = ndimage.gaussian_filter1d(hist, 1.0)
        peaks, _ = find_peaks(
            smooth,
            height=max(min_patch_points / 4.0, 1.0),
            distance=max(1, int(round(min_level_separation / level_bin))),
            prominence=max(min_patch_points / 8.0, 1.0),
        )
        if len(peaks) == 0:
            continue
        levels = lo + (peaks + 0.5) * level_bin
        # each candidate point goes to its nearest level, if within the band
        nearest = np.abs(z[:, None] - levels[None, :]).argmin(axis=1)
        near = np.abs(z - levels[nearest]) <= level_band
        for li in range(len(levels)):
            members = cand[near & (nearest == li)]
            if len(members) < min_patch_points:
                continue
            patches.extend(_components(xyz, members, cell, min_patch_points, min_patch_area, is_floor))
    patches.sort(key=lambda p: p.elevation)
    return patches


def _components(xyz, members, cell, min_points, min_area, is_floor) -> list[Patch]:
    xy = xyz[members, :2]
    ij = np.floor(xy / cell).astype(np.int64)
    base = ij.min(axis=0)
    ij -= base
    shape = tuple(ij.max(axis=0) + 1)
    grid = np.zeros(shape, dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    # close one-cell holes so that sparse TLS sampling does not fragment a tread,
    # but do not dilate: neighbouring flights a gap apart must stay apart
    closed = ndimage.binary_closing(grid, structure=np.ones((3, 3)), iterations=1) | grid
    lab, n = ndimage.label(closed, structure=np.ones((3, 3)))
    comp = lab[ij[:, 0], ij[:, 1]]
    out = []
    order = np.argsort(comp, kind="stable")
    bounds = np.searchsorted(comp[order], np.arange(1, n + 2))
    for c in range(n):
        idx = members[order[bounds[c] : bounds[c + 1]]]
        if len(idx) < min_points:
            continue
        patch = fit_patch(xyz, idx, cell, is_floor)
        if patch is not None and patch.area >= min_area and patch.support >= min_points:
            out.append(patch)
    return out


def plan_gap(a: Patch, b: Patch, cell: float) -> float:
    """Smallest plan distance between the occupied cells of two patches (metres,
    0 if touching; infinite when one has no cells: a level inferred, not seen)."""
    if len(a.cells) == 0 or len(b.cells) == 0:
        return float("inf")
    ca = (_keys_ij(a.cells) + 0.5) * cell
    cb = (_keys_ij(b.cells) + 0.5) * cell
    tree = cKDTree(ca)
    d, _ = tree.query(cb, k=1)
    return float(max(d.min() - cell, 0.0))


class PlanGaps:
    """:func:`plan_gap` for many pairs of the same patches, each patch's cells
    (and their tree) computed once: a chain search asks for every pair, and a
    noisy scan has thousands of patches."""

    def __init__(self, cell: float):
        self.cell = cell
        self._centres: dict[int, np.ndarray] = {}
        self._trees: dict[int, cKDTree] = {}

    def _of(self, p: Patch) -> np.ndarray:
        c = self._centres.get(id(p))
        if c is None:
            c = self._centres[id(p)] = (_keys_ij(p.cells) + 0.5) * self.cell
        return c

    def __call__(self, a: Patch, b: Patch) -> float:
        if len(a.cells) == 0 or len(b.cells) == 0:
            return float("inf")
        tree = self._trees.get(id(a))
        if tree is None:
            tree = self._trees[id(a)] = cKDTree(self._of(a))
        d, _ = tree.query(self._of(b), k=1)
        return float(max(d.min() - self.cell, 0.0))


def plan_overlap(upper: Patch, lower: Patch) -> float:
    """Fraction of ``upper``'s cells that lie over cells of ``lower``."""
    if len(upper.cells) == 0:
        return 0.0
    if len(lower.cells) == 0:
        return 0.0
    # (the cells are sorted and unique, see fit_patch: a search, not a set operation)
    pos = np.minimum(np.searchsorted(lower.cells, upper.cells), len(lower.cells) - 1)
    return float((lower.cells[pos] == upper.cells).mean())

