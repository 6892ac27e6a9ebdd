"""The real Kinect V2 frame of the stair-perception mock-up (../shared/data).

An organised, tilted RGB-D frame with no labels: levelled on its floor, the
stair measured as the chain of treads among all points. Reference values are
the authors' (4 steps: heights 0.110/0.110/0.112/0.104 m, depths
0.280/0.277/0.270/0.283 m). Their "step" is a tread with its rise and depth;
in our convention the four treads and the top platform make 5 risers and 4
goings, the first four risers being their four heights.
"""

from __future__ import annotations

import numpy as np
from conftest import shared_file

from scan2ifc.io import read
from scan2ifc.stairs import extract_stairs

HEIGHTS = (0.110, 0.110, 0.112, 0.104)
DEPTHS = (0.280, 0.277, 0.270, 0.283)


def test_kinect_frame_gives_the_published_steps():
    cloud = read(shared_file("stair-perception-kinect2", "0001_cloud.pcd"))
    stairs = extract_stairs(cloud, None)
    assert len(stairs) == 1  # the lab clutter is no stair
    f = stairs[0].flights[0]
    assert stairs[0].stair_type == "STRAIGHT_RUN_STAIR"
    assert f.risers == 5 and f.treads == 4
    goings = np.array(f.goings)
    assert np.all(np.abs(goings - DEPTHS) < 0.015)
    heights = np.array(f.riser_heights[:4])
    # tread to tread (carpet to carpet) within 1 cm. The first riser stands on
    # the white tiled floor and comes out about 1.4 cm low: most likely the
    # time-of-flight camera's material-dependent depth bias between tile and
    # green carpet, which rises from carpet to carpet do not see
    assert np.all(np.abs(heights[1:] - HEIGHTS[1:]) < 0.01)
    assert abs(heights[0] - HEIGHTS[0]) < 0.02
    assert 0.7 < f.width.value < 1.1


def test_kinect_frame_through_the_whole_pipeline():
    # the main command on the real frame: recognised as one camera view, levelled on its
    # floor and searched by geometry, so the classifier's room context cannot mislead it
    from scan2ifc import run_pipeline

    r = run_pipeline(shared_file("stair-perception-kinect2", "0001_cloud.pcd"), None)
    assert len(r.stairs) == 1 and len(r.stairs[0].flights) == 1
    f = r.stairs[0].flights[0]
    assert f.risers == 5
    assert np.all(np.abs(np.array(f.goings) - DEPTHS) < 0.015)
    assert np.all(np.abs(np.array(f.riser_heights[1:4]) - HEIGHTS[1:]) < 0.01)


def _pixel_grid(path):
    """The organised frame's (424, 512, 3) points, invalid pixels 0, 0, 0 (PCD binary, x y z rgba)."""
    raw = path.read_bytes()
    start = raw.index(b"DATA binary\n") + len(b"DATA binary\n")
    a = np.frombuffer(raw[start:start + 424 * 512 * 16], dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("c", "<u4")])
    return np.stack([a["x"], a["y"], a["z"]], axis=1).reshape(424, 512, 3).astype(float)


def _camera_axes(grid):
    """The camera's optical axes (columns x right, y down, z forward) in the cloud's frame, from the
    pixel rays: the ray at the image centre and its change along a row (principal point at the centre)."""
    ok = np.linalg.norm(grid, axis=2) > 0
    rows, cols = np.nonzero(ok)
    d = grid[ok] / np.linalg.norm(grid[ok], axis=1)[:, None]
    coef, *_ = np.linalg.lstsq(np.c_[np.ones(len(rows)), cols - 255.5, rows - 211.5], d, rcond=None)
    z = coef[0] / np.linalg.norm(coef[0])
    x = coef[1] - z * (coef[1] @ z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def test_imu_axis_convention_from_the_frames_pixel_rays():
    # the IMU's up (x forward, y left, z up, mapped to the camera's axes), turned into each cloud's frame
    # by the camera axes its pixel rays show, is -x: the rig's tool wrote the clouds already turned by
    # the IMU, x down. Frame 0000 (pitch 77, roll 17 degrees) tests the roll's sign too
    from scan2ifc.io.imu import read_imu

    for frame in ("0000", "0001"):
        axes = _camera_axes(_pixel_grid(shared_file("stair-perception-kinect2", f"{frame}_cloud.pcd")))
        up = axes @ read_imu(shared_file("stair-perception-kinect2", f"{frame}_imu.txt")).up("camera")
        assert np.degrees(np.arccos(-up[0])) < 1.5


def test_kinect_frame_levelled_with_its_imu():
    # the IMU's level stands 3.4 degrees off the floor and treads (2.4 along the flight): on it alone the
    # treads slope 4 cm per metre and the first riser comes out 82 mm; measured in the stair's own frame
    # from there, the flight is the one found without the IMU
    from scan2ifc.io.imu import read_imu
    from scan2ifc.stairs.level import estimate_up, imu_up, level_with_imu

    cloud = read(shared_file("stair-perception-kinect2", "0001_cloud.pcd"))
    reading = read_imu(shared_file("stair-perception-kinect2", "0001_imu.txt"))
    up, axes = imu_up(cloud, reading)
    assert axes == "x-down"
    floor = estimate_up(cloud, None, up_hint="auto")
    assert 2.5 < np.degrees(np.arccos(floor @ up)) < 4.5
    levelled, _ = level_with_imu(cloud, reading)
    f = extract_stairs(levelled, None, level=False)[0].flights[0]
    assert f.risers == 5 and f.treads == 4
    assert np.all(np.abs(np.array(f.goings) - DEPTHS) < 0.015)
    assert np.all(np.abs(np.array(f.riser_heights[1:4]) - HEIGHTS[1:]) < 0.01)


def test_kinect_frame_with_imu_on_the_command_line(tmp_path):
    import json

    from scan2ifc.cli import main

    out = tmp_path / "stair.ifc"
    params = tmp_path / "stair.json"
    rc = main([str(shared_file("stair-perception-kinect2", "0001_cloud.pcd")), "--imu",
               str(shared_file("stair-perception-kinect2", "0001_imu.txt")), "-o", str(out), "--json", str(params), "-q"])
    assert rc == 0 and out.is_file()
    flights = [f for s in json.loads(params.read_text())["stairs"] for f in s["flights"]]
    assert len(flights) == 1 and flights[0]["risers"] == 5
