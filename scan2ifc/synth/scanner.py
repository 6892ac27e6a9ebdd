"""A virtual laser scanner: cast rays from stations on the scanner's angular
grid into any triangle mesh and keep the first hit, the way a terrestrial laser
scanner (TLS), a mobile scanner or an RGB-D camera samples a scene.

What makes the points look like a real scan rather than a surface sampling:

* rays on an angular grid, so density falls with range and with grazing
  incidence, and surfaces hidden from every station get no points at all;
* a range window (no points beyond ``max_range`` or closer than ``min_range``,
  a hole under the tripod where the scanner cannot look down);
* Gaussian range noise along the ray (growing with range and incidence);
* mixed pixels at depth edges (a beam split between a foreground edge and the
  background returns a range between them) and a few stray outliers;
* a small registration error per station when the stations are merged;
* an RGB colour from the surface colour under room lighting, and an intensity
  from the surface's reflectance and the incidence angle.

Rays are cast in float32 in coordinates local to ``origin``; the hits are
moved back to world coordinates in float64 at the end, so points keep
millimetres at 5e5 m.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..constants import Label
from ..errors import Scan2IfcError, check_param
from ..progress import progress
from ..types import PointCloud

log = logging.getLogger(__name__)

MODES = ("tls", "mobile", "rgbd", "rough")


@dataclass(frozen=True)
class ScannerModel:
    """Settings of one kind of scanner (angles in degrees, lengths in metres)."""

    min_elevation: float  # lowest ray above the horizon (negative = below)
    max_elevation: float
    min_range: float
    max_range: float
    mixed_pixels: float  # probability that a pixel at a depth edge returns a mixed range
    outliers: float  # fraction of points that are stray returns
    registration_error: float  # 1 sigma translation error per station (rotation scaled from it)
    range_noise_growth: float  # noise sigma grows by this factor per metre (tls, mobile) or * r^2 (rgbd)
    fov_h: float = 360.0
    fov_v: float = 150.0
    noise_floor: float = 0.0  # the range noise is at least this, whatever ``noise`` asks for


SCANNERS = {
    # phase-based TLS (FARO Focus-like): 300 degrees vertical, 0.6-70 m
    "tls": ScannerModel(-60.0, 90.0, 0.6, 70.0, 0.5, 0.002, 0.002, 0.01),
    # handheld / backpack SLAM scanner: sparse, noisier, drifting poses
    "mobile": ScannerModel(-80.0, 90.0, 0.5, 30.0, 0.3, 0.006, 0.006, 0.03, noise_floor=0.008),
    # RGB-D camera (Kinect v2-like time-of-flight depth frame): 70.6 x 60 degrees, 0.5-4.5 m,
    # many flying pixels at depth edges
    "rgbd": ScannerModel(-30.0, 30.0, 0.5, 4.5, 0.7, 0.005, 0.0, 0.0008, fov_h=70.6, fov_v=60.0),
    # a rough survey with the same TLS: a mixed pixel at nearly every depth edge, 7 % stray
    # returns (dust, glass, multipath), a looser registration of the few stations
    "rough": ScannerModel(-60.0, 90.0, 0.6, 70.0, 0.9, 0.07, 0.004, 0.012),
}


@dataclass(frozen=True, eq=False)
class Mover:
    """Something that is in the scene during part of one station's panorama only (a person).

    A TLS panorama sweeps in azimuth: the mover is there while the head turns from
    ``az0`` to ``az1`` (world azimuth, radians, counter-clockwise from +x; the interval may
    wrap past 2 pi). ``poses`` are its meshes ``(vertices (m, 3) world, triangles (t, 3))``
    in time order: the interval is split evenly between them, so a walker is seen at
    several places along its path (smeared), a standing person at one.
    """

    station: int
    az0: float
    az1: float
    poses: tuple
    label: int = int(Label.UNCLASSIFIED)
    color: tuple = (90, 80, 110)


@dataclass(frozen=True)
class GapBox:
    """A box of missing data (an occluder that was not modelled, a dropout window): every
    point inside it is removed. ``axes`` (3, 3) are its unit axes as rows, ``half`` its half
    sizes along them, ``center`` (3,) world coordinates."""

    center: tuple
    axes: tuple
    half: tuple

    def contains(self, xyz: np.ndarray) -> np.ndarray:
        rel = (np.asarray(xyz, float) - np.asarray(self.center, float)) @ np.asarray(self.axes, float).T
        return np.all(np.abs(rel) <= np.asarray(self.half, float), axis=1)


# ---------------------------------------------------------------------- rays
def _sphere_grid(step: float, model: ScannerModel, phase: float):
    """Unit ray directions (n_el, n_az, 3) on a levelled scanner's angular grid."""
    el0, el1 = math.radians(model.min_elevation), math.radians(model.max_elevation)
    n_el = max(2, int(round((el1 - el0) / step)))
    n_az = max(4, int(round(2 * math.pi / step)))
    el = el0 + (np.arange(n_el) + 0.5) * (el1 - el0) / n_el
    az = phase + np.arange(n_az) * (2 * math.pi / n_az)
    ce, se = np.cos(el)[:, None], np.sin(el)[:, None]
    d = np.empty((n_el, n_az, 3), np.float32)
    d[..., 0] = ce * np.cos(az)[None]
    d[..., 1] = ce * np.sin(az)[None]
    d[..., 2] = se
    return d, True


