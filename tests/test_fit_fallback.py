"""A layout no design describes, or that no design agrees with, is modelled flight by flight as measured
and written to IFC; a stair through several storeys is one stair per storey pair."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from helpers.stacked import _flight, _half_turn, _stacked  # noqa: F401

from scan2ifc.design.fit import compare_with_measurement, fit_template
from scan2ifc.design.templates import TEMPLATE_DIR, load_template, load_templates
from scan2ifc.errors import ParameterError, ReadError
from scan2ifc.stairs.storeys import floor_levels, split_at_storeys
from scan2ifc.types import Landing, Measured, StairParameters


def _six_flights():
    # six 3-riser flights turning 90 degrees each time round an open well: no shipped design has six
    h, g, w = 0.15, 0.30, 1.0
    dirs = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0), (0.0, 1.0)]
    flights, x, y, z = [], 0.0, 0.0, 0.0
    for d in dirs:
        f = _flight((x, y, z), d, 3, h, g, w)
        flights.append(f)
        x, y, z = f.end[0] + d[0] * w, f.end[1] + d[1] * w, f.end[2]
    return StairParameters(flights=tuple(flights), bottom_elevation=Measured(0.0), top_elevation=Measured(z),
                           stair_type="NOTDEFINED", turn="left", name="well")


def test_unknown_layout_is_modelled_as_measured(tmp_path):
    p = _six_flights()
    m = fit_template(p)
    assert m.template == "AS_MEASURED" and len(m.flights) == 6 and "no template has 6 flights" in m.warnings[0]
    for fm, f in zip(m.flights, p.flights):
        assert fm.risers == f.risers and fm.riser_height == pytest.approx(0.15)
        assert fm.going == pytest.approx(0.30) and fm.start == pytest.approx(f.start)
    assert m.storey_elevations == pytest.approx((0.0, 2.7))
    from scan2ifc.ifc import write_ifc
    from scan2ifc.ifc.read import read_ifc_stairs

    out = tmp_path / "well.ifc"
    write_ifc([m], out)
    back = read_ifc_stairs(out)
    assert sum(f.risers for f in back[0].parameters.flights) == 18


def test_without_fallback_the_mismatch_is_an_error():
    with pytest.raises(ParameterError, match="no design has 6 flights"):
        fit_template(_six_flights(), fallback=False)






def _as_measured(m, p):
    assert m.template == "AS_MEASURED" and m.warnings
    for fm, f in zip(m.flights, p.flights):
        assert fm.going == pytest.approx(f.going.value, abs=1e-12)
        assert fm.riser_height == pytest.approx(f.riser_height.value, abs=1e-12)
        assert fm.width == pytest.approx(f.width.value, abs=1e-12)
        assert fm.start == pytest.approx(f.start, abs=1e-12)


def test_stacked_half_turns_match_no_template_and_are_written_as_measured():
    p, _ = _stacked()
    m = fit_template(p)
    _as_measured(m, p)
    goings = {t.name: t.parameters["going"].min for t in load_templates().values()}
    assert all(fm.going not in set(goings.values()) for fm in m.flights)  # no bound reached the model
    assert "no template agrees" in m.warnings[0] and "THREE_QUARTER_TURN_STAIR" in m.warnings[0]
    assert compare_with_measurement(m).agrees and m.residuals["agreement_worst_ratio"] == 0.0


def test_a_u_without_its_landing_is_written_as_measured():
    # Jesse.1: a 10-riser and an 8-riser flight side by side, the landing between them not there
    f1 = _flight((0.0, 0.0, 0.0), (1.0, 0.0), 10, 0.18, 0.235, 1.15)
    f2 = _flight((f1.end[0], 1.25, f1.end[2]), (-1.0, 0.0), 8, 0.18, 0.23, 1.15)
    p = StairParameters(flights=(f1, f2), bottom_elevation=Measured(0.0, 0.003, 100),
                        top_elevation=Measured(3.24, 0.003, 100), stair_type="HALF_TURN_STAIR", turn="left")
    m = fit_template(p)
    _as_measured(m, p)
    # the half-turn design was tried first and its landing depth was a guess
    assert "HALF_TURN_STAIR_LEFT: landing_length_1 was not measured" in m.warnings[0]
    # as the extraction reports it: a landing that only spans the two riser lines, 0 deep
    x = f1.end[0]
    flat = Landing(Measured(f1.end[2], 0.002, 0), ((x, -0.575), (x, -0.575), (x, 1.825), (x, 1.825)), 0, 1)
    q = dataclasses.replace(p, landings=(flat,))
    m = fit_template(q)
    _as_measured(m, q)
    assert "HALF_TURN_STAIR_LEFT: landing_length_1 ends on its bound 300.0 mm" in m.warnings[0]
    assert m.landings == ()  # 0 deep: no slab is written
    # the design is still had on request, and then its guess is there to see
    forced = fit_template(p, "HALF_TURN_STAIR_LEFT", verify=False)
    assert forced.template == "HALF_TURN_STAIR_LEFT"


def test_a_value_on_its_bound_is_a_failed_fit():
    # a ladder-like stair: goings of 140 mm, below the straight design's 150 mm minimum
    f = _flight((0.0, 0.0, 0.0), (0.0, 1.0), 12, 0.2, 0.14, 0.8)
    p = StairParameters(flights=(f,), bottom_elevation=Measured(0.0), top_elevation=Measured(2.4))
    m = fit_template(p)
    _as_measured(m, p)
    assert "going ends on its bound 150.0 mm" in m.warnings[0]
    loose = fit_template(p, verify=False)
    assert loose.flights[0].going == pytest.approx(0.15, abs=1e-6)  # what used to be written


def test_tolerances_come_from_the_template_file(tmp_path):
    rng = np.random.default_rng(3)
    f = _flight((0.0, 0.0, 0.0), (1.0, 0.0), 12, 0.175, 0.28, 1.1)
    goings = tuple(0.28 + rng.normal(0, 0.004, 11))
    # (no uncertainty stated: the tolerances alone decide)
    f = dataclasses.replace(f, goings=goings, going=Measured(float(np.mean(goings)), 0.0, 11), width=Measured(1.1))
    p = StairParameters(flights=(f,), bottom_elevation=Measured(0.0), top_elevation=Measured(2.1))
    good = fit_template(p)
    assert good.template == "STRAIGHT_RUN_STAIR"
    worst = compare_with_measurement(good).worst
    assert good.residuals["agreement_worst_ratio"] == pytest.approx(worst.ratio)
    assert 0 < worst.ratio <= 1.0
    data = json.loads((TEMPLATE_DIR / "straight_run_stair.json").read_text())
    data["name"], data["tolerances"] = "STRICT", {"flight_start": 0.0, "going": 0.0}
    path = tmp_path / "strict.json"
    path.write_text(json.dumps(data))
    assert fit_template(p, str(path)).template == "AS_MEASURED"
    data["tolerances"] = {"going": -1}
    path.write_text(json.dumps(data))
    with pytest.raises(ReadError, match="tolerance 'going'"):
        load_template(path)


# --------------------------------------------------------------------------- one stair per storey pair
def test_a_stair_through_three_storeys_is_cut_into_two():
    p, levels = _stacked()
    parts = split_at_storeys(p, levels)
    assert len(parts) == 2
    lower, upper = parts
    assert [f.risers for f in lower.flights] == [9, 9] and [f.risers for f in upper.flights] == [11, 11]
    assert lower.bottom_elevation.value == 0.0 and lower.top_elevation.value == pytest.approx(levels[1])
    assert upper.bottom_elevation.value == pytest.approx(levels[1]) and upper.top_elevation.value == pytest.approx(levels[2])
    assert lower.stair_type == upper.stair_type == "HALF_TURN_STAIR"
    assert [(l.flight_below, l.flight_above) for l in upper.landings] == [(0, 1)]
    for part, g, h in ((lower, 0.277, 0.1789), (upper, 0.270, 0.1773)):
        m = fit_template(part)
        assert m.template == "HALF_TURN_STAIR_LEFT"
        assert all(f.going == pytest.approx(g, abs=1e-6) and f.riser_height == pytest.approx(h, abs=1e-9)
                   for f in m.flights)
        assert m.flights[0].width == pytest.approx(1.29, abs=1e-6)
    # no storey levels, or a half landing the classifier took for floor: not cut there
    assert split_at_storeys(p) == (p,)
    assert len(split_at_storeys(p, (0.0, 9 * 0.1789, levels[2]))) == 1


def test_two_ifc_stairs_on_their_storeys(tmp_path):
    ifcopenshell = pytest.importorskip("ifcopenshell")
    from scan2ifc.ifc import write_ifc

    p, levels = _stacked()
    models = [fit_template(part) for part in split_at_storeys(p, levels)]
    out = tmp_path / "stacked.ifc"
    write_ifc(models, out)
    f = ifcopenshell.open(str(out))
    stairs = f.by_type("IfcStair")
    assert len(stairs) == 2
    on = sorted((st.ContainedInStructure[0].RelatingStructure.Elevation, st) for st in stairs)
    assert [e for e, _ in on] == pytest.approx(levels[:2], abs=1e-6)
    for (_, st), g in zip(on, (0.277, 0.270)):
        flights = [o for r in st.IsDecomposedBy for o in r.RelatedObjects if o.is_a("IfcStairFlight")]
        assert len(flights) == 2 and all(fl.TreadLength == pytest.approx(g, abs=1e-6) for fl in flights)


def test_floor_levels_beside_the_stairwell():
    from scan2ifc.constants import Label
    from scan2ifc.types import PointCloud

    p, levels = _stacked()
    rng = np.random.default_rng(0)
    xy = rng.uniform(-2.0, 0.0, (3000, 2)) + (-0.5, 1.0)  # floor slabs beside the stairwell, west of it
    z = rng.choice(levels, 3000) + rng.normal(0, 0.002, 3000)
    far = np.c_[rng.uniform(20, 30, (500, 2)), np.full(500, 1.5)]  # another room's floor at 1.5 m
    xyz = np.vstack([np.c_[xy, z], far])
    labels = np.full(len(xyz), int(Label.FLOOR), np.uint8)
    got = floor_levels(PointCloud(xyz), labels, p)
    assert got == pytest.approx(levels, abs=0.003)
    assert floor_levels(PointCloud(xyz), None, p) == ()


def test_a_simulated_two_storey_stairwell_gives_one_ifc_stair_per_storey_pair(tmp_path):
    """Two simulated half-turn stairs one storey apart (scan2ifc.synth, known truth): the extraction sees
    one chain of four flights; cut at the floors beside it, fitted, written: two IfcStair on their storeys."""
    ifcopenshell = pytest.importorskip("ifcopenshell")
    from scan2ifc.ifc import write_ifc
    from scan2ifc.stairs import extract_stairs
    from scan2ifc.synth import simulate
    from scan2ifc.types import PointCloud, stair_parameters_from_dict

    off = np.array([1000.0, 2000.0, 10.0])
    kw = dict(stair_type="half_turn", turn="left", seed=5, rotation=0.0, n_points=300_000, storey_height=3.0,
              upper_storey_height=3.0)
    a = simulate(offset=off, **kw)
    b = simulate(offset=off + (0.0, 0.0, 3.0), **kw)
    truth = stair_parameters_from_dict(a.truth["stairs"][0])
    labels = np.concatenate([a.cloud.attributes["label"], b.cloud.attributes["label"]])
    cloud = PointCloud(np.vstack([a.cloud.xyz, b.cloud.xyz]))
    (chain,) = extract_stairs(cloud, labels)
    assert len(chain.flights) == 4  # the defect: one stair through three storeys
    parts = split_at_storeys(chain, floor_levels(cloud, labels, chain))
    assert len(parts) == 2
    models = [fit_template(p) for p in parts]
    assert [m.template for m in models] == ["HALF_TURN_STAIR_LEFT"] * 2
    for m in models:
        for fm, tf in zip(m.flights, truth.flights):
            assert fm.risers == tf.risers and fm.going == pytest.approx(tf.going.value, abs=0.005)
    out = tmp_path / "stairwell.ifc"
    write_ifc(models, out)
    f = ifcopenshell.open(str(out))
    storeys = sorted(st.ContainedInStructure[0].RelatingStructure.Elevation for st in f.by_type("IfcStair"))
    assert storeys == pytest.approx([10.0, 13.0], abs=0.01)


def test_an_as_measured_model_round_trips_and_matches_the_schema():
    from importlib.resources import files

    from scan2ifc.types import stair_model_from_dict, to_dict

    p, _ = _stacked()
    m = fit_template(p)
    back = stair_model_from_dict(json.loads(json.dumps(to_dict(m))))
    assert back.warnings == m.warnings and back.template == "AS_MEASURED"
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((files("scan2ifc") / "schemas" / "stair_model.schema.json").read_text())
    assert list(jsonschema.Draft202012Validator(schema).iter_errors(json.loads(json.dumps(to_dict(m))))) == []


def test_a_half_landing_labelled_floor_is_no_storey_level():
    """A classifier calls a half landing floor: those points lie on the stair's own footprint, the
    storey floors run on beside it; only the floors beside give levels."""
    from scan2ifc.constants import Label
    from scan2ifc.types import PointCloud

    p, levels = _stacked()
    rng = np.random.default_rng(1)
    beside = np.c_[rng.uniform(-2.4, -1.6, (2000, 2)) + (0.0, 1.0), rng.choice(levels, 2000)]
    half = p.landings[0]  # the lower stair's half landing, 9 risers up
    o = np.asarray(half.outline)
    on_landing = np.c_[rng.uniform(o.min(0), o.max(0), (2000, 2)), np.full(2000, half.elevation.value)]
    xyz = np.vstack([beside, on_landing]) + np.c_[np.zeros((4000, 2)), rng.normal(0, 0.002, 4000)]
    got = floor_levels(PointCloud(xyz), np.full(len(xyz), int(Label.FLOOR), np.uint8), p)
    assert got == pytest.approx(levels, abs=0.003)


def test_a_chain_that_lost_its_first_flight_is_still_cut_at_the_storey():
    """The chain starts on the lower stair's half landing (its first flight unseen): the part below the
    storey rises 1.6 m only, but the storey under its foot (the floor at 0.0) is 3.2 m below the cut."""
    p, levels = _stacked()
    lost = dataclasses.replace(
        p, flights=p.flights[1:], bottom_elevation=p.landings[0].elevation,
        landings=tuple(dataclasses.replace(l, flight_below=l.flight_below - 1, flight_above=l.flight_above - 1)
                       for l in p.landings[1:]))
    parts = split_at_storeys(lost, levels)
    assert [[f.risers for f in part.flights] for part in parts] == [[9], [11, 11]]
    assert parts[1].bottom_elevation.value == pytest.approx(levels[1])
    # without the floor under its foot, a 1.6 m part is no storey: not cut
    assert len(split_at_storeys(lost, levels[1:])) == 1


@pytest.mark.parametrize("below_floor, cut", [(0.12, True), (0.18, False)])
def test_a_storey_landing_a_screed_below_the_floor_is_that_storey(below_floor, cut):
    """The stairwell's storey landing may lie a floor finish (0.12 m) under the floor beside it; a whole
    riser (0.18 m) under it, the landing is a step below the storey, not its floor."""
    p, (bottom, storey, top) = _stacked()
    parts = split_at_storeys(p, (bottom, storey + below_floor, top))
    assert len(parts) == (2 if cut else 1)
    if cut:
        assert parts[1].bottom_elevation.value == pytest.approx(storey)  # the measured landing, not the floor


def _upper_from_below():
    """The upper stair of the stack measured from the lower one's last tread: one riser and one going more
    below the storey floor (stacked stairs overlap in plan)."""
    p, (bottom, storey, top) = _stacked()
    f = p.flights[2]
    h, g = f.riser_heights[0], f.goings[0]
    start = (f.start[0] - g * f.direction[0], f.start[1] - g * f.direction[1], storey - h)
    longer = dataclasses.replace(f, risers=f.risers + 1, treads=f.treads + 1, riser_heights=(h,) + f.riser_heights,
                                 goings=(g,) + f.goings, start=start)
    landings = tuple(dataclasses.replace(l, flight_below=0, flight_above=1) for l in p.landings[2:])
    upper = dataclasses.replace(p, flights=(longer, p.flights[3]), landings=landings,
                                bottom_elevation=Measured(storey - h, 0.002, 100))
    return upper, f, (bottom, storey, top)


def test_a_stair_measured_from_the_tread_below_its_storey_starts_on_the_storey():
    upper, f, levels = _upper_from_below()
    (part,) = split_at_storeys(upper, levels)
    got = part.flights[0]
    assert got.risers == f.risers and got.riser_heights == f.riser_heights and got.goings == f.goings
    assert np.allclose(got.start, f.start) and part.bottom_elevation.value == pytest.approx(levels[1])
    assert fit_template(part).template == "HALF_TURN_STAIR_LEFT"
    # its foot on a floor (a level there): the riser is the stair's own
    (kept,) = split_at_storeys(upper, (*levels, upper.bottom_elevation.value))
    assert kept.flights[0].risers == f.risers + 1
