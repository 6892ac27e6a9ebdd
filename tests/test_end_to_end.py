"""The README's first command on every bundled sample: the IFC's flights against the truth JSON.

The IFC is read back (scan2ifc.ifc.read) and compared with the simulator's truth by the evaluation
module; the tolerances are the extraction issue's accuracy targets (riser 2 mm, going 5 mm, width
1 cm), applied per flight with a small margin since one scan is a single draw.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scan2ifc.cli import main
from scan2ifc.report import evaluate
from scan2ifc.report.evaluate import read_ifc_stairs, read_stairs

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
NAMES = ["straight", "half_turn", "two_quarter_turn", "two_stairs"]

TOL = {"Tread Height": 0.003, "Tread Width": 0.008, "Width": 0.015}


@pytest.mark.parametrize("name", NAMES)
def test_sample_scan_to_ifc_matches_truth(name, tmp_path, capsys):
    scan = SAMPLES / f"{name}.laz"
    out = tmp_path / f"{name}.ifc"
    js = tmp_path / f"{name}.json"
    rc = main([str(scan), "-o", str(out), "--json", str(js), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    truth = read_stairs(SAMPLES / f"{name}.truth.json")
    got = read_ifc_stairs(out)
    assert len(got) == len(truth)
    table = evaluate(got, truth)
    assert not table.unmatched_truth and not table.unmatched_extracted, table.to_text()
    assert not table.riser_count_errors, table.riser_count_errors
    for row in table.rows:
        assert row.abs_deviation <= TOL[row.quantity], table.to_text()
    doc = json.loads(js.read_text())
    assert len(doc["stairs"]) == len(truth)


def test_no_stair_exit_3_and_no_file(tmp_path, capsys):
    from scan2ifc.io import write
    from scan2ifc.synth import simulate

    scan = simulate(stair_type="none", seed=5, n_points=150_000)
    path = tmp_path / "room.ply"
    write(scan.cloud, path)
    out = tmp_path / "room.ifc"
    assert main([str(path), "-o", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no staircase" in err[0]
    assert not out.exists() and not list(tmp_path.glob(".room.ifc*"))


def test_same_scan_same_ifc(tmp_path):
    scan = SAMPLES / "straight.laz"
    # same file name in two folders: the IFC header names the file it was written as
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    a, b = tmp_path / "a" / "stair.ifc", tmp_path / "b" / "stair.ifc"
    assert main([str(scan), "-o", str(a), "--quiet"]) == 0
    assert main([str(scan), "-o", str(b), "--quiet", "--seed", "0"]) == 0
    assert a.read_bytes() == b.read_bytes()