def camera_rotation(position, target, roll: float = 0.0) -> np.ndarray:
    """Camera-to-world rotation (3, 3) of a camera at ``position`` looking at ``target``.

    Columns are the camera's axes in the world: x right, y down, z forward
    (the Kinect / OpenCV convention), rolled by ``roll`` radians about the
    viewing axis. ``world = position + R @ camera``.
    """
    fwd = np.asarray(target, float) - np.asarray(position, float)
    fwd /= np.linalg.norm(fwd)
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(fwd, up)
    if np.linalg.norm(right) < 1e-6:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    c, s = math.cos(roll), math.sin(roll)
    r2 = c * right + s * down
    d2 = -s * right + c * down
    return np.column_stack([r2, d2, fwd])


def _pinhole_grid(width: int, height: int, model: ScannerModel, rotation: np.ndarray):
    """Unit ray directions (height, width, 3) of a pinhole depth camera."""
    fx = (width / 2) / math.tan(math.radians(model.fov_h) / 2)
    fy = (height / 2) / math.tan(math.radians(model.fov_v) / 2)
    u = (np.arange(width) + 0.5 - width / 2) / fx
    v = (np.arange(height) + 0.5 - height / 2) / fy
    cam = np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((height, width))), axis=-1)
    cam /= np.linalg.norm(cam, axis=-1, keepdims=True)
    return (cam @ rotation.T).astype(np.float32), False


# ---------------------------------------------------------------------- engine
class _Caster:
    """Open3D's RaycastingScene over a float32 local mesh (imported lazily)."""

    def __init__(self, local_vertices: np.ndarray, triangles: np.ndarray):
        try:
            import open3d as o3d  # lazy: the core of scan2ifc works without Open3D
        except (ImportError, OSError) as exc:
            raise Scan2IfcError(
                f"the virtual scanner needs Open3D ({exc}); install it with 'pip install open3d' "
                "(on Linux it also needs libusb-1.0)"
            ) from None

        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(local_vertices, np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(triangles, np.uint32)),
        )

    def cast(self, origin: np.ndarray, dirs: np.ndarray, chunk: int = 1 << 21):
        """t (n,) float32 (inf for no hit), triangle (n,) int64 (-1), normal (n, 3) float32."""
        n = len(dirs)
        t = np.empty(n, np.float32)
        tri = np.empty(n, np.int64)
        nrm = np.empty((n, 3), np.float32)
        for s in range(0, n, chunk):
            d = dirs[s:s + chunk]
            rays = np.empty((len(d), 6), np.float32)
            rays[:, :3] = origin
            rays[:, 3:] = d
            ans = self.scene.cast_rays(self._o3d.core.Tensor(rays))
            t[s:s + chunk] = ans["t_hit"].numpy()
            ids = ans["primitive_ids"].numpy().astype(np.int64)
            ids[~np.isfinite(t[s:s + chunk])] = -1
            tri[s:s + chunk] = ids
            nrm[s:s + chunk] = ans["primitive_normals"].numpy()
        return t, tri, nrm


