"""Stair parameter extraction against the analytic scenes of tests/helpers/stair_scenes.py."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from helpers.stair_scenes import make_scene

from scan2ifc.constants import Label
from scan2ifc.errors import ExtractionError
from scan2ifc.stairs import classify_stair, extract_stair, extract_stairs, ifc_stair_type
from scan2ifc.stairs.measure import ExtractionSettings
from scan2ifc.types import PointCloud, stair_parameters_from_dict, to_dict


def _check_flights(found, truth, riser_tol=0.001, going_tol=0.002, width_tol=0.006, pos_tol=0.006):
    assert len(found.flights) == len(truth.flights)
    for f, t in zip(found.flights, truth.flights):
        assert f.risers == t.risers
        assert f.treads == t.risers - 1 == len(f.goings)
        assert len(f.riser_heights) == f.risers
        assert np.mean(np.abs(np.subtract(f.riser_heights, t.riser_heights))) < riser_tol
        assert np.mean(np.abs(np.subtract(f.goings, t.goings))) < going_tol
        assert abs(f.width.value - t.width.value) < width_tol
        cos = float(np.dot(f.direction, t.direction))
        assert math.degrees(math.acos(min(1.0, cos))) < 0.5
        assert np.linalg.norm(np.subtract(f.start, t.start)) < pos_tol
        assert np.linalg.norm(np.subtract(f.end, t.end)) < pos_tol
        # the flight convention: |end - start| in plan is the run, dz the rise
        assert math.isclose(math.dist(f.start[:2], f.end[:2]), sum(f.goings), abs_tol=1e-6)
        assert math.isclose(f.end[2] - f.start[2], sum(f.riser_heights), abs_tol=1e-6)
        for m in (f.riser_height, f.going, f.width):
            assert m.uncertainty > 0 and m.support > 0


@pytest.mark.parametrize(
    "stair_type, turn, rotation",
    [
        ("straight", "left", 27.0),
        ("two_straight", "right", -110.0),
        ("quarter_turn", "left", 63.0),
        ("quarter_turn", "right", 200.0),
        ("half_turn", "left", 0.0),
        ("half_turn", "right", 145.0),
        ("two_quarter_turn", "left", -35.0),
        ("three_quarter_turn", "right", 81.0),
    ],
)
def test_every_stair_type_is_measured_step_by_step(stair_type, turn, rotation):
    cloud, truth = make_scene(stair_type, turn, risers=(7,), rotation_deg=rotation, seed=3)
    found = extract_stairs(cloud)
    assert len(found) == 1
    s = found[0]
    assert s.method == "planes"
    assert s.stair_type == truth.stair_type
    assert s.turn == truth.turn
    _check_flights(s, truth)
    assert abs(s.bottom_elevation.value - truth.bottom_elevation.value) < 0.002
    assert abs(s.top_elevation.value - truth.top_elevation.value) < 0.002
    assert len(s.landings) == len(truth.landings)
    for a, b in zip(s.landings, truth.landings):
        assert abs(a.elevation.value - b.elevation.value) < 0.002
        assert (a.flight_below, a.flight_above) == (b.flight_below, b.flight_above)
        # counter-clockwise outline close to the true rectangle
        xy = np.array(a.outline)
        area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
        assert area > 0
        for corner in b.outline:
            assert np.min(np.linalg.norm(xy - corner, axis=1)) < 0.03
    assert s.handrail_height is not None and abs(s.handrail_height.value - 0.9) < 0.03
    # strict JSON round trip
    again = stair_parameters_from_dict(json.loads(json.dumps(to_dict(s))))
    assert again.flights[0].riser_heights == s.flights[0].riser_heights
    assert again.landings == s.landings


def test_occluded_treads_are_inferred_from_the_elevation_gap():
    cloud, truth = make_scene("straight", risers=(10,), occlude=[(0, 3), (0, 4)], rotation_deg=-60, seed=4)
    s = extract_stairs(cloud)[0]
    _check_flights(s, truth)


def test_nosings_do_not_move_the_risers():
    cloud, truth = make_scene("quarter_turn", "right", risers=(6,), nosing=0.03, rotation_deg=15, seed=5)
    s = extract_stairs(cloud)[0]
    _check_flights(s, truth)


def test_a_box_on_a_step_is_not_a_step():
    cloud, truth = make_scene("straight", risers=(9,), clutter=True, rotation_deg=40, seed=6)
    s = extract_stairs(cloud)[0]
    _check_flights(s, truth)


def test_stair_seen_only_from_above_has_no_riser_faces():
    cloud, truth = make_scene("straight", risers=(8,), risers_visible=False, rotation_deg=12, seed=7)
    s = extract_stairs(cloud)[0]
    # tread edges instead of riser faces: a little less exact
    _check_flights(s, truth, going_tol=0.01, pos_tol=0.02)


def test_scene_without_stair_gives_an_empty_list():
    rng = np.random.default_rng(0)
    floor = np.column_stack([rng.uniform(0, 5, 20000), rng.uniform(0, 4, 20000), rng.normal(0, 0.002, 20000)])
    wall = np.column_stack([rng.uniform(0, 5, 5000), np.full(5000, 4.0), rng.uniform(0, 2.5, 5000)])
    xyz = np.vstack([floor, wall]) + [4e5, 6e5, 10.0]
    labels = np.r_[np.full(20000, int(Label.FLOOR)), np.full(5000, int(Label.WALL))].astype(np.uint8)
    cloud = PointCloud(xyz, {"label": labels}, offset=np.array([4e5, 6e5, 10.0]))
    assert extract_stairs(cloud) == []
    assert extract_stairs(cloud, method="thesis") == []


def test_extract_stair_raises_when_the_points_hold_no_steps():
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(0, 2, 5000), rng.uniform(0, 1, 5000), rng.normal(0, 0.002, 5000)])
    cloud = PointCloud(xyz, {"label": np.full(5000, int(Label.STAIR), np.uint8)})
    with pytest.raises(ExtractionError):
        extract_stair(cloud, cloud.labels)


def test_unlabelled_cloud_finds_the_tread_chain():
    cloud, truth = make_scene("straight", risers=(8,), railing=False, rotation_deg=33, seed=8)
    bare = PointCloud(cloud.xyz, {}, cloud.offset)
    found = extract_stairs(bare, None)
    assert len(found) == 1
    f, t = found[0].flights[0], truth.flights[0]
    assert f.risers == t.risers
    assert np.max(np.abs(np.subtract(f.riser_heights, t.riser_heights))) < 0.003
    assert np.max(np.abs(np.subtract(f.goings, t.goings))) < 0.005


def test_thesis_baseline_runs_side_by_side():
    cloud, truth = make_scene("straight", risers=(8,), rotation_deg=0.0, seed=9)
    s = extract_stairs(cloud, method="thesis")[0]
    assert s.method == "thesis"
    assert s.stair_type == "STRAIGHT_RUN_STAIR"
    f = s.flights[0]
    # axis-aligned, dense, one flight: the thesis's formulas hold here
    assert f.risers == 8
    assert abs(f.riser_height.value - truth.flights[0].riser_height.value) < 0.002
    assert abs(f.going.value - truth.flights[0].going.value) < 0.005
    assert abs(f.width.value - truth.flights[0].width.value) < 0.02
    assert abs(np.dot(f.direction, truth.flights[0].direction) - 1.0) < 1e-9


def _fl(d, start=(0, 0, 0), end=(1, 0, 1)):
    from scan2ifc.types import Flight, Measured

    return Flight(2, 1, (0.17, 0.17), (0.28,), Measured(0.17), Measured(0.28), Measured(1.0), d, start, end)


def test_ifc_stair_types_from_flight_directions():
    fl = _fl

    e, n, w, s = (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)
    assert ifc_stair_type([fl(e)]) == ("STRAIGHT_RUN_STAIR", "none")
    assert ifc_stair_type([fl(e), fl(e)]) == ("TWO_STRAIGHT_RUN_STAIR", "none")
    assert ifc_stair_type([fl(e), fl(n)]) == ("QUARTER_TURN_STAIR", "left")
    assert ifc_stair_type([fl(e), fl(s)]) == ("QUARTER_TURN_STAIR", "right")
    assert ifc_stair_type([fl(e), fl(n), fl(w)]) == ("TWO_QUARTER_TURN_STAIR", "left")
    assert ifc_stair_type([fl(e), fl(s), fl(w), fl(n)]) == ("THREE_QUARTER_TURN_STAIR", "right")
    # a half turn's sense comes from where the next flight lies
    up = fl(e, (0, 0, 0), (2, 0, 1))
    assert ifc_stair_type([up, fl(w, (2, 1.2, 1), (0, 1.2, 2))]) == ("HALF_TURN_STAIR", "left")
    assert ifc_stair_type([up, fl(w, (2, -1.2, 1), (0, -1.2, 2))]) == ("HALF_TURN_STAIR", "right")


def test_classify_stair_is_a_deprecated_name_of_ifc_stair_type():
    flights = [_fl((1.0, 0.0)), _fl((0.0, -1.0))]
    with pytest.warns(DeprecationWarning, match="ifc_stair_type"):
        assert classify_stair(flights) == ifc_stair_type(flights) == ("QUARTER_TURN_STAIR", "right")


def test_the_settings_are_the_keyword_arguments_of_both_entry_points():
    import inspect

    fields = {f.name: f.default for f in dataclasses.fields(ExtractionSettings)}
    for func in (extract_stairs, extract_stair):
        params = inspect.signature(func).parameters
        assert {k: params[k].default for k in fields} == fields
        assert all(params[k].kind is inspect.Parameter.KEYWORD_ONLY for k in fields)
    cloud, _ = make_scene("straight", risers=(5,))
    with pytest.raises(TypeError, match="extract_stairs.*min_rizer"):
        extract_stairs(cloud, min_rizer=0.1)
    # a setting changes what is measured: a higher least riser than the scene's finds no stair
    assert extract_stairs(cloud, min_riser=0.2, max_riser=0.3) == []


def _with_blob(cloud, blob_xyz, label=Label.STAIR):
    """The cloud plus points that a classifier took for ``label``."""
    labels = np.r_[cloud.labels, np.full(len(blob_xyz), int(label), np.uint8)]
    return PointCloud(np.vstack([cloud.xyz, blob_xyz]), {"label": labels}, cloud.offset)


def _box_tops(rng, corner, size, levels, step, density=4000.0):
    """Horizontal tops (boxes of growing height side by side) at ``levels`` above
    ``corner``, each ``step`` metres further along x."""
    out = []
    for k, z in enumerate(levels):
        n = int(size[0] * size[1] * density)
        out.append(np.column_stack([corner[0] + k * step + rng.uniform(0, size[0], n), corner[1] + rng.uniform(0, size[1], n),
                                    corner[2] + z + rng.normal(0, 0.002, n)]))
    return np.vstack(out)


def test_boxes_taken_for_stair_are_not_a_staircase():
    # a classifier's typical mistake: boxes stacked beside the flight come out
    # as stair points; their tops rise like steps, but too few and too tall
    cloud, truth = make_scene("straight", risers=(9,), rotation_deg=20, seed=11)
    rng = np.random.default_rng(11)
    corner = np.array(truth.flights[0].start) + [-3.0, 2.5, 0.0]
    noisy = _with_blob(cloud, _box_tops(rng, corner, (0.4, 0.8), (0.38, 0.76), step=0.4))
    found = extract_stairs(noisy)
    assert len(found) == 1
    _check_flights(found[0], truth)


def test_clutter_rising_on_from_the_top_storey_is_cut_off():
    # boxes taken for stair stand in a row on the storey floor the flight
    # arrives at, right at its top, and rise on like steps (12 cm up, 12 cm
    # deep each): the chain runs on through them and is no plausible stair as
    # a whole, but the part up to the storey level is the staircase
    cloud, truth = make_scene("straight", risers=(9,), rotation_deg=0, seed=15)
    rng = np.random.default_rng(15)
    f = truth.flights[0]
    assert np.allclose(f.direction, (1.0, 0.0))
    corner = np.array(f.end) + [0.04, -0.4, 0.0]
    noisy = _with_blob(cloud, _box_tops(rng, corner, (0.12, 0.8), (0.1, 0.22, 0.34, 0.46), step=0.12))
    found = extract_stairs(noisy)
    assert len(found) == 1
    assert [fl.risers for fl in found[0].flights] == [9]
    _check_flights(found[0], truth)


def test_two_steps_are_no_staircase_unless_asked():
    cloud, truth = make_scene("straight", risers=(2,), rotation_deg=5, seed=12)
    assert extract_stairs(cloud) == []
    found = extract_stairs(cloud, min_risers=2)
    assert len(found) == 1 and found[0].flights[0].risers == 2


def test_stair_points_the_classifier_missed():
    # a tenth of the stair points scattered, and half a tread in one piece, labelled wall
    cloud, truth = make_scene("quarter_turn", "left", risers=(7,), rotation_deg=-25, seed=13)
    rng = np.random.default_rng(13)
    labels = cloud.labels.copy()
    stair = np.flatnonzero(labels == int(Label.STAIR))
    labels[rng.choice(stair, len(stair) // 10, replace=False)] = int(Label.WALL)
    f = truth.flights[0]
    d = np.array(f.direction)
    s = (cloud.xyz[:, :2] - f.start[:2]) @ d
    t = (cloud.xyz[:, :2] - f.start[:2]) @ np.array([-d[1], d[0]])
    on_tread_3 = (s > 2 * 0.28) & (s < 3 * 0.28) & (t > 0) & (np.abs(cloud.xyz[:, 2] - f.start[2] - 3 * 0.17) < 0.01)
    labels[on_tread_3] = int(Label.WALL)
    found = extract_stairs(cloud.with_attributes(label=labels))
    assert len(found) == 1
    _check_flights(found[0], truth, riser_tol=0.002, going_tol=0.004, width_tol=0.01, pos_tol=0.01)


def test_sparse_scan_is_still_measured_step_by_step():
    cloud, truth = make_scene("half_turn", "right", risers=(8,), density=400.0, noise=0.003, rotation_deg=70, seed=14)
    found = extract_stairs(cloud)
    assert len(found) == 1
    _check_flights(found[0], truth, riser_tol=0.002, going_tol=0.005, width_tol=0.01, pos_tol=0.015)


def test_labels_wrong_near_the_landing_and_the_walls():
    # a classifier's mistakes where the stair meets the building: half the
    # landing and a scrap of a tread called floor, the treads' rims along the
    # walls called wall, and the ceiling under the slab the stair arrives at
    # (seen from below, a few centimetres under the top tread) called floor
    cloud, truth = make_scene("half_turn", "left", risers=(8,), rotation_deg=35, seed=21)
    rng = np.random.default_rng(21)
    labels = cloud.labels.copy()
    xyz = cloud.xyz
    h, g, w = 0.17, 0.28, 1.0

    def frame(f):
        d = np.array(f.direction)
        rel = xyz[:, :2] - np.array(f.start[:2])
        return rel @ d, rel @ np.array([-d[1], d[0]]), xyz[:, 2] - f.start[2]

    f0, f1 = truth.flights
    s, t, z = frame(f0)
    run = 7 * g
    stair = labels == int(Label.STAIR)
    on_landing = stair & (np.abs(z - 8 * h) < 0.01) & (s > run - 0.01)
    labels[on_landing & (s > run + 0.5 * w)] = int(Label.FLOOR)
    labels[stair & (np.abs(t + 0.5 * w) < 0.04) & (z < 8 * h - 0.01)] = int(Label.WALL)
    s, t, z = frame(f1)
    labels[stair & (np.abs(z - 4 * h) < 0.01) & (np.abs(s - 3.5 * g) < 0.06) & (np.abs(t) < 0.06)] = int(Label.FLOOR)
    labels[stair & (np.abs(t + 0.5 * w) < 0.04) & (z > 0.01)] = int(Label.WALL)
    ceiling = _rect_points(rng, f1, (run + 0.02, run + 1.5), (-0.5 * w - 0.6, 0.5 * w + 0.6), 8 * h - 0.22)
    cloud = PointCloud(np.vstack([xyz, ceiling]), {"label": np.r_[labels, np.full(len(ceiling), int(Label.FLOOR))].astype(np.uint8)},
                       offset=cloud.offset)
    for regrow in (False, True):
        found = extract_stairs(cloud, regrow=regrow)
        assert len(found) == 1
        assert found[0].stair_type == truth.stair_type
        # (the rims called wall narrow the flight, and shift its centre line,
        # unless they are regrown)
        _check_flights(found[0], truth, riser_tol=0.002, going_tol=0.004, width_tol=0.03 if regrow else 0.06,
                       pos_tol=0.01 if regrow else 0.03)


def _rect_points(rng, flight, s_range, t_range, dz, density=2500.0):
    """Points on a level rectangle in a flight's (run, across) frame, ``dz`` above its start."""
    d = np.array(flight.direction)
    n = np.array([-d[1], d[0]])
    area = (s_range[1] - s_range[0]) * (t_range[1] - t_range[0])
    k = int(area * density)
    st = np.column_stack([rng.uniform(*s_range, k), rng.uniform(*t_range, k)])
    xy = np.array(flight.start[:2]) + st[:, :1] * d + st[:, 1:] * n
    return np.column_stack([xy, np.full(k, flight.start[2] + dz) + rng.normal(0, 0.002, k)])


