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
from ..errors import ParameterError, check_param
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


def _up_candidates(xyz: np.ndarray, normals: np.ndarray, bin_size: float = 0.01, viewpoint=None) -> list:
    """The dominant normal directions as up candidates, best first: ``[(score, up)]``.
    A direction scores by its biggest plane times the share of the points above
    that plane (the floor carries the scene). With a ``viewpoint`` (the sensor of
    an RGB-D frame, at its coordinate origin), the sensor must be above that
    plane, which settles the sign."""
    from scipy.cluster.vq import kmeans2

    both = np.vstack([normals, -normals])
    rng = np.random.default_rng(0)
    sample = both[rng.choice(len(both), size=min(len(both), 20000), replace=False)]
    centres, _ = kmeans2(sample, 8, seed=0, minit="++")
    centres = centres[np.linalg.norm(centres, axis=1) > 0.5]
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    out = []
    for c in centres:
        c, support = _refine_up(normals, c)
        if support < 50:
            continue
        on = np.abs(normals @ c) >= np.cos(0.1)
        e = xyz[on] @ c
        allz = xyz @ c
        hist, edges = np.histogram(e, bins=np.arange(e.min(), e.max() + 2 * bin_size, bin_size))
        peak = edges[int(hist.argmax())]
        above = float(np.mean(allz >= peak - 0.05))
        score = hist.max() * above
        if viewpoint is not None and float(viewpoint @ c) < peak:
            score *= 0.01  # a camera looks down at the floor, not up from under it
        out.append((float(score), c))
    out.sort(key=lambda sc: -sc[0])
    return out


def _auto_up(xyz: np.ndarray, normals: np.ndarray, bin_size: float = 0.01, viewpoint=None) -> np.ndarray:
    """Up from scratch: among the dominant normal directions, the one whose
    biggest plane is the lowest of its planes (the floor); see :func:`_up_candidates`."""
    found = _up_candidates(xyz, normals, bin_size, viewpoint)
    return found[0][1] if found else np.array([0.0, 0.0, 1.0])


