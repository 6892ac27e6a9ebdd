"""``--into``: the scanned stair added to the user's own IFC model, which otherwise stays as it was.

The user's models are the public ones in ../shared/data (duplex.ifc: IFC2X3,
metres, two straight stairs; AC20-FZK-Haus.ifc: IFC4, metres, a spiral stair;
IfcOpenHouse_IFC4.ifc: IFC4, millimetres, one entrance flight). The scanned
stairs are hand-made StairModels placed where a model's stair is (to be
recognised) or where the model has nothing (to be added), so the expected
answers are known without running the pipeline.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import ifcopenshell
import ifcopenshell.util.element as ue
import ifcopenshell.util.placement as up
import ifcopenshell.validate
import numpy as np
import pytest
from conftest import shared_file

from scan2ifc.errors import ParameterError
from scan2ifc.ifc.locate import element_boxes
from scan2ifc.ifc.merge import merge_into
from scan2ifc.ifc.read import read_ifc_stairs
from scan2ifc.types import FlightModel, StairModel


# --------------------------------------------------------------------------- helpers
def _straight(start, direction, risers=16, riser=0.19, going=0.26, width=1.0, name="") -> StairModel:
    fl = FlightModel(risers, risers - 1, riser, going, width, tuple(start), tuple(direction))
    return StairModel("STRAIGHT", "STRAIGHT_RUN_STAIR", "none", (fl,), (), (start[2], start[2] + risers * riser),
                      handrail_height=0.9, name=name)


def _like(record, risers=None) -> StairModel:
    """A scanned stair where the model's stair is, with its numbers (``risers`` to make one disagree)."""
    (f,) = record.parameters.flights
    n = risers or f.risers
    fl = FlightModel(n, n - 1, f.riser_height.value, f.going.value, f.width.value, f.start, f.direction)
    p = record.parameters
    return StairModel("STRAIGHT", "STRAIGHT_RUN_STAIR", "none", (fl,), (), (p.bottom_elevation.value, p.top_elevation.value))


def _value(v):
    if isinstance(v, ifcopenshell.entity_instance):
        return ("#", v.id()) if v.id() else (v.is_a(), _value(v.wrappedValue))
    if isinstance(v, (tuple, list)):
        return tuple(_value(x) for x in v)
    return v


def _snapshot(f) -> dict:
    """Every entity's class and attribute values (references by id)."""
    return {e.id(): (e.is_a(), tuple(_value(v) for v in e)) for e in f}


def _errors(f) -> set[str]:
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(f, log)
    return {str(s) for s in log.statements}


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _unchanged(before: dict, after) -> None:
    for eid, (cls, attrs) in before.items():
        e = after.by_id(eid)  # raises when an original entity is gone
        assert (e.is_a(), tuple(_value(v) for v in e)) == (cls, attrs), f"#{eid} changed"


class Model:
    """A user's model read once: its path, entities, validation errors and stairs."""

    def __init__(self, *parts):
        self.path = shared_file(*parts)
        self.file = ifcopenshell.open(str(self.path))
        self.snapshot = _snapshot(self.file)
        self.errors = _errors(self.file)
        self.stairs = read_ifc_stairs(self.path, railings=False)
        self.digest = _digest(self.path)

    def check_output(self, out):
        """The output keeps every original entity as it was, validates with no new error, and the input is untouched."""
        merged = ifcopenshell.open(str(out))
        assert merged.schema == self.file.schema
        _unchanged(self.snapshot, merged)
        assert _errors(merged) - self.errors == set()
        assert _digest(self.path) == self.digest
        return merged


@pytest.fixture(scope="module")
def duplex():
    return Model("web-ifc-tests", "duplex.ifc")


@pytest.fixture(scope="module")
def haus():
    return Model("web-ifc-tests", "AC20-FZK-Haus.ifc")


def _storey_of(merged, gid):
    return ue.get_container(merged.by_guid(gid))


