"""The IFC writer: entities, relationships, properties, geometry, validity, round trip."""

from __future__ import annotations

import math
from collections import Counter

import ifcopenshell
import ifcopenshell.geom
import ifcopenshell.guid
import ifcopenshell.util.element
import ifcopenshell.util.placement
import ifcopenshell.validate
import numpy as np
import pytest

from scan2ifc.design.fit import fit_template
from scan2ifc.design.templates import load_templates
from scan2ifc.errors import ParameterError, WriteError
from scan2ifc.ifc import build_ifc, write_ifc
from scan2ifc.types import Flight, Measured, StairParameters

TEMPLATES = load_templates()
NAMES = sorted(TEMPLATES)
TOL = 1e-4  # 0.1 mm

GEOM = ifcopenshell.geom.settings()
GEOM.set("use-world-coords", True)
GEOM.set("weld-vertices", False)


def _grid_model(name: str, case: str):
    """A representative grid: defaults at the origin / a far, rotated, non-default stair."""
    t = TEMPLATES[name]
    if case == "default":
        return t.build(name=f"{name}-default")
    v = t.defaults()
    v.update(going=0.31, width=1.45, nosing=0.03, waist=0.2, landing_thickness=0.25)
    for i, k in enumerate(sorted(v)):
        if k.startswith("risers_"):
            v[k] = (5, 11, 7, 9)[i % 4]
        if k.startswith("winder_steps_"):
            v[k] = 4
        if k.startswith("landing_length"):
            v[k] = 1.6
        if k.startswith("well_"):
            v[k] = 0.3
    return t.build(v, origin=(412345.678, 5412345.321, 512.3), direction=(math.cos(2.3), math.sin(2.3)),
                   top_elevation=None, handrail_height=0.95, name=f"{name}-far")


# --------------------------------------------------------------------------- independent read-back
def _offset(f) -> np.ndarray:
    conv = f.by_type("IfcMapConversion")
    if not conv:
        return np.zeros(3)
    c = conv[0]
    assert (c.XAxisAbscissa, c.XAxisOrdinate, c.Scale) in ((1.0, 0.0, 1.0), (None, None, None))
    return np.array([c.Eastings, c.Northings, c.OrthogonalHeight], float)


def _parts(stair, cls):
    out = [e for rel in stair.IsDecomposedBy for e in rel.RelatedObjects if e.is_a(cls)]
    return sorted(out, key=lambda e: int(e.Name.split()[-1]))


def _read_back(f):
    """Parameters of every stair, read from the IFC alone."""
    off = _offset(f)
    out = []
    for stair in f.by_type("IfcStair"):
        flights = []
        for e in _parts(stair, "IfcStairFlight"):
            M = ifcopenshell.util.placement.get_local_placement(e.ObjectPlacement)
            q = ifcopenshell.util.element.get_psets(e)
            flights.append({
                "risers": e.NumberOfRisers, "treads": e.NumberOfTreads, "riser_height": e.RiserHeight,
                "going": e.TreadLength, "width": q["Scan2Ifc_StairFlightQuantities"]["Width"],
                "start": M[:3, 3] + off, "direction": M[:2, 0], "winder": e.PredefinedType == "WINDER",
                "nosing": q["Pset_StairFlightCommon"]["NosingLength"],
                "waist": q["Pset_StairFlightCommon"]["WaistThickness"],
            })
        landings = []
        for e in _parts(stair, "IfcSlab"):
            M = ifcopenshell.util.placement.get_local_placement(e.ObjectPlacement)
            (rep,) = [r for r in e.Representation.Representations if r.RepresentationIdentifier == "Body"]
            (solid,) = rep.Items
            loc = np.array(solid.Position.Location.Coordinates)
            pts = np.array([p.Coordinates for p in solid.SweptArea.OuterCurve.Points])[:-1]
            landings.append({
                "elevation": M[2, 3] + loc[2] + solid.Depth + off[2],
                "thickness": solid.Depth,
                "outline": pts + M[:2, 3] + loc[:2] + off[:2],
            })
        rails = [ifcopenshell.util.element.get_psets(e)["Pset_RailingCommon"]["Height"]
                 for e in _parts(stair, "IfcRailing")]
        storey = ifcopenshell.util.element.get_container(stair)
        out.append({"flights": flights, "landings": landings, "rails": rails, "stair": stair,
                    "bottom": storey.Elevation + off[2]})
    return out


