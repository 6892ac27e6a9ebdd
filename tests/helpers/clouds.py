"""Test helpers shared by several test modules (moved from tests/test_io_roundtrip.py)."""

from __future__ import annotations

import numpy as np

from scan2ifc.types import PointCloud

#: survey-scale coordinates: float32 alone would be 0.06 m off here
ORIGIN = np.array([512_345.678, 5_403_210.987, 312.5])


def make_cloud(n=500, seed=0, attrs=("rgb", "intensity", "normals", "label", "roughness", "gps_time")):
    rng = np.random.default_rng(seed)
    xyz = ORIGIN + rng.random((n, 3)) * [12.0, 8.0, 3.0]
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    all_attrs = {
        "rgb": rng.integers(0, 256, (n, 3)).astype(np.uint8),
        "intensity": rng.integers(0, 4000, n).astype(np.float32),
        "normals": normals.astype(np.float32),
        "label": rng.choice([11, 22, 33, 44, 55, 66, 77], n).astype(np.int32),
        "roughness": rng.random(n).astype(np.float32),
        "gps_time": 3.1e8 + rng.random(n) * 1e3,  # float64 that float32 or 9 digits would round
    }
    return PointCloud(xyz, {k: all_attrs[k] for k in attrs}, source="test")