def _cast_movers(movers, casters, k, origin, dirs, t, tri, nrm):
    """The first hits of one station's rays with the movers present during its sweep."""
    az = np.arctan2(dirs[:, 1], dirs[:, 0])
    t, tri, nrm = t.copy(), tri.copy(), nrm.copy()
    for m, cs in zip(movers, casters):
        if m.station != k:
            continue
        span = (m.az1 - m.az0) % (2 * math.pi) or 2 * math.pi
        s = ((az - m.az0) % (2 * math.pi)) / span
        inside = s < 1.0
        pose = np.minimum((s * len(cs)).astype(np.int64), len(cs) - 1)
        for j, (c, base_id) in enumerate(cs):
            sel = np.flatnonzero(inside & (pose == j))
            if not len(sel):
                continue
            t2, tri2, n2 = c.cast(origin, dirs[sel])
            closer = np.isfinite(t2) & (t2 < t[sel])
            w = sel[closer]
            t[w] = t2[closer]
            tri[w] = tri2[closer] + base_id
            nrm[w] = n2[closer]
    return t, tri, nrm


def _shift(a, axis, shift, wrap, fill):
    """``a`` moved so that element i holds the neighbour i + shift along ``axis``."""
    if wrap:
        return np.roll(a, -shift, axis=axis)
    out = np.full_like(a, fill)
    src = [slice(None)] * a.ndim
    dst = [slice(None)] * a.ndim
    if shift > 0:
        src[axis], dst[axis] = slice(shift, None), slice(None, -shift)
    else:
        src[axis], dst[axis] = slice(None, shift), slice(-shift, None)
    out[tuple(dst)] = a[tuple(src)]
    return out


def _mixed_pixels(t, tri, valid, dirs, normals, wrap: bool, prob: float, rng):
    """Mixed pixels at depth edges of one station's range image (h, w).

    A pixel is at a depth edge when a neighbouring ray hits a surface well
    behind the plane of the pixel's own surface (a grazing wall is not an
    edge, the rim of a tread in front of the wall behind it is). With
    probability ``prob`` such a pixel returns a range between the two; it takes
    the class of whichever surface it lands nearer to. Returns new t, triangle
    and the mask of mixed pixels.
    """
    tt = np.where(valid, t, np.nan).astype(np.float64)
    pts = dirs * tt[..., None]
    partner_t = np.full(t.shape, np.nan)
    partner_tri = np.full(tri.shape, -1, np.int64)
    for axis, shift in ((1, 1), (1, -1), (0, 1), (0, -1)):
        w = wrap and axis == 1
        nb_t = _shift(tt, axis, shift, w, np.nan)
        nb_p = _shift(pts, axis, shift, w, np.nan)
        nb_tri = _shift(tri, axis, shift, w, -1)
        with np.errstate(invalid="ignore"):
            off_plane = np.abs(np.einsum("...k,...k->...", nb_p - pts, normals))
            edge = (nb_t > tt) & (off_plane > np.maximum(0.05, 0.01 * tt))
        take = edge & np.isnan(partner_t)
        partner_t[take] = nb_t[take]
        partner_tri[take] = nb_tri[take]
    edge = ~np.isnan(partner_t)
    mixed = edge & (rng.random(t.shape) < prob)
    u = rng.random(t.shape)
    t2 = t.astype(np.float64).copy()
    tri2 = tri.copy()
    t2[mixed] = tt[mixed] + u[mixed] * (partner_t[mixed] - tt[mixed])
    far = mixed & (u > 0.5)
    tri2[far] = partner_tri[far]
    return t2, tri2, mixed


def _texture(local: np.ndarray) -> np.ndarray:
    """A deterministic surface texture factor around 1 (n,) from the position:
    blotches of 0.3 m and grain of 3 cm, as paint, concrete and wood show."""
    out = np.ones(len(local))
    for size, amp in ((0.3, 0.05), (0.03, 0.035)):
        ijk = np.floor(local / size).astype(np.int64)
        h = (ijk[:, 0] * 73856093) ^ (ijk[:, 1] * 19349663) ^ (ijk[:, 2] * 83492791)
        h = (h * 2654435761) & 0xFFFF
        out += amp * (h / 32767.5 - 1.0)
    return out


