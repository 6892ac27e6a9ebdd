"""The parametric stair as open data: types, materials, stored constraints and `scan2ifc check` on them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import ifcopenshell
import ifcopenshell.api.constraint
import ifcopenshell.api.pset
import ifcopenshell.api.type
import ifcopenshell.util.constraint
import ifcopenshell.util.element as ue
import ifcopenshell.validate
import pytest
from conftest import shared_file

from scan2ifc.cli import main
from scan2ifc.design.templates import load_templates
from scan2ifc.ifc import build_ifc, write_ifc
from scan2ifc.ifc.constraints import read_metrics
from scan2ifc.rules import check_rules, results_to_rows
from scan2ifc.rules.files import check_file
from scan2ifc.types import Flight, Measured, StairParameters

REPO = Path(__file__).resolve().parents[1]
IDS = REPO / "templates" / "ids" / "scan2ifc_stair.ids"
TEMPLATES = load_templates()
CODES = ("neufert", "din18065-general", "ibc", "uk-k", "ada")


def _model(name="HALF_TURN_STAIR_LEFT", top=2.8, **values):
    v = {k: 8 for k in TEMPLATES[name].parameters if k.startswith("risers_")}
    v.update(values)
    return TEMPLATES[name].build(v, top_elevation=top, handrail_height=0.9, name=name)


def _rows(m, codes=CODES):
    return results_to_rows(check_rules(m, codes))


def _stair_constraints(stair):
    objs = set(ifcopenshell.util.constraint.get_constraints(stair))
    for part in ue.get_decomposition(stair):
        objs |= set(ifcopenshell.util.constraint.get_constraints(part))
    return objs


def _errors(f):
    lg = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(f, lg, express_rules=True)
    return [s for s in lg.statements if s.get("level", "ERROR") in ("ERROR", "error")]


# --------------------------------------------------------------------------- types
def test_one_type_per_design_and_identical_flights_share_one():
    a, b = _model(), _model()
    c = _model(going=0.3)
    f = build_ifc([a, b, c], checks=None)
    stairs = f.by_type("IfcStair")
    types = [ue.get_type(s) for s in stairs]
    assert types[0] == types[1] != types[2] and len(f.by_type("IfcStairType")) == 2
    st = types[0]
    assert st.PredefinedType == "HALF_TURN_STAIR" and stairs[0].PredefinedType == "HALF_TURN_STAIR"
    design = ue.get_psets(st)["Scan2Ifc_StairType"]
    assert design["Template"] == "HALF_TURN_STAIR_LEFT" and design["TurnDirection"] == "left"
    assert design["RiserHeight"] == pytest.approx(2.8 / 16) and design["Going"] == pytest.approx(0.28)
    assert "half-space" in design["LandingRule"] and design["Material"] == "Concrete"
    assert ue.get_psets(types[2])["Scan2Ifc_StairType"]["Going"] == pytest.approx(0.3)
    # two identical flights of a stair, and those of the equal stair, share one type
    flights = [p for p in ue.get_decomposition(stairs[0]) if p.is_a("IfcStairFlight")]
    assert len({ue.get_type(p) for p in flights}) == 1 and flights[0].PredefinedType == "STRAIGHT"
    assert len(f.by_type("IfcStairFlightType")) == 2
    (landing,) = [p for p in ue.get_decomposition(stairs[0]) if p.is_a("IfcSlab")]
    lt = ue.get_type(landing)
    assert lt.is_a("IfcSlabType") and lt.PredefinedType == "LANDING" and landing.PredefinedType == "LANDING"
    # the types are declared in the project
    declared = {d for rel in f.by_type("IfcRelDeclares") for d in rel.RelatedDefinitions}
    assert set(f.by_type("IfcTypeObject")) <= declared


def test_instances_keep_their_values():
    m = _model()
    f1 = m.flights[0]
    # a flight measured 2 mm off the design keeps its own value; its type holds the design's
    import dataclasses

    m2 = dataclasses.replace(m, flights=(dataclasses.replace(f1, riser_height=f1.riser_height + 0.002),) + m.flights[1:])
    f = build_ifc([m2])
    flights = sorted(f.by_type("IfcStairFlight"), key=lambda e: e.Name)
    own = [ue.get_psets(p)["Pset_StairFlightCommon"]["RiserHeight"] for p in flights]
    assert own[0] == pytest.approx(f1.riser_height + 0.002) and own[1] == pytest.approx(f1.riser_height)
    assert ue.get_type(flights[0]) != ue.get_type(flights[1])
    stair_type = ue.get_type(f.by_type("IfcStair")[0])
    assert ue.get_psets(stair_type)["Scan2Ifc_StairType"]["RiserHeight"] == pytest.approx(m2.flights[0].riser_height)


def test_winder_userdefined_and_schema_4x3():
    m = _model("QUARTER_WINDING_STAIR_LEFT")
    f = build_ifc([m], schema="IFC4X3", checks=[_rows(m)])
    assert _errors(f) == []
    kinds = {ue.get_type(p).PredefinedType for p in f.by_type("IfcStairFlight")}
    assert kinds == {"STRAIGHT", "WINDER"}
    u = _model("THREE_STRAIGHT_RUN_STAIR")
    fu = build_ifc([u])
    st = ue.get_type(fu.by_type("IfcStair")[0])
    assert st.PredefinedType == "USERDEFINED" and st.ElementType == "THREE_STRAIGHT_RUN_STAIR"


# --------------------------------------------------------------------------- materials
def _with_open_risers(m, open_risers: bool):
    flights = tuple(Flight(fl.risers, fl.treads, (fl.riser_height,) * fl.risers, (fl.going,) * fl.treads,
                           Measured(fl.riser_height), Measured(fl.going), Measured(fl.width), fl.direction,
                           fl.start, fl.end, open_risers=open_risers) for fl in m.flights)
    import dataclasses

    return dataclasses.replace(m, measured=StairParameters(flights=flights))


def _materials(f):
    out = {}
    for e in f.by_type("IfcElement"):
        direct = [r.RelatingMaterial for r in e.HasAssociations if r.is_a("IfcRelAssociatesMaterial")]
        assert direct, f"{e} has no material of its own"
        mat = ue.get_material(e, should_skip_usage=True)
        names = {m.Name for m in ue.get_materials(e)} if not mat.is_a("IfcMaterial") else {mat.Name}
        out[e.Name] = (direct[0].is_a(), names)
    return out


def test_material_from_the_construction():
    m = _model("STRAIGHT_RUN_STAIR", risers_1=16)
    concrete = _materials(build_ifc([m]))
    assert concrete["Flight 1"] == ("IfcMaterialLayerSetUsage", {"Concrete"})
    assert concrete["STRAIGHT_RUN_STAIR"] == ("IfcMaterial", {"Concrete"})
    assert concrete["Handrail 1"] == ("IfcMaterialProfileSetUsage", {"Steel"})
    steel = _materials(build_ifc([_with_open_risers(m, True)]))
    assert steel["Flight 1"] == ("IfcMaterial", {"Steel"})
    assert _materials(build_ifc([_with_open_risers(m, False)]))["Flight 1"][1] == {"Concrete"}
    timber = _materials(build_ifc([_with_open_risers(m, True)], material="timber"))
    assert all(names == {"Timber"} for _, names in timber.values())


def test_layer_sets_carry_waist_and_landing_thickness():
    m = _model(waist=0.18, landing_thickness=0.22)
    f = build_ifc([m])
    flight = f.by_type("IfcStairFlight")[0]
    (layer,) = ue.get_material(ue.get_type(flight)).MaterialLayers
    assert layer.LayerThickness == pytest.approx(0.18) and layer.Name == "Waist"
    slab = f.by_type("IfcSlab")[0]
    usage = ue.get_material(slab)
    assert usage.is_a("IfcMaterialLayerSetUsage") and usage.LayerSetDirection == "AXIS3"
    assert usage.DirectionSense == "NEGATIVE"
    assert usage.ForLayerSet.MaterialLayers[0].LayerThickness == pytest.approx(0.22)
    assert usage.ForLayerSet == ue.get_material(ue.get_type(slab))
    rail = f.by_type("IfcRailing")[0]
    (profile,) = ue.get_material(ue.get_type(rail)).MaterialProfiles
    assert profile.Profile.Radius == pytest.approx(0.02)


def test_bad_material():
    from scan2ifc.errors import ParameterError

    with pytest.raises(ParameterError, match="material"):
        build_ifc([_model()], material="marble")


def test_run_material_option_reaches_the_ifc_settings(monkeypatch):
    from scan2ifc import pipeline
    from scan2ifc.pipeline import default_config

    assert default_config()["ifc"]["material"] == "auto"
    seen = {}

    def fake(scan, output, *, config=None, **kw):
        seen["config"] = config
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "run_pipeline", fake)
    with pytest.raises(SystemExit):
        main(["run", "scan.laz", "-o", "x.ifc", "--material", "timber"])
    assert seen["config"]["ifc"]["material"] == "timber"


# --------------------------------------------------------------------------- constraints
def _rule_list(template: str, codes) -> tuple[int, int]:
    """Design rules and code rules as the data files state them, read without scan2ifc."""
    tpl = json.loads((REPO / "templates" / "stairs" / f"{template.lower()}.json").read_text())
    # the stated constraints, and each parameter's range (a landing's only where the layout has a landing)
    has_landing = any(p["part"] == "landing" for p in tpl["layout"])
    ranges = [k for k, p in tpl["parameters"].items() if (p.get("min") is not None or p.get("max") is not None)
              and (has_landing or not k.startswith("landing_"))]
    code = sum(len(json.loads((REPO / "templates" / "codes" / f"{c}.json").read_text())["rules"]) for c in codes)
    return len(tpl["constraints"]) + len(ranges), code


@pytest.mark.parametrize("name", ["HALF_TURN_STAIR_LEFT", "TWO_QUARTER_TURN_STAIR_RIGHT", "HALF_WINDING_STAIR_LEFT",
                                  "STRAIGHT_RUN_STAIR", "QUARTER_TURN_ZIGZAG_STAIR_LEFT_RIGHT"])
def test_an_objective_and_metrics_per_rule(name):
    m = _model(name)
    f = build_ifc([m], checks=[_rows(m)])
    (stair,) = f.by_type("IfcStair")
    objs = _stair_constraints(stair)
    design = [o for o in objs if o.ObjectiveQualifier == "DESIGNINTENT"]
    code = [o for o in objs if o.ObjectiveQualifier == "CODECOMPLIANCE"]
    assert (len(design), len(code)) == _rule_list(name, CODES)
    assert len(objs) == len(f.by_type("IfcObjective"))
    assert {o.ConstraintGrade for o in objs} == {"HARD"}
    names = {o.Name for o in code}
    assert {f"{c}.{r['id']}" for c in CODES
            for r in json.loads((REPO / "templates" / "codes" / f"{c}.json").read_text())["rules"]} == names
    # every objective bounds something, every bound names a property, every property that
    # the file can know is there on the elements governed (headroom, open risers: not measured)
    for o in objs:
        metrics = ifcopenshell.util.constraint.get_metrics(o)
        assert metrics and all(m.Benchmark in ("GREATERTHANOREQUALTO", "LESSTHANOREQUALTO", "EQUALTO") for m in metrics)
        for mt in metrics:
            ref = ifcopenshell.util.constraint.get_metric_reference(mt)
            assert ref.count(".") >= 1 and mt.DataValue is not None
            if ref.endswith(("Headroom", "OpenRisers")):
                continue
            pset, prop = ref.split(".", 1)
            for e in ifcopenshell.util.constraint.get_constrained_elements(o):
                assert prop in ue.get_psets(e).get(pset, {}), (o.Name, ref, e.Name)
    # the 2R + G rule states its formula and bounds the derived value
    (step,) = [o for o in code if o.Name == "neufert.step_rule"]
    assert "formula: Scan2Ifc_StairFlight.StepRule = 2 * Pset_StairFlightCommon.RiserHeight" in step.Description
    assert _errors(f) == []


def test_no_constraints_and_chosen_codes():
    m = _model()
    assert not build_ifc([m], constraints=False).by_type("IfcObjective")
    f = build_ifc([m], checks=[_rows(m)], constraint_codes=["ibc"])
    code = {o.Name.split(".")[0] for o in f.by_type("IfcObjective") if o.ObjectiveQualifier == "CODECOMPLIANCE"}
    assert code == {"ibc"}
    # without checks, only the design's rules
    f = build_ifc([m])
    assert {o.ObjectiveQualifier for o in f.by_type("IfcObjective")} == {"DESIGNINTENT"}


def test_deterministic_with_constraints(tmp_path):
    m = _model("TWO_QUARTER_TURN_STAIR_LEFT")
    rows = [_rows(m)]
    a, b = tmp_path / "a.ifc", tmp_path / "b" / "a.ifc"
    b.parent.mkdir()
    write_ifc([m, _model()], a, checks=rows + [_rows(_model())], guid_seed="s")
    write_ifc([m, _model()], b, checks=rows + [_rows(_model())], guid_seed="s")
    assert a.read_bytes() == b.read_bytes()
    guids = [e.GlobalId for e in ifcopenshell.open(str(a)).by_type("IfcRoot")]
    assert len(set(guids)) == len(guids)


# --------------------------------------------------------------------------- check reads them back
def _written(tmp_path, codes=("neufert", "din18065-general")):
    m = _model()
    path = tmp_path / "stair.ifc"
    write_ifc([m], path, checks=[_rows(m, codes)], guid_seed="edit")
    return m, path


def _stored(report):
    return [r for s in report["stairs"] for r in s["results"] if r["rule"].startswith("stored.")]


def test_an_edit_fails_exactly_the_constraints_that_bound_it(tmp_path):
    _, path = _written(tmp_path)
    out = tmp_path / "before.json"
    assert main(["check", str(path), "--json", str(out)]) == 0
    before = _stored(json.loads(out.read_text()))
    assert before and not [r for r in before if r["status"] == "fail"]

    f = ifcopenshell.open(str(path))
    (flight,) = [e for e in f.by_type("IfcStairFlight") if e.Name == "Flight 1"]
    pset = f.by_id(ue.get_psets(flight)["Pset_StairFlightCommon"]["id"])
    ifcopenshell.api.pset.edit_pset(f, pset=pset, properties={"RiserHeight": 0.21})
    edited = tmp_path / "edited.ifc"
    f.write(str(edited))

    out = tmp_path / "after.json"
    assert main(["check", str(edited), "--json", str(out)]) == 1
    report = json.loads(out.read_text())
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(report, json.loads((REPO / "scan2ifc" / "schemas" / "check_report.schema.json").read_text()))
    failed = {(r["rule"], r["flight"]) for r in _stored(report) if r["status"] == "fail"}
    # 0.21 m breaks the design's equal risers (175 mm), DIN's 190 mm and Neufert's 2R + G
    # (2 x 210 + 280 = 700 > 650 mm), on flight 1 only; the going, width and counts still hold
    assert failed == {("stored.HALF_TURN_STAIR_LEFT.equal_risers", 0), ("stored.din18065-general.riser_height", 0),
                      ("stored.neufert.step_rule", 0)}
    # each of them bounds RiserHeight: directly or through its formula
    objs = {o.Name: o for o in f.by_type("IfcObjective")}
    for rule, _ in failed:
        o = objs[rule[len("stored."):]]
        refs = {ifcopenshell.util.constraint.get_metric_reference(mt) for mt in o.BenchmarkValues}
        assert "Pset_StairFlightCommon.RiserHeight" in refs or "RiserHeight" in (o.Description or "")


def test_another_tools_constraint_is_judged(tmp_path):
    _, path = _written(tmp_path, codes=("neufert",))
    f = ifcopenshell.open(str(path))
    flights = f.by_type("IfcStairFlight")
    # the schema's long reference form, to an attribute, and a bare metric without an objective
    obj = ifcopenshell.api.constraint.add_objective(f)
    ifcopenshell.api.constraint.edit_objective(f, objective=obj, attributes={
        "Name": "client.low_risers", "ConstraintGrade": "SOFT", "ObjectiveQualifier": "REQUIREMENT"})
    metric = ifcopenshell.api.constraint.add_metric(f, objective=obj)
    inner = f.createIfcReference(None, "HasProperties", "RiserHeight", None, None)
    middle = f.createIfcReference(None, "RelatingPropertyDefinition", "Pset_StairFlightCommon", None, inner)
    metric.ReferencePath = f.createIfcReference(None, "IsDefinedBy", None, None, middle)
    ifcopenshell.api.constraint.edit_metric(f, metric=metric, attributes={
        "Benchmark": "LESSTHAN", "DataValue": f.createIfcLengthMeasure(0.16)})
    ifcopenshell.api.constraint.assign_constraint(f, products=list(flights), constraint=obj)
    bare = ifcopenshell.api.constraint.add_metric(f, objective=None)
    ifcopenshell.api.constraint.edit_metric(f, metric=bare, attributes={
        "Name": "client.treads", "Benchmark": "GREATERTHANOREQUALTO", "DataValue": f.createIfcInteger(7)})
    ifcopenshell.api.constraint.add_metric_reference(f, metric=bare, reference_path="NumberOfTreads")
    ifcopenshell.api.constraint.assign_constraint(f, products=[flights[0]], constraint=bare)
    other = tmp_path / "other.ifc"
    f.write(str(other))
    checks, report = check_file(other, ("neufert",))
    res = {(r.rule_id, r.flight): r for c in checks for r in c.results}
    assert res[("stored.client.low_risers", 0)].status == "fail" and res[("stored.client.low_risers", 1)].status == "fail"
    assert res[("stored.client.low_risers", 0)].actual == pytest.approx(0.175)
    assert res[("stored.client.treads", 0)].status == "pass" and res[("stored.client.treads", 0)].actual == 7
    assert report["status"] == "fail"
    checks, _ = check_file(other, ("neufert",), stored=False)
    assert not [r for c in checks for r in c.results if r.rule_id.startswith("stored.")]


def test_read_metrics_units_and_formula(tmp_path):
    m, path = _written(tmp_path)
    metrics = read_metrics(path)
    pitch = [x for x in read_metrics(build_ifc([m], checks=[_rows(m, ("uk-k",))])) if x.objective == "uk-k.pitch"]
    assert pitch and all(x.unit == "deg" and x.derived for x in pitch)
    assert pitch[0].limit == pytest.approx(42.0)
    assert pitch[0].actual == pytest.approx(math.degrees(math.atan(2.8 / 16 / 0.28)))
    counts = [x for x in metrics if x.reference == "Pset_StairFlightCommon.NumberOfRiser"]
    assert counts and all(x.unit == "1" and x.actual == 8 for x in counts)


def test_public_model_without_constraints_checks_as_before():
    path = shared_file("web-ifc-tests", "duplex.ifc")
    assert not ifcopenshell.open(str(path)).by_type("IfcRelAssociatesConstraint")
    with_stored, report = check_file(path, ("neufert",), railings=False)
    without, report2 = check_file(path, ("neufert",), railings=False, stored=False)
    assert [c.results for c in with_stored] == [c.results for c in without]
    assert report == report2


# --------------------------------------------------------------------------- the IDS
def test_ids_requires_types_and_materials(tmp_path):
    from ifctester import ids

    m = _model()
    path = tmp_path / "s.ifc"
    write_ifc([m, _model("QUARTER_WINDING_STAIR_LEFT")], path, checks=[_rows(m), _rows(m)])
    spec = ids.open(str(IDS), validate=True)
    model = ifcopenshell.open(str(path))
    spec.validate(model)
    assert all(s.status for s in spec.specifications), [s.name for s in spec.specifications if not s.status]
    names = {s.name for s in spec.specifications}
    assert {"Stair design as a type", "Flights are typed and have a material",
            "Landings are typed and have a material"} <= names
    # not vacuous: an untyped flight, and a landing without material, fail
    flight = model.by_type("IfcStairFlight")[0]
    ifcopenshell.api.type.unassign_type(model, related_objects=[flight])
    slab = model.by_type("IfcSlab")[0]
    ifcopenshell.api.material.unassign_material(model, products=[slab])
    ifcopenshell.api.type.unassign_type(model, related_objects=[slab])
    spec = ids.open(str(IDS))
    spec.validate(model)
    status = {s.name: s.status for s in spec.specifications}
    assert status["Flights are typed and have a material"] is False
    assert status["Landings are typed and have a material"] is False
    assert status["Stair design as a type"] is True


def test_ifc2x3_constraint_on_a_property():
    """IFC2X3 has no ReferencePath: an IfcPropertyConstraintRelationship names the property."""
    import ifcopenshell.guid

    from scan2ifc.rules.stored import results_of

    f = ifcopenshell.file(schema="IFC2X3")  # another tool's file, built entity by entity
    g = ifcopenshell.guid.new
    fl = f.create_entity("IfcStairFlight", GlobalId=g(), Name="F")
    prop = f.createIfcPropertySingleValue("RiserHeight", None, f.createIfcPositiveLengthMeasure(0.2), None)
    ps = f.create_entity("IfcPropertySet", GlobalId=g(), Name="Pset_StairFlightCommon", HasProperties=[prop])
    f.create_entity("IfcRelDefinesByProperties", GlobalId=g(), RelatedObjects=[fl], RelatingPropertyDefinition=ps)
    limit = f.create_entity("IfcMeasureWithUnit", f.createIfcLengthMeasure(0.19), None)
    metric = f.create_entity("IfcMetric", Name="m", ConstraintGrade="HARD", Benchmark="LESSTHANOREQUALTO",
                             DataValue=limit)
    obj = f.create_entity("IfcObjective", Name="x.riser", ConstraintGrade="HARD", ObjectiveQualifier="CODECOMPLIANCE",
                          BenchmarkValues=metric)
    f.createIfcPropertyConstraintRelationship(obj, [prop], None, None)
    f.createIfcRelAssociatesConstraint(g(), None, None, None, [fl], "intent", obj)
    ((stair, r),) = results_of(read_metrics(f))
    assert stair == "" and r.rule_id == "stored.x.riser" and r.status == "fail"
    assert r.actual == pytest.approx(0.2) and r.limit.max == pytest.approx(0.19) and r.unit == "m"
    prop.NominalValue = f.createIfcPositiveLengthMeasure(0.18)
    assert results_of(read_metrics(f))[0][1].status == "pass"


@pytest.mark.parametrize("name", sorted(TEMPLATES))
def test_every_design_keeps_its_own_rules(tmp_path, name):
    """A design built from its template meets every rule the IFC states for it (none is vacuous:
    the RiserHeight edit above breaks them)."""
    from scan2ifc.rules.stored import check_stored

    t = TEMPLATES[name]
    v = t.defaults()
    v.update(going=0.31, width=1.45, nosing=0.03, waist=0.2, landing_thickness=0.25)
    m = t.build(v, top_elevation=None, handrail_height=0.95, name=name)
    path = tmp_path / "d.ifc"
    write_ifc([m], path)
    own = [r for _, r in check_stored(path) if r.rule_id.startswith(f"stored.{name}.")]
    assert len(own) >= len(t.constraints)
    assert [r.message for r in own if r.status != "pass"] == []


def test_read_metrics_in_the_files_length_unit(tmp_path):
    """Limits and values come back in metres whatever the file's unit (here millimetres)."""
    _, path = _written(tmp_path, codes=("din18065-general",))
    f = ifcopenshell.open(str(path))
    (unit,) = [u for u in f.by_type("IfcSIUnit") if u.UnitType == "LENGTHUNIT"]
    unit.Prefix = "MILLI"  # now every length of the file reads in mm: 0.175 mm risers, 0.19 mm limits
    rows = [x for x in read_metrics(f) if x.objective == "din18065-general.riser_height"]
    assert rows and all(x.unit == "m" for x in rows)
    assert {round(x.actual, 9) for x in rows} == {round(2.8 / 16 / 1000, 9)}
    assert sorted({round(x.limit, 9) for x in rows}) == [0.00014, 0.00019]