def _flight_frame(xyz, flight):
    """Run, across and height of points in a flight's frame, from its start."""
    d = np.array(flight.direction)
    rel = xyz[:, :2] - np.array(flight.start[:2])
    return rel @ d, rel @ np.array([-d[1], d[0]]), xyz[:, 2] - flight.start[2]


def _with_points(cloud, keep, *parts):
    """The cloud's points where ``keep``, plus (xyz, label) parts."""
    xyz = np.vstack([cloud.xyz[keep]] + [p for p, _ in parts])
    labels = np.concatenate([cloud.labels[keep]] + [np.full(len(p), int(lab)) for p, lab in parts]).astype(np.uint8)
    return PointCloud(xyz, {"label": labels}, offset=cloud.offset)


def test_soffit_under_the_last_tread_and_the_slab_is_no_landing():
    # open risers: the last tread's plate has its underside at the level of the
    # soffit under the slab the flight arrives at, so the two read as one big
    # downward face a riser's fraction under the top. Neither the tread nor the
    # (partly seen) slab above covers most of it alone; together they do
    cloud, truth = make_scene("half_turn", "left", risers=(8,), rotation_deg=35, seed=23)
    rng = np.random.default_rng(23)
    h, g, w = 0.17, 0.28, 1.0
    f1 = truth.flights[1]
    s, t, z = _flight_frame(cloud.xyz, f1)
    run = 7 * g
    # the slab seen only near the stairwell's edge: beyond it the scanner saw nothing
    unseen = (np.abs(z - 8 * h) < 0.01) & (s > run + 0.3) & (np.abs(t) < 0.5 * w + 0.3)
    soffit = _rect_points(rng, f1, (6 * g + 0.01, run + 0.5), (-0.5 * w - 0.1, 0.5 * w + 0.1), 7 * h - 0.06, density=4000.0)
    cloud = _with_points(cloud, ~unseen, (soffit, Label.STAIR))
    found = extract_stairs(cloud)
    assert len(found) == 1
    assert [f.risers for f in found[0].flights] == [8, 8]
    assert abs(found[0].top_elevation.value - truth.top_elevation.value) < 0.005
    _check_flights(found[0], truth, riser_tol=0.002, going_tol=0.004)


