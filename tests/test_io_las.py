"""LAS/LAZ written by laspy directly (LAS 1.2 and 1.4 layouts): scale/offset, classification, colour."""

from __future__ import annotations

import laspy
import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.errors import ReadError


def _las(path, version, point_format, scale, offset, xyz, **dims):
    header = laspy.LasHeader(point_format=point_format, version=version)
    header.scales = np.array(scale)
    header.offsets = np.array(offset)
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    for k, v in dims.items():
        las[k] = v
    las.write(str(path))
    return path


@pytest.mark.parametrize("ext", ["las", "laz"])
def test_las12_scale_offset_classification_16bit_colour(tmp_path, ext):
    xyz = np.array([[600123.456, 5200987.654, 401.234], [600124.001, 5200988.002, 402.5]])
    p = _las(
        tmp_path / f"a.{ext}", "1.2", 3, [0.001, 0.001, 0.001], [600000.0, 5200000.0, 0.0], xyz,
        red=np.array([65535, 256], dtype=np.uint16), green=np.array([32768, 512], dtype=np.uint16),
        blue=np.array([0, 65280], dtype=np.uint16), classification=np.array([2, 6], dtype=np.uint8),
        intensity=np.array([100, 200], dtype=np.uint16),
    )
    cloud = io.read(p)
    np.testing.assert_allclose(cloud.xyz, xyz, rtol=0, atol=0.0005)  # half the 1 mm scale
    np.testing.assert_array_equal(cloud.attributes["classification"], [2, 6])
    assert "label" not in cloud.attributes  # ASPRS codes are not mapped to our classes
    np.testing.assert_array_equal(cloud.rgb, [[255, 128, 0], [1, 2, 255]])
    np.testing.assert_array_equal(cloud.intensity, [100, 200])
    # the header offset is near the points: it becomes the local origin
    np.testing.assert_array_equal(cloud.offset, [600000.0, 5200000.0, 0.0])
    summary = io.info(p)
    assert summary.point_count == 2
    assert summary.format.startswith("LAS 1.2 point format 3")
    assert {"rgb", "intensity", "classification"} <= set(summary.fields)


def test_far_header_offset_is_replaced(tmp_path):
    xyz = np.array([[500100.0, 10.0, 1.0], [500101.0, 11.0, 2.0]])
    p = _las(tmp_path / "f.las", "1.4", 6, [0.01] * 3, [0.0, 0.0, 0.0], xyz)
    cloud = io.read(p)
    np.testing.assert_array_equal(cloud.offset, [500100.0, 10.0, 1.0])


def test_written_header(tmp_path):
    from helpers.clouds import make_cloud

    cloud = make_cloud(n=20)
    io.write(cloud, tmp_path / "w.las")
    with laspy.open(str(tmp_path / "w.las")) as r:
        h = r.header
        assert str(h.version) == "1.4"
        assert h.point_format.id == 7
        np.testing.assert_array_equal(h.scales, [1e-4] * 3)
        np.testing.assert_array_equal(h.offsets, np.floor(cloud.xyz.min(axis=0)))
        assert "label" in h.point_format.extra_dimension_names


def test_corrupt_las(tmp_path):
    p = tmp_path / "x.las"
    p.write_bytes(b"LASF" + b"\0" * 50)
    with pytest.raises(ReadError, match=r"x\.las: corrupt LAS/LAZ"):
        io.read(p)


def test_truncated_las(tmp_path):
    xyz = np.random.default_rng(0).random((1000, 3))
    p = _las(tmp_path / "t.las", "1.4", 6, [0.001] * 3, [0, 0, 0], xyz)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) - 5000])
    with pytest.raises(ReadError, match=r"t\.las: "):
        io.read(p)