def _default_origin(vertices: np.ndarray) -> np.ndarray:
    # a round number near the data keeps float32 local coordinates small
    return np.round((vertices.min(axis=0) + vertices.max(axis=0)) / 2.0, 0)


def _luminance(rgb):
    return (0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]) / 255.0


_CLASS_COLORS = {
    int(Label.WALL): (222, 220, 212), int(Label.CEILING): (238, 238, 234), int(Label.FLOOR): (140, 130, 120),
    int(Label.FURNITURE): (120, 90, 60), int(Label.STAIR): (170, 166, 158), int(Label.COLUMN): (190, 188, 182),
    int(Label.RAILING): (60, 62, 66),
}


def class_colors(triangle_label: np.ndarray) -> np.ndarray:
    """A plausible surface colour (t, 3) uint8 per triangle from its class."""
    out = np.full((len(triangle_label), 3), 160, np.uint8)
    for code, col in _CLASS_COLORS.items():
        out[triangle_label == code] = col
    return out


@dataclass(frozen=True, eq=False)
class _Sensor:
    """One scan's scanner: its model, the settings that override it, and the ray grids."""

    mode: str
    model: ScannerModel
    noise: float
    min_range: float
    max_range: float
    p_mixed: float
    p_out: float
    reg: float
    outlier_label: int
    rotation: np.ndarray | None  # the RGB-D camera's orientation
    phases: np.ndarray  # the panorama's azimuth phase per station

    def grid(self, step_or_res, k: int):
        """Ray directions of station ``k``: a pinhole frame (width, height) or a panorama (step)."""
        if self.mode == "rgbd":
            w, h = step_or_res
            return _pinhole_grid(w, h, self.model, self.rotation)
        return _sphere_grid(step_or_res, self.model, phase=float(self.phases[k]))


@dataclass(frozen=True, eq=False)
class _Surfaces:
    """Class, instance and colour per triangle, the movers' after the scene's."""

    label: np.ndarray
    instance: np.ndarray
    colors: np.ndarray
    n_static: int  # the scene's triangles; higher ids are the movers'
    mover_casters: list


def _with_movers(movers, origin, triangle_label, triangle_instance, colors, n_static: int) -> _Surfaces:
    """Number the movers' triangles after the scene's, so labels and colours index one table."""
    mover_casters = []
    if movers:
        ext_lab, ext_ins, ext_col = [triangle_label], [triangle_instance], [colors]
        base_id = n_static
        for m in movers:
            cs = []
            for pv, pt in m.poses:
                pt = np.asarray(pt, np.int64)
                cs.append((_Caster(np.asarray(pv, float) - origin, pt), base_id))
                ext_lab.append(np.full(len(pt), m.label, triangle_label.dtype))
                ext_ins.append(np.zeros(len(pt), triangle_instance.dtype))
                ext_col.append(np.tile(np.asarray(m.color, np.uint8), (len(pt), 1)))
                base_id += len(pt)
            mover_casters.append(cs)
        triangle_label = np.concatenate(ext_lab)
        triangle_instance = np.concatenate(ext_ins)
        colors = np.concatenate(ext_col)
    return _Surfaces(triangle_label, triangle_instance, colors, n_static, mover_casters)


def _pose_errors(rng, mode: str, count: int, reg: float) -> np.ndarray:
    """(count, 4) registration error of each station (dx, dy, dz, rotation about z): independent
    for TLS (target-based registration), a random walk plus jitter for a mobile scanner (SLAM drift)."""
    if mode == "mobile":
        drift = np.cumsum(rng.normal(0.0, reg / 3.0, (count, 4)), axis=0)
        pose_err = drift + rng.normal(0.0, reg / 2.0, (count, 4))
    else:
        pose_err = rng.normal(0.0, reg, (count, 4))
    pose_err[:, 3] /= 10.0  # radians about z: 2 mm -> 0.01 degrees
    return pose_err