def _box_close(box, lo, hi, tol=0.02):
    assert np.allclose(box[0], lo, atol=tol) and np.allclose(box[1], hi, atol=tol), (box, lo, hi)


# --------------------------------------------------------------------------- duplex (IFC2X3)
def test_duplex_stairs_recognised_new_ones_added(duplex, tmp_path):
    a, b = duplex.stairs
    models = [
        _like(a),  # where stair a is, with its numbers: recognised, agrees
        _like(b, risers=18),  # where stair b is, two risers more: recognised, disagrees
        _straight((-30.0, -30.0, 3.1), (0.0, 1.0), risers=15, riser=0.193),  # outside, from Level 2
        _straight((-35.0, -30.0, 1.0), (1.0, 0.0), risers=6, riser=0.18),  # at +1.0 m: no storey there
    ]
    out = tmp_path / "duplex+stair.ifc"
    result = merge_into(duplex.path, models, out, guid_seed="test")

    assert [(r.index, r.global_id, r.name) for r in result.recognised] == [(0, a.global_id, a.name), (1, b.global_id, b.name)]
    first, second = result.recognised
    assert first.agrees and [c.quantity for c in first.comparisons] == ["risers", "riser_height", "going"]
    risers = {c.quantity: c for c in second.comparisons}
    assert not second.agrees and not risers["risers"].agrees and (risers["risers"].model, risers["risers"].scan) == (16, 18)
    assert risers["riser_height"].agrees and risers["going"].agrees
    assert result.targets[0].global_id == a.global_id and result.targets[1].global_id == b.global_id

    merged = duplex.check_output(out)
    assert len(merged.by_type("IfcStair")) == 4  # two recognised (not duplicated) + two added
    on_level2, on_new = result.added
    assert (on_level2.index, on_level2.storey_name, on_level2.new_storey) == (2, "Level 2", False)
    assert _storey_of(merged, on_level2.global_id).Name == "Level 2"
    assert on_new.new_storey and math.isclose(on_new.storey_elevation, 1.0)
    storey = _storey_of(merged, on_new.global_id)
    assert storey.GlobalId == on_new.storey_global_id and math.isclose(up.get_local_placement(storey.ObjectPlacement)[2, 3], 1.0)
    assert ue.get_aggregate(storey) == merged.by_type("IfcBuilding")[0]
    assert len(merged.by_type("IfcBuildingStorey")) == len(duplex.file.by_type("IfcBuildingStorey")) + 1

    # IFC2X3 spelling of the flight, geometry where the scan put it
    stair = merged.by_guid(on_level2.global_id)
    (flight,) = [p for p in ue.get_decomposition(stair) if p.is_a("IfcStairFlight")]
    assert flight.NumberOfRiser == 15 and math.isclose(flight.RiserHeight, 0.193)
    assert stair.ShapeType == "STRAIGHT_RUN_STAIR" and stair.OwnerHistory.ChangeAction == "ADDED"
    box = element_boxes(out, [on_level2.global_id])[on_level2.global_id]
    _box_close(box, (-30.5, -30.0, 3.1), (-29.5, -30.0 + 14 * 0.26, 3.1 + 15 * 0.193 + 0.9 + 0.02), tol=0.06)


def test_same_scan_same_file(duplex, tmp_path):
    m = [_straight((-30.0, -30.0, 0.0), (0.0, 1.0))]
    merge_into(duplex.path, m, tmp_path / "a.ifc", guid_seed="s")
    merge_into(duplex.path, m, tmp_path / "b.ifc", guid_seed="s")
    assert _digest(tmp_path / "a.ifc") == _digest(tmp_path / "b.ifc")


