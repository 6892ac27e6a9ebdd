"""BCF issues of the checks that did not pass: one topic per rule, GUIDs of real elements, viewpoints at them.

Every file is read back with IfcOpenShell's BCF library (bcf-client) and the
GlobalIds it names are looked up in the IFC with ifcopenshell.
"""

from __future__ import annotations

import uuid

import bcf.bcfxml as bcf_client
import ifcopenshell
import ifcopenshell.util.element
import numpy as np
import pytest
from conftest import shared_file

from scan2ifc.cli import main
from scan2ifc.export.bcf import NAMESPACE, camera, export_bcf
from scan2ifc.ifc import write_ifc
from scan2ifc.ifc.locate import element_boxes, stair_targets
from scan2ifc.rules import check_rules, results_to_rows
from scan2ifc.types import FlightModel, LandingModel, StairModel

CODES = ["din18065-general"]


def _half_turn(riser=0.21, going=0.22) -> StairModel:
    """Two flights and a landing; the risers and goings break DIN 18065 (14-19 cm, 26-37 cm)."""
    n = 8
    f1 = FlightModel(n, n - 1, riser, going, 1.0, (10.0, 20.0, 0.0), (1.0, 0.0))
    run = (n - 1) * going
    z = n * riser
    f2 = FlightModel(n, n - 1, riser, going, 1.0, (10.0 + run, 22.1, z), (-1.0, 0.0))
    land = LandingModel(z, ((10.0 + run, 19.5), (11.2 + run, 19.5), (11.2 + run, 22.6), (10.0 + run, 22.6)),
                        flight_below=0, flight_above=1)
    return StairModel("HALF_TURN", "HALF_TURN_STAIR", "left", (f1, f2), (land,), (0.0, 2 * z))


def _read(path):
    """The topics of a BCF file, read whole (the library reads lazily from the zip it closes with the object)."""
    b = bcf_client.load(path)
    topics = dict(b.topics)
    for t in topics.values():
        assert t.markup is not None and t.viewpoints is not None
    b.close()
    return topics


@pytest.fixture()
def written(tmp_path):
    model = _half_turn()
    results = check_rules(model, CODES)
    ifc = tmp_path / "stair.ifc"
    write_ifc([model], ifc, checks=[results_to_rows(results)], guid_seed="bcf-test")
    return ifc, results


def test_one_topic_per_rule_that_did_not_pass(written, tmp_path):
    ifc, results = written
    (target,) = stair_targets(ifc)
    out = tmp_path / "issues.bcfzip"
    n = export_bcf(out, ifc, [(target, results)])
    bad = [r for r in results if r.status != "pass"]
    assert {r.status for r in bad} == {"fail", "indeterminate"}  # both kinds are exercised
    topics = _read(out)
    assert n == len(topics) == len(bad)
    model = ifcopenshell.open(str(ifc))
    by_rule = {}
    for guid, t in topics.items():
        (vp,) = t.viewpoints.values()
        (gid,) = vp.get_selected_guids()
        el = model.by_guid(gid)  # raises when the GlobalId is not in the IFC
        rule = t.topic.title.split(": ", 1)[1].split(" (", 1)[0]
        by_rule.setdefault(rule, []).append(el)
        # deterministic topic GUIDs: uuid5 of the rule id and the element's GlobalId
        assert guid == str(uuid.uuid5(NAMESPACE, f"{rule}\x1f{gid}"))
        assert t.topic.topic_status == "Open" and t.topic.creation_date.year == 2000
        assert gid in t.topic.description
    for r in bad:
        els = by_rule[r.rule_id]
        if r.flight is None:
            assert [e.is_a() for e in els] == ["IfcStair"]
        else:  # a flight's rule points at that flight (Index is 1-based)
            flight = next(e for e in els if e.is_a("IfcStairFlight")
                          and ifcopenshell.util.element.get_pset(e, "Scan2Ifc_StairFlight", "Index") == r.flight + 1)
            assert flight.GlobalId == target.flights[r.flight]
    riser = next(t for t in topics.values() if "riser_height (flight 1" in t.topic.title)
    assert "210.0 mm" in riser.topic.description and "140..190 mm" in riser.topic.description
    assert "DIN 18065" in riser.topic.description


def test_viewpoints_look_at_the_element(written, tmp_path):
    ifc, results = written
    (target,) = stair_targets(ifc)
    out = tmp_path / "issues.bcfzip"
    export_bcf(out, ifc, [(target, results)])
    for t in _read(out).values():
        (vp,) = t.viewpoints.values()
        (gid,) = vp.get_selected_guids()
        cam = vp.visualization_info.perspective_camera
        assert cam is not None and cam.field_of_view == 60.0
        lo, hi = (np.array(c) for c in element_boxes(ifc, [gid])[gid])
        pos = np.array([cam.camera_view_point.x, cam.camera_view_point.y, cam.camera_view_point.z])
        d = np.array([cam.camera_direction.x, cam.camera_direction.y, cam.camera_direction.z])
        up = np.array([cam.camera_up_vector.x, cam.camera_up_vector.y, cam.camera_up_vector.z])
        to_centre = (lo + hi) / 2 - pos
        dist = np.linalg.norm(to_centre)
        assert np.allclose(to_centre / dist, d / np.linalg.norm(d), atol=1e-9)  # aimed at the centre
        assert abs(d @ up) < 1e-9 and up[2] > 0
        # outside the box, and the whole box within the 60 degree view
        assert not np.all((pos >= lo) & (pos <= hi))
        assert np.linalg.norm(hi - lo) / 2 <= dist * np.sin(np.radians(30))


