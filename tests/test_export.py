"""The Revit bridge: Excel workbook and Dynamo graph (issue 8)."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers.stairs import CHECKS, three_flight_stair  # noqa: F401
from openpyxl import load_workbook

from scan2ifc.errors import ParameterError, ReadError
from scan2ifc.export import export_dynamo, export_excel
from scan2ifc.export.dynamo import LENGTH_UNITS, RUN_WIDTH_PARAMETER, STAIR_PARAMETERS
from scan2ifc.rules.result import Limit, RuleResult
from scan2ifc.types import StairModel


@pytest.fixture()
def workbook(tmp_path):
    _, model = three_flight_stair()
    path = tmp_path / "stair.xlsx"
    going = RuleResult("din.going", "fail", 0.25, 0.002, Limit(min=0.26), "m", "going below 0.26 m", clause="DIN 18065 6.3", flight=1)
    export_excel([model], path, checks=[CHECKS + [going]])
    return path, model


# --------------------------------------------------------------------------- Excel
def test_parameter_sheet_matches_model(workbook):
    path, model = workbook
    wb = load_workbook(path, data_only=True)
    assert wb.sheetnames == ["Parameters", "Landings", "Storeys", "Steps", "Checks", "Uncertainty"]
    rows = list(wb["Parameters"].iter_rows(values_only=True))
    assert rows[0][:7] == ("Flight", "Steps", "Width (m)", "Length (m)", "Height (m)", "Tread Height (m)", "Tread Width (m)")
    assert [r[0] for r in rows[1:]] == ["a", "b", "c", "Total/Average"]
    for row, f in zip(rows[1:4], model.flights):
        assert row[1] == f.risers
        assert row[2] == pytest.approx(f.width, abs=1e-12)
        assert row[3] == pytest.approx(f.treads * f.going, abs=1e-12)
        assert row[4] == pytest.approx(f.risers * f.riser_height, abs=1e-12)
        assert row[5] == pytest.approx(f.riser_height, abs=1e-12)
        assert row[6] == pytest.approx(f.going, abs=1e-12)
    total = rows[4]
    assert total[1] == 18
    assert total[2] is None and total[3] is None
    assert total[4] == pytest.approx(18 * 0.16)
    assert total[5] == pytest.approx(0.16)
    assert total[6] == pytest.approx(0.30)
    assert total[7] == pytest.approx(0.0)           # base offset
    assert total[8] == pytest.approx(-0.004)        # stair top 4 mm below the top storey


def test_values_are_stored_numbers_dynamo_can_read(workbook):
    """Dynamo's OpenXML importer reads cached values: no formulas, numbers typed as numbers,
    no date formats, no empty <row> elements (its column count needs a last cell)."""
    path, _ = workbook
    with zipfile.ZipFile(path) as z:
        xml = z.read("xl/worksheets/sheet1.xml").decode()
        styles = z.read("xl/styles.xml").decode()
    assert "<f>" not in xml and "<f " not in xml
    assert not re.search(r"<row[^>]*/>", xml)
    numbers = re.findall(r'<c r="([A-Z]+)(\d+)"(?: s="\d+")?(?: t="n")?><v>([^<]*)</v>', xml)
    assert len(numbers) >= 3 * 6 + 6
    fmt_ids = [int(v) for v in re.findall(r'<xf [^>]*numFmtId="(\d+)"', styles)]
    assert not any(14 <= i <= 22 or 45 <= i <= 47 for i in fmt_ids)


def test_other_sheets_match_model(workbook):
    path, model = workbook
    wb = load_workbook(path, data_only=True)
    steps = list(wb["Steps"].iter_rows(values_only=True))[1:]
    assert len(steps) == 18
    k = 0
    for i, f in enumerate(model.measured.flights):
        for j in range(f.risers):
            row = steps[k]
            assert row[1] == "abc"[i] and row[2] == j + 1
            assert row[3] == pytest.approx(f.riser_heights[j], abs=1e-12)
            if j < f.treads:
                assert row[4] == pytest.approx(f.goings[j], abs=1e-12)
            else:
                assert row[4] is None  # the top step's tread is the landing
            assert row[5] == pytest.approx(f.start[2] + sum(f.riser_heights[: j + 1]), abs=1e-12)
            assert row[8] == pytest.approx(f.riser_heights[j] - 0.16, abs=1e-12)
            k += 1
    landings = list(wb["Landings"].iter_rows(values_only=True))[1:]
    assert [r[2] for r in landings] == pytest.approx([lm.elevation for lm in model.landings])
    assert [r[4] for r in landings] == pytest.approx([1.2, 1.2]) and [r[6] for r in landings] == pytest.approx([1.44, 1.44])
    assert [(r[7], r[8]) for r in landings] == [("a", "b"), ("b", "c")]
    storeys = list(wb["Storeys"].iter_rows(values_only=True))[1:]
    assert [r[2] for r in storeys[:2]] == pytest.approx([0.0, 2.884])
    checks = list(wb["Checks"].iter_rows(values_only=True))[1:]
    assert [(r[2], r[3]) for r in checks] == [("riser_height_max", "pass"), ("blondel", "indeterminate"), ("din.going", "fail")]
    assert checks[0][4] == pytest.approx(0.16) and checks[0][6] is None and checks[0][8] == "0.19"
    assert (checks[1][6], checks[1][7], checks[1][8]) == (pytest.approx(0.59), pytest.approx(0.65), "0.59..0.65")
    assert (checks[2][1], checks[2][6], checks[2][7], checks[2][11]) == ("b", pytest.approx(0.26), None, "DIN 18065 6.3")
    unc = {(r[1], r[2]): r for r in list(wb["Uncertainty"].iter_rows(values_only=True))[1:]}
    for i, f in enumerate(model.measured.flights):
        row = unc[(f"flight {'abc'[i]}", "going")]
        assert row[3] == pytest.approx(f.going.value) and row[4] == pytest.approx(f.going.uncertainty) and row[5] == f.treads
    assert unc[("stair", "top elevation")][4] == pytest.approx(0.003)
    assert unc[("fit", "residual rms")][3] == pytest.approx(0.0031)


def test_several_stairs_and_validation(tmp_path):
    _, m1 = three_flight_stair(1)
    _, m2 = three_flight_stair(2, riser=0.17, going=0.28)
    path = tmp_path / "two.xlsx"
    export_excel([m1, m2], path)
    wb = load_workbook(path)
    assert wb.sheetnames[:2] == ["Parameters", "Parameters 2"]
    assert wb["Parameters 2"]["F5"].value == pytest.approx(0.17)
    assert wb["Steps"].max_row == 1 + 36
    # a model without its measurement: the steps are the design's, the uncertainty only the fit's
    bare = StairModel(**{**m1.__dict__, "measured": None})
    export_excel([bare], path)
    wb = load_workbook(path)
    steps = list(wb["Steps"].iter_rows(values_only=True))[1:]
    assert len(steps) == 18 and {r[10] for r in steps} == {"model"}
    assert all(r[3] == pytest.approx(0.16) and r[8] == 0.0 for r in steps)
    assert [r[2] for r in list(wb["Uncertainty"].iter_rows(values_only=True))[1:]] == ["residual rms"]
    with pytest.raises(ParameterError):
        export_excel([], tmp_path / "x.xlsx")
    with pytest.raises(ParameterError):
        export_excel([m1], tmp_path / "x.xlsx", checks=[[], []])
    assert not (tmp_path / "x.xlsx").exists()


def test_atomic_write_keeps_old_file(tmp_path, monkeypatch):
    _, model = three_flight_stair()
    path = tmp_path / "stair.xlsx"
    path.write_bytes(b"old")
    import openpyxl.workbook.workbook as wbmod

    def boom(self, filename):
        Path(filename).write_bytes(b"half")
        raise RuntimeError("disk full")

    monkeypatch.setattr(wbmod.Workbook, "save", boom)
    with pytest.raises(RuntimeError):
        export_excel([model], path)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["stair.xlsx"]


@pytest.mark.skipif(shutil.which("soffice") is None, reason="LibreOffice (soffice) is not installed")
def test_libreoffice_reads_the_same_numbers(workbook, tmp_path):
    path, model = workbook
    out = tmp_path / "csv"
    out.mkdir()
    # CSV filter: comma, quote, UTF-8, from line 1, default formats, language, quoted as text,
    # detect numbers, *not* "as shown" (full precision), no formulas, no trimming, all sheets
    filt = 'csv:Text - txt - csv (StarCalc):44,34,76,1,,1033,false,true,false,false,false,-1'
    proc = subprocess.run(
        ["soffice", "--headless", f"-env:UserInstallation=file://{tmp_path}/lo", "--convert-to", filt, "--outdir", str(out), str(path)],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    files = sorted(out.glob("*.csv"))
    params = next(f for f in files if f.name.endswith("Parameters.csv"))
    rows = list(csv.reader(params.open(encoding="utf-8")))
    assert rows[0][:2] == ["Flight", "Steps"]
    for row, f in zip(rows[1:4], model.flights):
        assert int(row[1]) == f.risers
        assert float(row[2]) == pytest.approx(f.width, abs=1e-9)
        assert float(row[3]) == pytest.approx(f.treads * f.going, abs=1e-9)
        assert float(row[5]) == pytest.approx(f.riser_height, abs=1e-9)
    assert rows[4][0] == "Total/Average" and int(rows[4][1]) == 18
    assert float(rows[4][4]) == pytest.approx(18 * 0.16, abs=1e-9)
    steps = next(f for f in files if f.name.endswith("Steps.csv"))
    srows = list(csv.reader(steps.open(encoding="utf-8")))[1:]
    assert float(srows[0][3]) == pytest.approx(model.measured.flights[0].riser_heights[0], abs=1e-9)


# --------------------------------------------------------------------------- Dynamo
REQUIRED_KEYS = ("Uuid", "IsCustomNode", "Description", "Name", "ElementResolver", "Inputs", "Outputs",
                 "Nodes", "Connectors", "Dependencies", "Bindings", "View")


def _eval_code_block(code: str, env: dict) -> list:
    """Evaluate the graph's picking Code Block in Python (its DesignScript subset:
    indexing, arithmetic, Math.Floor and a list times a number)."""
    results = []
    for stmt in [s.strip() for s in code.split(";") if s.strip()]:
        name, expr = (p.strip() for p in stmt.split("=", 1)) if "=" in stmt else (None, stmt)
        expr = expr.replace("Math.Floor", "math.floor")
        if expr.startswith("["):
            expr = "np.array(" + expr.replace("] * ", "]) * ", 1) if "] * " in expr else "np.array(" + expr + ")"
        value = eval(expr, {"math": math, "np": np}, env)  # noqa: S307 - our own generated code
        results.append(value)
        if name:
            env[name] = value
    return results


def test_dynamo_graph_wiring(workbook, tmp_path):
    xlsx, model = workbook
    dyn = tmp_path / "stair.dyn"
    export_dynamo(dyn, xlsx)
    g = json.loads(dyn.read_text())
    for key in REQUIRED_KEYS:
        assert key in g
    assert g["IsCustomNode"] is False
    assert "NodeViews" in g["View"] and g["View"]["Dynamo"]["Version"].startswith("2.")
    node_ids = [n["Id"] for n in g["Nodes"]]
    assert len(set(node_ids)) == len(node_ids)
    assert {v["Id"] for v in g["View"]["NodeViews"]} == set(node_ids)
    outs = {p["Id"]: n for n in g["Nodes"] for p in n["Outputs"]}
    ins = {p["Id"]: n for n in g["Nodes"] for p in n["Inputs"]}
    assert not set(outs) & set(ins)
    ends = []
    for c in g["Connectors"]:
        assert c["Start"] in outs, c
        assert c["End"] in ins, c
        ends.append(c["End"])
    assert len(ends) == len(set(ends)), "an input port has two incoming connectors"
    # every input without a default value is connected
    for n in g["Nodes"]:
        for p in n["Inputs"]:
            assert p["UsingDefaultValue"] or p["Id"] in ends, (n.get("FunctionSignature") or n["NodeType"], p["Name"])
    for group in g["View"]["Annotations"]:
        assert set(group["Nodes"]) <= set(node_ids)

    by_type = {}
    for n in g["Nodes"]:
        by_type.setdefault(n.get("FunctionSignature") or n["ConcreteType"], []).append(n)
    (fp,) = by_type["CoreNodeModels.Input.Filename, CoreNodeModels"]
    assert (dyn.parent / fp["InputValue"].replace("\\", "/")).resolve() == xlsx.resolve()
    assert fp["HintPath"] == fp["InputValue"]  # no absolute path in the graph (byte-identical wherever written)
    (imp,) = by_type["DSOffice.Data.OpenXMLImportExcel@string,string,int,int,bool"]
    feeding = {c["End"]: outs[c["Start"]] for c in g["Connectors"]}
    assert feeding[imp["Inputs"][0]["Id"]] is fp
    assert feeding[imp["Inputs"][1]["Id"]]["InputValue"] == "Parameters"
    assert len(by_type["Dynamo.Nodes.DSModelElementSelection, DSRevitNodesUI"]) == 1

    setters = by_type["Revit.Elements.Element.SetParameterByName@string,var"]
    names = [feeding[s["Inputs"][1]["Id"]]["InputValue"] for s in setters]
    assert sorted(names) == sorted(list(STAIR_PARAMETERS.values()) + [RUN_WIDTH_PARAMETER] * 3)

    # run the picks on the rows the importer would return and follow each setter's value input
    rows = [list(r) for r in load_workbook(xlsx, data_only=True)["Parameters"].iter_rows(values_only=True)]
    cbs = {n["Id"]: n for n in g["Nodes"] if n["NodeType"] == "CodeBlockNode"}
    (total_get,) = [n for n in by_type["DSCore.List.GetItemAtIndex@var[]..[],int"] if feeding[n["Inputs"][0]["Id"]] is imp]
    index_cb = feeding[total_get["Inputs"][1]["Id"]]
    total_index = _eval_code_block(index_cb["Code"], {})[0]
    picks = next(n for n in cbs.values() if [p["Name"] for p in n["Inputs"]] == ["total", "data", "s"])
    # Dynamo numbers a code block's input ports by first appearance of each free variable,
    # its output ports by statement: the JSON must agree with that
    first_seen = []
    for name in re.findall(r"[A-Za-z_]\w*", re.sub(r"^\s*\w+\s*=", "", picks["Code"], flags=re.M)):
        if name in ("total", "data", "s") and name not in first_seen:
            first_seen.append(name)
    assert first_seen == [p["Name"] for p in picks["Inputs"]]
    assert len(picks["Outputs"]) == picks["Code"].count(";")
    unit = feeding[picks["Inputs"][2]["Id"]]
    assert unit["InputValue"] == LENGTH_UNITS["mm"]
    values = _eval_code_block(picks["Code"], {"total": rows[total_index], "data": rows, "s": unit["InputValue"]})
    port_value = {p["Id"]: v for p, v in zip(picks["Outputs"], values)}

    def value_into(node, k):
        c = next(c for c in g["Connectors"] if c["End"] == node["Inputs"][k]["Id"])
        return c["Start"], outs[c["Start"]]

    got = {}
    run_widths = []
    for s, name in zip(setters, names):
        start, src = value_into(s, 2)
        if name == RUN_WIDTH_PARAMETER:  # List.GetItemAtIndex(runWidths, i)
            lst_start, _ = value_into(src, 0)
            idx_start, idx_node = value_into(src, 1)
            i = _eval_code_block(idx_node["Code"], {})[[p["Id"] for p in idx_node["Outputs"]].index(idx_start)]
            run_start, run_src = value_into(s, 0)
            run_idx_start, run_idx_node = value_into(run_src, 1)
            assert run_idx_start == idx_start  # run i gets width i
            run_widths.append((i, port_value[lst_start][i]))
        else:
            got[name] = port_value[start]
    assert got["Desired Number of Risers"] == 18
    assert got["Actual Tread Depth"] == pytest.approx(300.0)
    assert got["Base Offset"] == pytest.approx(0.0)
    assert got["Top Offset"] == pytest.approx(-4.0)
    assert sorted(run_widths) == [(0, pytest.approx(1200.0)), (1, pytest.approx(1150.0)), (2, pytest.approx(1100.0))]


def test_dynamo_sheet_choice_and_errors(tmp_path):
    _, m1 = three_flight_stair()
    s2, m2 = three_flight_stair(3)
    m2 = StairModel(**{**m2.__dict__, "flights": m2.flights[:2], "landings": m2.landings[:1]})
    xlsx = tmp_path / "out" / "stairs.xlsx"
    xlsx.parent.mkdir()
    export_excel([m1, m2], xlsx)
    dyn = tmp_path / "graphs" / "second.dyn"
    dyn.parent.mkdir()
    export_dynamo(dyn, xlsx, sheet="Parameters 2", length_unit="m")
    g = json.loads(dyn.read_text())
    fp = next(n for n in g["Nodes"] if n["ConcreteType"].startswith("CoreNodeModels.Input.Filename"))
    assert fp["InputValue"] == "..\\out\\stairs.xlsx"
    setters = [n for n in g["Nodes"] if n.get("FunctionSignature", "").startswith("Revit.Elements.Element.SetParameterByName")]
    assert len(setters) == 4 + 2
    with pytest.raises(ReadError, match="no sheet"):
        export_dynamo(dyn, xlsx, sheet="Nope")
    with pytest.raises(ReadError):
        export_dynamo(tmp_path / "x.dyn", tmp_path / "missing.xlsx")
    with pytest.raises(ParameterError):
        export_dynamo(tmp_path / "x.dyn", xlsx, length_unit="furlong")
    assert not (tmp_path / "x.dyn").exists()
