"""Levelling: the up direction from the floors and treads, and extraction on a tilted scan."""

from __future__ import annotations

import math

import numpy as np
from helpers.stair_scenes import make_scene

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
