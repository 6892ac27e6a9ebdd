"""Levelling: estimate the up direction from the horizontal surfaces of a scan
(floors, treads, landings) and rotate the cloud so that z points up.

A scan that a total station or a levelled TLS produced is already level and
comes back unchanged (identity rotation). A handheld or RGB-D frame is tilted
arbitrarily; there, ``up_hint="auto"`` takes the up direction as the normal of
the biggest plane family whose biggest plane lies low (the floor is the big
low plane).
"""

from __future__ import annotations

import logging

import numpy as np

from ..constants import Label
from ..errors import check_param
from ..types import PointCloud
from .geometry import estimate_normals, voxel_thin

log = logging.getLogger(__name__)

#: labels whose surfaces are horizontal (walking surfaces)
_HORIZONTAL_LABELS = (int(Label.FLOOR), int(Label.STAIR))


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) that turns unit vector ``a`` onto unit vector ``b``."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # opposite: turn half a revolution about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1.0 - c) / s**2)


def _refine_up(normals: np.ndarray, up: np.ndarray, angles=(0.5, 0.2, 0.08)) -> tuple[np.ndarray, int]:
    """Principal direction of the normals within shrinking cones about ``up``."""
    used = 0
    for ang in angles:
        cosang = np.abs(normals @ up)
        sel = normals[cosang >= np.cos(ang)]
        if len(sel) < 20:
            break
        w, v = np.linalg.eigh(sel.T @ sel)
        new = v[:, 2]
        up = new if new @ up >= 0 else -new
        used = len(sel)
    return up, used


