"""E57: several scans, each with its pose, merged into one cloud."""

from __future__ import annotations

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.errors import ReadError

pye57 = pytest.importorskip("pye57")


def test_scans_are_posed_and_merged(tmp_path):
    rng = np.random.default_rng(1)
    local_a = rng.random((100, 3)) * 5
    local_b = rng.random((80, 3)) * 5
    # scan b: turned 90 degrees about z, then moved to a survey position
    half = np.sqrt(0.5)
    quat_b = np.array([half, 0.0, 0.0, half])  # w, x, y, z
    t_b = np.array([512000.0, 5403000.0, 300.0])
    rot_b = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    path = tmp_path / "two.e57"
    e = pye57.E57(str(path), mode="w")
    e.write_scan_raw(
        {"cartesianX": local_a[:, 0], "cartesianY": local_a[:, 1], "cartesianZ": local_a[:, 2],
         "intensity": np.full(100, 0.5, dtype=np.float32)},
        rotation=np.array([1.0, 0, 0, 0]), translation=np.array([512010.0, 5403010.0, 300.0]),
    )
    e.write_scan_raw(
        {"cartesianX": local_b[:, 0], "cartesianY": local_b[:, 1], "cartesianZ": local_b[:, 2],
         "intensity": np.full(80, 0.25, dtype=np.float32)},
        rotation=quat_b, translation=t_b,
    )
    e.close()
    cloud = io.read(path)
    assert len(cloud) == 180
    np.testing.assert_array_equal(cloud.attributes["scan_index"], [0] * 100 + [1] * 80)
    want_a = local_a.astype(np.float32) + [512010.0, 5403010.0, 300.0]
    want_b = local_b.astype(np.float32) @ rot_b.T + t_b
    np.testing.assert_allclose(cloud.xyz[:100], want_a, atol=1e-6, rtol=0)
    np.testing.assert_allclose(cloud.xyz[100:], want_b, atol=1e-6, rtol=0)
    np.testing.assert_array_equal(cloud.intensity, [0.5] * 100 + [0.25] * 80)
    summary = io.info(path)
    assert summary.point_count == 180
    assert summary.details["scans"] == 2
    np.testing.assert_allclose(summary.bounds_min, cloud.xyz.min(axis=0))


def test_not_an_e57(tmp_path):
    p = tmp_path / "n.e57"
    p.write_bytes(b"ASTM-E57" + b"\x01" * 100)
    with pytest.raises(ReadError, match=r"n\.e57: corrupt E57 file"):
        io.read(p)


def test_field_missing_in_one_scan_is_left_out(tmp_path, caplog):
    path = tmp_path / "mixed.e57"
    e = pye57.E57(str(path), mode="w")
    a = np.arange(30, dtype=np.float64).reshape(10, 3)
    e.write_scan_raw({"cartesianX": a[:, 0], "cartesianY": a[:, 1], "cartesianZ": a[:, 2],
                      "intensity": np.ones(10, dtype=np.float32)})
    e.write_scan_raw({"cartesianX": a[:, 0], "cartesianY": a[:, 1], "cartesianZ": a[:, 2] + 100})
    e.close()
    with caplog.at_level("WARNING", logger="scan2ifc"):
        cloud = io.read(path)
    assert len(cloud) == 20
    assert set(cloud.attributes) == {"scan_index"}
    assert "intensity only in some scans" in caplog.text
    assert io.info(path).fields == ("scan_index",)
