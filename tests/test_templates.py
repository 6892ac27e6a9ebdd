"""Stair templates (templates/stairs) and the least-squares template fit."""

from __future__ import annotations

import json
import math
import zlib

import numpy as np
import pytest

from scan2ifc.design.fit import fit_template, measured_turns
from scan2ifc.design.templates import (
    TEMPLATE_DIR,
    StairTemplate,
    flight_end,
    load_template,
    load_templates,
    winder_geometry,
)
from scan2ifc.errors import ParameterError, ReadError
from scan2ifc.types import Flight, Landing, Measured, StairModel, StairParameters, stair_model_from_dict, to_dict

TEMPLATES = load_templates()
NAMES = sorted(TEMPLATES)


# --------------------------------------------------------------------------- hand-made measurements
def _flight(start, direction, risers, h, g, w, winder=False, noise=None, end=None):
    """A measured flight built from the convention in scan2ifc.types (independent of the templates)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    treads = risers - 1
    rh = np.full(risers, h)
    go = np.full(treads, g)
    st = np.asarray(start, float)
    if noise is not None:
        rh = rh + noise.normal(0, 0.002, risers)
        go = go + noise.normal(0, 0.002, treads)
    if end is None:
        e = st[:2] + d * go.sum()
        end = (e[0], e[1], st[2] + rh.sum())
    return Flight(
        risers=risers, treads=treads, riser_heights=tuple(rh), goings=tuple(go),
        riser_height=Measured(h, 0.002, 200), going=Measured(g, 0.003, 200), width=Measured(w, 0.01, 500),
        direction=tuple(d), start=tuple(st), end=tuple(end), winder=winder,
    )


def _straight_params(noise=None):
    # 12 risers of 0.175 from 3.000 to 5.100, going 0.27, width 1.10, running along +y
    f = _flight((10.0, 20.0, 3.0), (0.0, 1.0), 12, 0.175, 0.27, 1.10, noise=noise)
    return StairParameters(
        flights=(f,), bottom_elevation=Measured(3.0, 0.002, 5000), top_elevation=Measured(5.1, 0.002, 4000),
        stair_type="STRAIGHT_RUN_STAIR", name="straight",
    )


def _tum_f0_like():
    """Three flights +x, -y, -x (the thesis's TUM-F0 layout: two right quarter turns), width 1.9."""
    w, g, h = 1.9, 0.30, 0.154
    n1, n2, n3 = 9, 16, 5
    s1 = np.array([0.0, 0.0, 0.0])
    e1 = s1[:2] + np.array([1, 0]) * (n1 - 1) * g
    # quarter landing w x w beyond e1; the second flight leaves its right side going -y
    s2 = np.array([e1[0] + w / 2, e1[1] - w / 2, n1 * h])
    e2 = s2[:2] + np.array([0, -1]) * (n2 - 1) * g
    s3 = np.array([e2[0] - w / 2, e2[1] - w / 2, (n1 + n2) * h])
    fl = (
        _flight(s1, (1, 0), n1, h, g, w),
        _flight(s2, (0, -1), n2, h, g, w),
        _flight(s3, (-1, 0), n3, h, g, w),
    )
    return StairParameters(
        flights=fl,
        landings=(Landing(Measured(n1 * h), (), 0, 1), Landing(Measured((n1 + n2) * h), (), 1, 2)),
        bottom_elevation=Measured(0.0, 0.003, 1000), top_elevation=Measured(30 * h, 0.003, 1000),
        stair_type="TWO_QUARTER_TURN_STAIR", turn="right", name="tum-f0-like",
    ), (w, g, h)


# --------------------------------------------------------------------------- library
def test_library_covers_the_thesis_designs():
    assert len(TEMPLATES) >= 16
    need = {
        "STRAIGHT_RUN_STAIR", "TWO_STRAIGHT_RUN_STAIR",
        "QUARTER_TURN_STAIR_LEFT", "QUARTER_TURN_STAIR_RIGHT",
        "HALF_TURN_STAIR_LEFT", "HALF_TURN_STAIR_RIGHT",
        "TWO_QUARTER_TURN_STAIR_LEFT", "TWO_QUARTER_TURN_STAIR_RIGHT",
        "THREE_QUARTER_TURN_STAIR_LEFT", "THREE_QUARTER_TURN_STAIR_RIGHT",
        "QUARTER_WINDING_STAIR_LEFT", "QUARTER_WINDING_STAIR_RIGHT",
        "HALF_WINDING_STAIR_LEFT", "HALF_WINDING_STAIR_RIGHT",
    }
    assert need <= set(TEMPLATES)
    # one to four flights, zero to three landings, both turn senses
    assert {t.n_flights for t in TEMPLATES.values() if not any(t.winders)} == {1, 2, 3, 4}
    assert {t.n_landings for t in TEMPLATES.values()} == {0, 1, 2, 3}
    assert {t.turn for t in TEMPLATES.values()} == {"none", "left", "right"}


@pytest.mark.parametrize("name", NAMES)
def test_template_declares_parameters_and_constraints(name):
    t = TEMPLATES[name]
    assert isinstance(t, StairTemplate)
    for key in ("riser_height", "going", "width", "nosing", "waist", "landing_thickness"):
        p = t.parameters[key]
        assert p.min is not None and p.max is not None and p.min <= p.default <= p.max
        assert p.unit == "m"
    assert t.parameters["going"].fitted and t.parameters["width"].fitted
    assert not t.parameters["waist"].fitted
    assert "storey_height / number_of_risers" in t.parameters["riser_height"].rule
    kinds = [c["kind"] for c in t.constraints]
    assert "equal_risers" in kinds
    if t.n_landings:
        assert "landing_width_equals_flight_width" in kinds
    # the design's flights obey the perpendicular / parallel constraints it declares
    m = t.build()
    dirs = [np.asarray(f.direction) for f in m.flights]
    for c in t.constraints:
        if c["kind"] in ("perpendicular", "parallel", "antiparallel"):
            a, b = (dirs[i - 1] for i in c["flights"])
            dot = float(a @ b)
            assert dot == pytest.approx({"perpendicular": 0.0, "parallel": 1.0, "antiparallel": -1.0}[c["kind"]], abs=1e-12)
    # same file loads by name and by path
    assert load_template(name).name == name
    assert load_template(TEMPLATE_DIR / f"{name.lower()}.json").layout == t.layout


@pytest.mark.parametrize("name", NAMES)
def test_build_keeps_the_constraints(name):
    t = TEMPLATES[name]
    v = t.defaults()
    v["width"] = 1.3
    m = t.build(v, origin=(2.0, -1.0, 0.5), direction=(0.6, 0.8), top_elevation=0.5 + 3.3)
    assert isinstance(m, StairModel) and m.template == name
    risers = sum(f.risers for f in m.flights)
    # equational constraint: every riser = storey height / number of risers
    h = 3.3 / risers
    assert all(f.riser_height == pytest.approx(h, abs=1e-12) for f in m.flights)
    assert m.storey_elevations == pytest.approx((0.5, 3.8))
    # the walking line is continuous: each flight starts where the previous one (or its landing) leaves
    for a, b, _k in zip(m.flights, m.flights[1:], range(len(m.flights))):
        assert b.start[2] == pytest.approx(a.start[2] + a.risers * a.riser_height, abs=1e-12)
    for lm in m.landings:
        fb, fa = m.flights[lm.flight_below], m.flights[lm.flight_above]
        assert lm.elevation == pytest.approx(fb.end[2]) and lm.elevation == pytest.approx(fa.start[2])
        # landing width = flight width: the landing's extent across the flight below is
        # the width (straight, quarter) or 2 widths + the well (half turn)
        d = np.asarray(fb.direction)
        across = np.asarray(lm.outline) @ np.array([-d[1], d[0]])
        extent = across.max() - across.min()
        well = [v for k2, v in t.defaults().items() if k2.startswith("well_")]
        assert any(extent == pytest.approx(x) for x in [1.3, 2 * 1.3 + (well[0] if well else 0)])
        # both flights touch the landing outline (start/end inside or on the boundary)
        for p in (fb.end[:2], fa.start[:2]):
            lo, hi = np.min(lm.outline, axis=0) - 1e-9, np.max(lm.outline, axis=0) + 1e-9
            assert np.all(p >= lo) and np.all(p <= hi)
    # JSON round trip of the model
    assert stair_model_from_dict(json.loads(json.dumps(to_dict(m)))) == m


def test_quarter_turn_left_by_hand():
    t = TEMPLATES["QUARTER_TURN_STAIR_LEFT"]
    v = {"risers_1": 6, "risers_2": 7, "going": 0.3, "width": 1.2, "riser_height": 0.18}
    m = t.build(v)
    f1, f2 = m.flights
    # flight 1: 5 treads of 0.3 along +x; landing 1.2 x 1.2; flight 2 leaves its left side along +y
    assert f1.end == pytest.approx((1.5, 0.0, 6 * 0.18))
    assert f2.start == pytest.approx((1.5 + 0.6, 0.6, 6 * 0.18))
    assert f2.direction == pytest.approx((0.0, 1.0))
    assert sorted(map(tuple, np.round(m.landings[0].outline, 9))) == sorted(
        [(1.5, -0.6), (2.7, -0.6), (2.7, 0.6), (1.5, 0.6)])
    assert m.storey_elevations[1] == pytest.approx(13 * 0.18)


def test_half_turn_right_by_hand():
    t = TEMPLATES["HALF_TURN_STAIR_RIGHT"]
    v = {"risers_1": 9, "risers_2": 9, "going": 0.25, "width": 1.0, "riser_height": 0.17,
         "landing_length_1": 1.1, "well_1": 0.2}
    f1, f2 = t.build(v).flights
    assert f1.end[:2] == pytest.approx((2.0, 0.0))
    # back along -x, 1.0 + 0.2 to the right (-y) of flight 1
    assert f2.start[:2] == pytest.approx((2.0, -1.2)) and f2.direction == pytest.approx((-1.0, 0.0))


def test_winder_wedges_tile_the_corner():
    t = TEMPLATES["QUARTER_WINDING_STAIR_RIGHT"]
    m = t.build({"winder_steps_2": 4, "width": 1.0})
    wf = m.flights[1]
    assert wf.winder and wf.treads == 4 and wf.risers == 3
    g = winder_geometry(wf, -90)
    area = lambda p: 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))
    assert sum(area(w) for w in g["wedges"]) == pytest.approx(1.0)  # the 1 x 1 corner square
    assert np.allclose(flight_end(wf, -90)[:2], m.flights[2].start[:2])
    # walking line going: quarter circle of radius w/2 over 4 wedges
    assert wf.going == pytest.approx(math.pi * 0.5 / 2 / 4)


