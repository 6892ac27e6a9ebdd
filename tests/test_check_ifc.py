"""`scan2ifc check` on IFC files (ours and third-party) and params JSON; the IDS with ifctester.

Third-party models are read once per module (module-scoped fixtures) and the
expected numbers are those ../shared/data/README.md states for each stair.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import shared_file

from scan2ifc.cli import main
from scan2ifc.errors import ReadError
from scan2ifc.ifc import write_ifc
from scan2ifc.rules import check_rules
from scan2ifc.types import FlightModel, LandingModel, StairModel, to_dict

REPO = Path(__file__).resolve().parents[1]
IDS = REPO / "templates" / "ids" / "scan2ifc_stair.ids"
SCHEMA = REPO / "scan2ifc" / "schemas" / "check_report.schema.json"


def _read(*parts, **kw):
    from scan2ifc.ifc.read import read_ifc_stairs

    return read_ifc_stairs(shared_file(*parts), **kw)


@pytest.fixture(scope="module")
def duplex():
    return _read("web-ifc-tests", "duplex.ifc")


@pytest.fixture(scope="module")
def office():
    return _read("web-ifc-tests", "Office_A_20110811.ifc", railings=False)  # Revit railings cost 0.15 s each


@pytest.fixture(scope="module")
def jesse():
    return _read("bimserver-testfiles", "Jesse.1.ifc", railings=False)


@pytest.fixture(scope="module")
def institute():
    return _read("bimserver-testfiles", "AC11-Institute-Var-2-IFC.ifc")


def statuses(record, rule, codes):
    return [r.status for r in check_rules(record, codes) if r.rule_id == rule]


# --------------------------------------------------------------------------- third-party files
def test_duplex(duplex):
    assert len(duplex) == 2
    for rec in duplex:
        assert rec.predefined_type == "STRAIGHT_RUN_STAIR" and rec.schema == "IFC2X3"
        (f,) = rec.flights
        assert (f.risers, f.treads) == (16, 15)
        assert f.riser_height == pytest.approx(0.19375, abs=1e-6)
        assert f.going == pytest.approx(0.25, abs=1e-6)
        assert f.width == pytest.approx(1.0, abs=1e-6)
        assert f.source == "pset" and f.sources["width"] == "pset"
        p = rec.parameters
        assert p.bottom_elevation.value == pytest.approx(0.0, abs=1e-3)
        assert p.top_elevation.value == pytest.approx(3.1, abs=1e-3)
        # the measured steps: 16 risers of 0.19375 m, 15 goings of 0.25 m
        steps = p.flights[0]
        assert len(steps.riser_heights) == 16 and max(abs(h - 0.19375) for h in steps.riser_heights) < 2e-3
        assert len(steps.goings) == 15 and max(abs(g - 0.25) for g in steps.goings) < 2e-3
        # Revit wrote the IfcStairFlight attributes in feet: flagged, not used
        feet = [a for a in rec.agreements if a.source == "IfcStairFlight.RiserHeight"]
        assert feet and feet[0].stated == pytest.approx(0.6357, abs=1e-3) and feet[0].feet == pytest.approx(0.19375, abs=1e-4)
        agree = check_rules(rec, [])
        bad = [r for r in agree if r.rule_id == "model.attributes_agree" and r.status == "fail"]
        assert len(bad) == 2 and all("feet" in r.message for r in bad)
        # verdicts: riser 193.75 mm is over DIN's 190 mm for buildings in general, within 200 mm for housing
        assert statuses(rec, "din18065-general.riser_height", ["din18065-general"]) == ["fail"]
        assert statuses(rec, "din18065-general.going", ["din18065-general"]) == ["fail"]
        assert statuses(rec, "din18065-housing.riser_height", ["din18065-housing"]) == ["pass"]
        assert statuses(rec, "neufert.step_rule", ["neufert"]) == ["pass"]  # 637.5 mm
        assert statuses(rec, "ibc.riser_height", ["ibc"]) == ["fail"]
        assert statuses(rec, "model.storey_height", []) == ["pass"]
        # the 900 mm handrail (Pset_RailingCommon.Height) is confirmed by its geometry above the pitch line;
        # the 1100 mm guard runs level along the floor above and is not taken for a handrail
        assert p.handrail_height.value == pytest.approx(0.9, abs=1e-6)
        rail = [a for a in rec.agreements if a.quantity == "handrail_height"]
        assert len(rail) == 1 and rail[0].measured == pytest.approx(0.9, abs=0.02)
        assert statuses(rec, "din18065-general.handrail_height", ["din18065-general"]) == ["pass"]


def test_office_a(office):
    assert len(office) == 2
    for rec in office:
        assert rec.predefined_type == "HALF_TURN_STAIR"
        assert [f.risers for f in rec.flights] == [12, 12] and [f.treads for f in rec.flights] == [11, 11]
        for f in rec.flights:
            assert f.riser_height == pytest.approx(0.1778, abs=1e-4)
            assert f.going == pytest.approx(0.28, abs=1e-6)
            assert f.width == pytest.approx(1.0, abs=1e-3)
        p = rec.parameters
        (landing,) = p.landings
        assert landing.elevation.value == pytest.approx(2.134, abs=2e-3)
        assert (landing.flight_below, landing.flight_above) == (0, 1)
        assert p.flights[0].direction[1] == pytest.approx(-p.flights[1].direction[1], abs=1e-6)  # a U turn
        res = check_rules(rec, ["neufert", "din18065-general", "ibc"])
        by = lambda rule: [r.status for r in res if r.rule_id == rule]  # noqa: E731
        for rule in ("din18065-general.riser_height", "din18065-general.going", "din18065-general.width",
                     "neufert.step_rule", "ibc.riser_height", "ibc.tread_depth", "ibc.width_under_50",
                     "model.treads", "model.landing_width", "model.flights_meet_landings", "model.storey_height"):
            assert set(by(rule)) == {"pass"}, rule
        assert by("ibc.width") == ["fail", "fail"]  # 1.0 m < 44 in


def test_jesse(jesse):
    assert [r.flights[0].risers for r in jesse] == [7, 10, 8, 7, 10]
    for rec in jesse:
        (f,) = rec.flights
        assert f.riser_height == pytest.approx(0.18, abs=1e-6)  # the file is in mm: 180 -> 0.18 m
        assert f.going == pytest.approx(0.23, abs=1e-6)
        assert f.width == pytest.approx(1.15, abs=5e-3) and f.sources["width"] == "geometry"
        assert statuses(rec, "din18065-general.going", ["din18065-general"]) == ["fail"]  # 230 < 260 mm
        assert statuses(rec, "din18065-housing.going", ["din18065-housing"]) == ["pass"]  # 230 mm is the limit
        assert statuses(rec, "neufert.step_rule", ["neufert"]) == ["pass"]  # 2 x 180 + 230 = 590 mm exactly
        assert statuses(rec, "uk-k.pitch", ["uk-k"]) == ["pass"]
    assert all(r.parameters.handrail_height.value == pytest.approx(0.9) for r in jesse)  # stated, 900 mm in a mm file
    tops = sorted(round(r.parameters.top_elevation.value, 2) for r in jesse)
    assert tops == [0.0, 0.0, 1.8, 1.8, 3.24]


def test_institute_geometry_only(institute):
    assert [r.name for r in institute] == ["Treppe-KG", "Treppe-EG", "Treppe-1-OG", "Treppe-2-OG"]
    for rec in institute:
        assert rec.predefined_type == "THREE_QUARTER_TURN_STAIR"
        assert [f.risers for f in rec.flights] == [8, 7, 7]  # 22 risers, 2 landings
        assert all(f.source == "geometry" for f in rec.flights)
        p = rec.parameters
        assert p.total_rise == pytest.approx(3.0, abs=1e-3)
        assert len(p.landings) == 2
        for f in rec.flights:
            assert f.riser_height == pytest.approx(3.0 / 22, abs=1e-3)
            assert f.going == pytest.approx(0.35, abs=5e-3)
            assert f.width == pytest.approx(1.5, abs=5e-3)
        res = check_rules(rec, ["neufert", "din18065-general"])
        by = lambda rule: [r.status for r in res if r.rule_id == rule]  # noqa: E731
        assert by("din18065-general.riser_height") == ["fail"] * 3  # 136 mm < 140 mm
        assert by("din18065-general.going") == ["pass"] * 3
        assert by("neufert.step_rule") == ["pass"] * 3  # 2 x 136.4 + 348.3 = 621 mm
        for rule in ("model.storey_height", "model.landing_width", "model.flights_meet_landings", "model.treads"):
            assert set(by(rule)) == {"pass"}, rule
        # the railings near these stairs are guards around the floor openings, not handrails along the flights
        assert p.handrail_height is None and by("din18065-general.handrail_height") == ["indeterminate"]


@pytest.mark.parametrize("parts, risers, riser", [
    (("bimserver-testfiles", "export1.ifc"), [13], 0.215),  # mm file, L winder, 0.06 m double faces
    (("bimserver-testfiles", "AC90R1-Jasmin-Sun-105-2x3.ifc"), [15], 0.193),  # U winder, 2.9 m storey
])
def test_archicad_winders(parts, risers, riser):
    recs = _read(*parts)
    for rec in recs:
        assert [f.risers for f in rec.flights] == risers
        assert rec.flights[0].riser_height == pytest.approx(riser, abs=1e-3)
        assert rec.parameters.flights[0].winder
        assert rec.flights[0].width == pytest.approx(1.0, abs=0.15)


def test_cli_on_duplex_writes_the_report(tmp_path, capsys):
    path = shared_file("web-ifc-tests", "duplex.ifc")
    out = tmp_path / "report.json"
    assert main(["check", str(path), "--code", "din18065-housing", "--json", str(out)]) == 1  # attributes in feet
    printed = capsys.readouterr().out
    assert "16 x 193.8 mm" in printed and "model.attributes_agree" in printed
    report = json.loads(out.read_text())
    assert report["codes"] == ["model", "din18065-housing"]
    stair = report["stairs"][0]
    assert stair["global_id"] == "0wkEuT1wr1kOyafLY4v_O1"
    f = stair["flights"][0]
    assert (f["risers"], f["source"]) == (16, "pset")
    assert f["riser_height"] == pytest.approx(0.19375) and f["going"] == pytest.approx(0.25) and f["width"] == pytest.approx(1.0)
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(report, json.loads(SCHEMA.read_text()))
    # without the model constraints, the housing code passes (headroom and handrail are not in the file)
    assert main(["check", str(path), "--code", "din18065-housing", "--no-constraints"]) == 0


# --------------------------------------------------------------------------- params JSON, bad input
def _straight(risers=16, rh=0.175, going=0.28, width=1.1):
    f = FlightModel(risers, risers - 1, rh, going, width, (0.0, 0.0, 0.0), (1.0, 0.0))
    return StairModel("straight_run_stair", "STRAIGHT_RUN_STAIR", "none", (f,), (), (0.0, risers * rh), name="S1")


def _half_turn():
    f1 = FlightModel(9, 8, 0.175, 0.28, 1.1, (0.0, 0.0, 0.0), (1.0, 0.0))
    x = f1.end[0]
    f2 = FlightModel(9, 8, 0.175, 0.28, 1.1, (x, 1.25, 9 * 0.175), (-1.0, 0.0))
    outline = ((x, -0.55), (x + 1.2, -0.55), (x + 1.2, 1.8), (x, 1.8))
    return StairModel("half_turn_stair_left", "HALF_TURN_STAIR", "left", (f1, f2),
                      (LandingModel(9 * 0.175, outline, 0.2, 0, 1),), (0.0, 18 * 0.175), handrail_height=0.95, name="U1")


def test_cli_params_json(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps([to_dict(_straight())]))
    out = tmp_path / "r.json"
    assert main(["check", str(good), "--code", "din18065-housing", "--code", "neufert", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["stairs"][0]["flights"][0]["source"] == "model" and report["status"] != "fail"
    steep = tmp_path / "steep.json"
    steep.write_text(json.dumps(to_dict(_straight(14, 0.2, 0.24))))
    assert main(["check", str(steep)]) == 1  # 200 mm riser, 240 mm going: DIN general fails


def test_bad_input_exits_2(tmp_path):
    assert main(["check", str(tmp_path / "missing.ifc")]) == 2
    junk = tmp_path / "junk.ifc"
    junk.write_text("not an ifc file")
    assert main(["check", str(junk)]) == 2
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"hello": 1}))
    assert main(["check", str(wrong)]) == 2
    good = tmp_path / "good.json"
    good.write_text(json.dumps(to_dict(_straight())))
    assert main(["check", str(good), "--code", "no-such-code"]) == 2
    from scan2ifc.rules.files import read_stairs

    with pytest.raises(ReadError, match="unsupported"):
        (tmp_path / "x.txt").write_text("x")
        read_stairs(tmp_path / "x.txt")


def test_ifc_without_stairs(tmp_path):
    import ifcopenshell.api

    f = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="empty")
    path = tmp_path / "empty.ifc"
    f.write(str(path))
    assert main(["check", str(path)]) == 2


# --------------------------------------------------------------------------- our own IFC: round trip and IDS
def _write_ifc():
    return write_ifc  # (a broken import fails here, it is not skipped)


def test_our_ifc_reads_back(tmp_path):
    write_ifc = _write_ifc()
    path = tmp_path / "ours.ifc"
    write_ifc([_straight(), _half_turn()], path)
    from scan2ifc.ifc.read import read_ifc_stairs

    recs = {r.name: r for r in read_ifc_stairs(path)}
    s, u = recs["S1"], recs["U1"]
    assert s.predefined_type == "STRAIGHT_RUN_STAIR" and u.predefined_type == "HALF_TURN_STAIR"
    (f,) = s.flights
    assert (f.risers, f.treads, f.source) == (16, 15, "pset")
    assert f.riser_height == pytest.approx(0.175) and f.going == pytest.approx(0.28) and f.width == pytest.approx(1.1)
    assert [g.risers for g in u.flights] == [9, 9]
    assert u.parameters.handrail_height.value == pytest.approx(0.95, abs=0.02)
    assert len(u.parameters.landings) == 1 and u.parameters.landings[0].elevation.value == pytest.approx(9 * 0.175, abs=1e-3)
    # our attributes, property sets and geometry agree
    for rec in (s, u):
        agree = [r for r in check_rules(rec, []) if r.rule_id == "model.attributes_agree"]
        assert agree and all(r.passed for r in agree), [r.message for r in agree if not r.passed]
        assert all(r.status == "pass" for r in check_rules(rec, [])
                   if r.rule_id in ("model.storey_height", "model.treads")), rec.name
    assert main(["check", str(path), "--code", "din18065-general", "--code", "neufert"]) == 0


def test_ids_on_our_ifc(tmp_path):
    from ifctester import ids

    write_ifc = _write_ifc()
    path = tmp_path / "ours.ifc"
    write_ifc([_straight(), _half_turn()], path)
    import ifcopenshell

    spec = ids.open(str(IDS), validate=True)
    model = ifcopenshell.open(str(path))
    spec.validate(model)
    failed = [(s.name, [str(r) for r in s.requirements if not r.status]) for s in spec.specifications if not s.status]
    assert not failed, failed
    # the IDS is not vacuous: a flight whose attributes are in feet (Revit's bug) fails it
    flight = model.by_type("IfcStairFlight")[0]
    flight.RiserHeight = 0.175 / 0.3048
    spec = ids.open(str(IDS))
    spec.validate(model)
    status = {s.name: s.status for s in spec.specifications}
    assert status["Flight dimensions"] is False and status["Stair type and place"] is True


def test_revit_feet_attributes_and_missing_psets(tmp_path):
    """Our IFC made to look like a Revit export (flight attributes in feet), then stripped of its
    property sets: the reader keeps the values that agree with the geometry and says where it took them."""
    import ifcopenshell
    import ifcopenshell.api
    import ifcopenshell.util.element as ue

    from scan2ifc.ifc.read import read_ifc_stairs

    write_ifc = _write_ifc()
    path = tmp_path / "ours.ifc"
    write_ifc([_straight()], path)
    model = ifcopenshell.open(str(path))
    (flight,) = model.by_type("IfcStairFlight")
    flight.RiserHeight = 0.175 / 0.3048
    flight.TreadLength = 0.28 / 0.3048
    feet = tmp_path / "feet.ifc"
    model.write(str(feet))
    (rec,) = read_ifc_stairs(feet)
    f = rec.flights[0]
    assert f.riser_height == pytest.approx(0.175) and f.source == "pset"
    bad = [r for r in check_rules(rec, []) if r.rule_id == "model.attributes_agree" and r.status == "fail"]
    assert len(bad) == 2 and all("exporter wrote feet" in r.message for r in bad)
    # no property sets at all: the geometry decides
    for el in (flight, model.by_type("IfcStair")[0]):
        for _name, props in ue.get_psets(el).items():
            ifcopenshell.api.pset.remove_pset(model, product=el, pset=model.by_id(props["id"]))
    bare = tmp_path / "bare.ifc"
    model.write(str(bare))
    (rec,) = read_ifc_stairs(bare)
    f = rec.flights[0]
    assert f.sources["riser_height"] == "geometry" and f.sources["going"] == "geometry"
    assert f.sources["risers"] == "attributes" and f.risers == 16
    assert f.riser_height == pytest.approx(0.175, abs=1e-4) and f.going == pytest.approx(0.28, abs=1e-4)
    assert f.width == pytest.approx(1.1, abs=1e-3) and f.sources["width"] == "geometry"
    assert any("disagrees with the geometry" in n for n in rec.notes)


def test_headroom_under_a_slab(tmp_path):
    """A 0.2 m slab whose underside is at 2.6 m over the first 1.02 m of a straight flight
    (16 x 0.175, going 0.28, from x = 0 up +x): the last pitch-line sample under it is at
    x = 1.00, where the nosing line is at 0.7 + (0.16 / 0.28) x 0.175 = 0.8 m, so the
    headroom is 2.6 - 0.8 = 1.8 m (DIN 18065 wants 2.0 m)."""
    import ifcopenshell
    import ifcopenshell.api
    import numpy as np

    from scan2ifc.ifc.read import read_ifc_stairs

    write_ifc = _write_ifc()
    path = tmp_path / "ours.ifc"
    write_ifc([_straight()], path)
    model = ifcopenshell.open(str(path))
    body = next(c for c in model.by_type("IfcGeometricRepresentationSubContext") if c.ContextIdentifier == "Body")
    slab = ifcopenshell.api.root.create_entity(model, ifc_class="IfcSlab", name="slab above")
    rep = ifcopenshell.api.geometry.add_wall_representation(model, context=body, length=2.02, height=0.2, thickness=3.0)
    ifcopenshell.api.geometry.assign_representation(model, product=slab, representation=rep)
    matrix = np.eye(4)
    matrix[:3, 3] = (-1.0, -1.5, 2.6)
    ifcopenshell.api.geometry.edit_object_placement(model, product=slab, matrix=matrix, is_si=True)
    ifcopenshell.api.spatial.assign_container(model, products=[slab], relating_structure=model.by_type("IfcBuildingStorey")[0])
    low = tmp_path / "low.ifc"
    model.write(str(low))
    (plain,) = read_ifc_stairs(low)
    assert plain.headroom is None  # not measured unless asked
    (rec,) = read_ifc_stairs(low, headroom=True)
    assert rec.headroom.value == pytest.approx(1.8, abs=1e-6)
    assert [r.status for r in check_rules(rec, ["din18065-general"]) if r.rule_id.endswith("headroom")] == ["fail"]
    (free,) = read_ifc_stairs(path, headroom=True)
    assert free.headroom is None  # nothing above the flight in the model: cannot be decided
    assert main(["check", str(low), "--headroom", "--code", "din18065-general"]) == 1


def test_duplex_headroom_under_the_ceiling():
    """The level-1 gypsum ceiling (underside 2.657 m) reaches over the foot of each duplex flight."""
    from scan2ifc.ifc.read import read_ifc_stairs

    for rec in read_ifc_stairs(shared_file("web-ifc-tests", "duplex.ifc"), headroom=True, railings=False):
        # the ceiling is above the first nosings (0.194 m and up), so the clearance is under 2.657 - 0.194 m
        assert 2.0 < rec.headroom.value < 2.657 - 0.19375
        assert [r.status for r in check_rules(rec, ["din18065-general"]) if r.rule_id.endswith("headroom")] == ["pass"]
