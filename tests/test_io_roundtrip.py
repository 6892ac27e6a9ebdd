"""Write-then-read round trips of every format on tiny generated clouds with survey coordinates."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.clouds import ORIGIN, make_cloud  # noqa: F401

from scan2ifc import io
from scan2ifc.types import PointCloud

TEXT = (".xyz", ".txt", ".asc", ".csv", ".pts")

# (file name, write options, xyz tolerance in m, attributes the format keeps)
CASES = [
    ("a.ply", {}, 0.0, "all"),
    ("a.ply", {"format": "ascii"}, 1e-9, "all"),
    ("a.ply", {"format": "binary_big_endian"}, 0.0, "all"),
    ("a.xyz", {}, 1e-6, "all"),
    ("a.txt", {}, 1e-6, "all"),
    ("a.asc", {}, 1e-6, "all"),
    ("a.csv", {}, 1e-6, "all"),
    ("a.pts", {}, 1e-6, ("rgb", "intensity")),
    ("a.las", {}, 0.5e-4 + 1e-9, "all"),  # half the 0.1 mm scale
    ("a.laz", {}, 0.5e-4 + 1e-9, "all"),
    ("a.e57", {}, 2e-6, ("rgb", "intensity")),  # pye57 stores float32 relative to the local origin
    ("a.pcd", {}, 0.0, "all"),
    ("a.pcd", {"encoding": "ascii"}, 1e-9, "all"),
    ("a.pcd", {"encoding": "binary_compressed"}, 0.0, "all"),
]


@pytest.mark.parametrize("name,opts,tol,kept", CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_round_trip(tmp_path, name, opts, tol, kept):
    cloud = make_cloud()
    path = tmp_path / name
    io.write(cloud, path, **opts)
    back = io.read(path)
    assert len(back) == len(cloud)
    assert np.abs(back.xyz - cloud.xyz).max() <= tol
    names = set(cloud.attributes) if kept == "all" else set(kept)
    assert names <= set(back.attributes)
    for k in names:
        got, want = back.attributes[k], cloud.attributes[k]
        assert got.shape == want.shape, k
        if want.dtype.kind == "f":
            if path.suffix not in TEXT:  # text has no types: other scalars come back float64
                assert got.dtype == want.dtype, k
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-6, err_msg=k)
        else:
            np.testing.assert_array_equal(got, want, err_msg=k)
    assert back.rgb.dtype == np.uint8
    assert back.intensity.dtype == np.float32
    if "label" in back.attributes:
        assert back.labels.dtype == np.int32
    # the local origin is a rounded point near the data, so float32 work keeps millimetres
    assert np.all(back.offset == np.round(back.offset))
    local = back.local_xyz()
    assert local.dtype == np.float32
    assert np.abs(local.astype(np.float64) + back.offset - back.xyz).max() < 1e-5
    assert str(path) == back.source


@pytest.mark.parametrize("name", ["a.ply", "a.las", "a.pcd", "a.xyz", "a.e57"])
def test_round_trip_coordinates_only(tmp_path, name):
    cloud = make_cloud(n=50, attrs=())
    io.write(cloud, tmp_path / name)
    back = io.read(tmp_path / name)
    np.testing.assert_allclose(back.xyz, cloud.xyz, rtol=0, atol=1e-4)
    # E57 always numbers its scans, LAS always has a classification
    assert set(back.attributes) <= {"scan_index", "classification"}


def test_float32_without_offset_would_lose_millimetres():
    """The precision the offset buys: the check above would fail without it."""
    cloud = make_cloud(n=200)
    naive = cloud.xyz.astype(np.float32).astype(np.float64)
    assert np.abs(naive - cloud.xyz).max() > 0.05  # 5 cm lost at 5.4e6 m
    io_cloud = PointCloud(cloud.xyz, offset=np.floor(cloud.xyz.min(axis=0)))
    kept = io_cloud.local_xyz().astype(np.float64) + io_cloud.offset
    assert np.abs(kept - cloud.xyz).max() < 1e-5


def test_ply_label_written_as_int_property(tmp_path):
    io.write(make_cloud(n=5), tmp_path / "l.ply")
    header = (tmp_path / "l.ply").read_bytes().split(b"end_header")[0].decode()
    assert "property int label" in header
    assert "property double x" in header and "property double z" in header
    assert "binary_little_endian" in header


def test_e57_scans_keep_their_index(tmp_path):
    cloud = make_cloud(n=300, attrs=("intensity",))
    scans = np.repeat(np.arange(3, dtype=np.int32), 100)
    cloud = cloud.with_attributes(scan_index=scans)
    io.write(cloud, tmp_path / "s.e57")
    back = io.read(tmp_path / "s.e57")
    np.testing.assert_array_equal(back.attributes["scan_index"], scans)
    np.testing.assert_allclose(back.xyz, cloud.xyz, atol=2e-6, rtol=0)


def test_write_options_are_checked(tmp_path):
    from scan2ifc.errors import ParameterError, WriteError

    with pytest.raises(ParameterError, match="encoding"):
        io.write(make_cloud(n=5), tmp_path / "a.ply", encoding="ascii")
    with pytest.raises(WriteError, match="unknown PLY format"):
        io.write(make_cloud(n=5), tmp_path / "a.ply", format="binary")
    assert not (tmp_path / "a.ply").exists()
    assert list(tmp_path.iterdir()) == []


def test_registry_lists_every_format():
    exts = io.supported_extensions()
    for ext in (".ply", ".xyz", ".txt", ".csv", ".pts", ".asc", ".las", ".laz", ".e57", ".pcd"):
        assert ext in exts
    assert io.formats()[".laz"].name == "LAS"


@pytest.mark.parametrize("encoding", ["binary", "ascii", "binary_compressed"])
def test_written_pcd_reads_in_pypcd4(tmp_path, encoding):
    """Our PCD files through an independent reader (small coordinates: float32 x y z, as PCL expects)."""
    import pypcd4

    cloud = make_cloud(n=300, attrs=("rgb",)).with_xyz(make_cloud(n=300).xyz - ORIGIN)
    io.write(cloud, tmp_path / "o.pcd", encoding=encoding)
    pc = pypcd4.PointCloud.from_path(str(tmp_path / "o.pcd"))
    assert pc.fields[:4] == ("x", "y", "z", "rgb")
    arr = pc.numpy(("x", "y", "z"))
    np.testing.assert_allclose(arr, cloud.xyz, atol=1e-6, rtol=0)
    rgb = pc.numpy(("rgb",))[:, 0].astype(np.float32).view(np.uint32)
    np.testing.assert_array_equal((rgb >> 16) & 255, cloud.rgb[:, 0])
    np.testing.assert_array_equal(rgb & 255, cloud.rgb[:, 2])


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_written_ply_reads_in_plyfile(tmp_path, fmt):
    import plyfile

    cloud = make_cloud(n=100)
    io.write(cloud, tmp_path / "o.ply", format=fmt)
    v = plyfile.PlyData.read(str(tmp_path / "o.ply"))["vertex"].data
    np.testing.assert_array_equal(np.stack([v["x"], v["y"], v["z"]], axis=1), cloud.xyz)
    np.testing.assert_array_equal(v["label"], cloud.labels)
    np.testing.assert_array_equal(v["red"], cloud.rgb[:, 0])
    np.testing.assert_array_equal(v["nz"], cloud.normals[:, 2])