def test_bad_template_files(tmp_path):
    with pytest.raises(ParameterError, match="template"):
        load_template("NO_SUCH_STAIR")
    with pytest.raises(ReadError):
        load_template(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ReadError, match="bad.json"):
        load_template(bad)
    data = json.loads((TEMPLATE_DIR / "quarter_turn_stair_left.json").read_text())
    data["constraints"].append({"kind": "parallel", "flights": [1, 2]})  # lies about the layout
    lie = tmp_path / "lie.json"
    lie.write_text(json.dumps(data))
    with pytest.raises(ReadError, match="disagrees"):
        load_template(lie)
    data = json.loads((TEMPLATE_DIR / "quarter_turn_stair_left.json").read_text())
    del data["parameters"]["going"]
    lie.write_text(json.dumps(data))
    with pytest.raises(ReadError, match="going"):
        load_template(lie)


# --------------------------------------------------------------------------- fitting
def test_fit_straight_exact():
    p = _straight_params()
    m = fit_template(p)
    assert m.template == "STRAIGHT_RUN_STAIR" and m.stair_type == "STRAIGHT_RUN_STAIR"
    f = m.flights[0]
    assert f.risers == 12 and f.treads == 11
    assert f.riser_height == pytest.approx(2.1 / 12, abs=1e-12)
    assert f.going == pytest.approx(0.27, abs=1e-6)
    assert f.width == pytest.approx(1.10, abs=1e-6)
    assert f.start == pytest.approx((10.0, 20.0, 3.0), abs=1e-6)
    assert f.direction == pytest.approx((0.0, 1.0), abs=1e-9)
    assert m.residuals["riser_position_rms"] < 1e-6
    assert m.residuals["rise_misfit"] == pytest.approx(0.0, abs=1e-12)
    assert m.measured is p and m.storey_elevations == pytest.approx((3.0, 5.1))