def _refine_up_planes(xyz: np.ndarray, normals: np.ndarray, up: np.ndarray, *, voxel: float,
                      cone: float = 0.3, iterations: int = 3) -> tuple[np.ndarray, int]:
    """Up as the mean normal of planes fitted to the *positions* of the
    horizontal surfaces. Point normals near an edge mix the two faces: at a
    stair's nosing (tread and the riser below) and at its back corner (tread
    and the riser above) both lean towards the foot of the flight, so on a
    cloud of little but stair the normals tilt the estimate by a degree or
    more. The positions of a tread's points lie on the tread's plane whatever
    their normals, so a trimmed plane fit per connected surface is unbiased."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    used = 0
    for _ in range(iterations):
        sel = np.flatnonzero(np.abs(normals @ up) >= np.cos(cone))
        if len(sel) < 30:
            break
        p = xyz[sel]
        tree = cKDTree(p)
        # neighbours on one surface: a few point spacings (a sparse cloud is coarser than the voxel)
        spacing = float(np.median(tree.query(p, k=2)[0][:, 1]))
        pairs = tree.query_pairs(min(max(1.6 * voxel, 2.5 * spacing), 0.1), output_type="ndarray")
        if len(pairs) == 0:
            break
        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p)))
        ncomp, comp = connected_components(g, directed=False)
        acc = np.zeros(3)
        used = 0
        for c in np.flatnonzero(np.bincount(comp, minlength=ncomp) >= 40):
            q = p[comp == c]
            keep = np.ones(len(q), bool)
            nrm = None
            for _trim in range(3):
                centre = q[keep].mean(axis=0)
                _, sv, vt = np.linalg.svd(q[keep] - centre, full_matrices=False)
                nrm = vt[2] if vt[2] @ up >= 0 else -vt[2]
                res = (q - centre) @ nrm
                mad = 1.4826 * float(np.median(np.abs(res[keep])))
                new = np.abs(res) <= max(3.0 * mad, 0.003)
                if new.sum() < 30 or np.array_equal(new, keep):
                    break
                keep = new
            # a surface too small or too narrow to fix a plane's tilt says nothing
            if nrm is None or sv[1] < 0.05 * np.sqrt(keep.sum()) or nrm @ up < np.cos(cone):
                continue
            acc += keep.sum() * nrm
            used += int(keep.sum())
        if not acc.any():
            break
        new_up = acc / np.linalg.norm(acc)
        done = float(new_up @ up) > np.cos(1e-5)
        up = new_up
        if done:
            break
    return up, used


def _camera_frame(xyz_world: np.ndarray) -> bool:
    """Whether the points are a depth camera's frame in a sensor-centred system:
    all in front of the origin (the camera) within a field of view, near it,
    and one surface per line of sight.

    Such a frame is often not gravity-aligned (the camera's axes, or a mount's),
    so its "z" cannot be trusted as up. The view axis is the mean viewing
    direction, not assumed to be z: exports differ (z forward in the camera
    convention, y forward in others). A view straight down is excluded, as a
    crop of a TLS scan below its scanner looks like one, and z is up there.
    A building model or a merged scan that merely lies to one side of the
    origin fills the same cone, but its lines of sight from the origin cross
    several surfaces (a front wall and a back wall); a depth image has one
    range per pixel, so only its depth edges show two.
    """
    r = np.linalg.norm(xyz_world, axis=1)
    ok = r > 0
    if ok.sum() < 30:
        return False
    r = r[ok]
    d = xyz_world[ok] / r[:, None]
    axis = d.mean(axis=0)
    if np.linalg.norm(axis) < 0.5:  # points all around the origin: a TLS station, not one view
        return False
    axis /= np.linalg.norm(axis)
    if axis[2] < -0.9:
        return False
    # (half-angle 65 degrees: wider than the diagonal field of view of common depth cameras)
    w = d @ axis
    if not (float(np.mean(w > np.cos(np.radians(65.0)))) >= 0.99 and float(np.median(r)) < 15.0):
        return False
    return _layered_share(d, r, w, axis) < 0.15


def _layered_share(d, r, w, axis, per_bin: int = 16) -> float:
    """Share of the lines of sight (small direction bins of about ``per_bin``
    points) whose ranges spread over more than a quarter of their mean range:
    the bins that see two surfaces, one behind the other."""
    e1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    front = w > 0.2
    d, r, w = d[front], r[front], w[front]
    u, v = (d @ e1) / w, (d @ e2) / w  # the image plane at unit distance
    ul, uh = np.percentile(u, [1, 99])
    vl, vh = np.percentile(v, [1, 99])
    cell = float(np.sqrt(max((uh - ul) * (vh - vl), 1e-12) / max(1.0, len(u) / per_bin)))
    iu = np.floor((u - ul) / cell).astype(np.int64)
    iv = np.floor((v - vl) / cell).astype(np.int64)
    key = (iu - iu.min()) * (int(iv.max() - iv.min()) + 1) + (iv - iv.min())
    order = np.argsort(key, kind="stable")
    k, rr = key[order], r[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    count = np.diff(np.r_[starts, len(k)])
    spread = np.maximum.reduceat(rr, starts) - np.minimum.reduceat(rr, starts)
    mean = np.add.reduceat(rr, starts) / count
    full = count >= 4
    return float(np.mean((spread > 0.25 * mean)[full])) if full.any() else 1.0


def is_camera_frame(cloud: PointCloud, max_points: int = 200_000, seed: int = 0) -> bool:
    """Whether ``cloud`` is a single depth-camera frame in sensor coordinates.

    True when (nearly) every point lies in one field of view (a cone of
    65 degrees half-angle) from the local origin and near it (median range
    under 15 m); see :func:`_camera_frame`. A TLS station (points all around
    its origin), a georeferenced or merged scan is not one.
    """
    xyz = cloud.xyz - cloud.offset
    if len(xyz) > max_points:
        xyz = xyz[np.random.default_rng(seed).choice(len(xyz), max_points, replace=False)]
    return _camera_frame(xyz + np.asarray(cloud.offset, float))


def _auto_up(xyz: np.ndarray, normals: np.ndarray, bin_size: float = 0.01, viewpoint=None) -> np.ndarray:
    """Up from scratch: among the dominant normal directions, the one whose
    biggest plane is the lowest of its planes (the floor). With a
    ``viewpoint`` (the sensor of an RGB-D frame, at its coordinate origin),
    the sensor must be above that floor, which settles the sign."""
    from scipy.cluster.vq import kmeans2

    both = np.vstack([normals, -normals])
    rng = np.random.default_rng(0)
    sample = both[rng.choice(len(both), size=min(len(both), 20000), replace=False)]
    centres, _ = kmeans2(sample, 8, seed=0, minit="++")
    centres = centres[np.linalg.norm(centres, axis=1) > 0.5]
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    best, best_score = np.array([0.0, 0.0, 1.0]), -1.0
    for c in centres:
        c, support = _refine_up(normals, c)
        if support < 50:
            continue
        on = np.abs(normals @ c) >= np.cos(0.1)
        e = xyz[on] @ c
        allz = xyz @ c
        hist, edges = np.histogram(e, bins=np.arange(e.min(), e.max() + 2 * bin_size, bin_size))
        peak = edges[int(hist.argmax())]
        # the floor carries the scene: almost everything lies above it
        above = float(np.mean(allz >= peak - 0.05))
        score = hist.max() * above
        if viewpoint is not None and float(viewpoint @ c) < peak:
            score *= 0.01  # a camera looks down at the floor, not up from under it
        if score > best_score:
            best, best_score = c, score
    return best


def estimate_up(
    cloud: PointCloud,
    labels: np.ndarray | None = None,
    *,
    up_hint="z",
    max_tilt: float = 0.6,
    voxel: float = 0.03,
    k_normals: int = 16,
    max_points: int = 200_000,
    seed: int = 0,
) -> np.ndarray:
    """The up direction of a scan, (3,) unit vector in the cloud's frame.

    Parameters
    ----------
    up_hint : "z", "auto" or a 3-vector
        Roughly where up is. ``"z"``: +z (a TLS scan, levelled or slightly
        tilted); ``"auto"``: the normal of the big low plane (the floor).
    max_tilt : float
        Radians; normals farther than this from the hint are not horizontal surfaces.
    voxel : float
        Thinning before the normals (metres); the fit needs directions, not detail.
    """
    check_param(max_tilt > 0 and max_tilt < np.pi / 2, "max_tilt", "estimate_up", "a float in (0, pi/2)", max_tilt)
    # (the sample is drawn before the offset is taken off: on tens of millions
    # of points the full-size temporaries cost more than the estimate itself)
    xyz = cloud.xyz
    if labels is not None:
        labels = np.asarray(labels)
        horizontal = np.flatnonzero(np.isin(labels, _HORIZONTAL_LABELS))
        if len(horizontal) >= 100:
            xyz = xyz[horizontal]
    if len(xyz) > max_points:
        rng = np.random.default_rng(seed)
        xyz = xyz[rng.choice(len(xyz), max_points, replace=False)]
    xyz = xyz - cloud.offset
    pts, _ = voxel_thin(xyz, voxel)
    if len(pts) < 30:
        return np.array([0.0, 0.0, 1.0])
    normals, flatness = estimate_normals(pts, k=k_normals)
    all_pts, all_normals = pts, normals  # (the plane fits want every point of a surface, its rims too)
    flat = flatness > 0.8
    pts, normals = pts[flat], normals[flat]
    sensor = -np.asarray(cloud.offset, float)
    # (judged on the sample, not the thinned flat points: one surface per line of
    # sight is a property of the whole depth image)
    # a labelled cloud went through the classifier: a room scan, not a camera frame (frames are extracted
    # unlabelled). Its floor-, ceiling- and tread-labelled sample, seen from the corner of a scan moved to
    # its minimum, passes for one field of view and would be levelled upside down: no translation may do that
    if isinstance(up_hint, str) and up_hint == "z" and labels is None and _camera_frame(xyz - sensor):
        # an RGB-D frame in the camera's axes (z the optical axis): "z" cannot be meant
        log.info("the points lie in a camera's field of view: levelling on the floor instead of z")
        up_hint = "auto"
    if isinstance(up_hint, str) and up_hint == "auto":
        # an RGB-D frame is in sensor coordinates: its origin is the camera
        near = np.linalg.norm(np.median(pts, axis=0) - sensor) < 15.0
        # (no plane refinement here: a frame's floor dominates its normals, and
        # extract_stairs re-levels an unlabelled frame on the stair's own treads)
        return _auto_up(pts, normals, viewpoint=sensor if near else None)
    hint = np.array([0.0, 0.0, 1.0]) if (isinstance(up_hint, str) and up_hint == "z") else np.asarray(up_hint, float)
    if hint.shape != (3,) or not np.linalg.norm(hint) > 0:
        check_param(False, "up_hint", "level_cloud", '"z", "auto" or a non-zero 3-vector', up_hint)
    hint = hint / np.linalg.norm(hint)
    up, support = _refine_up(normals, hint, angles=(max_tilt, 0.2, 0.08, 0.04))
    if support < 20:
        log.info("too few horizontal surfaces to estimate the up direction; keeping the hint")
        return hint
    refined, support = _refine_up_planes(all_pts, all_normals, up, voxel=voxel)
    return refined if support >= 100 else up


def level_cloud(
    cloud: PointCloud,
    labels: np.ndarray | None = None,
    *,
    up_hint="z",
    max_tilt: float = 0.6,
    min_tilt: float = 0.0015,
    voxel: float = 0.03,
    k_normals: int = 16,
    seed: int = 0,
) -> tuple[PointCloud, np.ndarray]:
    """Rotate a cloud so that its floors and treads are horizontal (z up).

    The rotation turns about the cloud's local origin (:attr:`PointCloud.offset`),
    so survey coordinates stay exact. Point normals, if present, are rotated too.

    Parameters
    ----------
    cloud : PointCloud
    labels : (n,) class codes, optional
        When given, only Floor and Stair points vote for the up direction.
    up_hint, max_tilt, voxel, k_normals, seed
        See :func:`estimate_up`.
    min_tilt : float
        Radians; a smaller estimated tilt counts as level and returns the identity
        (a levelled scan is not rotated by its own noise).

    Returns
    -------
    levelled : PointCloud
    rotation : (3, 3) float64
        ``levelled.local = rotation @ cloud.local``.

    Example
    -------
    >>> levelled, R = level_cloud(cloud)            # doctest: +SKIP
    """
    if labels is None:
        labels = cloud.labels
    up = estimate_up(cloud, labels, up_hint=up_hint, max_tilt=max_tilt, voxel=voxel, k_normals=k_normals, seed=seed)
    tilt = float(np.arccos(np.clip(up[2], -1.0, 1.0)))
    if tilt < min_tilt:
        return cloud, np.eye(3)
    rot = rotation_between(up, [0.0, 0.0, 1.0])
    log.info("levelling: up direction tilted %.3f degrees from z", np.degrees(tilt))
    local = (cloud.xyz - cloud.offset) @ rot.T
    local += cloud.offset
    out = cloud.with_xyz(local)
    if cloud.normals is not None:
        out = out.with_attributes(normals=(np.asarray(cloud.normals, float) @ rot.T).astype(cloud.normals.dtype))
    return out, rot
