"""Levelling: the up direction from the floors and treads, and extraction on a tilted scan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.stair_scenes import make_scene

from scan2ifc.errors import ParameterError
from scan2ifc.stairs import estimate_up, extract_stairs, level_cloud
from scan2ifc.stairs.level import rotation_between
from scan2ifc.types import PointCloud


def _tilt(cloud, axis, degrees):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = math.radians(degrees)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K
    return cloud.with_xyz((cloud.xyz - cloud.offset) @ R.T + cloud.offset), R


def test_rotation_between_turns_a_onto_b():
    for a, b in [((0, 0, 1), (0, 0, 1)), ((0, 0, -1), (0, 0, 1)), ((1, 2, 3), (0, 0, 1)), ((1, 0, 0), (0, 1, 0))]:
        R = rotation_between(a, b)
        assert np.allclose(R @ (np.array(a) / np.linalg.norm(a)), np.array(b) / np.linalg.norm(b), atol=1e-12)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-12)


def test_level_scan_comes_back_unchanged():
    cloud, _ = make_scene("straight", risers=(6,), seed=1)
    out, R = level_cloud(cloud)
    assert out is cloud
    assert np.array_equal(R, np.eye(3))


def test_tilted_scan_is_levelled_and_measured():
    cloud, truth = make_scene("quarter_turn", "left", risers=(7,), rotation_deg=20, seed=2)
    tilted, Rt = _tilt(cloud, (1.0, 0.4, 0.0), 4.0)
    up = estimate_up(tilted, tilted.labels)
    true_up = Rt @ [0.0, 0.0, 1.0]
    assert math.degrees(math.acos(min(1.0, float(up @ true_up)))) < 0.05
    levelled, R = level_cloud(tilted)
    assert math.degrees(math.acos(min(1.0, float((R @ true_up)[2])))) < 0.05
    # survey coordinates stay exact: the rotation turns about the local origin
    assert np.allclose(levelled.offset, cloud.offset)
    s = extract_stairs(tilted)[0]  # extract_stairs levels first
    assert [f.risers for f in s.flights] == [f.risers for f in truth.flights]
    heights = np.concatenate([f.riser_heights for f in s.flights])
    assert np.max(np.abs(heights - 0.17)) < 0.002


def test_auto_up_finds_the_floor_of_a_sideways_frame():
    # an RGB-D camera frame: y points down, the floor is the big low plane
    # (camera at the origin, 1.2 m above the floor, 1.5 m before the first riser)
    cloud, _ = make_scene("straight", risers=(5,), railing=False, offset=(1.5, 0.0, -1.2), seed=3)
    bare = PointCloud(cloud.xyz, {}, np.zeros(3))
    sideways, R = _tilt(bare, (1.0, 0.0, 0.0), 90.0)  # z up -> -y
    up = estimate_up(sideways, None, up_hint="auto")
    assert float(up @ (R @ [0.0, 0.0, 1.0])) > 0.999


def test_camera_frame_is_told_from_a_station_whatever_the_frame_axes():
    from scan2ifc.stairs.level import is_camera_frame
    from scan2ifc.synth import simulate

    frame = simulate(stair_type="straight", mode="rgbd", frame="sensor", seed=3, n_points=20_000).cloud
    assert is_camera_frame(frame)
    # the same frame exported with y forward instead of z (as the Kinect sample is) is still one view
    turned, _ = _tilt(frame, (1, 0, 0), -90.0)
    assert is_camera_frame(turned)
    # a TLS station sees all around its origin; a georeferenced cloud is far from the origin
    tls = simulate(stair_type="straight", mode="tls", seed=3, n_points=20_000).cloud
    assert not is_camera_frame(tls)
    far = PointCloud(frame.xyz + [2.5e6, 5.6e6, 300.0], offset=np.array([2.5e6, 5.6e6, 300.0]))
    assert not is_camera_frame(far)
    # a whole building lying in front of the origin (a model's own coordinates) fills one
    # cone too, but its lines of sight cross a front and a back wall: not one depth image
    x = tls.xyz - tls.offset
    beside = x - x.min(axis=0) + [2.0, -np.ptp(x[:, 1]) / 2, -1.0]
    assert not is_camera_frame(PointCloud(beside))


def _foot_frame(seed, stair_type="straight", turn="left"):
    from scan2ifc.synth import simulate

    scan = simulate(mode="rgbd", camera="foot", frame="sensor", n_points=120_000, stair_type=stair_type, turn=turn,
                    seed=seed, variety=True)
    pose = np.asarray(scan.truth["scene"]["sensor_pose"])
    cloud = scan.cloud
    cloud = PointCloud(cloud.xyz, {k: v for k, v in cloud.attributes.items() if k != "label"}, cloud.offset)
    return cloud, pose[:3, :3].T @ np.array([0.0, 0.0, 1.0]), scan.stairs[0].flights[0]


def test_imu_levels_a_frame_of_known_tilt(tmp_path):
    from scan2ifc.io.imu import IMU_TO_CAMERA, read_imu
    from scan2ifc.stairs.level import imu_up, level_with_imu

    cloud, true_up, _ = _foot_frame(171)
    # the reading an IMU on the camera gives (x forward, y left, z up), 2 degrees off
    side = np.cross(true_up, [1.0, 0.0, 0.0])
    off = math.cos(math.radians(2.0)) * true_up + math.sin(math.radians(2.0)) * side / np.linalg.norm(side)
    acc = 980.0 * (IMU_TO_CAMERA.T @ off)
    p = tmp_path / "frame_imu.txt"
    p.write_text("Euler[0-2],Acc[0-2]\n0,0,0," + ",".join(f"{a:.4f}" for a in acc) + ",\n")
    reading = read_imu(p)
    up, axes = imu_up(cloud, reading)
    assert axes == "camera"
    assert math.degrees(math.acos(np.clip(up @ true_up, -1, 1))) == pytest.approx(2.0, abs=0.01)
    levelled, R = level_with_imu(cloud, reading)
    assert np.allclose(R @ up, [0.0, 0.0, 1.0], atol=1e-9)
    # as a prior, the floor and treads take the 2 degrees out
    _, R = level_with_imu(cloud, reading, refine=True)
    assert math.degrees(math.acos(np.clip((R @ true_up)[2], -1, 1))) < 0.5
    # turned a quarter about x, the frame is in neither convention: said so, not levelled at random
    quarter, _ = _tilt(cloud, (1.0, 0.0, 0.0), 90.0)
    with pytest.raises(ParameterError, match="cannot tell the cloud's axes"):
        imu_up(quarter, reading)


def test_frame_between_walls_is_measured_on_the_floor_not_a_side_wall():
    # at this flight's foot a side wall shows more points than the floor, and "auto" levels on it:
    # the extraction tries the next plane family and measures the flight there
    from scan2ifc.stairs.level import estimate_up

    cloud, true_up, flight = _foot_frame(103)
    assert abs(float(estimate_up(cloud, None, up_hint="auto") @ true_up)) < 0.1
    stairs = extract_stairs(cloud, None)
    assert len(stairs) == 1
    f = stairs[0].flights[0]
    assert f.riser_height.value == pytest.approx(flight.riser_height.value, abs=0.005)
    assert f.going.value == pytest.approx(flight.going.value, abs=0.005)