# --------------------------------------------------------------------------- FZK-Haus (IFC4)
def test_haus_stair_recognised_new_one_added(haus, tmp_path):
    (spiral,) = haus.stairs
    models = [_straight((20.0, 20.0, 2.7), (1.0, 0.0), risers=8, riser=0.17), _like(spiral)]
    out = tmp_path / "haus+stair.ifc"
    result = merge_into(haus.path, models, out, guid_seed="haus")
    assert [(r.index, r.global_id) for r in result.recognised] == [(1, spiral.global_id)]
    (added,) = result.added
    assert added.storey_name == "Dachgeschoss" and not added.new_storey
    merged = haus.check_output(out)
    assert _storey_of(merged, added.global_id).Name == "Dachgeschoss"
    assert merged.by_guid(added.global_id).PredefinedType == "STRAIGHT_RUN_STAIR"
    # the copied geometry uses the model's own contexts: no second project, site, building or context
    for cls in ("IfcProject", "IfcSite", "IfcBuilding", "IfcGeometricRepresentationContext"):
        assert len(merged.by_type(cls)) == len(haus.file.by_type(cls)), cls


# --------------------------------------------------------------------------- units and georeferencing
def test_millimetres_and_map_conversion(tmp_path):
    import ifcopenshell.api.georeference

    src = shared_file("web-ifc-tests", "IfcOpenHouse_IFC4.ifc")
    f = ifcopenshell.open(str(src))
    assert ifcopenshell.util.unit.calculate_unit_scale(f) == 0.001
    # georeference a copy: engineering (0, 0) is at E 500000 m, N 5600000 m, 100 m high, x axis turned 30 degrees
    ifcopenshell.api.georeference.add_georeferencing(f)
    angle = math.radians(30.0)
    ifcopenshell.api.georeference.edit_georeferencing(f, coordinate_operation={
        "Eastings": 500000e3, "Northings": 5600000e3, "OrthogonalHeight": 100e3,  # project units (mm)
        "XAxisAbscissa": math.cos(angle), "XAxisOrdinate": math.sin(angle), "Scale": 1.0})
    model = tmp_path / "house_geo.ifc"
    f.write(str(model))
    before = _snapshot(ifcopenshell.open(str(model)))
    errors = _errors(ifcopenshell.open(str(model)))

    local_start, local_dir = np.array([10.0, -8.0]), np.array([0.0, 1.0])
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    world = np.array([500000.0, 5600000.0]) + rot @ local_start
    stair = _straight((*world, 100.0), tuple(rot @ local_dir), risers=4, riser=0.175, going=0.28, width=0.9)
    out = tmp_path / "house+stair.ifc"
    result = merge_into(model, [stair], out, guid_seed="geo")
    assert result.georeferenced and result.unit_scale == 0.001
    (added,) = result.added
    assert not added.new_storey and abs(added.storey_elevation) < 0.1

    merged = ifcopenshell.open(str(out))
    _unchanged(before, merged)
    assert _errors(merged) - errors == set()
    new = merged.by_guid(added.global_id)
    (flight,) = [p for p in ue.get_decomposition(new) if p.is_a("IfcStairFlight")]
    assert math.isclose(flight.RiserHeight, 175.0) and math.isclose(flight.TreadLength, 280.0)  # millimetres
    assert math.isclose(ue.get_pset(flight, "Pset_StairFlightCommon", "RiserHeight"), 175.0)
    # in engineering coordinates (boxes are metres): the map conversion undone
    box = element_boxes(out, [flight.GlobalId])[flight.GlobalId]
    _box_close(box, (9.55, -8.0, 0.0), (10.45, -8.0 + 3 * 0.28, 3 * 0.175), tol=0.01)  # the top step is the floor above
    # and read back through the map conversion, the stair is where the scan saw it
    (back,) = [r for r in read_ifc_stairs(out, railings=False) if r.global_id == added.global_id]
    assert np.allclose(back.parameters.flights[0].start[:2], world, atol=0.01)
    assert math.isclose(back.parameters.bottom_elevation.value, 100.0, abs_tol=0.01)


def test_the_model_itself_is_never_the_output(tmp_path):
    src = shared_file("web-ifc-tests", "IfcOpenHouse_IFC4.ifc")
    copy = tmp_path / "house.ifc"
    copy.write_bytes(src.read_bytes())
    with pytest.raises(ParameterError, match="never changed"):
        merge_into(copy, [_straight((30.0, 30.0, 0.0), (1.0, 0.0))], copy)
    assert copy.read_bytes() == src.read_bytes()


