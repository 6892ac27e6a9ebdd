"""The whole pipeline on scans that are not the tidy TLS case: other units, a stair with no room
around it, a tilted RGB-D frame, broken files. Each compares with the simulator's known stair."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from scan2ifc.cli import main
from scan2ifc.io import read
from scan2ifc.pipeline import run_pipeline
from scan2ifc.report import evaluate
from scan2ifc.synth import read_truth, simulate, stairs_from_truth

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


@pytest.fixture(scope="module")
def straight():
    return read(SAMPLES / "straight.laz")


def _flight_errors(got, truth):
    table = evaluate(got, truth)
    assert not table.unmatched_truth and not table.unmatched_extracted, table.to_text()
    assert not table.riser_count_errors, table.riser_count_errors
    return {(r.quantity, r.part): r.abs_deviation for r in table.rows}


@pytest.mark.parametrize("unit,scale,flag", [("mm", 1000.0, None), ("ft", 1 / 0.3048, "ft")])
def test_scan_in_other_units(straight, unit, scale, flag):
    # millimetres are detected from the extent; feet look like metres, so the user says so
    truth = stairs_from_truth(read_truth(SAMPLES / "straight.truth.json"))
    r = run_pipeline(replace(straight, xyz=straight.xyz * scale), None, units=flag)
    stair = max(r.stairs, key=lambda s: sum(f.risers for f in s.flights))
    f, t = stair.flights[0], truth[0].flights[0]
    assert f.risers == t.risers
    assert f.riser_height.value == pytest.approx(t.riser_height.value, abs=0.002)
    assert f.going.value == pytest.approx(t.going.value, abs=0.005)


@pytest.mark.xfail(strict=True, reason="known gap: with no floor around it, the classifier calls the first "
                   "tread's strip floor and the chain starts one riser late (17 of 18 risers)")
def test_stair_with_nothing_around_it():
    # a cropped cloud: only the stair's own points, no walls, floors or ceilings to give context
    scan = simulate(stair_type="straight", seed=41, n_points=400_000)
    lab = scan.cloud.attributes["label"]
    only = scan.cloud.select(np.isin(lab, (55, 77)))
    only = only.with_attributes(label=np.zeros(len(only), np.uint8))  # the pipeline must not read the truth
    r = run_pipeline(only, None)
    errs = _flight_errors(r.stairs, stairs_from_truth(scan.truth))
    assert max(v for (q, _), v in errs.items() if q == "Tread Height") <= 0.003


def test_tilted_rgbd_frame():
    # one depth-camera frame in the camera's own axes (y down, tilted): levelled before extraction
    scan = simulate(stair_type="straight", mode="rgbd", frame="sensor", seed=3, n_points=200_000)
    r = run_pipeline(scan.cloud.with_attributes(label=np.zeros(len(scan.cloud), np.uint8)), None)
    assert len(r.stairs) == 1
    truth = stairs_from_truth(scan.truth)[0]
    f = r.stairs[0].flights[0]
    assert f.riser_height.value == pytest.approx(truth.flights[0].riser_height.value, abs=0.01)
    assert f.going.value == pytest.approx(truth.flights[0].going.value, abs=0.015)


def test_truncated_file_one_line_error_and_no_output(tmp_path, capsys):
    src = (SAMPLES / "straight.laz").read_bytes()
    bad = tmp_path / "cut.laz"
    bad.write_bytes(src[: len(src) // 3])
    out = tmp_path / "cut.ifc"
    assert main([str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cut.laz" in err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_big_scan_goes_through_the_tiles(tmp_path):
    # tile_above set below the sample's size: the same staircase comes out of the tiled path
    scan = SAMPLES / "straight.laz"
    cfg = {"pipeline": {"tile_above": 1000}, "tile": {"tile_size": 4.0, "overlap": 1.7}}
    tiled = run_pipeline(scan, tmp_path / "t.ifc", config=cfg)
    whole = run_pipeline(scan, None)
    # only the tiled path splits the file into tiles and selects the stairwells
    assert {"split", "select"} <= set(tiled.timings) and "split" not in whole.timings
    assert [f.risers for s in tiled.stairs for f in s.flights] == [f.risers for s in whole.stairs for f in s.flights]
    for a, b in zip(tiled.stairs[0].flights, whole.stairs[0].flights):
        assert a.riser_height.value == pytest.approx(b.riser_height.value, abs=0.001)
        assert a.going.value == pytest.approx(b.going.value, abs=0.003)
    assert tiled.point_count == whole.point_count
    assert (tmp_path / "t.ifc").stat().st_size > 0
