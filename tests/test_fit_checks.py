"""The pipeline's checks judge the right thing: the code checks the measured stair, the model
checks the fitted design (a failure there is a fit warning); every output carries the written numbers."""

from __future__ import annotations

import dataclasses
import json

import pytest

from scan2ifc import pipeline
from scan2ifc.design.fit import fit_template
from scan2ifc.types import Flight, Landing, Measured, StairParameters


def _flight(start, direction, risers, h, g, w, sigma=0.001):
    treads = risers - 1
    end = (start[0] + direction[0] * g * treads, start[1] + direction[1] * g * treads, start[2] + h * risers)
    return Flight(risers=risers, treads=treads, riser_heights=(h,) * risers, goings=(g,) * treads,
                  riser_height=Measured(h, sigma, 100), going=Measured(g, sigma, 100), width=Measured(w, 0.005, 100),
                  direction=direction, start=start, end=end)


def _half_turn(depth):
    """A half-turn stair whose landing is ``depth`` deep (the model wants at least the width, 1.0 m)."""
    w, well = 1.0, 0.1
    f1 = _flight((0.0, 0.0, 0.0), (1.0, 0.0), 8, 0.175, 0.28, w)
    f2 = _flight((f1.end[0], w + well, f1.end[2]), (-1.0, 0.0), 8, 0.175, 0.28, w)
    x = f1.end[0]
    landing = Landing(Measured(f1.end[2], 0.001, 500),
                      ((x, -w / 2), (x + depth, -w / 2), (x + depth, 1.5 * w + well), (x, 1.5 * w + well)), 0, 1)
    return StairParameters(flights=(f1, f2), landings=(landing,), bottom_elevation=Measured(0.0, 0.001, 100),
                           top_elevation=Measured(2.8, 0.001, 100), stair_type="HALF_TURN_STAIR", turn="left",
                           name="u")


def _checks(params, codes=None):
    cfg = pipeline.default_config()
    model = fit_template(params)
    return pipeline._check_stairs((params,), (model,), cfg, codes)


def test_a_failing_model_check_is_a_fit_warning_not_a_code_failure():
    p = _half_turn(depth=0.6)
    checks, fit_checks, (model,) = _checks(p)
    assert model.template == "HALF_TURN_STAIR_LEFT"
    assert checks[0] and not any(r.rule_id.startswith("model.") for r in checks[0])
    assert {r.rule_id.split(".")[0] for r in fit_checks[0]} == {"model"}
    failed = [r for r in fit_checks[0] if r.status == "fail"]
    assert [r.rule_id for r in failed] == ["model.landing_width"]
    assert any(w.startswith("model check model.landing_width failed") for w in model.warnings)
    # a deep enough landing: no warning
    _, fit_checks, (model,) = _checks(_half_turn(depth=1.2))
    assert all(r.status != "fail" for r in fit_checks[0]) and not model.warnings


def test_code_checks_judge_the_measured_stair_with_its_uncertainty():
    # risers measured at 189.0 mm +- 1 mm; the storey over 14 risers gives the design 190.5 mm
    f = _flight((0.0, 0.0, 0.0), (1.0, 0.0), 14, 0.189, 0.27, 1.1, sigma=0.001)
    p = StairParameters(flights=(f,), bottom_elevation=Measured(0.0, 0.0005, 100),
                        top_elevation=Measured(14 * 0.1905, 0.0005, 100), stair_type="STRAIGHT_RUN_STAIR")
    checks, _, (model,) = _checks(p, ["din18065-general"])
    assert model.flights[0].riser_height == pytest.approx(0.1905)
    riser = [r for r in checks[0] if r.rule_id == "din18065-general.riser_height"]
    # DIN's <= 190 mm: the measured 189.0 +- 2 mm cannot decide; it is the measurement that is judged
    assert riser[0].actual == pytest.approx(0.189) and riser[0].uncertainty == pytest.approx(0.001)
    assert riser[0].status == "indeterminate"


def test_summary_and_json_carry_the_written_numbers(tmp_path):
    rng_goings = (0.281, 0.279, 0.283, 0.277, 0.280, 0.284, 0.276, 0.280, 0.282, 0.278, 0.280)
    f = _flight((0.0, 0.0, 0.0), (1.0, 0.0), 12, 0.175, 0.28, 1.1)
    f = dataclasses.replace(f, goings=rng_goings, going=Measured(0.2805, 0.001, 11), width=Measured(1.113, 0.01, 50))
    p = StairParameters(flights=(f,), bottom_elevation=Measured(0.0, 0.001, 100),
                        top_elevation=Measured(2.1, 0.001, 100), stair_type="STRAIGHT_RUN_STAIR")
    cfg = pipeline.default_config()
    model = fit_template(p)
    checks, fit_checks, models = pipeline._check_stairs((p,), (model,), cfg, None)
    result = pipeline.PipelineResult(source="scan", point_count=1000, stairs=(p,), models=models, checks=checks,
                                     timings={}, peak_memory_mb=0.0, fit_checks=fit_checks)
    text = "\n".join(pipeline.summary_lines(result))
    fm = models[0].flights[0]
    assert f"going {1000 * fm.going:.1f} mm" in text  # what the IFC's TreadLength holds
    if f"{1000 * fm.going:.1f}" != "280.5":
        assert "(measured 280.5)" in text
    assert f"width {1000 * fm.width:.0f} mm" in text
    assert "fit: worst disagreement" in text and "model checks (fitted design)" in text
    path = tmp_path / "out.json"
    pipeline._write_json(path, (p,), models, checks, "scan", fit_checks)
    doc = json.loads(path.read_text())
    assert doc["models"][0]["flights"][0]["going"] == pytest.approx(fm.going)
    assert {r["rule"].split(".")[0] for r in doc["fit_checks"][0]} == {"model"}
    assert doc["agreement"][0]["worst"]["ratio"] <= 1.0


