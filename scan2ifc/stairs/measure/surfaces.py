"""Walking surfaces: the raw points of a patch out to its edges, and what
stands above a point (a wall, a stringer, a baluster or a post).

Every function works in the local frame of a :class:`~.scene.Scene`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import _CELL_SPAN, Patch, _keys_ij
from .scene import Scene

#: a patch's points lie within this many of its plane's standard deviations of its elevation...
BAND_SIGMAS = 3.0
#: ...and at least this close to it (metres)
MIN_BAND = 0.006
#: the height band over a surface in which a structure stands (metres above it)
HEADROOM = (0.03, 0.3)
#: half-size of the box over a point in which a structure is looked for: across the run, along it (metres)
ACROSS, ALONG = 0.005, 0.03
#: a structure is at least this many points in the box
MIN_OVER = 4
#: the side edges of the points across the run, for the strips judged: these quantiles
SIDE_QUANTILES = (0.02, 0.98)
#: only the outer strips of this width across the run are judged (metres)
RIM = 0.15
#: a surface's edge that stops within this of the structure beyond it runs into it (metres)
JOIN = 0.004
#: the points of a surface's rim whose spacing tells how densely it is scanned
RIM_POINTS = 30


def patch_band(p: Patch) -> float:
    """Half-height of the elevation band of a patch's points (metres)."""
    return max(BAND_SIGMAS * p.sigma, MIN_BAND)


def _ring(p: Patch) -> tuple[np.ndarray, np.ndarray]:
    """A patch's cells and their neighbours: their (i, j) and their keys."""
    ij = _keys_ij(p.cells)
    ring = np.concatenate([(ij + [di, dj]) for di in (-1, 0, 1) for dj in (-1, 0, 1)])
    return ring, np.unique(ring[:, 0] * _CELL_SPAN + ring[:, 1])


def edge_xy(scene: Scene, p: Patch) -> np.ndarray:
    """Plan coordinates of every raw point at a patch's elevation over its
    cells and their neighbours, whatever its normal: the normals of the
    last centimetre or two before a nosing lean towards the riser, so the
    patch itself stops short of the edge."""
    _, keys = _ring(p)
    band = patch_band(p)
    m = (np.abs(scene.raw[:, 2] - p.elevation) < band) & (scene.raw_is_floor == p.floor)
    m &= np.isin(scene.raw_cells, keys)
    return scene.raw[m, :2]


def walking_xy(scene: Scene, p: Patch, headroom: tuple = HEADROOM, across: float = ACROSS, along: float = ALONG,
               d: np.ndarray | None = None, min_over: int = MIN_OVER) -> np.ndarray:
    """Plan coordinates of the walking surface of a tread: every point of the
    scan (whatever its label) at the patch's elevation over its cells and
    their neighbours, as :func:`edge_xy`, less those with anything standing
    over them (``headroom`` above, within ``across`` metres sideways and
    ``along`` metres along ``d``, the run).

    The tread's side edges are measured on these. A tread is free above;
    a wall, a stringer, a baluster or a post crosses the tread's elevation
    and runs on up. Where a classifier calls the strip of wall beside a
    flight stair (or a railing's foot), those points at the tread's level
    would push the edge out to the wall; where it calls the tread's rim
    wall or floor, taking the stair-labelled points only would cut it off.
    (Against a wall the flight touches, the last ``across`` metres before
    the wall go: the wall stands over them.)"""
    band = patch_band(p)
    xyz, keys = scene.band.between(p.elevation - band, p.elevation + band)
    ring, ring_keys = _ring(p)
    cell = scene.cell
    box = np.all((xyz[:, :2] >= ring.min(axis=0) * cell) & (xyz[:, :2] < (ring.max(axis=0) + 1) * cell), axis=1)
    box = np.flatnonzero(box)
    sel = box[(np.abs(xyz[box, 2] - p.elevation) < band) & np.isin(keys[box], ring_keys)]
    q = xyz[sel, :2]
    if len(sel) == 0:
        return q
    return q[free_above(scene, q, p.elevation, d, headroom=headroom, across=across, along=along, min_over=min_over)]