def test_fit_straight_noisy_is_least_squares():
    rng = np.random.default_rng(7)
    p = _straight_params(noise=rng)
    m = fit_template(p)
    f = m.flights[0]
    # the least-squares going is close to the mean measured going, far closer than the noise
    assert f.going == pytest.approx(np.mean(p.flights[0].goings), abs=1e-3)
    assert f.riser_height == pytest.approx(2.1 / 12, abs=1e-12)  # constraint, not the noisy mean
    assert m.residuals["riser_height_rms"] == pytest.approx(
        np.sqrt(np.mean((np.asarray(p.flights[0].riser_heights) - 2.1 / 12) ** 2)))
    assert 0 < m.residuals["riser_position_rms"] < 0.01
    assert m.residuals["going_rms"] > 0


def test_fit_picks_two_quarter_turn_right_for_the_thesis_layout():
    p, (w, g, h) = _tum_f0_like()
    assert measured_turns(p) == (-90, -90)
    m = fit_template(p)
    assert m.template == "TWO_QUARTER_TURN_STAIR_RIGHT"
    assert [f.risers for f in m.flights] == [9, 16, 5]
    assert m.flights[0].going == pytest.approx(g, abs=1e-6)
    assert m.flights[0].width == pytest.approx(w, abs=1e-6)
    assert m.flights[0].riser_height == pytest.approx(h, abs=1e-9)
    for a, b in zip(m.flights, p.flights):
        assert a.start == pytest.approx(b.start, abs=1e-5)
    assert len(m.landings) == 2 and m.residuals["riser_position_max"] < 1e-5


