"""Hand-computed checks of every rule, including the indeterminate cases."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest

from scan2ifc.errors import ParameterError, ReadError
from scan2ifc.rules import (
    Agreement,
    Limit,
    RuleResult,
    available_codes,
    check_rules,
    load_code,
    render_table,
    results_to_json,
    results_to_properties,
    results_to_rows,
    verdict,
)
from scan2ifc.types import Flight, FlightModel, Landing, LandingModel, Measured, StairModel, StairParameters

SCHEMA = __import__("pathlib").Path(__file__).resolve().parents[1] / "scan2ifc" / "schemas" / "check_report.schema.json"


def flight(risers=16, rh=0.175, going=0.28, width=1.1, *, sr=0.0, sg=0.0, sw=0.0, heights=None, goings=None,
           start=(0.0, 0.0, 0.0), direction=(1.0, 0.0), open_risers=False):
    heights = tuple(heights) if heights is not None else (rh,) * risers
    goings = tuple(goings) if goings is not None else (going,) * (risers - 1)
    run = sum(goings)
    end = (start[0] + direction[0] * run, start[1] + direction[1] * run, start[2] + sum(heights))
    return Flight(len(heights), len(goings), heights, goings, Measured(rh, sr), Measured(going, sg),
                  Measured(width, sw), direction, start, end, open_risers=open_risers)


def stair(*flights, bottom=None, top=None, landings=(), handrail=None):
    kw = {}
    if bottom is not None:
        kw["bottom_elevation"] = bottom if isinstance(bottom, Measured) else Measured(bottom)
    if top is not None:
        kw["top_elevation"] = top if isinstance(top, Measured) else Measured(top)
    return StairParameters(tuple(flights), tuple(landings), handrail_height=handrail, **kw)


def only(results, rule_id, flight=None):
    hits = [r for r in results if r.rule_id == rule_id and (flight is None or r.flight == flight)]
    assert hits, f"no result {rule_id}"
    return hits


def status(stair_, code, rule, **kw):
    return [r.status for r in only(check_rules(stair_, [code], constraints=False, **kw), f"{code}.{rule}")]


# --------------------------------------------------------------------------- the verdict
def test_verdict_interval_logic():
    lim = Limit(0.14, 0.19)
    assert verdict(0.19, 0.0, lim) == "pass"  # inclusive
    assert verdict(0.1937500000000122, 0.0, lim) == "fail"
    assert verdict(0.185, 0.002, lim) == "pass"  # [0.181, 0.189]
    assert verdict(0.188, 0.002, lim) == "indeterminate"  # [0.184, 0.192] straddles 0.19
    assert verdict(0.195, 0.002, lim) == "fail"  # [0.191, 0.199]
    assert verdict(0.188, 0.002, lim, coverage=0.0) == "pass"
    assert verdict(0.141, 0.001, lim) == "indeterminate"  # [0.139, 0.143] straddles 0.14
    assert verdict(None, 0.0, lim) == "indeterminate"
    assert verdict(5.0, 0.0, Limit()) == "pass"
    assert verdict(0.9, 0.0, Limit(min=1.0)) == "fail"
    assert verdict(1.2, 0.0, Limit(max=1.0)) == "fail"


def test_rule_result_is_truthy_like_ifctester():
    r = RuleResult("x.y", "pass", 1.0, 0.0, Limit(0, 2), "m", "ok")
    assert r and r.passed and r.code == "x"
    assert not RuleResult("x.y", "indeterminate", None, 0.0, Limit(0, 2), "m", "?")
    with pytest.raises(ValueError):
        RuleResult("x.y", "maybe", 1.0, 0.0, Limit(), "m", "")


# --------------------------------------------------------------------------- Neufert / Blondel
def test_neufert_step_rule():
    assert status(stair(flight(rh=0.17, going=0.29)), "neufert", "step_rule") == ["pass"]  # 63 cm
    assert status(stair(flight(rh=0.20, going=0.27)), "neufert", "step_rule") == ["fail"]  # 67 cm
    assert status(stair(flight(rh=0.15, going=0.28)), "neufert", "step_rule") == ["fail"]  # 58 cm
    # 2 * 0.18 + 0.28 = 0.64; u = sqrt(4 * 0.002^2 + 0.004^2) = 0.005657; +-2u = [0.6287, 0.6513] straddles 0.65
    res = only(check_rules(stair(flight(rh=0.18, going=0.28, sr=0.002, sg=0.004)), ["neufert"], constraints=False),
               "neufert.step_rule")[0]
    assert res.status == "indeterminate"
    assert res.actual == pytest.approx(0.64)
    assert res.uncertainty == pytest.approx(math.sqrt(4 * 0.002**2 + 0.004**2))
    assert res.limit.ideal == 0.63 and "+10.0 mm from the ideal 630 mm" in res.message
    # coverage 1: [0.6343, 0.6457] fits
    assert status(stair(flight(rh=0.18, going=0.28, sr=0.002, sg=0.004)), "neufert", "step_rule", coverage=1.0) == ["pass"]


# --------------------------------------------------------------------------- DIN 18065
def test_din_riser_going_width_general_vs_housing():
    duplex_like = stair(flight(16, 0.19375, 0.25, 1.0))
    assert status(duplex_like, "din18065-general", "riser_height") == ["fail"]
    assert status(duplex_like, "din18065-housing", "riser_height") == ["pass"]
    assert status(duplex_like, "din18065-general", "going") == ["fail"]
    assert status(duplex_like, "din18065-housing", "going") == ["pass"]
    assert status(duplex_like, "din18065-general", "width") == ["pass"]  # exactly 1.00 m
    # riser 0.188 +- 2 x 0.002 straddles 0.19
    assert status(stair(flight(rh=0.188, sr=0.002)), "din18065-general", "riser_height") == ["indeterminate"]
    # width 0.95 +- 2 x 0.03 = [0.89, 1.01]: indeterminate for >= 1.0, a pass for >= 0.80
    s = stair(flight(width=0.95, sw=0.03))
    assert status(s, "din18065-general", "width") == ["indeterminate"]
    assert status(s, "din18065-housing", "width") == ["pass"]
    # going 0.262 +- 0.002 x 2 straddles 0.26
    assert status(stair(flight(going=0.262, sg=0.002)), "din18065-general", "going") == ["indeterminate"]


def test_din_risers_per_flight_and_per_flight_results():
    s = stair(flight(19), flight(18, start=(5.0, 0.0, 3.5)), flight(2, start=(9.0, 0.0, 7.0)))
    assert status(s, "din18065-general", "risers_before_landing") == ["fail", "pass", "pass"]
    assert status(s, "din18065-general", "min_risers") == ["pass", "pass", "fail"]
    res = only(check_rules(s, ["din18065-general"], constraints=False), "din18065-general.min_risers")
    assert [r.flight for r in res] == [0, 1, 2] and res[2].actual == 2


def test_headroom_and_handrail():
    # nothing measured: cannot be decided
    assert status(stair(flight()), "din18065-general", "headroom") == ["indeterminate"]
    assert status(stair(flight()), "din18065-general", "handrail_height") == ["indeterminate"]
    assert status(stair(flight(), handrail=Measured(0.95, 0.01)), "din18065-general", "handrail_height") == ["pass"]
    # 0.92 +- 2 x 0.02 = [0.88, 0.96] straddles 0.90
    assert status(stair(flight(), handrail=Measured(0.92, 0.02)), "din18065-general", "handrail_height") == ["indeterminate"]
    assert status(stair(flight(), handrail=Measured(0.85)), "din18065-general", "handrail_height") == ["fail"]
    assert status(stair(flight(), handrail=Measured(1.0)), "ibc", "handrail_height") == ["fail"]  # 34-38 in
    rec = lambda h: SimpleNamespace(parameters=stair(flight()), agreements=(), headroom=Measured(h))  # noqa: E731
    assert status(rec(2.05), "din18065-general", "headroom") == ["pass"]
    assert status(rec(1.95), "din18065-general", "headroom") == ["fail"]
    assert status(rec(2.01), "ibc", "headroom") == ["fail"]  # 80 in = 2032 mm


def test_din_step_tolerances_use_every_measured_step():
    # nominal 0.176 (the flight's riser); steps 0.170 .. 0.182: neighbours differ 4 mm (pass),
    # but the first and last are 6 mm off the nominal (fail)
    f = flight(4, 0.176, heights=(0.170, 0.174, 0.178, 0.182))
    assert status(stair(f), "din18065-general", "neighbour_risers") == ["pass"]
    assert status(stair(f), "din18065-general", "riser_tolerance") == ["fail"]
    res = only(check_rules(stair(f), ["din18065-general"], constraints=False), "din18065-general.riser_tolerance")[0]
    assert res.actual == pytest.approx(0.006, abs=1e-12) and " of 4 is " in res.message and "6.0 mm off 176.0 mm" in res.message
    # one step 3 mm off: within +-5 mm
    assert status(stair(flight(4, 0.17, heights=(0.17, 0.17, 0.173, 0.17))), "din18065-general", "riser_tolerance") == ["pass"]
    # 8 mm off with u = 1 mm: [6, 10] mm > 5 mm, a sure fail; 5.5 mm off: [3.5, 7.5] straddles 5
    assert status(stair(flight(4, 0.17, sr=0.001, heights=(0.17, 0.17, 0.178, 0.17))), "din18065-general", "riser_tolerance") == ["fail"]
    assert status(stair(flight(4, 0.17, sr=0.001, heights=(0.17, 0.17, 0.1755, 0.17))), "din18065-general", "riser_tolerance") == ["indeterminate"]
    # goings: 0.28, 0.287, 0.28: 7 mm jump -> both going rules fail
    g = flight(4, going=0.28, goings=(0.28, 0.287, 0.28))
    assert status(stair(g), "din18065-general", "going_tolerance") == ["fail"]
    assert status(stair(g), "din18065-general", "neighbour_goings") == ["fail"]
    # neighbour difference 4 mm with u = 1 mm: sqrt(2) mm each, [1.17, 6.83] mm straddles 5 mm
    n = flight(3, going=0.28, sg=0.001, goings=(0.28, 0.284))
    res = only(check_rules(stair(n), ["din18065-general"], constraints=False), "din18065-general.neighbour_goings")[0]
    assert res.status == "indeterminate" and res.uncertainty == pytest.approx(math.sqrt(2) * 0.001)
    # a single going cannot be compared with a neighbour
    assert status(stair(flight(2)), "din18065-general", "neighbour_goings") == ["indeterminate"]


# --------------------------------------------------------------------------- IBC / ADA
def test_ibc_ada_dimensions_and_uniformity():
    office = stair(flight(12, 0.1778, 0.28, 1.0))
    assert status(office, "ibc", "riser_height") == ["pass"]  # 177.8 <= 178
    assert status(office, "ibc", "tread_depth") == ["pass"]  # 280 >= 279
    assert status(office, "ibc", "width") == ["fail"]  # < 44 in
    assert status(office, "ibc", "width_under_50") == ["pass"]  # >= 36 in
    assert status(stair(flight(rh=0.18)), "ada", "riser_height") == ["fail"]
    assert status(stair(flight(going=0.275)), "ada", "tread_depth") == ["fail"]
    spread10 = flight(3, 0.175, heights=(0.170, 0.175, 0.180))
    assert status(stair(spread10), "ibc", "riser_uniformity") == ["fail"]  # 10 mm > 9.5 mm
    assert status(stair(flight(2, 0.174, heights=(0.170, 0.178))), "ibc", "riser_uniformity") == ["pass"]  # 8 mm
    # 8 mm spread, u 1 mm per step: sqrt(2) mm, [5.17, 10.83] mm straddles 9.5 mm
    assert status(stair(flight(2, 0.174, sr=0.001, heights=(0.170, 0.178))), "ibc", "riser_uniformity") == ["indeterminate"]
    assert status(stair(flight(4, going=0.28, goings=(0.28, 0.29, 0.28))), "ada", "tread_uniformity") == ["fail"]


def test_ada_open_risers():
    assert status(stair(flight(open_risers=True)), "ada", "open_risers") == ["fail"]
    assert status(stair(flight(open_risers=False)), "ada", "open_risers") == ["pass"]
    model = StairModel("straight", "STRAIGHT_RUN_STAIR", "none",
                       (FlightModel(16, 15, 0.175, 0.28, 1.1, (0.0, 0.0, 0.0), (1.0, 0.0)),), (), (0.0, 2.8))
    assert status(model, "ada", "open_risers") == ["indeterminate"]  # a model does not say


# --------------------------------------------------------------------------- UK Approved Document K
def test_uk_k_private_stair():
    ok = stair(flight(rh=0.18, going=0.25))
    for rule in ("riser_height", "going", "step_rule", "pitch"):
        assert status(ok, "uk-k", rule) == ["pass"], rule
    steep = stair(flight(rh=0.22, going=0.22))
    assert status(steep, "uk-k", "pitch") == ["fail"]  # 45 deg
    assert status(steep, "uk-k", "riser_height") == ["pass"]  # 220 mm is the limit
    assert status(stair(flight(rh=0.22, going=0.30)), "uk-k", "step_rule") == ["fail"]  # 740 mm
    # atan(0.200 / 0.222) = 41.99 deg; u_R = 2 mm gives u = g / (r^2 + g^2) * u_R rad
    s = stair(flight(rh=0.2, going=0.222, sr=0.002))
    res = only(check_rules(s, ["uk-k"], constraints=False), "uk-k.pitch")[0]
    assert res.actual == pytest.approx(math.degrees(math.atan(0.2 / 0.222)))
    assert res.uncertainty == pytest.approx(math.degrees(0.222 / (0.2**2 + 0.222**2) * 0.002))
    assert res.status == "indeterminate" and res.unit == "deg"


# --------------------------------------------------------------------------- model constraints
def test_storey_height():
    s = stair(flight(16, 0.175), bottom=0.0, top=2.8)
    assert [r.status for r in only(check_rules(s, []), "model.storey_height")] == ["pass"]
    s = stair(flight(16, 0.175), bottom=0.0, top=2.83)
    res = only(check_rules(s, []), "model.storey_height")[0]
    assert res.status == "fail" and res.actual == pytest.approx(0.03)
    # 5 mm off; u = sqrt(0.003^2 + 0.003^2 + (16 x 0.0002)^2) = 5.31 mm: [-5.6, 15.6] mm straddles 10 mm
    s = stair(flight(16, 0.175, sr=0.0002), bottom=Measured(0.0, 0.003), top=Measured(2.805, 0.003))
    res = only(check_rules(s, []), "model.storey_height")[0]
    assert res.status == "indeterminate"
    assert res.uncertainty == pytest.approx(math.sqrt(2 * 0.003**2 + (16 * 0.0002) ** 2))
    assert only(check_rules(stair(flight()), []), "model.storey_height")[0].status == "indeterminate"  # unknown storeys


def test_treads_per_flight(tmp_path):
    good = StairModel("t", "STRAIGHT_RUN_STAIR", "none",
                      (FlightModel(16, 15, 0.175, 0.28, 1.1, (0.0, 0.0, 0.0), (1.0, 0.0)),), (), (0.0, 2.8))
    bad = StairModel("t", "STRAIGHT_RUN_STAIR", "none",
                     (FlightModel(16, 16, 0.175, 0.28, 1.1, (0.0, 0.0, 0.0), (1.0, 0.0)),), (), (0.0, 2.8))
    assert only(check_rules(good, []), "model.treads")[0].status == "pass"
    assert only(check_rules(bad, []), "model.treads")[0].status == "fail"
    # a template that declares treads = risers (top tread built into the flight): a code file with offset 0
    code = json.loads(load_code("model").path and open(load_code("model").path).read())
    code["id"] = "mytemplate"
    for r in code["rules"]:
        if r["id"] == "treads":
            r["offset"] = 0
    path = tmp_path / "mytemplate.json"
    path.write_text(json.dumps(code))
    assert only(check_rules(bad, [str(path)], constraints=False), "mytemplate.treads")[0].status == "pass"


def _half_turn(landing_depth=1.2, landing_z=1.4, gap=0.0):
    """Two 8-riser flights (0.175 x 0.28, width 1.0) and a landing 2.1 wide x landing_depth deep."""
    f1 = FlightModel(8, 7, 0.175, 0.28, 1.0, (0.0, 0.0, 0.0), (1.0, 0.0))
    x_end = f1.end[0]
    f2 = FlightModel(8, 7, 0.175, 0.28, 1.0, (x_end, 1.1, 1.4), (-1.0, 0.0))
    outline = ((x_end + gap, -0.5), (x_end + gap + landing_depth, -0.5), (x_end + gap + landing_depth, 1.6), (x_end + gap, 1.6))
    return StairModel("u", "HALF_TURN_STAIR", "left", (f1, f2),
                      (LandingModel(landing_z, outline, flight_below=0, flight_above=1),), (0.0, 2.8))


def test_landing_width_and_flights_meet_landings():
    res = check_rules(_half_turn(), [])
    assert only(res, "model.landing_width")[0].status == "pass"
    assert only(res, "model.flights_meet_landings")[0].status == "pass"
    assert only(res, "model.storey_height")[0].status == "pass"
    shallow = only(check_rules(_half_turn(landing_depth=0.8), []), "model.landing_width")[0]
    assert shallow.status == "fail" and shallow.actual == pytest.approx(0.8) and shallow.limit.min == 1.0
    high = only(check_rules(_half_turn(landing_z=1.45), []), "model.flights_meet_landings")[0]
    assert high.status == "fail" and high.actual == pytest.approx(0.05)
    away = only(check_rules(_half_turn(gap=0.1), []), "model.flights_meet_landings")[0]
    assert away.status == "fail" and away.actual == pytest.approx(0.1) and "outside landing 1" in away.message
    # measured parameters: a landing without declared flights is matched by elevation
    f1 = flight(8, 0.175, 0.28, 1.0)
    land = Landing(Measured(1.4), ((f1.end[0], -0.5), (f1.end[0] + 1.2, -0.5), (f1.end[0] + 1.2, 1.6), (f1.end[0], 1.6)))
    f2 = flight(8, 0.175, 0.28, 1.0, start=(f1.end[0], 1.1, 1.4), direction=(-1.0, 0.0))
    res = check_rules(stair(f1, f2, bottom=0.0, top=2.8, landings=(land,)), [])
    assert only(res, "model.landing_width")[0].status == "pass"
    assert only(res, "model.flights_meet_landings")[0].status == "pass"


def test_attributes_agree_with_geometry():
    rec = SimpleNamespace(
        parameters=stair(flight(16, 0.19375, 0.25, 1.0)),
        agreements=(
            Agreement(0, "riser_height", "IfcStairFlight.RiserHeight", 0.6356627, 0.19375, 0.6356627 * 0.3048),
            Agreement(0, "riser_height", "Pset_StairFlightCommon.RiserHeight", 0.19375, 0.1950),
            Agreement(0, "risers", "Pset_StairFlightCommon.NumberOfRiser", 16, 16),
            Agreement(0, "treads", "IfcStairFlight.NumberOfTreads", 16, 15),
            Agreement(0, "width", "PSet_Revit_Dimensions.Width", 1.0, 0.914),
        ),
        headroom=None,
    )
    res = only(check_rules(rec, []), "model.attributes_agree")
    assert [r.status for r in res] == ["fail", "pass", "pass", "fail", "pass"]
    assert "exporter wrote feet" in res[0].message and res[0].actual == pytest.approx(0.6356627 - 0.19375)
    assert res[1].limit.max == pytest.approx(0.005)  # 5 mm or 2 %
    assert res[4].limit.max == pytest.approx(0.10)


# --------------------------------------------------------------------------- codes, reporters, API
def test_codes_are_data_with_clauses():
    names = available_codes()
    for want in ("neufert", "din18065-general", "din18065-housing", "ibc", "ada", "uk-k", "model"):
        assert want in names
        code = load_code(want)
        assert code.source and all(r.clause for r in code.rules)
    assert load_code("din18065-housing").rules[0].limit == Limit(0.14, 0.20)
    with pytest.raises(ReadError, match="unknown stair code"):
        load_code("din4711")


def test_bad_code_file(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"id": "bad", "rules": [{"id": "x", "check": "no_such_check", "clause": "c"}]}))
    with pytest.raises(ReadError, match="unknown check"):
        load_code(p)
    p.write_text(json.dumps({"id": "bad", "rules": [{"id": "x", "check": "going"}]}))
    with pytest.raises(ReadError, match="source clause"):
        load_code(p)


def test_check_rules_validates_and_defaults():
    with pytest.raises(ParameterError, match="'coverage' parameter of check_rules"):
        check_rules(stair(flight()), coverage=-1)
    with pytest.raises(TypeError):
        check_rules("not a stair")
    res = check_rules(stair(flight()))
    codes = {r.code for r in res}
    assert codes == {"model", "neufert", "din18065-general"}


def test_reporters():
    res = check_rules(stair(flight(16, 0.19375, 0.25, 1.0, sr=0.001), bottom=0.0, top=3.1),
                      ["neufert", "din18065-general"])
    table = render_table(res, title="duplex", width=100)
    assert "din18065-general.riser_height" in table and "FAIL" in table and "passed" in table
    data = results_to_json(res)
    assert data[0]["rule"] == res[0].rule_id and {"actual", "uncertainty", "limit", "unit", "message"} <= set(data[0])
    json.dumps(data, allow_nan=False)
    rows = results_to_rows(res)
    assert len(rows) == len(res) and len({tuple(r) for r in rows}) == 1  # one set of keys
    riser = next(r for r in rows if r["rule"] == "din18065-general.riser_height")
    assert riser["status"] == "fail" and riser["limit_max"] == 0.19 and riser["flight"] == 1
    props = results_to_properties(res)
    assert props["Overall"] == "fail" and props["din18065-general.riser_height@flight1"] == "fail"
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    report = {"schema_version": "1.0", "file": "x", "codes": ["neufert"], "status": "fail",
              "summary": {"pass": 1, "fail": 1, "indeterminate": 0},
              "stairs": [{"name": "s", "global_id": None, "flights": [
                  {"risers": 16, "riser_height": 0.19375, "going": 0.25, "width": 1.0, "source": "measured"}],
                  "results": data}]}
    jsonschema.validate(report, schema)


def test_model_with_its_measurement_uses_the_measured_steps():
    design = FlightModel(4, 3, 0.176, 0.28, 1.1, (0.0, 0.0, 0.0), (1.0, 0.0))
    measured = stair(flight(4, 0.176, sr=0.0003, heights=(0.170, 0.176, 0.176, 0.182)))
    bare = StairModel("t", "STRAIGHT_RUN_STAIR", "none", (design,), (), (0.0, 0.704))
    with_steps = StairModel("t", "STRAIGHT_RUN_STAIR", "none", (design,), (), (0.0, 0.704), measured=measured)
    assert status(bare, "din18065-general", "riser_tolerance") == ["pass"]  # equal design steps
    assert status(with_steps, "din18065-general", "riser_tolerance") == ["fail"]  # 6 mm off, u 0.3 mm
    res = only(check_rules(with_steps, ["din18065-general"], constraints=False), "din18065-general.riser_height")[0]
    assert res.actual == 0.176 and res.uncertainty == 0.0003


def test_unknown_values_are_indeterminate_not_failures():
    blank = Flight(0, 0, (), (), Measured(0.0), Measured(0.0), Measured(0.0), (1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    res = check_rules(stair(blank), ["neufert", "din18065-general", "uk-k"], constraints=False)
    for rid in ("neufert.step_rule", "din18065-general.riser_height", "din18065-general.going",
                "din18065-general.width", "din18065-general.min_risers", "uk-k.pitch"):
        assert only(res, rid)[0].status == "indeterminate", rid


def test_codes_judge_the_measurement_and_the_model_checks_the_design():
    # the design's going sits on a template bound far from the measured 277 mm: the codes must
    # not judge the design's 150 mm, the model checks must (and do) judge the design
    design = FlightModel(4, 3, 0.176, 0.15, 1.1, (0.0, 0.0, 0.0), (1.0, 0.0))
    measured = stair(flight(4, 0.176, 0.277, sr=0.0003, sg=0.0005))
    model = StairModel("t", "STRAIGHT_RUN_STAIR", "none", (design,), (), (0.0, 0.704), measured=measured)
    res = check_rules(model, ["din18065-general"])
    going = only(res, "din18065-general.going")[0]
    assert going.actual == pytest.approx(0.277) and going.status == "pass"
    assert only(check_rules(model.measured, ["din18065-general"], constraints=False), "din18065-general.going")[0] == going
    treads = only(res, "model.treads")[0]
    assert treads.actual == 3 and treads.status == "pass"
    bare = StairModel("t", "STRAIGHT_RUN_STAIR", "none", (design,), (), (0.0, 0.704))
    assert only(check_rules(bare, ["din18065-general"]), "din18065-general.going")[0].status == "fail"