def _mesh(e, off):
    sh = ifcopenshell.geom.create_shape(GEOM, e)
    v = np.asarray(sh.geometry.verts, float).reshape(-1, 3) + off
    t = np.asarray(sh.geometry.faces, int).reshape(-1, 3)
    return v, t


def _closed(v, t) -> bool:
    """Every edge of the welded triangle mesh is used once in each direction (closed, oriented)."""
    key = {}
    ids = np.array([key.setdefault(tuple(np.round(p, 6)), len(key)) for p in v])
    tri = ids[t]
    edges = Counter()
    for a, b, c in tri:
        for e in ((a, b), (b, c), (c, a)):
            edges[e] += 1
    return all(edges[(b, a)] == n == 1 for (a, b), n in edges.items())


def _upward_levels(v, t) -> list[float]:
    tri = v[t]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    up = n[:, 2] > 0.999999 * norm
    return sorted({round(float(z), 6) for z in tri[up][:, 0, 2]})


def _volume(v, t) -> float:
    tri = v[t] - v.mean(axis=0)
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6)


def _errors(path, express=False):
    lg = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(str(path), lg, express_rules=express)
    return [s for s in lg.statements if s.get("level", "ERROR") in ("ERROR", "error")]


# --------------------------------------------------------------------------- per template and grid point
@pytest.mark.parametrize("case", ["default", "far"])
@pytest.mark.parametrize("name", NAMES)
def test_template_ifc(tmp_path, name, case):
    m = _grid_model(name, case)
    path = tmp_path / "stair.ifc"
    write_ifc([m], path, guid_seed=f"{name}/{case}")
    assert _errors(path) == []
    f = ifcopenshell.open(str(path))
    assert f.schema == "IFC4"

    # units: metres, explicitly
    (length,) = [u for u in f.by_type("IfcSIUnit") if u.UnitType == "LENGTHUNIT"]
    assert length.Name == "METRE" and length.Prefix is None

    # spatial structure
    (project,) = f.by_type("IfcProject")
    (site,) = f.by_type("IfcSite")
    (building,) = f.by_type("IfcBuilding")
    assert ifcopenshell.util.element.get_aggregate(site) == project
    assert ifcopenshell.util.element.get_aggregate(building) == site
    storeys = sorted(f.by_type("IfcBuildingStorey"), key=lambda s: s.Elevation)
    off = _offset(f)
    assert [s.Elevation + off[2] for s in storeys] == pytest.approx(list(m.storey_elevations), abs=TOL)
    assert all(ifcopenshell.util.element.get_aggregate(s) == building for s in storeys)
    if case == "far":
        assert np.all(np.abs(off[:2]) > 1e4)  # far from the origin: local coords + map conversion
        assert f.by_type("IfcProjectedCRS")
    else:
        assert not f.by_type("IfcMapConversion")

    # the stair and its parts
    (stair,) = f.by_type("IfcStair")
    if m.stair_type == "USERDEFINED":
        assert stair.PredefinedType == "USERDEFINED" and stair.ObjectType == m.template
    else:
        assert stair.PredefinedType == m.stair_type
    assert ifcopenshell.util.element.get_container(stair) == storeys[0]
    flights = _parts(stair, "IfcStairFlight")
    slabs = _parts(stair, "IfcSlab")
    rails = _parts(stair, "IfcRailing")
    assert len(flights) == len(m.flights) and len(slabs) == len(m.landings)
    assert all(s.PredefinedType == "LANDING" for s in slabs)
    assert len(rails) == (0 if m.handrail_height is None else sum(not x.winder for x in m.flights))
    assert all(r.PredefinedType == "HANDRAIL" for r in rails)
    for e, fm in zip(flights, m.flights):
        assert e.PredefinedType == ("WINDER" if fm.winder else "STRAIGHT")
        ps = ifcopenshell.util.element.get_psets(e)
        common = ps["Pset_StairFlightCommon"]
        assert common["NumberOfRiser"] == fm.risers and common["NumberOfTreads"] == fm.treads
        assert common["RiserHeight"] == pytest.approx(fm.riser_height, abs=1e-9)
        assert common["TreadLength"] == pytest.approx(fm.going, abs=1e-9)
        assert common["WaistThickness"] == pytest.approx(fm.waist) and common["Status"] == ["EXISTING"]
        assert ps["Scan2Ifc_StairFlight"]["Width"] == pytest.approx(fm.width)
        assert ps["Qto_StairFlightBaseQuantities"]["GrossVolume"] > 0
        assert {r.RepresentationIdentifier for r in e.Representation.Representations} == {"Body", "Axis"}
    sq = ifcopenshell.util.element.get_psets(stair, qtos_only=True)["Scan2Ifc_StairQuantities"]
    assert sq["Width"] == pytest.approx(m.flights[0].width)
    assert sq["TotalRise"] == pytest.approx(m.storey_elevations[-1] - m.storey_elevations[0])
    sc = ifcopenshell.util.element.get_psets(stair)["Pset_StairCommon"]
    assert sc["NumberOfRiser"] == sum(x.risers for x in m.flights) and sc["Status"] == ["EXISTING"]

    # flights connected to the landings they meet
    conns = {(r.RelatingElement.id(), r.RelatedElement.id()) for r in f.by_type("IfcRelConnectsElements")}
    for lm, slab in zip(m.landings, slabs):
        assert (flights[lm.flight_below].id(), slab.id()) in conns
        assert (slab.id(), flights[lm.flight_above].id()) in conns

    # tessellated geometry, in world coordinates (local + map conversion offset)
    for e, fm in zip(flights, m.flights):
        v, t = _mesh(e, off)
        assert _closed(v, t), e.Name
        vol = _volume(v, t)
        assert vol > 0
        assert vol == pytest.approx(ifcopenshell.util.element.get_psets(e)["Qto_StairFlightBaseQuantities"]["GrossVolume"], rel=1e-6)
        z0, h = fm.start[2], fm.riser_height
        levels = _upward_levels(v, t)
        if fm.winder:
            expect = [z0 + j * h for j in range(fm.treads)]  # wedge j at j risers above the start
        else:
            expect = [z0 + i * h for i in range(1, fm.treads + 1)]
            # plan bounding box: the flight's rectangle (plus the first nosing) in world coordinates
            d = np.asarray(fm.direction)
            left = np.array([-d[1], d[0]])
            corners = [np.asarray(fm.start[:2]) + d * u + left * y
                       for u in (-fm.nosing, fm.treads * fm.going) for y in (-fm.width / 2, fm.width / 2)]
            assert v[:, :2].min(axis=0) == pytest.approx(np.min(corners, axis=0), abs=TOL)
            assert v[:, :2].max(axis=0) == pytest.approx(np.max(corners, axis=0), abs=TOL)
            assert v[:, 2].min() == pytest.approx(z0, abs=TOL)
        assert len(levels) == fm.treads
        assert levels == pytest.approx(expect, abs=TOL)
        assert v[:, 2].max() == pytest.approx(max(expect), abs=TOL)
    for s, lm in zip(slabs, m.landings):
        v, t = _mesh(s, off)
        assert _closed(v, t) and _volume(v, t) > 0
        assert _upward_levels(v, t) == pytest.approx([lm.elevation], abs=TOL)
        assert v[:, 2].min() == pytest.approx(lm.elevation - lm.thickness, abs=TOL)
        assert v[:, :2].min(axis=0) == pytest.approx(np.min(lm.outline, axis=0), abs=TOL)
        assert v[:, :2].max(axis=0) == pytest.approx(np.max(lm.outline, axis=0), abs=TOL)
    for r in rails:
        v, t = _mesh(r, off)
        assert len(t) > 0 and v[:, 2].max() > m.storey_elevations[0] + m.handrail_height

    # round trip: the parameters read back equal the model's within 0.1 mm
    (rb,) = _read_back(f)
    assert rb["bottom"] == pytest.approx(m.storey_elevations[0], abs=TOL)
    for got, fm in zip(rb["flights"], m.flights):
        assert (got["risers"], got["treads"], got["winder"]) == (fm.risers, fm.treads, fm.winder)
        for key in ("riser_height", "going", "width", "nosing", "waist"):
            assert got[key] == pytest.approx(getattr(fm, key), abs=TOL), key
        assert got["start"] == pytest.approx(fm.start, abs=TOL)
        assert got["direction"] == pytest.approx(fm.direction, abs=1e-6)
    for got, lm in zip(rb["landings"], m.landings):
        assert got["elevation"] == pytest.approx(lm.elevation, abs=TOL)
        assert got["thickness"] == pytest.approx(lm.thickness, abs=TOL)
        assert got["outline"] == pytest.approx(np.asarray(lm.outline), abs=TOL)
    if m.handrail_height is not None:
        assert rb["rails"] == pytest.approx([m.handrail_height] * len(rails), abs=TOL)


