"""E57 (ASTM E2807) through pye57.

Every scan in the file is read, moved into the file's world frame by its pose
(rotation quaternion, then translation), and the scans are merged into one
cloud with a ``scan_index`` field (0-based, in file order). Intensity and
colour are kept where a scan has them; points flagged invalid are dropped.

Written files hold one scan per ``scan_index`` value (or one scan). pye57
stores coordinates as float32, so each scan is written relative to the cloud's
local origin and the origin goes into the scan's pose translation: survey
coordinates keep their millimetres.
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import ReadError
from ..types import PointCloud
from . import _common

log = logging.getLogger(__name__)

EXTENSIONS = (".e57",)


def _open(path):
    import pye57

    try:
        return pye57.E57(str(path))
    except Exception as exc:
        raise ReadError(f"{path}: corrupt E57 file ({_reason(exc)})") from None


def _reason(exc) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:200] if text else type(exc).__name__


def _quat_matrix(q) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _scan(e57, index: int, path):
    """(xyz in the world frame, {attributes}) of scan ``index``."""
    header = e57.get_header(index)
    fields = set(header.point_fields)
    try:
        data = e57.read_scan(
            index,
            intensity="intensity" in fields,
            colors={"colorRed", "colorGreen", "colorBlue"} <= fields,
            transform=False,
            ignore_missing_fields=True,
        )
    except Exception as exc:
        raise ReadError(f"{path}: corrupt E57 scan {index} ({_reason(exc)})") from None
    if "cartesianX" in data:
        xyz = np.stack([data["cartesianX"], data["cartesianY"], data["cartesianZ"]], axis=1).astype(np.float64)
    elif "sphericalRange" in data:
        r, az, el = data["sphericalRange"], data["sphericalAzimuth"], data["sphericalElevation"]
        xyz = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], axis=1)
    else:
        raise ReadError(f"{path}: E57 scan {index} has no cartesian or spherical coordinates")
    if header.has_pose():
        # in float64 here: pye57 would do the same, but we want to be sure of it
        xyz = xyz @ _quat_matrix(header.rotation).T + np.asarray(header.translation, dtype=np.float64)
    attrs = {}
    if "intensity" in data:
        attrs["intensity"] = np.asarray(data["intensity"], dtype=np.float32)
    if "colorRed" in data:
        attrs["rgb"] = _common.to_rgb8([data["colorRed"], data["colorGreen"], data["colorBlue"]])
    attrs["scan_index"] = np.full(len(xyz), index, dtype=np.int32)
    return xyz, attrs


def read(path, max_memory_bytes=None) -> PointCloud:
    """Read every scan of an E57 file, posed and merged.

    Parameters
    ----------
    path : str or Path
    max_memory_bytes : int, optional
        Memory budget; the default is 60 % of the available memory.
    """
    e57 = _open(path)
    try:
        counts = [int(e57.get_header(i).point_count) for i in range(e57.scan_count)]
        # pye57 reads a scan into float64 buffers, then we copy them
        _common.check_memory(path, sum(counts), 24 * 2 + 4 + 3 + 4, max_memory_bytes)
        parts = [_scan(e57, i, path) for i in range(len(counts)) if counts[i] > 0]
    finally:
        e57.close()
    if not parts:
        raise ReadError(f"{path}: the file holds no points")
    names = set.intersection(*(set(a) for _, a in parts))
    missing = set.union(*(set(a) for _, a in parts)) - names
    if missing:
        log.warning("%s: %s only in some scans; left out", path, ", ".join(sorted(missing)))
    xyz = np.concatenate([p[0] for p in parts])
    attrs = {k: np.concatenate([p[1][k] for p in parts]) for k in sorted(names)}
    return _common.finish(path, xyz, attrs)


def stream(path, **_) -> _common.Stream:
    """Coordinates scan by scan, for :func:`scan2ifc.io.info.info`."""
    e57 = _open(path)
    counts = [int(e57.get_header(i).point_count) for i in range(e57.scan_count)]
    fields = ["scan_index"]
    heads = [set(e57.get_header(i).point_fields) for i in range(len(counts))]
    if heads and all("intensity" in h for h in heads):
        fields.insert(0, "intensity")
    if heads and all({"colorRed", "colorGreen", "colorBlue"} <= h for h in heads):
        fields.insert(0, "rgb")

    def chunks():
        try:
            for i, c in enumerate(counts):
                if c:
                    yield _scan(e57, i, path)[0]
        finally:
            e57.close()

    return _common.Stream(
        format="E57", point_count=sum(counts), fields=tuple(fields), chunks=chunks(),
        details={"scans": len(counts), "points_per_scan": counts},
    )


def write(cloud: PointCloud, path) -> None:
    """Write an E57 file: one scan per ``scan_index`` value, posed at the local origin."""
    import pye57

    # float32 storage: coordinates relative to the rounded minimum keep 1e-6 m per 10 m of extent
    origin = np.floor(cloud.xyz.min(axis=0)) if len(cloud) else np.zeros(3)
    if "scan_index" in cloud.attributes:
        index = np.asarray(cloud.attributes["scan_index"])
        groups = [index == s for s in np.unique(index)]
    else:
        groups = [slice(None)]
    e57 = pye57.E57(str(path), mode="w")
    try:
        for sel in groups:
            local = cloud.xyz[sel] - origin
            data = {"cartesianX": local[:, 0], "cartesianY": local[:, 1], "cartesianZ": local[:, 2]}
            if cloud.intensity is not None:
                data["intensity"] = np.asarray(cloud.intensity[sel], dtype=np.float32)
            if cloud.rgb is not None:
                rgb = _common.to_rgb8([cloud.rgb[sel][:, i] for i in range(3)])
                data["colorRed"], data["colorGreen"], data["colorBlue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
            e57.write_scan_raw(data, rotation=np.array([1.0, 0.0, 0.0, 0.0]), translation=np.asarray(origin, dtype=np.float64))
    finally:
        e57.close()
