"""Stair instances: split the stair-labelled points of a scan into staircases.

DBSCAN over the Stair and Railing points (thesis section 3.3.1: eps 0.134 m,
minPts 4, after Hahsler et al. 2019), optionally with eps read off the
k-distance curve. The points are thinned to a voxel grid first so that the
clustering costs the same whatever the scan density, and clusters with fewer
than ``min_cluster_points`` original points are dropped (Open3D's and
scikit-learn's ``min_points``/``min_samples`` is a core-point test, not a
minimum cluster size).
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial import cKDTree

from ..constants import STAIR_LABELS, Label
from ..errors import check_param
from ..types import PointCloud
from .geometry import voxel_thin

log = logging.getLogger(__name__)


def k_distance_eps(xyz: np.ndarray, k: int = 4, *, max_points: int = 20000, seed: int = 0) -> float:
    """DBSCAN eps from the knee of the sorted k-distance curve (Kneedle: farthest
    point from the chord joining the curve's ends)."""
    xyz = np.asarray(xyz, float)
    if len(xyz) <= k + 1:
        return float("nan")
    if len(xyz) > max_points:
        xyz = xyz[np.random.default_rng(seed).choice(len(xyz), max_points, replace=False)]
    d, _ = cKDTree(xyz).query(xyz, k=k + 1)
    curve = np.sort(d[:, -1])
    x = np.linspace(0.0, 1.0, len(curve))
    span = curve[-1] - curve[0]
    if span <= 0:
        return float(curve[-1])
    y = (curve - curve[0]) / span
    knee = int(np.argmax(x - y))  # convex increasing curve: knee is farthest below the chord
    return float(curve[knee])


def _dbscan(xyz: np.ndarray, eps: float, min_points: int, backend: str) -> np.ndarray:
    if backend in ("auto", "open3d"):
        try:
            import open3d as o3d  # lazy: the core must run where libusb/Open3D is missing

            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(xyz)))
            return np.asarray(pc.cluster_dbscan(eps=eps, min_points=min_points, print_progress=False))
        except (ImportError, OSError) as exc:
            if backend == "open3d":
                raise
            log.debug("open3d unavailable (%s); DBSCAN with scikit-learn", exc)
    from sklearn.cluster import DBSCAN

    return DBSCAN(eps=eps, min_samples=min_points).fit_predict(xyz)