# --------------------------------------------------------------------------- whole files
def test_templates_in_one_file_pass_express_rules(tmp_path):
    # every layout once (the right-hand twins differ only in sign; each file above passed the schema check)
    names = [n for n in NAMES if not n.endswith("_RIGHT") and not n.endswith("RIGHT_LEFT")]
    models = [_grid_model(n, "far" if i % 2 else "default") for i, n in enumerate(names)]
    # place them side by side, all far from the origin so one map conversion carries them
    models = [
        TEMPLATES[m.template].build(
            {**TEMPLATES[m.template].defaults(), "width": 1.1}, origin=(7.0e5 + 15 * i, 5.3e6, 100.0),
            handrail_height=0.9 if i % 2 else None, name=m.name)
        for i, m in enumerate(models)
    ]
    path = tmp_path / "all.ifc"
    write_ifc(models, path, guid_seed="all")
    assert _errors(path, express=True) == []
    f = ifcopenshell.open(str(path))
    assert len(f.by_type("IfcStair")) == len(names)
    # distinct storey levels only
    levels = sorted({round(e, 4) for m in models for e in m.storey_elevations})
    assert len(f.by_type("IfcBuildingStorey")) == len(levels)
    guids = [e.GlobalId for e in f.by_type("IfcRoot")]
    assert len(set(guids)) == len(guids)
    assert all(len(ifcopenshell.guid.expand(g)) == 32 for g in guids)