def test_ceiling_beside_the_top_tread_is_no_landing():
    # the ceiling under the slab the flight arrives at, taken for stair: a
    # landing-sized plane 6 cm under the top tread, reaching far under the
    # slab, whose top the scanner saw only near the stairwell (so the surfaces
    # above cover too little of it to call it an underside). Chained in, it
    # would give a 0.65 and a 1.35 riser instead of two whole ones
    cloud, truth = make_scene("half_turn", "left", risers=(8,), rotation_deg=35, seed=24)
    rng = np.random.default_rng(24)
    h, g, w = 0.17, 0.28, 1.0
    f1 = truth.flights[1]
    s, t, z = _flight_frame(cloud.xyz, f1)
    run = 7 * g
    unseen = (np.abs(z - 8 * h) < 0.01) & (s > run + 0.15) & (s < run + 1.6) & (np.abs(t) < 0.5 * w + 0.6)
    ceiling = _rect_points(rng, f1, (6 * g + 0.01, run + 1.6), (-0.5 * w - 0.6, 0.5 * w + 0.6), 7 * h - 0.06, density=4000.0)
    # the storey floor seen again beyond, as a room is
    room = _rect_points(rng, f1, (run + 1.6, run + 4.5), (-2.5, 2.5), 8 * h)
    cloud = _with_points(cloud, ~unseen, (ceiling, Label.STAIR), (room, Label.FLOOR))
    found = extract_stairs(cloud)
    assert len(found) == 1
    assert [f.risers for f in found[0].flights] == [8, 8]
    _check_flights(found[0], truth, riser_tol=0.002, going_tol=0.004)