def test_fit_forced_and_user_file(tmp_path):
    p, _ = _tum_f0_like()
    forced = fit_template(p, "STRAIGHT_QUARTER_TURN_STAIR_RIGHT", verify=False)
    assert forced.template == "STRAIGHT_QUARTER_TURN_STAIR_RIGHT"
    # a forced design that contradicts the measurement is not written: the stair is, as measured
    checked = fit_template(p, "STRAIGHT_QUARTER_TURN_STAIR_RIGHT")
    assert checked.template == "AS_MEASURED"
    assert any("STRAIGHT_QUARTER_TURN_STAIR_RIGHT: flight 1 starts" in w for w in checked.warnings)
    best = fit_template(p)
    assert forced.residuals["riser_position_rms"] > 100 * best.residuals["riser_position_rms"] + 0.05
    data = json.loads((TEMPLATE_DIR / "two_quarter_turn_stair_right.json").read_text())
    data["name"] = "MY_STAIR"
    path = tmp_path / "my_stair.json"
    path.write_text(json.dumps(data))
    mine = fit_template(p, str(path))
    assert mine.template == "MY_STAIR" and mine.flights == best.flights
    with pytest.raises(ParameterError, match="flights"):
        fit_template(p, "STRAIGHT_RUN_STAIR")
    held = fit_template(p, fixed={"going": 0.31, "waist": 0.2}, verify=False)
    assert held.flights[0].going == 0.31 and held.flights[0].waist == 0.2
    # 15 treads at a held 0.31 put the next flight 7 cm off where it was measured
    assert fit_template(p, fixed={"going": 0.31}).template == "AS_MEASURED"
    assert held.residuals["riser_position_rms"] > best.residuals["riser_position_rms"]
    with pytest.raises(ParameterError, match="fixed"):
        fit_template(p, fixed={"no_such": 1.0})


