"""scan2ifc batch on a local Dask cluster started inside the test."""

from __future__ import annotations

import csv
import json
import os
import time

import pytest

from scan2ifc.batch import find_scans, run_batch
from scan2ifc.io import write
from scan2ifc.synth import simulate


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scans")
    truths = {}
    for name, kind, seed in (("a_straight", "straight", 11), ("b_halfturn", "half_turn", 12)):
        scan = simulate(stair_type=kind, seed=seed, n_points=150_000, noise=0.002)
        write(scan.cloud, folder / f"{name}.ply")
        truths[name] = scan.truth
    (folder / "c_corrupt.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\n")
    (folder / "notes.txt.bak").write_text("not a scan")
    return folder, truths


def test_find_scans_lists_supported_files(scans):
    folder, _ = scans
    names = [p.name for p in find_scans([folder])]
    assert names == ["a_straight.ply", "b_halfturn.ply", "c_corrupt.ply"]


def test_batch_summary_failure_and_resume(scans, tmp_path):
    folder, truths = scans
    out = tmp_path / "out"
    s = run_batch([folder], out, workers=1)
    rows = {os.path.basename(r["scan"]): r for r in s.rows}
    assert rows["c_corrupt.ply"]["status"] == "failed"
    assert "c_corrupt.ply" in rows["c_corrupt.ply"]["error"]
    for name in ("a_straight", "b_halfturn"):
        row = rows[f"{name}.ply"]
        assert row["status"] == "ok", row
        truth = truths[name]["stairs"][0]
        assert row["risers"] == sum(f["risers"] for f in truth["flights"])
        assert row["riser_height"] == pytest.approx(truth["flights"][0]["riser_height"]["value"], abs=0.003)
        assert (out / f"{name}.ifc").stat().st_size > 1000
    with open(out / "summary.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [r["status"] for r in table] == ["ok", "ok", "failed"]
    assert json.loads((out / "summary.json").read_text())["scans"][2]["status"] == "failed"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temp files left

    # resume: the complete scans are skipped, the failed one is retried
    mtime = (out / "a_straight.ifc").stat().st_mtime
    s2 = run_batch([folder], out, workers=1)
    assert s2.skipped == 2
    assert (out / "a_straight.ifc").stat().st_mtime == mtime
    assert [r["status"] for r in s2.rows] == ["ok", "ok", "failed"]

    # a scan newer than its outputs is processed again
    time.sleep(0.01)
    os.utime(folder / "a_straight.ply")
    s3 = run_batch([folder], out, workers=1)
    assert s3.skipped == 1
    assert (out / "a_straight.ifc").stat().st_mtime > mtime