def test_landing_seen_as_a_strip_is_still_a_landing():
    # the treads seen as front strips (grazing angles) but the first of each
    # flight whole, and the quarter-turn landing only as a strip along the
    # lower flight: no deeper than the best-seen treads, yet four times as deep
    # as the flight's own treads, and the flight turns right after it
    h, g, r = 0.17, 0.28, 8
    cloud, truth = make_scene("quarter_turn", "left", risers=(r,), rotation_deg=30, seed=41)
    xyz, labels = cloud.xyz, cloud.labels
    stair = labels == int(Label.STAIR)
    drop = np.zeros(len(xyz), bool)
    for fi, f in enumerate(truth.flights):
        d = np.array(f.direction)
        s = (xyz[:, :2] - np.array(f.start[:2])) @ d
        z = xyz[:, 2] - f.start[2]
        for k in range(2, r):
            on = stair & (np.abs(z - k * h) < 0.01) & (s > (k - 1) * g - 0.01) & (s < k * g + 0.01)
            drop |= on & (s > (k - 1) * g + 0.08)
        if fi == 0:
            drop |= stair & (np.abs(z - r * h) < 0.01) & (s > (r - 1) * g + 0.38)
    found = extract_stairs(PointCloud(xyz[~drop], {"label": labels[~drop]}, offset=cloud.offset))
    assert len(found) == 1
    assert found[0].stair_type == truth.stair_type == "QUARTER_TURN_STAIR"
    assert [f.risers for f in found[0].flights] == [r, r]
    assert not any(f.winder for f in found[0].flights)
    assert len(found[0].landings) == 1
    assert abs(found[0].landings[0].elevation.value - truth.landings[0].elevation.value) < 0.003