@pytest.mark.parametrize("name", NAMES)
def test_fit_recovers_every_template(name):
    """Measured flights taken from a design with known parameters and 2 mm noise are fitted back."""
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    t = TEMPLATES[name]
    v = t.defaults()
    v.update(going=0.29, width=1.2)
    for k in v:
        if k.startswith("landing_length"):
            v[k] = 1.4
        if k.startswith("well"):
            v[k] = 0.25
    truth = t.build(v, origin=(5.0e5 + 3.2, 5.0e6 - 1.1, 10.0), direction=(math.cos(0.7), math.sin(0.7)))
    flights = []
    for i, f in enumerate(truth.flights):
        turn = 0.0
        if f.winder:
            nxt = truth.flights[i + 1].direction
            d = f.direction
            turn = math.degrees(math.atan2(d[0] * nxt[1] - d[1] * nxt[0], d[0] * nxt[0] + d[1] * nxt[1]))
            if abs(abs(turn) - 180) < 1e-6:
                turn = 180.0 if t.turn == "left" else -180.0
        e = flight_end(f, turn)
        start = np.asarray(f.start) + np.r_[rng.normal(0, 0.002, 2), 0.0]
        flights.append(Flight(
            risers=f.risers, treads=f.treads,
            riser_heights=tuple(f.riser_height + rng.normal(0, 0.002, f.risers)),
            goings=tuple(f.going + rng.normal(0, 0.002, f.treads)),
            riser_height=Measured(f.riser_height, 0.002, 100), going=Measured(f.going, 0.002, 100),
            width=Measured(f.width + rng.normal(0, 0.002), 0.002, 100),
            direction=f.direction, start=tuple(start), end=e, winder=f.winder))
    landings = tuple(Landing(Measured(l.elevation), l.outline, l.flight_below, l.flight_above) for l in truth.landings)
    p = StairParameters(tuple(flights), landings, Measured(10.0), Measured(truth.storey_elevations[1]), name=name)
    m = fit_template(p)
    assert m.template == name
    assert m.flights[0].going == pytest.approx(0.29, abs=2e-3)
    assert m.flights[0].width == pytest.approx(1.2, abs=5e-3)
    for a, b in zip(m.flights, truth.flights):
        assert np.linalg.norm(np.subtract(a.start, b.start)) < 0.015
    for a, b in zip(m.landings, truth.landings):
        assert np.abs(np.subtract(a.outline, b.outline)).max() < 0.03
    assert m.residuals["riser_position_rms"] < 0.01
    assert m.residuals["rise_misfit"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("turn", ["left", "right"])
def test_fit_synthetic_truths(turn):
    """The simulator's truth stairs (scan2ifc.synth, written independently) are fitted back exactly."""
    sc = pytest.importorskip("scan2ifc.synth.staircase")
    expect = {
        "straight": "STRAIGHT_RUN_STAIR", "two_straight": "TWO_STRAIGHT_RUN_STAIR",
        "quarter_turn": f"QUARTER_TURN_STAIR_{turn.upper()}", "half_turn": f"HALF_TURN_STAIR_{turn.upper()}",
        "two_quarter_turn": f"TWO_QUARTER_TURN_STAIR_{turn.upper()}",
        "three_quarter_turn": f"THREE_QUARTER_TURN_STAIR_{turn.upper()}",
    }
    for i, kind in enumerate(sc.STAIR_KINDS):
        design = sc.sample_design(np.random.default_rng(100 + i), kind, turn)
        p = sc.parameters(design, *sc.layout(design))
        m = fit_template(p)
        assert m.template == expect[kind]
        for a, b, rh, go in zip(m.flights, p.flights, design.riser_heights, design.goings):
            assert a.risers == b.risers and a.riser_height == pytest.approx(rh[0], abs=1e-9)
            assert a.going == pytest.approx(go[0], abs=1e-6) and a.width == pytest.approx(design.width, abs=1e-6)
            assert a.start == pytest.approx(b.start, abs=1e-6) and a.direction == pytest.approx(b.direction, abs=1e-9)
        for a, b in zip(m.landings, p.landings):
            assert a.elevation == pytest.approx(b.elevation.value, abs=1e-9)
            assert sorted(map(tuple, np.round(a.outline, 5))) == sorted(map(tuple, np.round(b.outline, 5)))
        assert m.residuals["riser_position_max"] < 1e-6
        assert m.handrail_height == pytest.approx(design.handrail_height)


def test_models_match_the_json_schema():
    jsonschema = pytest.importorskip("jsonschema")
    from importlib.resources import files

    schema = json.loads((files("scan2ifc") / "schemas" / "stair_model.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    val = jsonschema.Draft202012Validator(schema)
    p, _ = _tum_f0_like()
    models = [fit_template(p), fit_template(_straight_params())]
    models += [TEMPLATES[n].build(handrail_height=0.9) for n in ("HALF_WINDING_STAIR_LEFT", "THREE_STRAIGHT_RUN_STAIR")]
    for m in models:
        errors = list(val.iter_errors(json.loads(json.dumps(to_dict(m)))))
        assert errors == []
    bad = to_dict(models[0])
    bad["flights"][0]["riser_height"] = -0.1
    assert list(val.iter_errors(bad))


def test_thesis_table_9_tum_f0():
    """The thesis's TUM-F0 values (Table 9): 9 + 16 + 5 steps, storey height 4.625618 m.

    The equational constraint gives every riser 4.625618 / 30 = 0.154187 m, the
    figure the thesis reports (section 4.3); runs +x, -y, -x are two right quarter turns.
    """
    widths = (1.9139509, 1.8632183, 1.9070921)
    goings = (0.309852918, 0.301437526, 0.299777508)
    heights = (1.3795312, 2.4858317, 0.7602551)
    steps = (9, 16, 5)
    dirs = ((1.0, 0.0), (0.0, -1.0), (-1.0, 0.0))
    flights, z, p = [], 0.0, np.zeros(2)
    for k in range(3):
        d = np.asarray(dirs[k])
        f = _flight((p[0], p[1], z), d, steps[k], heights[k] / steps[k], goings[k], widths[k])
        flights.append(f)
        z += heights[k]
        if k < 2:
            w = widths[k + 1]
            nd = np.asarray(dirs[k + 1])
            p = np.asarray(f.end[:2]) + d * w / 2 + nd * w / 2
    params = StairParameters(tuple(flights), bottom_elevation=Measured(0.0, 0.005, 100),
                             top_elevation=Measured(4.625618, 0.005, 100), name="TUM-F0")
    m = fit_template(params)
    assert m.template == "TWO_QUARTER_TURN_STAIR_RIGHT"
    assert sum(f.risers for f in m.flights) == 30
    assert m.flights[0].riser_height == pytest.approx(0.154187266, abs=1e-8)
    assert m.flights[0].going == pytest.approx(np.mean(goings), abs=0.01)
    assert m.flights[0].width == pytest.approx(np.mean(widths), abs=0.03)
    assert m.residuals["riser_height_rms"] == pytest.approx(
        np.sqrt(np.mean(np.concatenate([np.full(n, hh / n - 0.154187266) for n, hh in zip(steps, heights)]) ** 2)))
