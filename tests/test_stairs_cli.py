"""``scan2ifc extract``: labelled scan in, parameters JSON out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.stair_scenes import make_scene

from scan2ifc.cli import main
from scan2ifc.constants import Label
from scan2ifc.io import write
from scan2ifc.types import PointCloud, stair_parameters_from_dict

SCHEMA = Path(__file__).resolve().parents[1] / "scan2ifc" / "schemas" / "stair_parameters.schema.json"


def _validate(doc):
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(doc, json.loads(SCHEMA.read_text()))


def test_extract_writes_the_parameters(tmp_path):
    cloud, truth = make_scene("half_turn", "right", risers=(6,), rotation_deg=70, seed=11)
    scan = tmp_path / "labelled.ply"
    write(cloud, scan)
    out = tmp_path / "params.json"
    assert main(["extract", str(scan), "-o", str(out), "-q"]) == 0
    doc = json.loads(out.read_text())
    _validate(doc)
    assert doc["method"] == "planes"
    (stair,) = [stair_parameters_from_dict(s) for s in doc["stairs"]]
    assert stair.stair_type == "HALF_TURN_STAIR" and stair.turn == "right"
    assert [f.risers for f in stair.flights] == [6, 6]
    # survey coordinates survive the file round trip to the millimetre
    assert np.linalg.norm(np.subtract(stair.flights[0].start, truth.flights[0].start)) < 0.01

    thesis = tmp_path / "thesis.json"
    assert main(["extract", str(scan), "-o", str(thesis), "--method", "thesis", "-q"]) == 0
    doc = json.loads(thesis.read_text())
    _validate(doc)
    assert doc["method"] == "thesis" and doc["stairs"][0]["method"] == "thesis"


def test_extract_without_labels_is_a_clear_error(tmp_path, capsys):
    cloud, _ = make_scene("straight", risers=(5,), seed=12)
    scan = tmp_path / "bare.ply"
    write(PointCloud(cloud.xyz, {}, cloud.offset), scan)
    out = tmp_path / "params.json"
    assert main(["extract", str(scan), "-o", str(out)]) == 2
    assert "no 'label' field" in capsys.readouterr().err
    assert not out.exists()


def test_extract_with_no_stair_exits_3_and_writes_an_empty_list(tmp_path, capsys):
    rng = np.random.default_rng(0)
    xyz = np.column_stack([rng.uniform(0, 4, 5000), rng.uniform(0, 4, 5000), rng.normal(0, 0.002, 5000)])
    cloud = PointCloud(xyz, {"label": np.full(5000, int(Label.FLOOR), np.uint8)})
    scan = tmp_path / "floor.ply"
    write(cloud, scan)
    out = tmp_path / "params.json"
    assert main(["extract", str(scan), "-o", str(out)]) == 3
    assert "no staircase found" in capsys.readouterr().err
    doc = json.loads(out.read_text())
    _validate(doc)
    assert doc["stairs"] == []