def test_small_tops_without_riser_faces_are_no_staircase():
    # furniture a classifier took for stair: three small tops rising by a
    # riser's height each, a few centimetres deep and nothing vertical between
    # them, over a floor. Their elevations chain like a flight; no scanner
    # position would show a real flight so: it sees the risers, or whole treads
    rng = np.random.default_rng(31)

    def rect(x0, x1, y0, y1, z, density=4000.0):
        k = int((x1 - x0) * (y1 - y0) * density)
        return np.column_stack([rng.uniform(x0, x1, k), rng.uniform(y0, y1, k), z + rng.normal(0, 0.002, k)])

    floor = rect(-1.5, 2.5, -1.5, 2.0, 0.0)
    tops = [rect(0.3 * k, 0.3 * k + 0.12, 0.0, 0.6, 0.51 + 0.17 * k) for k in range(3)]
    off = np.array([2e5, 4e5, 50.0])
    labels = np.r_[np.full(len(floor), int(Label.FLOOR)), np.full(sum(map(len, tops)), int(Label.STAIR))].astype(np.uint8)
    cloud = PointCloud(np.vstack([floor] + tops) + off, {"label": labels}, offset=off)
    assert extract_stairs(cloud) == []
    # the same tops seen whole (a step in front of each, as deep as its going) are steps
    whole = [rect(0.3 * k, 0.3 * k + 0.3, 0.0, 0.6, 0.51 + 0.17 * k) for k in range(3)]
    labels = np.r_[np.full(len(floor), int(Label.FLOOR)), np.full(sum(map(len, whole)), int(Label.STAIR))].astype(np.uint8)
    found = extract_stairs(PointCloud(np.vstack([floor] + whole) + off, {"label": labels}, offset=off))
    assert len(found) == 1