def _ray_density(caster, sensor: _Sensor, local_st, *, n_points, angular_step, resolution):
    """The angular step (panoramas) or the frame size (RGB-D) that brings ``n_points`` back:
    a pilot scan measures how many rays come back within the range window. Returns
    (step, resolution)."""
    mode, model = sensor.mode, sensor.model
    fov = math.radians(model.fov_h) * math.radians(model.max_elevation - model.min_elevation) if mode != "rgbd" \
        else 1.0
    if n_points is None:
        if mode == "rgbd" and resolution is None:
            resolution = (512, 424)
        return float(angular_step), resolution
    pilot_rays = 0
    pilot_hits = 0
    for k in range(len(local_st)):
        arg = (64, 43) if mode == "rgbd" else math.sqrt(fov / 4096)
        d, _ = sensor.grid(arg, k)
        d = d.reshape(-1, 3)
        t, _, _ = caster.cast(local_st[k], d)
        pilot_rays += len(d)
        pilot_hits += int(np.count_nonzero((t >= sensor.min_range) & (t <= sensor.max_range)))
    frac = max(pilot_hits / max(pilot_rays, 1), 1e-3)
    want_rays = n_points / frac * 1.04 + 64
    if mode != "rgbd":
        return math.sqrt(len(local_st) * fov / want_rays), resolution
    if resolution is None:
        aspect = 512 / 424
        h = int(round(math.sqrt(want_rays / aspect)))
        w = int(round(h * aspect))
        if w * h > 1280 * 1060:
            log.info("an RGB-D frame holds at most 1280 x 1060 pixels; n_points %d not reached", n_points)
            w, h = 1280, 1060
        resolution = (max(w, 8), max(h, 6))
    return None, resolution


def _station_hits(rng, caster, sensor: _Sensor, surf: _Surfaces, movers, k: int, st, step_or_res):
    """The rays of station ``k`` that came back within the range window, with mixed pixels
    at depth edges: (t, tri, nrm, d), float64 ranges and directions."""
    d, wrap = sensor.grid(step_or_res, k)
    shape = d.shape[:2]
    d = d.reshape(-1, 3)
    t, tri, nrm = caster.cast(st, d)
    if movers:
        t, tri, nrm = _cast_movers(movers, surf.mover_casters, k, st, d, t, tri, nrm)
    valid = np.isfinite(t) & (t >= sensor.min_range) & (t <= sensor.max_range)
    t_img = t.reshape(shape)
    tri_img = tri.reshape(shape)
    if sensor.p_mixed > 0:
        t_m, tri_m, mixed = _mixed_pixels(t_img, tri_img, valid.reshape(shape), d.reshape(*shape, 3),
                                          nrm.reshape(*shape, 3), wrap, sensor.p_mixed, rng)
        t, tri = t_m.reshape(-1), tri_m.reshape(-1)
    keep = np.flatnonzero(valid)
    return t[keep].astype(np.float64), tri[keep], nrm[keep], d[keep].astype(np.float64)


def _noisy_ranges(rng, sensor: _Sensor, t, cos_inc, albedo):
    """Measured ranges: range noise, and stray returns (multipath, dust, a passer-by) mostly a
    little in front of or behind the surface, some anywhere along the ray. Returns
    (ranges, stray mask)."""
    model, min_range = sensor.model, sensor.min_range
    # range noise: grows with range (and with r^2 for a depth camera) and at grazing incidence
    base_noise = max(sensor.noise, model.noise_floor)
    if sensor.mode == "rgbd":
        sigma = base_noise + model.range_noise_growth * t ** 2
    else:
        sigma = base_noise * (1.0 + model.range_noise_growth * t)
    # weaker returns (grazing incidence, dark surfaces) range worse
    sigma = sigma * (1.0 + 0.5 * (1.0 - cos_inc)) * np.sqrt(0.6 / albedo)
    t_noisy = t + rng.normal(0.0, 1.0, len(t)) * sigma
    stray = rng.random(len(t)) < sensor.p_out
    n_s = int(stray.sum())
    near = t[stray] + rng.laplace(0.0, 0.15, n_s)
    anywhere = rng.uniform(min_range, np.maximum(t[stray], min_range + 1e-3))
    t_noisy[stray] = np.clip(np.where(rng.random(n_s) < 0.8, near, anywhere), min_range, sensor.max_range)
    return t_noisy, stray