# --------------------------------------------------------------------------- end to end
@pytest.mark.slow
def test_cli_into_a_georeferenced_model(tmp_path):
    """``scan2ifc samples/straight.laz --into model.ifc -o out.ifc --bcf issues.bcfzip``, then the same stair again.

    The sample scan is in survey coordinates (E 135181, N 291777, floor at 36.594 m); the
    model, IfcOpenHouse in millimetres, is georeferenced so that its storey at 0 is that
    floor and the scan lands about 20 m beside the house.
    """
    import json

    import bcf.bcfxml
    import ifcopenshell.api.georeference

    from scan2ifc.cli import main
    from scan2ifc.types import stair_model_from_dict

    scan = Path(__file__).resolve().parents[1] / "samples" / "straight.laz"
    truth = json.loads(scan.with_suffix("").with_suffix(".truth.json").read_text())
    east, north, floor = truth["scene"]["offset"]
    src = shared_file("web-ifc-tests", "IfcOpenHouse_IFC4.ifc")
    f = ifcopenshell.open(str(src))
    ifcopenshell.api.georeference.add_georeferencing(f)
    ifcopenshell.api.georeference.edit_georeferencing(f, coordinate_operation={
        "Eastings": (east - 20.0) * 1000, "Northings": (north - 20.0) * 1000, "OrthogonalHeight": floor * 1000,
        "XAxisAbscissa": 1.0, "XAxisOrdinate": 0.0, "Scale": 1.0})
    model = tmp_path / "house_geo.ifc"
    f.write(str(model))
    before, errors = _snapshot(ifcopenshell.open(str(model))), _errors(ifcopenshell.open(str(model)))

    out, issues, js = tmp_path / "house+stair.ifc", tmp_path / "issues.bcfzip", tmp_path / "stair.json"
    rc = main([str(scan), "--into", str(model), "-o", str(out), "--bcf", str(issues), "--json", str(js),
               "--code", "din18065-general"])
    doc = json.loads(js.read_text())
    statuses = [r["status"] for r in doc["checks"][0]]
    assert rc == (1 if "fail" in statuses else 0)
    merged = ifcopenshell.open(str(out))
    _unchanged(before, merged)
    assert _errors(merged) - errors == set()
    (new,) = [s for s in merged.by_type("IfcStair")]
    storey = ue.get_container(new)
    assert storey.GlobalId in {s.GlobalId for s in f.by_type("IfcBuildingStorey")}  # the model's own storey at 0
    # the BCF topics point at the added stair's elements
    b = bcf.bcfxml.load(issues)
    topics = dict(b.topics)
    assert len(topics) == sum(s != "pass" for s in statuses)
    ours = {new.GlobalId} | {p.GlobalId for p in ue.get_decomposition(new)}
    for t in topics.values():
        for vp in t.viewpoints.values():
            assert set(vp.get_selected_guids()) <= ours
    b.close()

    # adding the same scan again: the stair is recognised, not duplicated, and agrees with itself
    models = [stair_model_from_dict(m) for m in doc["models"]]
    again = merge_into(out, models, tmp_path / "again.ifc", guid_seed="again")
    assert not again.added and [r.global_id for r in again.recognised] == [new.GlobalId]
    assert again.recognised[0].agrees


def test_a_scan_far_from_the_model_is_warned_about(tmp_path, caplog):
    """Survey coordinates into a model without georeferencing: added where told, with a warning."""
    src = shared_file("web-ifc-tests", "IfcOpenHouse_IFC4.ifc")
    with caplog.at_level("WARNING", logger="scan2ifc.ifc.merge"):
        result = merge_into(src, [_straight((135181.0, 291777.0, 0.0), (1.0, 0.0))], tmp_path / "far.ifc")
    assert len(result.added) == 1 and not result.georeferenced
    assert "no IfcMapConversion" in caplog.text and "stair 1" in caplog.text
