"""Text point clouds as real tools write them: headers, separators, PTS, column mappings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.errors import ReadError

DATA = Path(__file__).parent / "data"


def test_cloudcompare_ascii_with_header():
    cloud = io.read(DATA / "cloudcompare_header.txt")
    assert len(cloud) == 4
    np.testing.assert_array_equal(cloud.xyz[0], [512034.125, 5403211.5, 312.25])
    np.testing.assert_array_equal(cloud.rgb[:, 0], [255, 10, 0, 1])
    np.testing.assert_allclose(cloud.normals[3], [0.6, 0.8, 0.0])
    # "Scalar_field": CloudCompare's prefix stripped, the rest of the name kept
    np.testing.assert_allclose(cloud.attributes["field"], [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(cloud.offset, [512034.0, 5403211.0, 312.0])


def test_pts_with_two_scan_blocks():
    """PTS: a count line before each block, then x y z intensity r g b."""
    cloud = io.read(DATA / "two_scans.pts")
    assert len(cloud) == 5
    np.testing.assert_array_equal(cloud.xyz[:, 0], [1.5, 4.5, 7.5, 10.5, 13.5])
    np.testing.assert_array_equal(cloud.intensity, [-1200, 0, 2047, 5, 6])
    np.testing.assert_array_equal(cloud.rgb[4], [4, 5, 6])


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_semicolon_with_decimal_comma(tmp_path):
    p = write(tmp_path, "eu.csv", "X;Y;Z;Intensity\n1,5;2,25;3,0;7\n4,5;5,25;6,0;8\n")
    cloud = io.read(p)
    np.testing.assert_array_equal(cloud.xyz, [[1.5, 2.25, 3.0], [4.5, 5.25, 6.0]])
    np.testing.assert_array_equal(cloud.intensity, [7, 8])


def test_tab_separated_headerless_with_colour(tmp_path):
    p = write(tmp_path, "t.txt", "1\t2\t3\t255\t0\t7\n4\t5\t6\t1\t2\t3\n")
    cloud = io.read(p)
    np.testing.assert_array_equal(cloud.rgb, [[255, 0, 7], [1, 2, 3]])
    assert set(cloud.attributes) == {"rgb"}


def test_headerless_guesses(tmp_path):
    # 4 columns: x y z intensity; 6 with unit vectors: normals; 7: rgb + a scalar
    c4 = io.read(write(tmp_path, "a.xyz", "1 2 3 0.5\n4 5 6 0.7\n"))
    np.testing.assert_allclose(c4.intensity, [0.5, 0.7])
    c6 = io.read(write(tmp_path, "b.xyz", "1 2 3 0 0 1\n4 5 6 0.6 0.8 0\n"))
    np.testing.assert_allclose(c6.normals, [[0, 0, 1], [0.6, 0.8, 0]])
    c7 = io.read(write(tmp_path, "c.xyz", "1 2 3 10 20 30 0.25\n4 5 6 40 50 60 0.5\n"))
    np.testing.assert_array_equal(c7.rgb, [[10, 20, 30], [40, 50, 60]])
    np.testing.assert_allclose(c7.intensity, [0.25, 0.5])
    c8 = io.read(write(tmp_path, "d.xyz", "1 2 3 10 20 30 0.25 9\n4 5 6 40 50 60 0.5 9\n"))
    assert set(c8.attributes) == {"rgb", "field_7", "field_8"}


def test_columns_mapping_for_unusual_layouts(tmp_path):
    p = write(tmp_path, "odd.txt", "7 0.5 1.0 2.0 3.0 200 100 50 33\n8 0.6 4.0 5.0 6.0 1 2 3 55\n")
    cloud = io.read(p, columns="_,intensity,x,y,z,r,g,b,label")
    np.testing.assert_array_equal(cloud.xyz, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_allclose(cloud.intensity, [0.5, 0.6])
    np.testing.assert_array_equal(cloud.rgb, [[200, 100, 50], [1, 2, 3]])
    np.testing.assert_array_equal(cloud.labels, [33, 55])
    assert cloud.labels.dtype == np.int32


def test_columns_override_header_and_skip_rows(tmp_path):
    p = write(tmp_path, "pre.csv", "exported by scanner v1\nsite 12\nE,N,H\n10,20,30\n11,21,31\n")
    cloud = io.read(p, skip_rows=2, columns="x,y,z")
    np.testing.assert_array_equal(cloud.xyz, [[10, 20, 30], [11, 21, 31]])


def test_comments_count_line_and_trailing_separator(tmp_path):
    p = write(tmp_path, "c.asc", "# scan of stair 2\n2\n//X,Y,Z\n1,2,3,\n4,5,6,\n")
    cloud = io.read(p)
    np.testing.assert_array_equal(cloud.xyz, [[1, 2, 3], [4, 5, 6]])


def test_non_numeric_row_names_its_line(tmp_path):
    p = write(tmp_path, "bad.xyz", "x y z\n1 2 3\n4 5 6\n7 eight 9\n10 11 12\n")
    with pytest.raises(ReadError, match=r"bad\.xyz: line 4: not a row of 3 numbers"):
        io.read(p)


def test_row_with_too_many_values_names_its_line(tmp_path):
    p = write(tmp_path, "wide.xyz", "1 2 3\n4 5 6\n7 8 9 10\n")
    with pytest.raises(ReadError, match=r"line 3"):
        io.read(p)


def test_header_and_data_disagree(tmp_path):
    p = write(tmp_path, "h.csv", "x,y,z,intensity\n1,2,3\n")
    with pytest.raises(ReadError, match="header names 4 columns but line 2 has 3 values"):
        io.read(p)


def test_nan_rows_dropped_with_counting_warning(tmp_path, caplog):
    p = write(tmp_path, "n.xyz", "1 2 3\nnan 5 6\n7 inf 9\n10 11 12\n")
    with caplog.at_level("WARNING", logger="scan2ifc"):
        cloud = io.read(p)
    assert len(cloud) == 2
    assert "dropped 2 of 4 points with NaN or infinite coordinates" in caplog.text


def test_text_info_streams_bounds(tmp_path):
    rows = "\n".join(f"{i} {2 * i} {i % 7}" for i in range(1000))
    p = write(tmp_path, "s.xyz", "//X Y Z\n" + rows + "\n")
    summary = io.info(p)
    assert summary.point_count == 1000
    assert summary.bounds_min == (0.0, 0.0, 0.0)
    assert summary.bounds_max == (999.0, 1998.0, 6.0)
    assert summary.fields == ()


def test_esri_ascii_grid_is_not_a_point_cloud(tmp_path):
    p = write(tmp_path, "dem.asc", "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5 6\n")
    with pytest.raises(ReadError, match="ESRI ASCII raster grid"):
        io.read(p)