def _registered(local, st, pose_err) -> np.ndarray:
    """Points of a station as registered into the common frame: off by a small rigid motion."""
    ca, sa = math.cos(pose_err[3]), math.sin(pose_err[3])
    rel = local - st
    rel = np.column_stack([ca * rel[:, 0] - sa * rel[:, 1], sa * rel[:, 0] + ca * rel[:, 1], rel[:, 2]])
    return st + rel + pose_err[:3]


def _scan_station(rng, caster, sensor: _Sensor, surf: _Surfaces, *, movers, gaps, k: int, st, step_or_res,
                  pose_err, origin) -> dict:
    """The points of station ``k`` (local frame) and their attributes, outside the gaps."""
    t, tri, nrm, d = _station_hits(rng, caster, sensor, surf, movers, k, st, step_or_res)
    cos_inc = np.abs(np.einsum("ij,ij->i", nrm.astype(np.float64), d))
    cos_inc = np.clip(cos_inc, 0.02, 1.0)
    base = surf.colors[np.maximum(tri, 0)].astype(np.float32)
    albedo = 0.15 + 0.75 * _luminance(base)
    t_noisy, stray = _noisy_ranges(rng, sensor, t, cos_inc, albedo)
    local = st.astype(np.float64) + d * t_noisy[:, None]
    if sensor.reg > 0:
        local = _registered(local, st, pose_err)
    lab = surf.label[np.maximum(tri, 0)].astype(np.uint8)
    ins = surf.instance[np.maximum(tri, 0)].astype(np.int32)
    tri32 = np.where(tri < surf.n_static, tri, -1).astype(np.int32)
    lab[stray] = sensor.outlier_label
    ins[stray] = 0
    tri32[stray] = -1
    # room light from above: horizontal faces lit evenly, walls a bit darker, a
    # per-station exposure; the laser's own incidence does not light the photo
    nz = np.abs(nrm[:, 2])
    shade = (0.78 + 0.17 * nz) * rng.uniform(0.92, 1.08) * _texture(local)
    rgb = base * shade[:, None] + rng.normal(0.0, 4.0, (len(t), 3))
    rgb[stray] = rng.uniform(0, 255, (int(stray.sum()), 3))
    inten = albedo * (0.2 + 0.8 * cos_inc) / (1.0 + (t / 35.0) ** 2) + rng.normal(0.0, 0.015, len(t))
    inten[stray] *= 0.3
    seen = np.ones(len(t), bool)
    for g in gaps:
        seen &= ~g.contains(origin + local)
    return {
        "xyz": local[seen], "label": lab[seen], "instance": ins[seen],
        "rgb": np.clip(rgb, 0, 255).astype(np.uint8)[seen],
        "intensity": np.clip(inten, 0.0, 1.0).astype(np.float32)[seen],
        "scan_index": np.full(int(seen.sum()), k, np.int32), "triangle": tri32[seen],
    }


def _checked_inputs(vertices, triangles, triangle_label, triangle_instance, stations, *, mode, noise, n_points,
                    angular_step):
    """``scan_mesh``'s settings checked and its mesh and stations as arrays."""
    check_param(mode in MODES, "mode", "scan_mesh", f"one of {MODES}", mode)
    check_param(noise is not None and noise >= 0, "noise", "scan_mesh", "a float in [0, inf)", noise)
    check_param(n_points is None or n_points > 0, "n_points", "scan_mesh", "a positive int or None", n_points)
    check_param(n_points is not None or (angular_step is not None and angular_step > 0), "angular_step",
                "scan_mesh", "a positive float when n_points is None", angular_step)
    vertices = np.asarray(vertices, np.float64)
    triangles = np.asarray(triangles, np.int64)
    triangle_label = np.asarray(triangle_label)
    triangle_instance = np.asarray(triangle_instance)
    stations = np.asarray(stations, np.float64).reshape(-1, 3)
    check_param(len(stations) > 0, "stations", "scan_mesh", "at least one (3,) position", stations.shape)
    check_param(len(triangles) > 0, "triangles", "scan_mesh", "a non-empty (t, 3) array", triangles.shape)
    return vertices, triangles, triangle_label, triangle_instance, stations


