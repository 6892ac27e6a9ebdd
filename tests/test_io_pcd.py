"""PCD: the real Kinect v2 clouds from ../shared, organised clouds, packed colour, encodings."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file

from scan2ifc import io
from scan2ifc.errors import ReadError


@pytest.mark.parametrize("name", ["0000_cloud.pcd", "0001_cloud.pcd"])
def test_real_kinect_clouds(name):
    path = shared_file("stair-perception-kinect2", name)
    cloud = io.read(path)
    # a 512 x 424 depth image; pixels without depth are stored as 0, 0, 0 and dropped
    assert 0.9 * 512 * 424 < len(cloud) < 512 * 424
    assert not np.any(np.all(cloud.xyz == 0, axis=1))
    assert np.isfinite(cloud.xyz).all()
    # a Kinect v2 sees 0.5-8 m: the points are metres, within that range of the camera
    dist = np.linalg.norm(cloud.xyz, axis=1)
    assert 0.3 < np.percentile(dist, 1) and np.percentile(dist, 99) < 9.0
    assert set(cloud.attributes) == {"rgb"}
    assert cloud.rgb.dtype == np.uint8 and cloud.rgb.shape == (len(cloud), 3)
    assert len(np.unique(cloud.rgb, axis=0)) > 1000  # real colour, unpacked from rgba
    np.testing.assert_array_equal(cloud.offset, [0, 0, 0])
    summary = io.info(path)
    assert summary.point_count == 512 * 424
    assert summary.valid_count == len(cloud)
    np.testing.assert_allclose(summary.bounds_min, cloud.xyz.min(axis=0))
    np.testing.assert_allclose(summary.bounds_max, cloud.xyz.max(axis=0))
    assert summary.details["width"] == 512 and summary.details["height"] == 424
    # 217k points over a few m² of stair and wall: thousands to a million per m²
    assert 1e3 < summary.density < 1e6


def _pcd(path, fields, sizes, types, width, height, data, body):
    n = width * height
    header = (
        "VERSION .7\n"
        f"FIELDS {' '.join(fields)}\nSIZE {' '.join(map(str, sizes))}\nTYPE {' '.join(types)}\n"
        f"COUNT {' '.join('1' for _ in fields)}\nWIDTH {width}\nHEIGHT {height}\n"
        f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )
    path.write_bytes(header.encode() + body)
    return path


def test_organised_cloud_drops_nan_and_zero(tmp_path, caplog):
    pts = np.array([[1, 2, 3], [np.nan, np.nan, np.nan], [0, 0, 0], [4, 5, 6]], dtype=np.float32)
    rgb = np.array([0xFF0A141E, 0, 0, 0x00010203], dtype=np.uint32).view(np.float32)
    rec = np.empty(4, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<f4")])
    rec["x"], rec["y"], rec["z"], rec["rgb"] = pts[:, 0], pts[:, 1], pts[:, 2], rgb
    p = _pcd(tmp_path / "o.pcd", ["x", "y", "z", "rgb"], [4] * 4, ["F"] * 4, 2, 2, "binary", rec.tobytes())
    with caplog.at_level("WARNING", logger="scan2ifc"):
        cloud = io.read(p)
    np.testing.assert_array_equal(cloud.xyz, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(cloud.rgb, [[10, 20, 30], [1, 2, 3]])
    assert "dropped" not in caplog.text  # invalid pixels are expected in organised clouds: no warning


def test_unorganised_zero_point_is_kept(tmp_path):
    p = _pcd(tmp_path / "u.pcd", ["x", "y", "z"], [4] * 3, ["F"] * 3, 2, 1, "ascii", b"0 0 0\n1 1 1\n")
    assert len(io.read(p)) == 2


def test_ascii_pcd_with_intensity_and_label(tmp_path):
    p = _pcd(tmp_path / "a.pcd", ["x", "y", "z", "intensity", "label"], [4, 4, 4, 4, 4], ["F", "F", "F", "F", "U"],
             2, 1, "ascii", b"1 2 3 0.5 55\n4 5 6 0.25 77\n")
    cloud = io.read(p)
    np.testing.assert_array_equal(cloud.labels, [55, 77])
    np.testing.assert_allclose(cloud.intensity, [0.5, 0.25])


def test_binary_compressed_written_by_pypcd4(tmp_path):
    """An independent writer's binary_compressed file (column-major LZF)."""
    import pypcd4

    rng = np.random.default_rng(3)
    xyz = rng.random((200, 3)).astype(np.float32)
    pc = pypcd4.PointCloud.from_xyz_points(xyz)
    pc.save(str(tmp_path / "c.pcd"), encoding=pypcd4.Encoding.BINARY_COMPRESSED)
    cloud = io.read(tmp_path / "c.pcd")
    np.testing.assert_array_equal(cloud.xyz, xyz.astype(np.float64))


@pytest.mark.parametrize(
    "header,message",
    [
        ("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 10\nHEIGHT 1\nPOINTS 10\nDATA binary\n", "truncated PCD file"),
        ("VERSION .7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n", "differ in length"),
        ("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n", "POINTS 3"),
        ("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\n", "no DATA line"),
        ("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA zipped\n", "unsupported PCD DATA"),
        ("VERSION .7\nFIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n", "no x, y, z fields"),
    ],
)
def test_bad_pcd_files(tmp_path, header, message):
    p = tmp_path / "bad.pcd"
    p.write_bytes(header.encode() + b"\0" * 12)
    with pytest.raises(ReadError, match=message):
        io.read(p)
