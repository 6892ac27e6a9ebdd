"""The scene families that reproduce scans we did not make: rough surveys (stray returns,
people, a data gap, stations near the stair), more stair styles, depth frames from a
flight's foot and 2.5D elevation maps. Each ingredient is checked against its known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scan2ifc.constants import Label
from scan2ifc.synth import build_scene, scan_mesh, simulate
from scan2ifc.synth._mesh import MeshBuilder
from scan2ifc.synth.rough import RoughSettings, tread_point
from scan2ifc.synth.scanner import GapBox, Mover

QUIET = dict(people=0, gap=False, outliers=0.0, mixed_pixels=0.0)


def _rough(seed=3, n=40_000, stair_type="straight", **kw):
    settings = dict(QUIET)
    settings.update(kw)
    return simulate(stair_type, seed=seed, n_points=n, mode="rough", rough=settings)


def _flight_frame(f, xyz):
    d = np.asarray(f.direction, float)
    left = np.array([-d[1], d[0]])
    rel = xyz[:, :2] - np.asarray(f.start[:2])
    return rel @ d, rel @ left


def test_rough_outlier_share_is_what_was_asked():
    for share in (0.05, 0.10):
        scan = _rough(outliers=share)
        stray = scan.triangle == -1
        assert abs(stray.mean() - share) < 0.012
        assert np.all(scan.cloud.attributes["label"][stray] == Label.UNCLASSIFIED)
    # default: drawn in 5-10 %
    out = simulate("straight", seed=4, n_points=20_000, mode="rough").truth["scene"]["rough"]["outliers"]
    assert 0.05 <= out <= 0.10


def test_rough_stations_are_near_the_stair():
    for seed in (1, 2, 3):
        scan = simulate("half_turn", seed=seed, n_points=20_000, mode="rough", rough=QUIET)
        st = np.asarray(scan.truth["scene"]["stations"])
        assert 1 <= len(st) <= 2
        ends = np.array([p for f in scan.stairs[0].flights for p in (f.start, f.end)])
        for p in st:
            assert np.min(np.linalg.norm(ends[:, :2] - p[:2], axis=1)) < 3.5
    one = simulate("half_turn", seed=1, n_points=20_000, mode="rough", rough=dict(QUIET, stations=1))
    assert len(one.truth["scene"]["stations"]) == 1


def test_rough_people_stand_on_treads_and_carry_label_0():
    calm = _rough(seed=5)
    busy = _rough(seed=5, people=4, walkers=2)
    lab_c = calm.cloud.attributes["label"]
    lab = busy.cloud.attributes["label"]
    assert np.count_nonzero(lab_c == Label.UNCLASSIFIED) == 0
    person = lab == Label.UNCLASSIFIED
    assert person.sum() > 100
    assert np.all(busy.cloud.attributes["instance"][person] == 0)
    people = busy.truth["scene"]["rough"]["people"]
    assert len(people) == 4 and sum(p["walking"] for p in people) == 2
    # every person point lies within a body's reach of a place a person was put
    feet = np.array([q for p in people for q in p["path"]])
    xyz = busy.cloud.xyz[person]
    near = np.min(np.linalg.norm(xyz[:, None, :2] - feet[None, :, :2], axis=2), axis=1)
    assert np.all(near < 0.45)
    f = busy.stairs[0].flights[0]
    a, c = _flight_frame(f, feet)
    assert np.all((a > 0) & (a < sum(f.goings)) & (np.abs(c) < f.width.value / 2))
    # feet on tread surfaces: each foot height is a tread top
    tops = f.start[2] + np.cumsum(f.riser_heights)
    assert np.all(np.min(np.abs(feet[:, 2, None] - tops[None]), axis=1) < 1e-6)


def _floor_and_post():
    mb = MeshBuilder()
    mb.box((-10, -10, -0.1), (10, 10, 0.0), Label.FLOOR)
    v, t, lab, ins, _ = mb.arrays()
    body = MeshBuilder()
    body.box((2.8, -0.3, 0.0), (3.2, 0.3, 1.8), Label.UNCLASSIFIED)
    bv, bt, *_ = body.arrays()
    return v, t, lab, ins, bv, bt


def test_a_mover_is_seen_only_during_its_azimuth_interval():
    v, t, lab, ins, bv, bt = _floor_and_post()
    st = np.array([[0.0, 0.0, 1.5]])
    # the body spans azimuths of about -0.1 to +0.1 rad; the person is there from az 0 on only
    m = Mover(station=0, az0=0.0, az1=1.0, poses=((bv, bt),), label=int(Label.UNCLASSIFIED))
    cloud = scan_mesh(v, t, lab, ins, st, n_points=None, angular_step=math.radians(0.3), noise=0.0,
                      mixed_pixels=0.0, outliers=0.0, registration_error=0.0, movers=[m], origin=np.zeros(3))
    body = cloud.attributes["label"] == Label.UNCLASSIFIED
    assert body.sum() > 50
    az = np.arctan2(cloud.xyz[body, 1], cloud.xyz[body, 0])
    assert np.all(az >= -1e-3)
    assert np.all(cloud.attributes["triangle"][body] == -1)
    # a walker: two poses, the first half of the interval sees the first one only
    body2 = MeshBuilder()
    body2.box((2.8, 1.2, 0.0), (3.2, 1.8, 1.8), Label.UNCLASSIFIED)
    b2v, b2t, *_ = body2.arrays()
    w = Mover(station=0, az0=-0.2, az1=0.8, poses=((bv, bt), (b2v, b2t)))
    cloud = scan_mesh(v, t, lab, ins, st, n_points=None, angular_step=math.radians(0.3), noise=0.0,
                      mixed_pixels=0.0, outliers=0.0, registration_error=0.0, movers=[w], origin=np.zeros(3))
    body = cloud.attributes["label"] == Label.UNCLASSIFIED
    y = cloud.xyz[body, 1]
    assert np.any(y < 0.35) and np.any(y > 1.15)  # seen at both places along its path


def test_rough_gap_box_holds_no_points():
    open_ = _rough(seed=6, n=60_000)
    gapped = _rough(seed=6, n=60_000, gap=True)
    g = gapped.truth["scene"]["rough"]["gap"]
    box = GapBox(tuple(g["center"]), tuple(tuple(a) for a in g["axes"]), tuple(g["half"]))
    assert box.contains(open_.cloud.xyz).sum() > 30  # the box covers scanned stair
    assert box.contains(gapped.cloud.xyz).sum() == 0
    # it runs across the flight: its width covers the flight's
    f = gapped.stairs[0].flights[g["flight"]]
    assert g["half"][1] * 2 >= f.width.value


def test_rough_mixed_pixels_follow_the_setting():
    clean = _rough(seed=7)
    mixed = _rough(seed=7, mixed_pixels=1.0)

    # mixed pixels put points between surfaces: the share of stair points off the tread/riser grid grows
    def share_between(scan):
        f = scan.stairs[0].flights[0]
        lab = scan.cloud.attributes["label"]
        xyz = scan.cloud.xyz[lab == Label.STAIR]
        a, c = _flight_frame(f, xyz)
        ok = (a > 0.05) & (a < sum(f.goings) - 0.05) & (np.abs(c) < f.width.value / 2 - 0.05)
        tops = f.start[2] + np.cumsum(f.riser_heights)
        gs = np.concatenate([[0.0], np.cumsum(f.goings)])
        i = np.clip(np.searchsorted(gs, a[ok]) - 1, 0, len(tops) - 1)
        dz = np.abs(xyz[ok, 2] - tops[i])
        da = np.minimum(np.abs(a[ok] - gs[i]), np.abs(a[ok] - gs[np.minimum(i + 1, len(gs) - 1)]))
        return float(np.mean((dz > 0.02) & (da > 0.02)))

    assert share_between(mixed) > share_between(clean) + 0.003


def test_rough_is_deterministic():
    a = simulate("quarter_turn", seed=9, n_points=15_000, mode="rough")
    b = simulate("quarter_turn", seed=9, n_points=15_000, mode="rough")
    assert np.array_equal(a.cloud.xyz, b.cloud.xyz)
    assert a.truth["scene"]["rough"] == b.truth["scene"]["rough"]


def test_rough_settings_only_with_rough_mode():
    from scan2ifc.errors import Scan2IfcError

    with pytest.raises(Scan2IfcError):
        simulate("straight", seed=1, n_points=5_000, mode="tls", rough=RoughSettings())


def test_elevation_map_one_point_per_cell_and_no_riser_faces():
    cell = 0.02
    scan = simulate("straight", seed=3, mode="elevation", noise=0.001)
    xyz = scan.cloud.xyz - scan.cloud.offset
    ij = np.floor(xyz[:, :2] / cell + 1e-6).astype(np.int64)
    assert len(np.unique(ij, axis=0)) == len(xyz)  # one height per cell
    centre = (ij + 0.5) * cell
    assert np.allclose(centre, xyz[:, :2], atol=1e-6)
    # every point on a flight's walking area sits on a tread top (or the floor / arrival), never on a riser face
    f = scan.stairs[0].flights[0]
    a, c = _flight_frame(f, scan.cloud.xyz)
    on = (np.abs(c) < f.width.value / 2 - 0.1) & (a > -0.3) & (a < sum(f.goings) + 0.2)
    levels = np.concatenate([[f.start[2]], f.start[2] + np.cumsum(f.riser_heights)])
    dz = np.min(np.abs(scan.cloud.xyz[on, 2, None] - levels[None]), axis=1)
    assert on.sum() > 500
    assert np.all(dz < 0.006)
    # every tread is in the map
    lab = scan.cloud.attributes["label"]
    for i in range(len(f.goings)):
        p = tread_point(f, i)
        d = np.linalg.norm(scan.cloud.xyz[:, :2] - p[:2], axis=1)
        near = (d < 0.05) & (lab == Label.STAIR)
        assert near.any() and abs(np.median(scan.cloud.xyz[near, 2]) - p[2]) < 0.005
    assert not np.any(lab == Label.CEILING)


def test_foot_frame_is_in_optical_axes_and_sees_the_first_tread():
    for seed in (2, 5):
        scan = simulate("straight", seed=seed, n_points=40_000, mode="rgbd", camera="foot", frame="sensor")
        pose = np.asarray(scan.truth["scene"]["sensor_pose"])
        xyz = scan.cloud.xyz
        assert np.all(xyz[:, 2] > 0.4)  # z forward, in front of the camera
        f = scan.stairs[0].flights[0]
        # the camera stands before the foot, looking up the flight
        cam = pose[:3, 3]
        a_cam, _ = _flight_frame(f, cam[None])
        assert a_cam[0] < 0
        fwd = pose[:3, 2]
        assert np.dot(fwd[:2], f.direction) > 0.5 and fwd[2] > -0.9
        world = xyz @ pose[:3, :3].T + pose[:3, 3]
        lab = scan.cloud.attributes["label"]
        p = tread_point(f, 0)
        a, _ = _flight_frame(f, world)
        first = (lab == Label.STAIR) & (a > 0) & (a < f.goings[0]) & (np.abs(world[:, 2] - p[2]) < 0.02)
        assert first.sum() > 30
        # far treads are sampled more sparsely than near ones
        last = len(f.goings) - 1
        far = (lab == Label.STAIR) & (a > sum(f.goings[:last])) & (a < sum(f.goings))
        assert far.sum() < first.sum()


def test_variety_draws_wall_gaps_styles_and_keeps_defaults():
    gaps, materials, rails = [], set(), set()
    for seed in range(12):
        s = build_scene("quarter_turn", seed=seed, variety=True, offset=(0, 0, 0), rotation=0.0)
        d = s.info["designs"][0]
        open_key = ("-y" if d["turn"] == "left" else "+y") if d["open_side"] else None
        gaps += [v for k, v in d["wall_gaps"].items() if k != open_key]
        materials.add(d["material"])
        rails.add(d["wall_handrail"])
        assert d["open_risers"] == (d["material"] in ("steel", "wood"))
    gaps = np.array(gaps)
    assert np.any(gaps == 0.0) and np.all((gaps == 0.0) | ((gaps >= 0.02) & (gaps <= 0.08)))
    assert {"concrete", "steel"} <= materials and rails == {True, False}
    plain = build_scene("quarter_turn", seed=3, offset=(0, 0, 0), rotation=0.0)
    assert plain.info["designs"][0]["material"] is None and "wall_gaps" not in plain.info["designs"][0]


def test_a_flight_against_its_wall_has_no_gap():
    # find a scene whose first flight's -y side (its right side, walking up +x) stands against the wall
    for seed in range(40):
        s = build_scene("quarter_turn", turn="left", seed=seed, variety=True, offset=(0, 0, 0), rotation=0.0)
        if s.info["designs"][0]["wall_gaps"]["-y"] == 0.0:
            break
    else:
        pytest.fail("no scene drawn with a flight against its wall")
    f = s.stairs[0].flights[0]
    wall = s.triangle_label == Label.WALL
    # the wall face nearest the flight's right edge, at tread height
    edge_y = f.start[1] - f.width.value / 2
    mid_x = f.start[0] + 0.5 * sum(f.goings)
    tri = s.vertices[s.triangles[wall]]
    ys = tri[..., 1]
    spans_x = (tri[..., 0].min(1) <= mid_x) & (tri[..., 0].max(1) >= mid_x)
    flat_y = np.ptp(ys, axis=1) < 1e-9
    cand = ys[spans_x & flat_y, 0]
    cand = cand[cand <= edge_y + 1e-6]
    assert len(cand) and abs(cand.max() - edge_y) < 1e-6


def test_variety_opens_the_first_flights_outer_side_with_a_railing():
    for seed in range(40):
        s = build_scene("quarter_turn", turn="left", seed=seed, variety=True, offset=(0, 0, 0), rotation=0.0)
        if s.info["designs"][0]["open_side"]:
            break
    else:
        pytest.fail("no open side drawn")
    d = s.info["designs"][0]
    assert 0.4 <= d["wall_gaps"]["-y"] <= 1.2
    f = s.stairs[0].flights[0]
    edge_y = f.start[1] - f.width.value / 2
    tri = s.vertices[s.triangles]
    cy = tri[..., 1].mean(1)
    cx = tri[..., 0].mean(1)
    along = (cx > f.start[0] + 0.3) & (cx < f.start[0] + sum(f.goings) - 0.3)
    rail = (s.triangle_label == Label.RAILING) & along & (np.abs(cy - (edge_y + 0.05)) < 0.06)
    assert rail.any()  # a railing along the open side
    wall = (s.triangle_label == Label.WALL) & along & (cy < edge_y) & (cy > edge_y - 0.35)
    assert not wall.any()  # and no wall within 35 cm of it


def test_building_stations_stand_free_never_inside_walls():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import ifc_buildings as ib

    mb = MeshBuilder()
    mb.box((0, 0, -0.2), (10, 10, 0.0), Label.FLOOR)
    mb.box((4.85, 0, 0.0), (5.15, 10, 3.0), Label.WALL)  # a wall across the room
    mb.box((1, 1, 0.7), (2, 2, 0.75), Label.FURNITURE)  # a table top
    for lo, hi in (((0, 0, 0), (0.2, 10, 3)), ((9.8, 0, 0), (10, 10, 3)), ((0, 0, 0), (10, 0.2, 3)),
                   ((0, 9.8, 0), (10, 10, 3))):
        mb.box(lo, hi, Label.WALL)  # the room's own walls
    mb.box((0, 0, 3.0), (10, 10, 3.2), Label.CEILING)
    v, t, lab, ins, _ = mb.arrays()
    b = ib.Building("box", v, t, lab, ins, ())
    rays = ib._Rays(v, t, np.zeros(3))
    gx, gy = np.meshgrid(np.arange(0.05, 10, 0.1), np.arange(0.05, 10, 0.1))
    floor = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.005)])
    st = ib.free_stations(b, floor, rays)
    assert len(st) > 1000
    assert np.all(np.abs(st[:, 2] - 1.505) < 1e-9)
    assert not np.any((st[:, 0] > 4.85 - 0.35) & (st[:, 0] < 5.15 + 0.35))  # not in or against the wall
    assert not np.any((st[:, 0] > 1) & (st[:, 0] < 2) & (st[:, 1] > 1) & (st[:, 1] < 2))  # not over the table
    assert not np.any((st[:, :2] < 0.54).any(axis=1) | (st[:, :2] > 9.46).any(axis=1))  # clear of the room's walls
