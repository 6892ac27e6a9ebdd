"""The deviation table of the thesis's Table 12 (issue 8): perfect answer -> zero, shift -> the shift."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from scan2ifc.cli import main
from scan2ifc.errors import ParameterError, ReadError
from scan2ifc.report import (
    EvaluationTable,
    TapeMeasurement,
    evaluate,
    parameters_from_model,
    read_stairs,
    read_truth_or_measurements,
)
from scan2ifc.types import Flight, Landing, Measured, StairParameters, to_dict


def _flight(risers, d, s, w, riser=0.16, going=0.30):
    treads = risers - 1
    end = (s[0] + d[0] * treads * going, s[1] + d[1] * treads * going, s[2] + risers * riser)
    return Flight(
        risers=risers, treads=treads, riser_heights=(riser,) * risers, goings=(going,) * treads,
        riser_height=Measured(riser), going=Measured(going), width=Measured(w),
        direction=d, start=s, end=end,
    )


def u_stair(origin=(0.0, 0.0, 0.0), name="U"):
    ox, oy, oz = origin
    fl = (
        _flight(6, (1.0, 0.0), (ox, oy, oz), 1.20),
        _flight(8, (0.0, -1.0), (ox + 2.1, oy - 0.6, oz + 0.96), 1.15),
        _flight(4, (-1.0, 0.0), (ox + 1.5, oy - 3.3, oz + 2.24), 1.10),
    )
    return StairParameters(
        flights=fl,
        landings=(Landing(Measured(oz + 0.96), ((ox + 1.5, oy - 0.6), (ox + 2.7, oy - 0.6), (ox + 2.7, oy + 0.6))),),
        bottom_elevation=Measured(oz), top_elevation=Measured(oz + 2.88), name=name,
    )


def shifted(stair: StairParameters, dw=0.0, dr=0.0, dg=0.0, move=(0.0, 0.0, 0.0)) -> StairParameters:
    fl = []
    for f in stair.flights:
        fl.append(dataclasses.replace(
            f,
            width=Measured(f.width.value + dw),
            riser_height=Measured(f.riser_height.value + dr),
            going=Measured(f.going.value + dg),
            start=tuple(a + b for a, b in zip(f.start, move)),
            end=tuple(a + b for a, b in zip(f.end, move)),
        ))
    return dataclasses.replace(stair, flights=tuple(fl))


def test_perfect_answer_has_zero_error():
    truth = [u_stair()]
    table = evaluate(truth, truth)
    assert isinstance(table, EvaluationTable)
    assert len(table.rows) == 9
    assert {r.quantity for r in table.rows} == {"Width", "Tread Height", "Tread Width"}
    assert all(r.deviation == 0.0 for r in table.rows)
    assert table.mean_error == 0.0
    assert "Mean error: 0.000 m" in table.to_text()
    assert not table.unmatched_truth and not table.unmatched_extracted


def test_shifted_answer_gives_the_shift():
    truth = u_stair()
    got = shifted(truth, dw=0.05, dr=0.01, dg=-0.02, move=(0.07, -0.04, 0.01))
    table = evaluate([got], [truth])
    q = table.by_quantity()
    assert q["Width"]["mean"] == pytest.approx(0.05) and q["Width"]["max_abs"] == pytest.approx(0.05)
    assert q["Tread Height"]["mean"] == pytest.approx(0.01)
    assert q["Tread Width"]["mean"] == pytest.approx(-0.02) and q["Tread Width"]["mean_abs"] == pytest.approx(0.02)
    assert table.mean_error == pytest.approx((0.05 + 0.01 + 0.02) / 3)
    widths = dict(zip("abc", (1.20, 1.15, 1.10)))
    for r in table.rows:
        expected = widths[r.flight] if r.quantity == "Width" else {"Tread Height": 0.16, "Tread Width": 0.30}[r.quantity]
        assert r.actual == pytest.approx(expected)
    text = table.to_text()
    assert "+0.050" in text and "-0.020" in text and "Mean error: 0.027 m" in text
    assert table.riser_count_errors == () and "Riser counts: 3 of 3 flights right" in text


def test_wrong_riser_count_is_reported():
    truth = u_stair()
    fl = list(truth.flights)
    fl[1] = _flight(9, (0.0, -1.0), fl[1].start, 1.15)  # one riser too many
    table = evaluate([dataclasses.replace(truth, flights=tuple(fl))], [truth])
    assert table.riser_count_errors == (("U", "b", 8, 9),)
    assert "U/b 9 extracted, 8 actual" in table.to_text()
    assert table.to_dict()["risers"][1] == {"stair": "U", "flight": "b", "actual": 8, "extracted": 9}


def test_matching_by_position_not_by_order():
    """Two staircases listed in the other order, flights reversed: matched by position."""
    a, b = u_stair((0, 0, 0), "A"), u_stair((20.0, 5.0, 3.0), "B")
    b_found = shifted(b, dw=0.1)
    b_found = dataclasses.replace(b_found, flights=b_found.flights[::-1], name="")
    a_found = dataclasses.replace(a, name="")
    table = evaluate([b_found, a_found], [a, b])
    dev = {(r.stair, r.flight, r.quantity): r.deviation for r in table.rows}
    assert dev[("A", "a", "Width")] == pytest.approx(0.0)
    assert dev[("B", "a", "Width")] == pytest.approx(0.1)
    assert dev[("B", "c", "Width")] == pytest.approx(0.1)
    assert table.by_quantity()["Width"]["count"] == 6


def test_missing_flight_and_far_stair_are_listed():
    truth = u_stair()
    two = dataclasses.replace(truth, flights=truth.flights[:2])
    table = evaluate([two], [truth])
    assert table.unmatched_truth == ("U/c",)
    assert len(table.rows) == 6
    far = shifted(truth, move=(50.0, 0.0, 0.0))
    table = evaluate([far], [truth])
    assert table.rows == () and math.isnan(table.mean_error)
    assert len(table.unmatched_truth) == 3 and len(table.unmatched_extracted) == 3
    assert "n/a" in table.to_text()
    with pytest.raises(ParameterError):
        evaluate([truth], [truth], max_distance=0)
    with pytest.raises(ParameterError):
        evaluate(["x"], [truth])


def test_tape_measurements_csv(tmp_path):
    csv_path = tmp_path / "measured.csv"
    csv_path.write_text(
        "# tape, TUM-like U stair\n"
        "stair,flight,width,riser_height,going\n"
        "1,a,1.25,0.155,0.300\n"
        "1,b,1.15,,0.31\n"
        "1,3,1.00,0.16,0.30\n"
    )
    tape = read_truth_or_measurements(csv_path)
    assert tape[0] == TapeMeasurement("1", 0, 1.25, 0.155, 0.30)
    assert tape[2] == TapeMeasurement("1", 2, 1.00, 0.16, 0.30)
    assert (tape[1].flight, tape[1].width, tape[1].going) == (1, 1.15, 0.31) and math.isnan(tape[1].riser_height)
    table = evaluate([u_stair()], tape)
    assert table.truth_kind == "tape"
    dev = {(r.flight, r.quantity): r.deviation for r in table.rows}
    assert len(dev) == 8  # one blank cell
    assert dev[("a", "Width")] == pytest.approx(1.20 - 1.25)
    assert dev[("a", "Tread Height")] == pytest.approx(0.005)
    assert dev[("b", "Tread Width")] == pytest.approx(-0.01)
    assert dev[("c", "Width")] == pytest.approx(0.10)
    assert "Tape (m)" in table.to_text()
    bad = tmp_path / "bad.csv"
    bad.write_text("stair,flight,width\n1,a,wide\n")
    with pytest.raises(ReadError, match="bad.csv:2"):
        read_truth_or_measurements(bad)
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ReadError, match="header"):
        read_truth_or_measurements(bad)


def test_cli_evaluate_json_files(tmp_path, capsys):
    truth = u_stair()
    truth_path = tmp_path / "truth.json"
    truth_path.write_text(json.dumps({"schema_version": "1.0", "stairs": [to_dict(truth)]}))
    params = tmp_path / "params.json"
    params.write_text(json.dumps([to_dict(shifted(truth, dg=0.015))]))
    out_json = tmp_path / "table.json"
    assert main(["evaluate", str(params), "--truth", str(truth_path), "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "Tread Width" in text and "+0.015" in text and "Mean error: 0.005 m" in text
    data = json.loads(out_json.read_text())
    assert data["mean_error"] == pytest.approx(0.005)
    assert len(data["rows"]) == 9
    # a perfect answer, as {"stairs": [...]}
    params.write_text(json.dumps({"stairs": [to_dict(truth)]}))
    assert main(["evaluate", str(params), "--truth", str(truth_path)]) == 0
    assert "Mean error: 0.000 m" in capsys.readouterr().out
    # --max-error: exit 1 above the limit, 0 within it
    params.write_text(json.dumps([to_dict(shifted(truth, dg=0.015))]))
    assert main(["evaluate", str(params), "--truth", str(truth_path), "--max-error", "0.004"]) == 1
    assert main(["evaluate", str(params), "--truth", str(truth_path), "--max-error", "0.006"]) == 0
    capsys.readouterr()
    # errors are one line and exit 2
    assert main(["evaluate", str(tmp_path / "none.json"), "--truth", str(truth_path)]) == 2
    assert "none.json" in capsys.readouterr().err
    params.write_text("{not json")
    assert main(["evaluate", str(params), "--truth", str(truth_path)]) == 2


def test_models_json_and_parameters_from_model(tmp_path):
    from helpers.stairs import three_flight_stair  # the same hand-built stair

    stair, model = three_flight_stair()
    p = parameters_from_model(model)
    assert [f.risers for f in p.flights] == [6, 8, 4]
    assert p.flights[1].end == pytest.approx(model.flights[1].end)
    path = tmp_path / "models.json"
    path.write_text(json.dumps({"models": [to_dict(model)]}))
    (read,) = read_stairs(path)
    table = evaluate([read], [stair])
    # the fitted design against the measurement it was fitted to: the width offset of 1 cm
    assert table.by_quantity()["Width"]["mean"] == pytest.approx(-0.01)
    assert table.by_quantity()["Tread Height"]["max_abs"] < 0.003


def test_ifc_result_round_trip(tmp_path, capsys):
    """RESULT.ifc written by the IFC writer and read back by the IFC reader."""
    pytest.importorskip("ifcopenshell")
    try:
        from scan2ifc.ifc.writer import write_ifc
    except ImportError:
        pytest.skip("the IFC writer is not available")
    from helpers.stairs import three_flight_stair

    stair, model = three_flight_stair()
    ifc = tmp_path / "stair.ifc"
    write_ifc([model], ifc)
    truth_path = tmp_path / "truth.json"
    truth_path.write_text(json.dumps({"schema_version": "1.0", "stairs": [to_dict(parameters_from_model(model))]}))
    assert main(["evaluate", str(ifc), "--truth", str(truth_path)]) == 0
    out = capsys.readouterr().out
    m = [line for line in out.splitlines() if line.startswith("Mean error")]
    assert m and float(m[0].split()[2]) < 0.01, out