def test_camera_fits_the_box():
    pos, d, _ = camera(((0.0, 0.0, 0.0), (4.0, 2.0, 3.0)))
    centre = np.array([2.0, 1.0, 1.5])
    assert np.allclose(pos + np.linalg.norm(centre - pos) * d, centre)
    assert np.linalg.norm(centre - pos) > np.linalg.norm([4.0, 2.0, 3.0])  # radius / sin 30 deg = the diagonal


def test_same_input_same_bytes(written, tmp_path, monkeypatch):
    ifc, results = written
    (target,) = stair_targets(ifc)
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    a, b = tmp_path / "a.bcfzip", tmp_path / "b.bcfzip"
    export_bcf(a, ifc, [(target, results)])
    export_bcf(b, ifc, [(target, results)])
    assert a.read_bytes() == b.read_bytes()
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    export_bcf(b, ifc, [(target, results)])
    assert {t.topic.creation_date.year for t in _read(b).values()} == {2023}
    assert set(_read(a)) == set(_read(b))  # the dates differ, the GUIDs do not


def test_check_command_writes_bcf(written, tmp_path):
    ifc, _ = written
    out, js = tmp_path / "check.bcfzip", tmp_path / "check.json"
    rc = main(["check", str(ifc), "--code", CODES[0], "--bcf", str(out), "--json", str(js)])
    assert rc == 1  # a rule fails
    import json

    report = json.loads(js.read_text())
    s = report["summary"]
    topics = _read(out)
    assert len(topics) == s["fail"] + s["indeterminate"]
    model = ifcopenshell.open(str(ifc))
    for t in topics.values():
        (vp,) = t.viewpoints.values()
        assert model.by_guid(vp.get_selected_guids()[0]).is_a() in ("IfcStair", "IfcStairFlight")


def test_check_bcf_on_a_third_party_model(tmp_path):
    path = shared_file("web-ifc-tests", "duplex.ifc")
    out = tmp_path / "duplex.bcfzip"
    main(["check", str(path), "--code", "ibc", "--no-railings", "--bcf", str(out)])
    topics = _read(out)
    assert topics
    model = ifcopenshell.open(str(path))
    names = {model.by_guid(vp.get_selected_guids()[0]).is_a() for t in topics.values() for vp in t.viewpoints.values()}
    assert names <= {"IfcStair", "IfcStairFlight"}
    cams = [vp.visualization_info.perspective_camera for t in topics.values() for vp in t.viewpoints.values()]
    assert all(c is not None for c in cams)  # every element has a body to aim at


def test_bcf_of_a_json_check_is_refused(tmp_path):
    from scan2ifc.errors import ParameterError
    from scan2ifc.export.bcf import export_check_bcf

    with pytest.raises(ParameterError, match="IFC"):
        export_check_bcf(tmp_path / "x.bcfzip", tmp_path / "params.json", [])


def test_targets_follow_the_models_and_their_flights(tmp_path):
    """Two stairs in one file: each rule result goes to its own stair's flight, by the flight's Index."""
    a, b = _half_turn(), _half_turn(riser=0.17, going=0.29)
    b = StairModel(b.template, b.stair_type, b.turn,
                   tuple(FlightModel(f.risers, f.treads, f.riser_height, f.going, f.width,
                                     (f.start[0] + 10.0, f.start[1], f.start[2]), f.direction) for f in b.flights),
                   tuple(LandingModel(l.elevation, tuple((x + 10.0, y) for x, y in l.outline), l.thickness,
                                      l.flight_below, l.flight_above) for l in b.landings),
                   b.storey_elevations)
    ifc = tmp_path / "two.ifc"
    write_ifc([a, b], ifc, guid_seed="two")
    ta, tb = stair_targets(ifc)
    model = ifcopenshell.open(str(ifc))
    for target, m in ((ta, a), (tb, b)):
        stair = model.by_guid(target.global_id)
        assert target.element(None) == stair.GlobalId
        for k, fl in enumerate(m.flights):
            el = model.by_guid(target.element(k))
            assert ifcopenshell.util.element.get_aggregate(el) == stair
            box = element_boxes(ifc, [el.GlobalId])[el.GlobalId]
            assert box[0][2] == pytest.approx(fl.start[2], abs=1e-6)  # flight k starts at its own height
        assert target.element(len(m.flights)) == stair.GlobalId  # a flight the file lacks: the stair
    assert {ta.global_id, *ta.flights}.isdisjoint({tb.global_id, *tb.flights})


@pytest.mark.slow
def test_run_writes_bcf_about_its_own_ifc(tmp_path):
    """``scan2ifc samples/straight.laz -o stair.ifc --bcf issues.bcfzip``: one topic per rule that did not pass."""
    import json
    from pathlib import Path

    scan = Path(__file__).resolve().parents[1] / "samples" / "straight.laz"
    out, issues, js = tmp_path / "stair.ifc", tmp_path / "issues.bcfzip", tmp_path / "stair.json"
    main([str(scan), "-o", str(out), "--bcf", str(issues), "--json", str(js), "--code", "ibc"])
    statuses = [r["status"] for r in json.loads(js.read_text())["checks"][0]]
    topics = _read(issues)
    assert len(topics) == sum(s != "pass" for s in statuses) > 0
    model = ifcopenshell.open(str(out))
    for t in topics.values():
        (vp,) = t.viewpoints.values()
        assert model.by_guid(vp.get_selected_guids()[0]).is_a() in ("IfcStair", "IfcStairFlight")
        assert vp.visualization_info.perspective_camera is not None