def _make_sensor(rng, mode: str, stations, vertices, *, look_at, roll, noise, min_range, max_range, mixed_pixels,
                 outliers, registration_error, outlier_label) -> _Sensor:
    """The scanner of ``mode`` with the given settings over its model's; draws the RGB-D
    camera's roll (unless given) and each panorama's phase."""
    model = SCANNERS[mode]
    rotation = None
    if mode == "rgbd":
        target = (vertices.min(0) + vertices.max(0)) / 2 if look_at is None else np.asarray(look_at, float)
        r = roll if roll is not None else math.radians(rng.uniform(-8.0, 8.0))
        rotation = camera_rotation(stations[0], target, r)
    return _Sensor(
        mode=mode, model=model, noise=noise,
        min_range=model.min_range if min_range is None else float(min_range),
        max_range=model.max_range if max_range is None else float(max_range),
        p_mixed=model.mixed_pixels if mixed_pixels is None else float(mixed_pixels),
        p_out=model.outliers if outliers is None else float(outliers),
        reg=model.registration_error if registration_error is None else float(registration_error),
        outlier_label=outlier_label, rotation=rotation, phases=rng.uniform(0, 2 * math.pi, len(stations)))


def _gathered(rng, parts, n_points):
    """All stations' points and attributes in one, subsampled to ``n_points`` when more came back."""
    local = np.concatenate([p["xyz"] for p in parts]) if parts else np.zeros((0, 3))
    attrs = {name: np.concatenate([p[name] for p in parts])
             for name in ("label", "instance", "rgb", "intensity", "scan_index", "triangle")}
    if n_points is not None and len(local) > n_points:
        pick = np.sort(rng.choice(len(local), n_points, replace=False))
        local = local[pick]
        attrs = {k: v[pick] for k, v in attrs.items()}
    return local, attrs