def test_validation_catches_errors(tmp_path):
    """The validator used above is not blind: a broken file reports errors."""
    f = build_ifc([TEMPLATES["STRAIGHT_RUN_STAIR"].build()])
    f.by_type("IfcStair")[0].GlobalId = f.by_type("IfcStairFlight")[0].GlobalId
    f.write(str(tmp_path / "dup.ifc"))
    assert "GlobalId" in _errors(tmp_path / "dup.ifc")[0]["message"]
    f = build_ifc([TEMPLATES["STRAIGHT_RUN_STAIR"].build()])
    f.by_type("IfcStairFlight")[0].Representation.Representations[0].Items[0].Depth = -1.0
    f.write(str(tmp_path / "neg.ifc"))
    assert _errors(tmp_path / "neg.ifc") == []
    assert any("IfcPositiveLengthMeasure" in str(e.get("attribute")) for e in _errors(tmp_path / "neg.ifc", express=True))


def test_ifc4x3(tmp_path):
    models = [TEMPLATES[n].build(handrail_height=0.9, origin=(20.0 * i, 0, 0)) for i, n in
              enumerate(["HALF_TURN_STAIR_RIGHT", "QUARTER_WINDING_STAIR_LEFT"])]
    path = tmp_path / "x3.ifc"
    write_ifc(models, path, schema="IFC4X3")
    assert _errors(path, express=True) == []
    f = ifcopenshell.open(str(path))
    assert f.schema.upper().startswith("IFC4X3")
    assert len(f.by_type("IfcStairFlight")) == 5 and len(f.by_type("IfcSlab")) == 1
    rb = _read_back(f)
    assert rb[1]["flights"][2]["start"] == pytest.approx(models[1].flights[2].start, abs=TOL)


def test_deterministic_bytes(tmp_path):
    m = _grid_model("TWO_QUARTER_TURN_STAIR_LEFT", "far")
    a, b, c = tmp_path / "a.ifc", tmp_path / "b" / "a.ifc", tmp_path / "c.ifc"
    b.parent.mkdir()
    write_ifc([m], a, guid_seed="scan.ply:123")
    write_ifc([m], b, guid_seed="scan.ply:123")
    assert a.read_bytes() == b.read_bytes()
    write_ifc([m], c, guid_seed="other.ply")
    ga = {e.GlobalId for e in ifcopenshell.open(str(a)).by_type("IfcRoot")}
    gc = {e.GlobalId for e in ifcopenshell.open(str(c)).by_type("IfcRoot")}
    assert not ga & gc


def _measured_stair():
    h, g, w = 0.175, 0.27, 1.1
    f = Flight(risers=12, treads=11, riser_heights=(h,) * 12, goings=(g,) * 11,
               riser_height=Measured(h, 0.0015, 850, 0.0012), going=Measured(g, 0.002, 640, 0.0018),
               width=Measured(w, 0.01, 3000, 0.006), direction=(0.0, 1.0), start=(10.0, 20.0, 3.0),
               end=(10.0, 20.0 + 11 * g, 3.0 + 12 * h))
    return StairParameters(flights=(f,), bottom_elevation=Measured(3.0, 0.002, 5000, 0.001),
                           top_elevation=Measured(3.0 + 12 * h, 0.002, 4000, 0.001),
                           handrail_height=Measured(0.9, 0.01, 300, 0.004), point_count=12345,
                           method="test", name="measured")