def test_report_shows_fitted_and_measured_side_by_side(tmp_path):
    from scan2ifc.export.tables import agreement_rows
    from scan2ifc.report import render_report

    f1 = _flight((0.0, 0.0, 0.0), (1.0, 0.0), 8, 0.175, 0.284, 1.0)
    p = _half_turn(depth=1.2)
    p = dataclasses.replace(p, flights=(dataclasses.replace(p.flights[0], going=Measured(0.284, 0.001, 7),
                                                            goings=f1.goings),) + p.flights[1:])
    m = fit_template(p, verify=False)
    rows = agreement_rows(m)
    going = [r for r in rows if r.quantity == "going" and r.item == "flight a"]
    assert going and going[0].measured == pytest.approx(0.284) and going[0].fitted == pytest.approx(m.flights[0].going)
    assert all(r.difference >= 5e-5 or not r.agrees for r in rows)  # only where they differ
    out = tmp_path / "r.html"
    render_report(out, stairs=[p], models=[m], checks=[[]])
    html = out.read_text()
    assert "Fitted and measured" in html and "0.284" in html


def test_summary_json_sheet_and_ifc_carry_the_same_numbers(tmp_path):
    """One design, four outputs: the going and riser height of every flight agree to the digit shown."""
    ifcopenshell = pytest.importorskip("ifcopenshell")
    pytest.importorskip("openpyxl")
    from scan2ifc.export import export_excel
    from scan2ifc.export.excel import parameter_sheet_name, read_parameter_sheet
    from scan2ifc.ifc import write_ifc

    p = _half_turn(depth=1.2)
    noisy = tuple(dataclasses.replace(f, going=Measured(g, 0.001, 7), width=Measured(wd, 0.005, 50))
                  for f, g, wd in zip(p.flights, (0.2843, 0.2788), (1.012, 0.991)))
    p = dataclasses.replace(p, flights=noisy)
    cfg = pipeline.default_config()
    checks, fit_checks, models = pipeline._check_stairs((p,), (fit_template(p),), cfg, None)
    m = models[0]
    result = pipeline.PipelineResult(source="scan", point_count=1, stairs=(p,), models=models, checks=checks,
                                     timings={}, peak_memory_mb=0.0, fit_checks=fit_checks)
    text = "\n".join(pipeline.summary_lines(result))
    write_ifc(models, tmp_path / "s.ifc")
    export_excel(models, tmp_path / "s.xlsx", checks=checks)
    pipeline._write_json(tmp_path / "s.json", (p,), models, checks, "scan", fit_checks)
    doc = json.loads((tmp_path / "s.json").read_text())
    sheet = read_parameter_sheet(tmp_path / "s.xlsx", sheet=parameter_sheet_name(0))
    ifc = ifcopenshell.open(str(tmp_path / "s.ifc"))
    flights = sorted(ifc.by_type("IfcStairFlight"), key=lambda e: e.Name)
    for k, fm in enumerate(m.flights):
        assert flights[k].TreadLength == pytest.approx(fm.going, abs=1e-9)
        assert flights[k].RiserHeight == pytest.approx(fm.riser_height, abs=1e-9)
        assert doc["models"][0]["flights"][k]["going"] == pytest.approx(fm.going, abs=1e-12)
        assert sheet[1 + k][6] == pytest.approx(fm.going, abs=1e-9) and sheet[1 + k][5] == pytest.approx(fm.riser_height, abs=1e-9)
        assert f"going {1000 * fm.going:.1f} mm" in text and f"x {1000 * fm.riser_height:.1f} mm" in text
    # and the measured value stands beside the written one where they differ
    assert "(measured 284.3)" in text and "(measured 278.8)" in text


def test_the_pipeline_cuts_a_stair_at_the_floors_beside_its_stairwell():
    import numpy as np
    from helpers.stacked import _stacked

    from scan2ifc.constants import Label
    from scan2ifc.types import PointCloud

    p, levels = _stacked()
    rng = np.random.default_rng(1)
    xyz = np.c_[rng.uniform(-2.5, -0.5, (2000, 2)) + (0.0, 1.5), rng.choice(levels, 2000)]
    labels = np.full(len(xyz), int(Label.FLOOR), np.uint8)
    cfg = pipeline.default_config()
    parts = pipeline._split_storeys((p,), PointCloud(xyz), labels, cfg)
    assert [len(s.flights) for s in parts] == [2, 2]
    assert pipeline._split_storeys((p,), PointCloud(xyz), None, cfg) == (p,)  # no labels, no floors to read
    cfg["storeys"]["min_storey_height"] = 5.0  # storeys this high: the stair is one
    assert len(pipeline._split_storeys((p,), PointCloud(xyz), labels, cfg)) == 1