def scan_mesh(vertices, triangles, triangle_label, triangle_instance, stations, *,
              triangle_color=None, mode: str = "tls", n_points: int | None = 1_000_000,
              angular_step: float | None = None, noise: float = 0.003, max_range: float | None = None,
              min_range: float | None = None, mixed_pixels: float | None = None, outliers: float | None = None,
              registration_error: float | None = None, look_at=None, roll: float | None = None,
              resolution: tuple[int, int] | None = None, origin=None, seed: int = 0,
              outlier_label: int = int(Label.UNCLASSIFIED), movers=(), gaps=(),
              source: str = "scan_mesh") -> PointCloud:
    """Scan any triangle mesh with a virtual scanner.

    Parameters
    ----------
    vertices : (m, 3) float64 world coordinates (metres)
    triangles : (t, 3) int vertex indices
    triangle_label : (t,) class code per triangle
    triangle_instance : (t,) instance id per triangle (0 = none)
    stations : (k, 3) scanner positions, world coordinates. ``rgbd`` uses the
        first one as the camera position.
    triangle_color : (t, 3) uint8 surface colour; default by class
    mode : ``"tls"`` (levelled panorama per station), ``"mobile"`` (the
        same, sparse, noisier, drifting poses; give many stations along a path)
        or ``"rgbd"`` (one pinhole depth frame from ``stations[0]`` towards
        ``look_at``, tilted and rolled)
    n_points : target number of points in total; the angular step is chosen to
        reach it (a pilot scan measures how many rays hit) and the result is
        subsampled to exactly it when more came back. None: use ``angular_step``.
    angular_step : the angular step (radians) when ``n_points`` is None
    noise : 1 sigma range noise (metres) at short range; it grows with range and
        incidence as the scanner model says
    max_range, min_range, mixed_pixels, outliers, registration_error :
        override the :data:`SCANNERS` model of the mode
    look_at : (3,) world point the RGB-D camera looks at (default: the mesh centre)
    roll : RGB-D camera roll (radians); default random within +-8 degrees
    resolution : RGB-D frame (width, height); default from ``n_points`` (aspect 512 x 424
        like a Kinect v2), at most 1280 x 1060
    origin : (3,) local origin for the float32 ray casting; default the mesh centre, rounded
    seed : seeds every random choice; the same seed gives the same cloud
    outlier_label : class code of stray returns (they hit no surface)
    movers : :class:`Mover` objects (people) present during part of one station's
        panorama (``tls`` / ``rough`` only); their points carry the mover's label,
        instance 0 and triangle -1
    gaps : :class:`GapBox` regions of missing data: no point lies inside one

    Returns
    -------
    PointCloud
        ``xyz`` float64 world; attributes ``label`` uint8, ``instance`` int32,
        ``rgb`` (n, 3) uint8, ``intensity`` float32 in [0, 1], ``scan_index``
        int32 (station), ``triangle`` int32 (hit triangle, -1 for outliers).
        ``offset`` is ``origin``.
    """
    vertices, triangles, triangle_label, triangle_instance, stations = _checked_inputs(
        vertices, triangles, triangle_label, triangle_instance, stations, mode=mode, noise=noise,
        n_points=n_points, angular_step=angular_step)
    colors = class_colors(triangle_label) if triangle_color is None else np.asarray(triangle_color, np.uint8)
    origin = _default_origin(vertices) if origin is None else np.asarray(origin, np.float64).reshape(3)
    rng = np.random.default_rng([int(seed), 0x5CA7])
    caster = _Caster(vertices - origin, triangles)
    local_st = (stations - origin).astype(np.float32)
    movers = tuple(movers)
    check_param(not movers or mode in ("tls", "rough"), "movers", "scan_mesh", "empty unless mode is tls or rough",
                len(movers))
    surf = _with_movers(movers, origin, triangle_label, triangle_instance, colors, len(triangles))
    if mode == "rgbd":
        stations, local_st = stations[:1], local_st[:1]
    sensor = _make_sensor(rng, mode, stations, vertices, look_at=look_at, roll=roll, noise=noise,
                          min_range=min_range, max_range=max_range, mixed_pixels=mixed_pixels, outliers=outliers,
                          registration_error=registration_error, outlier_label=outlier_label)
    pose_err = _pose_errors(rng, mode, len(stations), sensor.reg)
    step, resolution = _ray_density(caster, sensor, local_st, n_points=n_points, angular_step=angular_step,
                                    resolution=resolution)
    parts = [_scan_station(rng, caster, sensor, surf, movers=movers, gaps=gaps, k=k, st=local_st[k],
                           step_or_res=resolution if mode == "rgbd" else step, pose_err=pose_err[k], origin=origin)
             for k in progress(range(len(stations)), "scanning", total=len(stations))]
    local, attrs = _gathered(rng, parts, n_points)
    log.info("scanned %d points from %d stations (%s)", len(local), len(stations), mode)
    return PointCloud(origin + local, attrs, offset=origin, source=source)

def stations_around(vertices, *, count: int = 4, height: float = 1.5, distance: float = 1.0,
                    levels=None) -> np.ndarray:
    """Scanner stations for a mesh that comes without a scene (an IFC stair, say).

    ``count`` stations per level, spread around the mesh's plan bounding box
    grown by ``distance``, ``height`` above each level (default: the mesh's
    lowest and highest z). Returns (k, 3) float64 world positions.
    """
    v = np.asarray(vertices, np.float64)
    check_param(len(v) > 0, "vertices", "stations_around", "a non-empty (m, 3) array", v.shape)
    check_param(count >= 1, "count", "stations_around", "a positive int", count)
    lo, hi = v.min(axis=0), v.max(axis=0)
    levels = (lo[2], hi[2]) if levels is None else tuple(levels)
    cx, cy = (lo[:2] + hi[:2]) / 2
    rx, ry = (hi[:2] - lo[:2]) / 2 + distance
    out = []
    for j, z in enumerate(levels):
        for k in range(count):
            a = 2 * math.pi * (k + 0.5 * j) / count + math.pi / 4
            # on the rectangle around the box, in the direction a
            s = 1.0 / max(abs(math.cos(a)) / rx, abs(math.sin(a)) / ry)
            out.append((cx + s * math.cos(a), cy + s * math.sin(a), z + height))
    return np.asarray(out, np.float64)