def free_above(scene: Scene, q: np.ndarray, z_ref: float, d: np.ndarray | None = None, *, headroom: tuple = HEADROOM,
               across: float = ACROSS, along: float = ALONG, min_over: int = MIN_OVER, rim: float = RIM) -> np.ndarray:
    """Mask of the plan points ``q`` (local frame) over which nothing of the
    scan stands in ``z_ref + headroom``: a box ``across`` metres to either
    side across the run ``d``, ``along`` metres along it. Only the outer
    ``rim`` metres of the points across the run are judged (the rest can
    set no side edge); a structure is ``min_over`` points or more rising
    through the band, not a few stray returns (mixed
    pixels hover over a rim seen against the floor below) but in at least
    three of the band's four quarters."""
    keep = np.ones(len(q), bool)
    if len(q) == 0:
        return keep
    d = np.array([1.0, 0.0]) if d is None else np.asarray(d, float)
    n = np.array([-d[1], d[0]])
    lo, hi = headroom
    half = 0.5 * (hi - lo)
    t = q @ n
    t_lo, t_hi = np.quantile(t, list(SIDE_QUANTILES))
    outer = np.flatnonzero((t < t_lo + rim) | (t > t_hi - rim))
    xyz, _ = scene.band.between(z_ref + lo, z_ref + hi)
    q_lo, q_hi = q.min(axis=0) - along - across, q.max(axis=0) + along + across
    over = np.flatnonzero((xyz[:, 0] >= q_lo[0]) & (xyz[:, 0] <= q_hi[0]))
    over = over[(xyz[over, 1] >= q_lo[1]) & (xyz[over, 1] <= q_hi[1])
                & (np.abs(xyz[over, 2] - z_ref - lo - half) <= half)]
    # only what stands over the judged strips along the two sides
    ot = xyz[over, :2] @ n
    over = over[(ot < t_lo + rim + across) | (ot > t_hi - rim - across)]
    if len(over) < min_over:
        return keep
    # a box query (Chebyshev distance) in coordinates scaled to the box's half sizes
    o = xyz[over]
    tree = cKDTree(np.c_[(o[:, :2] @ d) / along, (o[:, :2] @ n) / across, (o[:, 2] - z_ref - lo - half) / half])
    hits = tree.query_ball_point(np.c_[(q[outer] @ d) / along, t[outer] / across, np.zeros(len(outer))], r=1.0, p=np.inf)
    counts = np.fromiter((len(h) for h in hits), np.int64, len(hits))
    busy = np.flatnonzero(counts >= min_over)
    if len(busy) == 0:
        return keep
    # a wall, a stringer or a post rises through the whole band: points
    # in at least three of its four quarters (one bit per quarter, OR-ed
    # over each point's hits)
    idx = np.concatenate([hits[b] for b in busy])
    bits = np.left_shift(1, np.clip(((o[idx, 2] - z_ref - lo) / (0.5 * half)).astype(np.int64), 0, 3))
    starts = np.concatenate([[0], np.cumsum(counts[busy])[:-1]])
    seen = np.bitwise_or.reduceat(bits, starts)
    quarters = (seen & 1) + ((seen >> 1) & 1) + ((seen >> 2) & 1) + ((seen >> 3) & 1)
    keep[outer[busy[quarters >= 3]]] = False
    return run_into_structure(t, keep)


def run_into_structure(t: np.ndarray, keep: np.ndarray, join: float = JOIN) -> np.ndarray:
    """``keep`` again with the points restored that a surface running into a
    wall (or any structure flush with its side) loses to :func:`free_above`.

    Where a tread butts against a wall, its points come right up to the wall's
    face and the last few millimetres are dropped with the wall standing over
    them. Where there is a gap to the wall, the dropped points (the wall's own,
    at the tread's level) lie beyond a void. So on each side, when the dropped
    points beyond the kept ones start within ``join`` of them (or one and a half
    point spacings at the edge, on a sparse scan), the surface runs on to the
    structure's face: the dropped points up to their median across are kept.
    """
    if keep.all() or not keep.any():
        return keep
    out = keep.copy()
    kt = np.sort(t[keep])
    for side in (-1.0, 1.0):
        edge = kt[-1] if side > 0 else kt[0]
        beyond = np.flatnonzero(~keep & (side * (t - edge) > 0))
        if len(beyond) == 0:
            continue
        rim = kt[-min(len(kt), RIM_POINTS):] if side > 0 else kt[:min(len(kt), RIM_POINTS)]
        spacing = float(np.median(np.diff(rim))) if len(rim) > 2 else 0.0
        gap = float(np.min(side * (t[beyond] - edge)))
        if gap <= max(join, 1.5 * spacing):
            face = float(np.median(t[beyond]))
            out[beyond[side * (t[beyond] - face) <= 0]] = True
    return out
