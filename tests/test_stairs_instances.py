"""Stair instances: DBSCAN over the stair-labelled points."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.stair_scenes import make_scene

from scan2ifc.constants import Label
from scan2ifc.stairs import extract_stairs, find_stair_instances, k_distance_eps
from scan2ifc.stairs.instances import regrow_instance
from scan2ifc.types import PointCloud


def _two_stairs():
    a, ta = make_scene("straight", risers=(6,), offset=(1000.0, 2000.0, 50.0), seed=1)
    b, tb = make_scene("quarter_turn", "right", risers=(5,), offset=(1006.0, 2003.0, 50.0), seed=2)
    rng = np.random.default_rng(3)
    # a few stray stair-labelled points (misclassified clutter) far from both
    stray = rng.normal([1003.0, 1996.0, 51.0], 0.02, (30, 3))
    xyz = np.vstack([a.xyz, b.xyz, stray])
    labels = np.r_[a.labels, b.labels, np.full(30, int(Label.STAIR))].astype(np.uint8)
    return PointCloud(xyz, {"label": labels}, offset=np.array([1000.0, 2000.0, 50.0])), (ta, tb), len(a)


@pytest.mark.parametrize("backend", ["open3d", "sklearn"])
def test_each_staircase_is_its_own_instance(backend):
    pytest.importorskip(backend if backend == "sklearn" else "open3d")
    cloud, _, n_a = _two_stairs()
    inst = find_stair_instances(cloud, backend=backend)
    assert len(inst) == 2
    stair_pts = np.isin(cloud.labels, [int(Label.STAIR), int(Label.RAILING)])
    first_a = np.flatnonzero(stair_pts[:n_a])
    # each instance holds one stair's points only; the stray cluster is dropped
    owner = [set(np.where(i < n_a, 0, 1)) for i in inst]
    assert sorted(len(o) for o in owner) == [1, 1]
    assert sum(len(i) for i in inst) == stair_pts.sum() - 30
    assert any(np.array_equal(i, first_a) for i in inst)


def test_auto_eps_from_the_k_distance_curve():
    cloud, _, _ = _two_stairs()
    eps = k_distance_eps(cloud.xyz[cloud.labels == int(Label.STAIR)], k=4)
    assert 0.0 < eps < 0.13
    assert len(find_stair_instances(cloud, auto_eps=True)) == 2


def test_two_stairs_are_both_measured():
    cloud, truths, _ = _two_stairs()
    found = extract_stairs(cloud)
    assert sorted(s.stair_type for s in found) == sorted(t.stair_type for t in truths)
    for s in found:
        t = min(truths, key=lambda t: np.linalg.norm(np.subtract(t.flights[0].start, s.flights[0].start)))
        assert [f.risers for f in s.flights] == [f.risers for f in t.flights]


def test_no_stair_points_no_instance():
    cloud = PointCloud(np.zeros((10, 3)), {"label": np.full(10, int(Label.FLOOR), np.uint8)})
    assert find_stair_instances(cloud) == []


def test_regrow_takes_back_the_tread_rims_called_wall_and_not_the_wall():
    # a wall 1 cm beside the flight; the classifier called the treads' last
    # 5 cm along it wall. Regrown, the rims are stair again and the wall stays wall
    cloud, truth = make_scene("straight", risers=(8,), rotation_deg=30, railing=False, seed=4)
    f = truth.flights[0]
    d = np.array(f.direction)
    n = np.array([-d[1], d[0]])
    rng = np.random.default_rng(4)
    k = 40000
    s_w, z_w = rng.uniform(-1.0, 3.0, k), rng.uniform(0.0, 2.5, k)
    wall_xy = np.array(f.start[:2]) + s_w[:, None] * d + (0.51 + rng.normal(0, 0.002, k))[:, None] * n
    wall = np.column_stack([wall_xy, f.start[2] + z_w])
    xyz = np.vstack([cloud.xyz, wall])
    labels = np.r_[cloud.labels, np.full(k, int(Label.WALL))].astype(np.uint8)
    t = (xyz[:, :2] - np.array(f.start[:2])) @ n
    rel_z = xyz[:, 2] - f.start[2]
    on_tread = np.abs(rel_z / 0.17 - np.round(rel_z / 0.17)) * 0.17 < 0.008
    rim = (labels == int(Label.STAIR)) & (t > 0.45) & on_tread
    labels[rim] = int(Label.WALL)
    cloud = PointCloud(xyz, {"label": labels}, offset=cloud.offset)
    inst = find_stair_instances(cloud)
    assert len(inst) == 1
    back = regrow_instance(cloud, labels, inst[0])
    is_wall = np.r_[np.zeros(len(xyz) - k, bool), np.ones(k, bool)]
    assert not is_wall[back].any()
    # (the tread tops: not the foot of the riser face over each tread, nor the
    # last centimetre by the wall, which have something standing over them)
    sv = (xyz[:, :2] - np.array(f.start[:2])) @ d
    top = rim & (np.abs(sv / 0.28 - np.round(sv / 0.28)) * 0.28 > 0.02) & (t < 0.49)
    assert np.isin(np.flatnonzero(top), back).mean() > 0.9
    # and the flight is as wide as it was built
    found = extract_stairs(cloud, regrow=True)
    assert len(found) == 1 and found[0].flights[0].risers == 8
    assert abs(found[0].flights[0].width.value - 1.0) < 0.01