def _groups(cluster: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The cluster ids >= 0 of ``cluster`` (ascending) and, per id, the positions that carry it.

    One sort instead of one scan of the whole array per cluster: a noisy scan
    has thousands of small clusters, and ``cluster == c`` per id is quadratic."""
    order = np.flatnonzero(cluster >= 0)
    order = order[np.argsort(cluster[order], kind="stable")]
    ids, starts = np.unique(cluster[order], return_index=True)
    return ids, np.split(order, starts[1:]) if len(ids) else []


def _relabelled(cluster: np.ndarray, new_id: dict) -> np.ndarray:
    """``cluster`` with each id ``c`` in ``new_id`` replaced by ``new_id[c]`` (-1 stays -1)."""
    out = cluster.copy()
    if not new_id or not len(cluster):
        return out
    table = np.arange(int(cluster.max()) + 1)
    for c, r in new_id.items():
        table[c] = r
    ok = cluster >= 0
    out[ok] = table[cluster[ok]]
    return out


def _attach_railings(centres, voxel_cluster, inverse, labels, gap) -> np.ndarray:
    """Cluster id per point, with railing-only clusters merged into the nearest stair cluster."""
    point_cluster = voxel_cluster[inverse].copy()
    ids = np.unique(voxel_cluster[voxel_cluster >= 0])
    if len(ids) < 2:
        return point_cluster
    ok = point_cluster >= 0
    size = np.bincount(point_cluster[ok], minlength=int(ids[-1]) + 1)
    stair_count = np.bincount(point_cluster[ok], weights=(labels[ok] == int(Label.STAIR)), minlength=len(size))
    is_stair_cluster = np.zeros(len(size), bool)
    is_stair_cluster[ids] = stair_count[ids] / size[ids] >= 0.2
    if not is_stair_cluster.any():
        return point_cluster
    # one tree over the voxels of every stair cluster: the nearest of them names the nearest cluster
    in_stair = np.flatnonzero((voxel_cluster >= 0) & is_stair_cluster[np.maximum(voxel_cluster, 0)])
    others = np.flatnonzero((voxel_cluster >= 0) & ~is_stair_cluster[np.maximum(voxel_cluster, 0)])
    if not len(others):
        return point_cluster
    dist, nearest = cKDTree(centres[in_stair]).query(centres[others], k=1, distance_upper_bound=gap)
    new_id = {}
    for c, rows in zip(*_groups(voxel_cluster[others]), strict=True):
        j = rows[np.argmin(dist[rows])]
        if dist[j] <= gap:
            new_id[int(c)] = int(voxel_cluster[in_stair[nearest[j]]])
    return _relabelled(point_cluster, new_id)


def _merge_near(centres, point_cluster, inverse, gap) -> np.ndarray:
    """Merge clusters whose closest voxels are within ``gap`` (union-find over cluster pairs)."""
    voxel_label = np.full(len(centres), -1)
    voxel_label[inverse] = point_cluster
    ids, members = _groups(voxel_label)
    if len(ids) < 2 or gap <= 0:
        return point_cluster
    parent = list(range(len(ids)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]  # (path halving: the roots stay the same, the walks short)
            i = parent[i]
        return i

    pts = [centres[m] for m in members]
    lo = np.array([p.min(axis=0) for p in pts])
    hi = np.array([p.max(axis=0) for p in pts])
    trees = {}
    for a in range(len(ids) - 1):
        # only the pairs whose boxes come within gap (noise clusters are many and far apart)
        near = a + 1 + np.flatnonzero(np.all(lo[a] - hi[a + 1:] <= gap, axis=1) & np.all(lo[a + 1:] - hi[a] <= gap, axis=1))
        for b in near:
            if root(a) == root(b):
                continue
            small, big = (a, b) if len(pts[a]) <= len(pts[b]) else (b, a)
            if big not in trees:
                trees[big] = cKDTree(pts[big])
            if trees[big].query(pts[small], k=1, distance_upper_bound=gap)[0].min() <= gap:
                parent[root(a)] = root(b)
    return _relabelled(point_cluster, {int(c): int(ids[root(i)]) for i, c in enumerate(ids)})


def find_stair_instances(
    cloud: PointCloud,
    labels: np.ndarray | None = None,
    *,
    eps: float = 0.13,
    min_points: int = 4,
    auto_eps: bool = False,
    min_cluster_points: int = 500,
    voxel: float = 0.04,
    stair_labels: tuple[int, ...] = tuple(int(v) for v in STAIR_LABELS),
    backend: str = "auto",
    railing_gap: float = 1.2,
    merge_gap: float = 0.5,
) -> list[np.ndarray]:
    """Index arrays of the points of each staircase, biggest first.

    Parameters
    ----------
    cloud : PointCloud
    labels : (n,) class codes; defaults to the cloud's ``label`` attribute.
    eps : float
        DBSCAN neighbourhood radius in metres (thesis: 0.134).
    min_points : int
        DBSCAN core-point count (thesis: 4), counted on the voxel-thinned points.
    auto_eps : bool
        Take eps from the knee of the k-distance curve instead (never below ``1.5 * voxel``).
    min_cluster_points : int
        Clusters with fewer original points are dropped (noise, stray misclassifications).
    voxel : float
        Thinning before clustering (metres); must be well below ``eps``.
    stair_labels : label codes that belong to a staircase (Stair, Railing).
    backend : "auto", "open3d" or "sklearn"
    railing_gap : float
        A cluster of (mostly) railing points joins the nearest stair cluster
        within this distance (metres): a handrail on sparse posts may not touch
        the flight within eps (it runs about a metre above the treads), but it
        belongs to that staircase.
    merge_gap : float
        Clusters closer than this (metres) are one staircase: the flights of a
        half-turn stair a well apart, joined by a landing the scanner barely
        saw, fall apart at the thesis's eps.

    Returns
    -------
    list of (m,) int64 arrays into ``cloud`` (empty when there is no stair point).
    """
    check_param(eps > 0, "eps", "find_stair_instances", "a float in (0, inf)", eps)
    check_param(min_points >= 1, "min_points", "find_stair_instances", "an int >= 1", min_points)
    check_param(backend in ("auto", "open3d", "sklearn"), "backend", "find_stair_instances", '"auto", "open3d" or "sklearn"', backend)
    if labels is None:
        labels = cloud.labels
    if labels is None:
        check_param(False, "labels", "find_stair_instances", "per-point class codes (or a cloud with a 'label' attribute)", None)
    labels = np.asarray(labels)
    cand = np.flatnonzero(np.isin(labels, stair_labels))
    if len(cand) < max(min_cluster_points, 1):
        return []
    local = cloud.xyz[cand] - cloud.xyz[cand].min(axis=0)
    centres, inverse = voxel_thin(local, voxel if voxel < eps else 0.0)
    if auto_eps:
        est = k_distance_eps(centres, k=min_points)
        if np.isfinite(est):
            eps = max(est, 1.5 * voxel)
            log.info("automatic DBSCAN eps: %.3f m", eps)
    voxel_cluster = _dbscan(centres, eps, min_points, backend)
    point_cluster = voxel_cluster[inverse]
    point_cluster = _attach_railings(centres, voxel_cluster, inverse, labels[cand], railing_gap)
    point_cluster = _merge_near(centres, point_cluster, inverse, merge_gap)
    out = [np.sort(cand[rows]) for rows in _groups(point_cluster)[1] if len(rows) >= min_cluster_points]
    out.sort(key=len, reverse=True)
    log.info("%d stair instance(s) from %d stair points", len(out), len(cand))
    return out


def regrow_instance(
    cloud: PointCloud,
    labels: np.ndarray,
    index: np.ndarray,
    *,
    reach: float = 0.05,
    band: float = 0.008,
    clearance: float = 0.015,
    headroom: tuple[float, float] = (0.03, 0.25),
    cell: float = 0.1,
    iterations: int = 3,
    min_neighbours: int = 3,
    stair_labels: tuple[int, ...] = tuple(int(v) for v in STAIR_LABELS),
) -> np.ndarray:
    """Points of other labels that lie on the instance's own walking surfaces.

    A classifier errs most where a stair meets the building: the rims of the
    treads along a wall come out wall (or clutter, column, unclassified).
    Those points continue a horizontal surface of the staircase, so they are
    found by geometry alone: a point is re-admitted when instance points lie
    within ``reach`` in plan and ``band`` in elevation (the same plane), it is
    inside the instance's plan footprint (grid of ``cell`` metres, one cell of
    margin), and nothing stands over it within ``clearance`` in plan between
    ``headroom`` above it (a wall, a riser face or a post rises there; a tread
    is open to the air). Grown ``iterations`` times from the points admitted.

    Used by ``extract_stairs(..., regrow=True)``. Not yet on by default: on a
    10 M point half-turn stairwell the re-admitted points reshaped a patch of
    the arrival floor into a tread-sized one, and the chain ran on over the
    clutter above it (the chain's tolerance of long skips is the weak point).

    Parameters
    ----------
    cloud : PointCloud
    labels : (n,) class codes
    index : (m,) int, the instance's points (an entry of :func:`find_stair_instances`)

    Returns
    -------
    (k,) int64 sorted indices into ``cloud`` of the re-admitted points (not in ``index``).
    """
    index = np.asarray(index)
    labels = np.asarray(labels)
    if len(index) == 0:
        return np.zeros(0, np.int64)
    origin = cloud.xyz[index].min(axis=0)
    seed_xyz = cloud.xyz[index] - origin
    box, local, c = _regrow_candidates(cloud, labels, seed_xyz, origin, reach=reach, iterations=iterations,
                                       headroom=headroom, stair_labels=stair_labels)
    if len(c):
        c = _in_footprint(seed_xyz, local, c, cell)
    if len(c):
        c = _open_to_air(local, c, clearance, headroom)
    if len(c) == 0:
        return np.zeros(0, np.int64)
    admitted = _grown(seed_xyz, local, c, reach=reach, band=band, iterations=iterations,
                      min_neighbours=min_neighbours)
    out = np.sort(box[c][admitted])
    log.debug("%d points of other labels re-admitted to the instance", len(out))
    return out


def _regrow_candidates(cloud, labels, seed_xyz, origin, *, reach, iterations, headroom, stair_labels):
    """The points near the instance (its box grown by the reach of every iteration, and the headroom
    above) that may join it: (box indices into the cloud, their local xyz, candidate rows of box)."""
    lo, hi = seed_xyz.min(axis=0) - reach * iterations, seed_xyz.max(axis=0) + reach * iterations
    up = np.array([0.0, 0.0, headroom[1]])
    box = np.flatnonzero(np.all((cloud.xyz >= origin + lo - up) & (cloud.xyz <= origin + hi + up), axis=1))
    local = cloud.xyz[box] - origin
    # (not the floor: a storey floor runs on level with the foot of the first
    # riser and the arrival, and grown into, it would make a tread of its rim;
    # floor-labelled scraps on a stair are judged by their extent later. Not
    # the ceiling either: that label says the surface faces down, which no
    # tread does, and a slab's underside may lie level with one)
    c = np.flatnonzero(~np.isin(labels[box], tuple(stair_labels) + (int(Label.FLOOR), int(Label.CEILING))))
    c = c[np.all((local[c] >= lo) & (local[c] <= hi), axis=1)]
    return box, local, c


def _footprint_keys(ij):
    # (unique for the ring, whose cells are >= -1: the local origin is the seeds' minimum)
    return (ij[:, 0] + 1) * (1 << 31) + (ij[:, 1] + 1)


def _in_footprint(seed_xyz, local, c, cell):
    """The candidates inside the plan cells the instance occupies, with one cell of margin."""
    ij = np.unique(np.floor(seed_xyz[:, :2] / cell).astype(np.int64), axis=0)
    ring = np.unique(np.concatenate([_footprint_keys(ij + [da, db]) for da in (-1, 0, 1) for db in (-1, 0, 1)]))
    return c[np.isin(_footprint_keys(np.floor(local[c, :2] / cell).astype(np.int64)), ring)]


def _open_to_air(local, c, clearance, headroom):
    """The candidates with no point over them (an ellipsoid standing for the column above)."""
    z_mid, z_half = 0.5 * (headroom[0] + headroom[1]), 0.5 * (headroom[1] - headroom[0])
    squash = np.array([1.0, 1.0, clearance / z_half])
    covered = cKDTree(local * squash).query_ball_point((local[c] + [0.0, 0.0, z_mid]) * squash, r=clearance,
                                                       return_length=True) > 0
    return c[~covered]


def _grown(seed_xyz, local, c, *, reach, band, iterations, min_neighbours):
    """(len(c),) bool: the candidates reached from the instance in the same plane, grown ``iterations`` times."""
    # the same plane: scale elevation so that a ball of radius reach is the (reach, band) cylinder
    flat = np.array([1.0, 1.0, reach / band])
    seeds = seed_xyz
    admitted = np.zeros(len(c), bool)
    for _ in range(iterations):
        todo = np.flatnonzero(~admitted)
        if len(todo) == 0:
            break
        counts = cKDTree(seeds * flat).query_ball_point(local[c[todo]] * flat, r=reach, return_length=True)
        new = todo[counts >= min_neighbours]
        if len(new) == 0:
            break
        admitted[new] = True
        seeds = local[c[new]]
    return admitted
