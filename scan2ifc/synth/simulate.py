"""One call from a stair type and a seed to a scanned scene and its truth."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..atomic import atomic_path
from ..constants import STAIR_LABELS
from ..errors import check_param
from ..types import PointCloud, StairParameters
from .elevation import elevation_map
from .rough import rough_survey
from .scanner import MODES, camera_rotation, scan_mesh
from .scene import Scene, build_scene
from .truth import make_truth, stairs_from_truth

log = logging.getLogger(__name__)

#: what ``stations=None`` means per mode
DEFAULT_STATIONS = {"mobile": 60, "rgbd": 1}

#: the modes :func:`simulate` knows: the scanners' and the 2.5D elevation map
SIMULATE_MODES = MODES + ("elevation",)


def foot_camera(scene: Scene, seed: int = 0, stair: int = 0) -> np.ndarray:
    """(2, 3) a depth camera held at the foot of a staircase's first flight, looking up it:
    0.5-1.3 m before the first riser, 1.1-1.6 m above the floor, heading up the flight and
    pitched 22-32 degrees down (like the Kinect frames of ``../shared/data``), so the first
    tread is in view and the far treads come in thin at grazing angles."""
    rng = np.random.default_rng([int(seed), 0xF007])
    f = scene.stairs[stair].flights[0]
    d = np.asarray(f.direction, float)
    left = np.array([-d[1], d[0]])
    s = np.asarray(f.start, float)
    back = rng.uniform(0.5, 1.3)
    p = s[:2] - d * back + left * rng.uniform(-0.2, 0.2) * f.width.value
    pos = np.array([p[0], p[1], s[2] + rng.uniform(1.1, 1.6)])
    heading = math.atan2(d[1], d[0]) + math.radians(rng.uniform(-8.0, 8.0))
    pitch = math.radians(rng.uniform(22.0, 32.0))
    look = pos + np.array([math.cos(heading) * math.cos(pitch), math.sin(heading) * math.cos(pitch), -math.sin(pitch)])
    return np.vstack([pos, look])


@dataclass(frozen=True, eq=False)
class SimulatedScan:
    """A simulated scan: the cloud, its truth (plain JSON data) and the scene it came from.

    triangle : (n,) int32 the scene triangle each point's ray hit (-1 for stray returns)
    """

    cloud: PointCloud
    truth: dict
    scene: Scene
    triangle: np.ndarray

    @property
    def stairs(self) -> tuple[StairParameters, ...]:
        return stairs_from_truth(self.truth)


def _path_stations(path: np.ndarray, count: int) -> np.ndarray:
    """``count`` positions spread evenly by length along a polyline."""
    if len(path) == 1:
        return np.repeat(path, count, axis=0)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(q, s, path[:, i]) for i in range(3)])


def scene_stations(scene: Scene, stations=None, mode: str = "tls", seed: int = 0) -> np.ndarray:
    """Scanner positions (k, 3) for a scene.

    ``stations`` may be an array of positions, a count, or None (the mode's
    default: for TLS every stairwell station, on the floors and landings, and
    one in the corridor; for mobile 60 along the walking path; for RGB-D the
    scene's camera).
    """
    if stations is not None and not np.isscalar(stations):
        return np.asarray(stations, float).reshape(-1, 3)
    if mode == "rgbd":
        return scene.camera[:1]
    if mode == "mobile":
        n = int(stations) if stations is not None else DEFAULT_STATIONS["mobile"]
        return _path_stations(scene.walk_path, max(n, 1))
    base = scene.stations
    if stations is None:
        # all stairwell stations and the corridor's bottom one (the corridor's top one is last)
        return base[:-1] if len(base) > 2 else base
    n = int(stations)
    check_param(n >= 1, "stations", "scan_scene", "a positive int, an (k, 3) array or None", stations)
    if n <= len(base):
        return base[:n]
    # more: extra positions along the walking path (it stays in free space)
    extra = _path_stations(scene.walk_path, n - len(base) + 2)[1:-1]
    return np.vstack([base, extra])


def scan_scene(scene: Scene, *, stations=None, mode: str = "tls", n_points: int | None = 2_000_000,
               noise: float = 0.003, seed: int = 0, **scan_kw) -> PointCloud:
    """Scan a :class:`Scene` with the virtual scanner (see :func:`scan_mesh` for ``scan_kw``)."""
    check_param(mode in MODES, "mode", "scan_scene", f"one of {MODES}", mode)
    st = scene_stations(scene, stations, mode, seed)
    if mode == "rgbd":
        scan_kw.setdefault("look_at", scene.camera[1])
    return scan_mesh(scene.vertices, scene.triangles, scene.triangle_label, scene.triangle_instance, st,
                     triangle_color=scene.triangle_color, mode=mode, n_points=n_points, noise=noise,
                     origin=scene.origin, seed=seed, source=f"synth:{scene.info.get('stair_type', '')}",
                     **scan_kw)


def simulate(stair_type: str = "half_turn", turn: str | None = None, seed: int = 7,
             n_points: int = 2_000_000, stations=None, noise: float = 0.003, mode: str = "tls",
             two_stairs: bool = False, offset=None, rotation: float | None = None,
             scan_kw: dict | None = None, frame: str = "world", camera: str | None = None,
             rough=None, elevation_kw: dict | None = None, **scene_kw) -> SimulatedScan:
    """Build a random scene, scan it, and return the cloud with its truth.

    Parameters
    ----------
    stair_type : ``straight, two_straight, quarter_turn, half_turn,
        two_quarter_turn, three_quarter_turn, none`` or ``random``
    turn : ``"left"``, ``"right"`` or None (random)
    seed : the scene and the scan derive from it; the same seed gives the same cloud
    n_points : target number of points
    stations : scanner positions (k, 3), a count, or None (the mode's default)
    noise : range noise, 1 sigma, metres
    mode : ``"tls"``, ``"mobile"``, ``"rgbd"``, ``"rough"`` (a rough TLS survey: 1-2
        stations near the stair, people, a data gap across a flight, 5-10 % stray returns,
        mixed pixels at nearly every depth edge; see :mod:`scan2ifc.synth.rough`) or
        ``"elevation"`` (a 2.5D elevation map of the first staircase, one height per
        2 cm cell; see :func:`scan2ifc.synth.elevation.elevation_map`)
    two_stairs : a second stairwell across the corridor
    offset, rotation : the scene's world placement (default random, far from the origin)
    scan_kw : more settings of :func:`scan2ifc.synth.scan_mesh` (max_range, outliers, ...)
    frame : ``"world"`` (default: points registered in world coordinates, z up) or, for
        ``mode="rgbd"``, ``"sensor"``: points in the camera's own frame (x right, y down,
        z forward, not levelled, like a raw depth frame); the truth stays in world
        coordinates and ``truth["scene"]["sensor_pose"]`` (4 x 4, camera to world) links them
    camera : for ``mode="rgbd"``: None (the scene's camera, in front of the stair looking
        down at its lower steps) or ``"foot"`` (at the first flight's foot looking up it,
        :func:`foot_camera`)
    rough : for ``mode="rough"``: a :class:`scan2ifc.synth.rough.RoughSettings` or a dict
        of its fields (None: every ingredient drawn from the seed)
    elevation_kw : for ``mode="elevation"``: settings of ``elevation_map`` (cell, margin, ...)
    **scene_kw : settings of :func:`scan2ifc.synth.build_scene` (storey_height,
        riser_height, going, width, riser_counts, nosing, open_risers,
        step_irregularity, furniture, columns, ...)

    Returns
    -------
    SimulatedScan
        ``cloud`` (attributes label, instance, rgb, intensity, scan_index),
        ``truth`` (the truth file's dictionary), ``scene``, ``triangle``.
    """
    check_param(frame in ("world", "sensor"), "frame", "simulate", "'world' or 'sensor'", frame)
    check_param(frame == "world" or mode == "rgbd", "frame", "simulate", "'world' unless mode='rgbd'", frame)
    check_param(mode in SIMULATE_MODES, "mode", "simulate", f"one of {SIMULATE_MODES}", mode)
    check_param(camera in (None, "foot"), "camera", "simulate", "None or 'foot'", camera)
    check_param(camera is None or mode == "rgbd", "camera", "simulate", "None unless mode='rgbd'", camera)
    check_param(rough is None or mode == "rough", "rough", "simulate", "None unless mode='rough'", rough)
    scene = build_scene(stair_type, turn, seed, two_stairs=two_stairs, offset=offset, rotation=rotation, **scene_kw)
    scan_kw = dict(scan_kw or {})
    if mode == "elevation":
        check_param(len(scene.stairs) > 0, "stair_type", "simulate", "a staircase for mode='elevation'", stair_type)
        cloud = elevation_map(scene, noise=noise, seed=seed, **dict(elevation_kw or {}))
        return _finish(scene=scene, cloud=cloud, seed=seed, mode=mode, noise=noise, st=np.zeros((0, 3)), turn=turn,
            frame=frame, pose=None, extra_info={"elevation": dict(elevation_kw or {})},
            stair_type=stair_type)
    st, extra_info = _survey_stations(scene, mode, stations, rough, camera, seed, scan_kw)
    pose = _sensor_pose(scene, st, seed, scan_kw) if mode == "rgbd" else None
    cloud = scan_scene(scene, stations=st, mode=mode, n_points=n_points, noise=noise, seed=seed, **scan_kw)
    return _finish(scene=scene, cloud=cloud, seed=seed, mode=mode, noise=noise, st=st, turn=turn, frame=frame,
        pose=pose, extra_info=extra_info, stair_type=stair_type)


def _survey_stations(scene: Scene, mode: str, stations, rough, camera, seed: int, scan_kw: dict):
    """The scanner positions of a survey and what its truth says about them; fills
    ``scan_kw`` with the rough survey's and the foot camera's settings."""
    extra_info = {}
    if mode == "rough":
        st, rough_kw, extra_info = rough_survey(scene, rough, seed)
        if stations is not None:
            st = scene_stations(scene, stations, "tls", seed)
        for k, v in rough_kw.items():
            scan_kw.setdefault(k, v)
        extra_info = {"rough": extra_info}
    else:
        st = scene_stations(scene, stations, mode, seed)
    if mode == "rgbd" and camera == "foot":
        check_param(len(scene.stairs) > 0, "camera", "simulate", "'foot' only in a scene with a staircase", camera)
        cam = foot_camera(scene, seed)
        if stations is None:
            st = cam[:1]
        scan_kw.setdefault("look_at", cam[1])
        extra_info["camera"] = "foot"
    return st, extra_info


def _sensor_pose(scene: Scene, st: np.ndarray, seed: int, scan_kw: dict) -> np.ndarray:
    """(4, 4) camera to world of a hand-held depth camera at ``st[0]``: it is rolled a few
    degrees (drawn from the seed unless ``scan_kw`` names it), and its pose is part of the truth;
    sets ``scan_kw["roll"]``."""
    roll = scan_kw.pop("roll", None)
    if roll is None:
        roll = math.radians(np.random.default_rng([int(seed), 0xCA]).uniform(-8.0, 8.0))
    look = np.asarray(scan_kw.get("look_at", scene.camera[1]), float)
    pose = np.eye(4)
    pose[:3, :3] = camera_rotation(st[0], look, roll)
    pose[:3, 3] = st[0]
    scan_kw["roll"] = roll
    return pose


def _finish(scene, cloud, seed, mode, noise, st, turn, frame, pose, extra_info, stair_type) -> SimulatedScan:
    """The truth of a scanned scene: point counts per staircase, the scan's description."""
    triangle = cloud.attributes["triangle"]
    attrs = {k: v for k, v in cloud.attributes.items() if k != "triangle"}
    cloud = PointCloud(cloud.xyz, attrs, cloud.offset, cloud.source)
    label = attrs["label"]
    inst = attrs["instance"]
    stairs = []
    is_stair = np.isin(label, [int(v) for v in STAIR_LABELS])
    for k, s in enumerate(scene.stairs, start=1):
        from dataclasses import replace

        stairs.append(replace(s, point_count=int(np.count_nonzero(is_stair & (inst == k)))))
    info = dict(scene.info)
    info.update(mode=mode, n_points=int(len(cloud)), noise=float(noise),
                stations=[[float(v) for v in p] for p in st], turn=turn, frame=frame, **extra_info)
    if pose is not None:
        info["sensor_pose"] = pose.tolist()
        if frame == "sensor":
            local = (cloud.xyz - pose[:3, 3]) @ pose[:3, :3]
            cloud = PointCloud(local, cloud.attributes, np.zeros(3), cloud.source)
    truth = make_truth(stairs, seed=seed, scene=info)
    log.info("simulated %s scene (seed %d): %d points, %d stair(s)", stair_type, seed, len(cloud), len(stairs))
    return SimulatedScan(cloud, truth, scene, triangle)


def write_scan(cloud: PointCloud, path) -> None:
    """Write a simulated cloud with ``x y z red green blue intensity label instance``, atomically."""

    keep = {k: cloud.attributes[k] for k in ("rgb", "intensity", "label", "instance") if k in cloud.attributes}
    out = PointCloud(cloud.xyz, keep, cloud.offset, cloud.source)
    try:
        from ..io import write as io_write
    except ImportError:  # the io package is optional here: write a binary PLY directly
        io_write = None
    if io_write is not None:
        io_write(out, path)
        return
    with atomic_path(path) as tmp:
        _write_ply(out, tmp)


def _write_ply(cloud: PointCloud, path) -> None:
    n = len(cloud)
    fields = [("x", "<f8", cloud.xyz[:, 0]), ("y", "<f8", cloud.xyz[:, 1]), ("z", "<f8", cloud.xyz[:, 2])]
    a = cloud.attributes
    if "rgb" in a:
        fields += [(c, "u1", a["rgb"][:, i]) for i, c in enumerate(("red", "green", "blue"))]
    for name, dt in (("intensity", "<f4"), ("label", "u1"), ("instance", "<i4")):
        if name in a:
            fields.append((name, dt, a[name]))
    names = {"<f8": "double", "<f4": "float", "u1": "uchar", "<i4": "int"}
    rec = np.empty(n, dtype=[(f, d) for f, d, _ in fields])
    for f, _, v in fields:
        rec[f] = v
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += [f"property {names[d]} {f}" for f, d, _ in fields] + ["end_header"]
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(rec.tobytes())