def test_measurement_quality_and_checks(tmp_path):
    model = fit_template(_measured_stair())
    checks = [[
        {"rule": "riser_height", "status": "pass", "actual": 0.175, "uncertainty": 0.0015,
         "limit": [0.14, 0.19], "unit": "m", "message": "0.175 m within 0.14..0.19 m"},
        {"rule": "2R+G (Blondel)", "status": "fail", "actual": 0.62, "uncertainty": 0.004,
         "limit": 0.63, "unit": "m", "message": "short"},
        {"rule": "din.going", "flight": 1, "status": "indeterminate", "actual": 0.27, "uncertainty": 0.01,
         "limit": {"min": 0.26, "max": 0.37}, "limit_min": 0.26, "unit": "m", "message": "close", "clause": "6.3"},
    ]]
    path = tmp_path / "q.ifc"
    write_ifc([model], path, checks=checks, guid_seed="q")
    assert _errors(path) == []
    f = ifcopenshell.open(str(path))
    (stair,) = f.by_type("IfcStair")
    ps = ifcopenshell.util.element.get_psets(stair)
    mq = ps["Scan2Ifc_MeasurementQuality"]
    assert mq["BottomElevationValue"] == 3.0 and mq["BottomElevationUncertainty"] == 0.002
    assert mq["BottomElevationSupport"] == 5000 and mq["HandrailHeightResidual"] == 0.004
    assert mq["PointCount"] == 12345
    (flight,) = f.by_type("IfcStairFlight")
    fq = ifcopenshell.util.element.get_psets(flight)["Scan2Ifc_MeasurementQuality"]
    assert fq["RiserHeightSupport"] == 850 and fq["GoingResidual"] == 0.0018 and fq["WidthUncertainty"] == 0.01
    cc = ps["Scan2Ifc_CodeChecks"]
    assert cc["riser_height.Status"] == "pass" and cc["riser_height.Actual"] == 0.175
    assert cc["2R_G_Blondel.Status"] == "fail" and cc["2R_G_Blondel.Limit"] == 0.63
    assert (cc["Summary.Pass"], cc["Summary.Fail"], cc["Summary.Indeterminate"]) == (1, 1, 1)
    fc = ifcopenshell.util.element.get_psets(flight)["Scan2Ifc_CodeChecks"]
    assert fc["din.going.Status"] == "indeterminate" and fc["din.going.LimitMin"] == 0.26
    assert fc["din.going.LimitMax"] == 0.37 and fc["din.going.Clause"] == "6.3"
    assert "din.going.Status" not in cc
    fr = ps["Scan2Ifc_FitResiduals"]
    assert fr["riser_position_rms"] == pytest.approx(model.residuals["riser_position_rms"])
    assert len(f.by_type("IfcRailing")) == 1


def test_write_is_atomic(tmp_path, monkeypatch):
    m = TEMPLATES["STRAIGHT_RUN_STAIR"].build()
    path = tmp_path / "s.ifc"
    path.write_text("old")

    def broken(self, *a, **k):
        with open(a[0], "w") as fh:
            fh.write("ISO-10303-21; half")
        raise OSError("disk full")

    monkeypatch.setattr(ifcopenshell.file, "write", broken)
    with pytest.raises(WriteError, match="s.ifc"):
        write_ifc([m], path)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.ifc"]
    monkeypatch.undo()
    with pytest.raises(WriteError, match="does not exist"):
        write_ifc([m], tmp_path / "missing" / "s.ifc")


def test_bad_arguments():
    m = TEMPLATES["STRAIGHT_RUN_STAIR"].build()
    with pytest.raises(ParameterError, match="models"):
        build_ifc([])
    with pytest.raises(ParameterError, match="schema"):
        build_ifc([m], schema="IFC2X3")
    with pytest.raises(ParameterError, match="checks"):
        build_ifc([m], checks=[[], []])


def test_one_riser_flight_still_has_a_body(tmp_path):
    t = TEMPLATES["TWO_STRAIGHT_RUN_STAIR"]
    m = t.build({"risers_1": 2, "risers_2": 2}, check=False)
    from dataclasses import replace

    m = replace(m, flights=(m.flights[0], replace(m.flights[1], risers=1, treads=0)))
    path = tmp_path / "one.ifc"
    write_ifc([m], path)
    assert _errors(path) == []
    f = ifcopenshell.open(str(path))
    v, t3 = _mesh(f.by_type("IfcStairFlight")[1], np.zeros(3))
    assert _closed(v, t3) and _volume(v, t3) > 0