def up_candidates(cloud: PointCloud, *, voxel: float = 0.03, k_normals: int = 16, max_points: int = 200_000,
                  seed: int = 0, min_angle: float = 0.35) -> list[np.ndarray]:
    """Up directions a raw frame may have, best first ((3,) unit vectors in the cloud's frame).

    The first is what ``up_hint="auto"`` levels on. At the foot of a flight
    between walls a side wall can outweigh the floor in view: the others are the
    next dominant plane families (each at least ``min_angle`` radians from those
    before it), for an extraction that finds no stair on the first to try.
    """
    xyz = cloud.xyz
    if len(xyz) > max_points:
        xyz = xyz[np.random.default_rng(seed).choice(len(xyz), max_points, replace=False)]
    pts, _ = voxel_thin(xyz - cloud.offset, voxel)
    if len(pts) < 30:
        return []
    normals, flatness = estimate_normals(pts, k=k_normals)
    flat = flatness > 0.8
    sensor = -np.asarray(cloud.offset, float)
    near = np.linalg.norm(np.median(pts[flat], axis=0) - sensor) < 15.0
    out: list[np.ndarray] = []
    for _, c in _up_candidates(pts[flat], normals[flat], viewpoint=sensor if near else None):
        if all(abs(float(c @ u)) < np.cos(min_angle) for u in out):
            out.append(c)
    return out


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
    refine: bool = True,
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
    refine : bool
        With a vector hint: refine it on the horizontal surfaces (a prior, e.g. an
        IMU's gravity) or, ``False``, take it as the up direction itself.
    """
    if not isinstance(up_hint, str) and not refine:
        hint = np.asarray(up_hint, float)
        check_param(hint.shape == (3,) and np.linalg.norm(hint) > 0, "up_hint", "estimate_up",
                    '"z", "auto" or a non-zero 3-vector', up_hint)
        return hint / np.linalg.norm(hint)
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
    if (isinstance(up_hint, str) and up_hint == "z" and labels is not None and len(normals) >= 100
            and float(np.mean(np.abs(normals[:, 2]) >= np.cos(max_tilt))) < 0.5):
        # labelled, yet most of its floor and tread surfaces stand far from level in z: a labelled depth
        # frame in the camera's axes (z the optical axis, the risers facing it), not a tilted survey
        log.info("most floor and tread surfaces are far from horizontal in z: levelling on the floor instead")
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
    return _refined_hint(hint / np.linalg.norm(hint), normals, all_pts, all_normals, max_tilt=max_tilt, voxel=voxel)


def _refined_hint(hint, normals, all_pts, all_normals, *, max_tilt: float, voxel: float) -> np.ndarray:
    """The hint refined on the flat normals within ``max_tilt`` of it, then on plane fits to the
    horizontal surfaces' positions; the hint itself when too few surfaces are horizontal."""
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
    refine: bool = True,
) -> tuple[PointCloud, np.ndarray]:
    """Rotate a cloud so that its floors and treads are horizontal (z up).

    The rotation turns about the cloud's local origin (:attr:`PointCloud.offset`),
    so survey coordinates stay exact. Point normals, if present, are rotated too.

    Parameters
    ----------
    cloud : PointCloud
    labels : (n,) class codes, optional
        When given, only Floor and Stair points vote for the up direction.
    up_hint, max_tilt, voxel, k_normals, seed, refine
        See :func:`estimate_up`; ``up_hint`` may be an IMU's up (:func:`imu_up`).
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
    up = estimate_up(cloud, labels, up_hint=up_hint, max_tilt=max_tilt, voxel=voxel, k_normals=k_normals, seed=seed,
                     refine=refine)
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


def view_axis(cloud: PointCloud, max_points: int = 200_000, seed: int = 0) -> np.ndarray:
    """The mean viewing direction of a sensor-centred frame, (3,) unit vector: nearly
    the optical axis of a depth image whose pixels are (nearly) all valid."""
    xyz = cloud.xyz
    if len(xyz) > max_points:
        xyz = xyz[np.random.default_rng(seed).choice(len(xyz), max_points, replace=False)]
    r = np.linalg.norm(xyz, axis=1)
    d = xyz[r > 0] / r[r > 0, None]
    axis = d.mean(axis=0) if len(d) else np.array([0.0, 0.0, 1.0])
    return axis / max(float(np.linalg.norm(axis)), 1e-12)


def imu_up(cloud: PointCloud, reading, axes: str = "auto") -> tuple[np.ndarray, str]:
    """The up direction an IMU reading gives for a depth frame, in the cloud's frame.

    Parameters
    ----------
    reading : :class:`scan2ifc.io.imu.ImuReading`
    axes : "auto", "camera" or "x-down"
        The cloud's axes (see :meth:`~scan2ifc.io.imu.ImuReading.up`). ``"auto"``:
        ``"camera"`` when the points' mean viewing direction lies within 30 degrees
        of +z (the optical axis); ``"x-down"`` when it lies as far below the plane
        normal to x as the reading's pitch (within 10 degrees): the recording tool
        already turned the frame with this reading.

    Returns
    -------
    up : (3,) unit vector
    axes : the axes used
    """
    if axes == "auto":
        axis = view_axis(cloud)
        pitch = reading.pitch_roll[0]
        if axis[2] > np.cos(np.radians(30.0)):
            axes = "camera"
        elif abs(np.degrees(np.arcsin(np.clip(axis[0], -1.0, 1.0))) - pitch) < 10.0:
            axes = "x-down"
        else:
            raise ParameterError(
                f"{cloud.source or 'cloud'}: cannot tell the cloud's axes from its points (view axis "
                f"{np.round(axis, 2).tolist()}, the IMU's pitch {pitch:.1f} degrees); give them "
                "(camera: x right, y down, z forward; x-down: already turned by the IMU, x down)")
    return reading.up(axes), axes


def level_with_imu(cloud: PointCloud, reading, *, axes: str = "auto", refine: bool = False,
                   **options) -> tuple[PointCloud, np.ndarray]:
    """Level a depth frame with the IMU reading taken with it (:func:`scan2ifc.io.imu.read_imu`).

    ``refine=False`` (the default) levels on the IMU alone; the extraction of an
    unlabelled frame then measures the stair in its own treads' frame, with the
    IMU's level as the start that a side wall cannot take over. ``refine=True``
    takes the IMU's up as a prior that every horizontal surface refines (within
    ``max_tilt``). The other options are :func:`level_cloud`'s.

    >>> from scan2ifc.io.imu import read_imu                               # doctest: +SKIP
    >>> levelled, R = level_with_imu(read("0001_cloud.pcd"), read_imu("0001_imu.txt"))  # doctest: +SKIP
    """
    up, used = imu_up(cloud, reading, axes)
    log.info("levelling on the IMU's gravity (%s axes): up %s", used, np.round(up, 4).tolist())
    return level_cloud(cloud, None, up_hint=up, refine=refine, **options)
