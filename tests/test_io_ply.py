"""PLY layouts beyond our own writer's: plyfile's big-endian output, CloudCompare fields, meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.errors import ReadError

DATA = Path(__file__).parent / "data"


def test_big_endian_file_with_scalar_prefix_and_faces():
    """Written by plyfile (not by us): big endian, scalar_ fields, a face element after the vertices."""
    cloud = io.read(DATA / "bigendian_scalar_fields.ply")
    assert len(cloud) == 3
    np.testing.assert_array_equal(cloud.xyz[:, 0], [100000.5, 100001.5, 100002.5])
    np.testing.assert_array_equal(cloud.xyz[:, 2], [10.0, 10.5, 11.0])
    np.testing.assert_array_equal(cloud.rgb[1], [0, 128, 20])
    np.testing.assert_array_equal(cloud.intensity, [0.5, 1.5, 2.5])
    np.testing.assert_array_equal(cloud.labels, [11, 55, 77])
    np.testing.assert_allclose(cloud.attributes["Roughness"], [3, 4, 5])
    assert set(cloud.attributes) == {"rgb", "intensity", "label", "Roughness"}
    np.testing.assert_array_equal(cloud.offset, [100000.0, 200000.0, 10.0])


def _ply(path, header_lines, body=b""):
    path.write_bytes(("\n".join(["ply"] + header_lines + ["end_header"]) + "\n").encode() + body)
    return path


def test_ascii_with_uchar_colour_and_nan(tmp_path, caplog):
    p = _ply(
        tmp_path / "a.ply",
        ["format ascii 1.0", "element vertex 3", "property float x", "property float y", "property float z",
         "property uchar red", "property uchar green", "property uchar blue", "element face 1",
         "property list uchar int vertex_indices"],
        b"0 0 0 1 2 3\nnan 1 1 4 5 6\n2 2 2 7 8 9\n3 0 1 2\n",
    )
    with caplog.at_level("WARNING", logger="scan2ifc"):
        cloud = io.read(p)
    assert len(cloud) == 2
    np.testing.assert_array_equal(cloud.rgb, [[1, 2, 3], [7, 8, 9]])
    assert "dropped 1 of 3" in caplog.text


def test_list_element_before_vertices_falls_back_to_plyfile(tmp_path):
    import plyfile

    faces = np.array([([0, 1, 2],)], dtype=[("vertex_indices", "O")])
    verts = np.array([(1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    plyfile.PlyData([plyfile.PlyElement.describe(faces, "face"), plyfile.PlyElement.describe(verts, "vertex")]).write(
        str(tmp_path / "f.ply")
    )
    cloud = io.read(tmp_path / "f.ply")
    np.testing.assert_array_equal(cloud.xyz, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_sixteen_bit_colour_and_normals(tmp_path):
    v = np.array([(0, 0, 0, 65535, 32768, 0, 0, 0, 1)], dtype=[
        ("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "<u2"), ("green", "<u2"), ("blue", "<u2"),
        ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")])
    header = ["format binary_little_endian 1.0", "element vertex 1"] + [
        f"property {t} {n}" for n, t in [("x", "float"), ("y", "float"), ("z", "float"), ("red", "ushort"),
                                          ("green", "ushort"), ("blue", "ushort"), ("nx", "float"), ("ny", "float"), ("nz", "float")]]
    cloud = io.read(_ply(tmp_path / "c.ply", header, v.tobytes()))
    np.testing.assert_array_equal(cloud.rgb, [[255, 128, 0]])
    np.testing.assert_array_equal(cloud.normals, [[0, 0, 1]])


@pytest.mark.parametrize(
    "lines,body,message",
    [
        (["format binary_little_endian 1.0", "element vertex 10", "property float x", "property float y",
          "property float z"], b"\0" * 40, "truncated PLY file: the header declares 10 vertices"),
        (["format binary_little_endian 1.0", "element vertex ten", "property float x"], b"", "corrupt PLY header, line 3"),
        (["format binary_middle_endian 1.0", "element vertex 1"], b"", "corrupt PLY header, line 2"),
        (["format ascii 1.0", "element vertex 1", "property float x", "property float y"], b"1 2\n", "no x, y, z fields"),
        (["format ascii 1.0", "element vertex 3", "property float x", "property float y", "property float z"],
         b"1 2 3\n4 5 6\n", "declares 3 vertices, found 2"),
        (["format ascii 1.0", "element vertex 2", "property float x", "property float y", "property float z"],
         b"1 2 3\n4 five 6\n", "line 9: not a row of 3 numbers"),
        (["format ascii 1.0", "element face 0"], b"", "no 'vertex' element"),
    ],
)
def test_bad_ply_files(tmp_path, lines, body, message):
    with pytest.raises(ReadError, match=message):
        io.read(_ply(tmp_path / "bad.ply", lines, body))


def test_no_end_header(tmp_path):
    p = tmp_path / "h.ply"
    p.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\n")
    with pytest.raises(ReadError, match="no 'end_header' line"):
        io.read(p)


def test_packed_rgb_property(tmp_path):
    """Some PLY writers (PCL's pcl_io among them) store colour as one packed 'rgb' value."""
    v = np.array([(1.0, 2.0, 3.0, 0xFF102030), (4.0, 5.0, 6.0, 0x00FFFE01)],
                 dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    header = ["format binary_little_endian 1.0", "element vertex 2", "property float x", "property float y",
              "property float z", "property uint rgb"]
    cloud = io.read(_ply(tmp_path / "p.ply", header, v.tobytes()))
    np.testing.assert_array_equal(cloud.rgb, [[0x10, 0x20, 0x30], [255, 254, 1]])
    assert set(cloud.attributes) == {"rgb"}
