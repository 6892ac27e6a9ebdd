"""`scan2ifc info`: counts, bounds, fields and density without a full read."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.cli import main
from scan2ifc.io.info import surface_density
from scan2ifc.types import PointCloud


def grid_box(step=0.01, size=1.0, origin=(300_000.0, 6_000_000.0, 50.0)):
    """Floor and one wall of a room, sampled on a square grid: density 1 / step² per m²."""
    u = np.arange(0.0, size, step)
    a, b = np.meshgrid(u, u)
    floor = np.stack([a.ravel(), b.ravel(), np.zeros(a.size)], axis=1)
    wall = np.stack([a.ravel(), np.zeros(a.size) - 0.5, b.ravel() + 0.1], axis=1)
    return np.concatenate([floor, wall]) + origin


@pytest.mark.parametrize("step", [0.01, 0.02])
def test_density_of_a_grid(step):
    xyz = grid_box(step)
    density, spacing = surface_density(xyz)
    assert density == pytest.approx(1 / step**2, rel=0.05)
    assert spacing == pytest.approx(step, rel=0.03)


def test_density_from_a_subsample_scales_back():
    """A 10 % random sample of a random-spread plane still gives the full cloud's density."""
    rng = np.random.default_rng(5)
    n = 400_000
    xyz = np.column_stack([rng.random(n) * 20, rng.random(n) * 20, np.zeros(n)])  # 1000 points/m²
    sample = xyz[rng.choice(n, 40_000, replace=False)]
    density, _ = surface_density(sample, fraction=0.1)
    assert density == pytest.approx(1000, rel=0.08)


def test_info_matches_a_full_read(tmp_path):
    xyz = grid_box(0.02)
    rng = np.random.default_rng(0)
    cloud = PointCloud(xyz, {"rgb": rng.integers(0, 255, (len(xyz), 3)).astype(np.uint8), "label": np.full(len(xyz), 33)})
    p = tmp_path / "room.ply"
    io.write(cloud, p)
    s = io.info(p, sample_size=1000)
    assert s.point_count == s.valid_count == len(xyz)
    np.testing.assert_array_equal(s.bounds_min, xyz.min(axis=0))
    np.testing.assert_array_equal(s.bounds_max, xyz.max(axis=0))
    assert s.fields == ("rgb", "label")
    assert s.sample_size == 1000
    assert s.density == pytest.approx(2500, rel=0.15)  # from a 20 % sample
    assert s.format == "PLY binary_little_endian"
    np.testing.assert_array_equal(s.offset, io.read(p).offset)


def test_sample_is_uniform_across_chunks(tmp_path, monkeypatch):
    """The bottom-k sample over several chunks draws from every chunk in proportion."""
    from scan2ifc.io import _common

    monkeypatch.setattr(_common, "CHUNK_POINTS", 1000)
    from scan2ifc.io import ply

    monkeypatch.setattr(ply._common, "CHUNK_POINTS", 1000)
    xyz = np.column_stack([np.arange(10_000) // 1000, np.zeros(10_000), np.zeros(10_000)]).astype(float)
    p = tmp_path / "c.ply"
    io.write(PointCloud(xyz), p)
    import importlib

    info_mod = importlib.import_module("scan2ifc.io.info")  # the module (the package exports the function)

    captured = {}
    real = info_mod.surface_density

    def spy(sample, **kw):
        captured["sample"] = sample
        return real(sample, **kw)

    monkeypatch.setattr(info_mod, "surface_density", spy)
    s = io.info(p, sample_size=2000)
    counts = np.bincount(captured["sample"][:, 0].astype(int), minlength=10)
    assert s.point_count == 10_000
    assert counts.sum() == 2000
    assert counts.min() > 120 and counts.max() < 280  # 200 each, binomial spread


def test_cli_info_human_and_json(tmp_path, capsys):
    p = tmp_path / "room.xyz"
    io.write(PointCloud(grid_box(0.05), {"intensity": np.ones(800, dtype=np.float32)}), p)
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    assert "points    800" in out
    assert "fields    intensity" in out
    spacing = re.search(r"points/m², spacing ~(\d+\.\d) mm", out)
    assert spacing and float(spacing.group(1)) == pytest.approx(50, rel=0.03)
    assert "x         300000.000 .. 300000.950  (0.950 m)" in out
    assert main(["info", str(p), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["point_count"] == 800
    assert data["fields"] == ["intensity"]
    assert data["bounds_min"] == [300000.0, 5999999.5, 50.0]
    assert data["density"] == pytest.approx(400, rel=0.05)
    assert data["offset"] == [300000.0, 5999999.0, 50.0]


def test_cli_info_with_columns(tmp_path, capsys):
    p = tmp_path / "odd.txt"
    p.write_text("9 1 2 3\n9 4 5 6\n")
    assert main(["info", str(p), "--columns", "label,x,y,z", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["bounds_max"] == [4.0, 5.0, 6.0]
    assert data["fields"] == ["label"]
