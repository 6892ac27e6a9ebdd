"""The HTML report and its figures (issue 8)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers.report import _Collect, _pngs, sample_stair_points, scene  # noqa: F401
from helpers.stairs import CHECKS, three_flight_stair

from scan2ifc.errors import ParameterError
from scan2ifc.report import evaluate, figures, render_report
from scan2ifc.types import Classification


def test_report_is_self_contained_with_every_figure_and_table(tmp_path):
    stair, model, cloud, labels, _ = scene()
    path = tmp_path / "report.html"
    timings = {"read": 0.8, "classify": 12.25, "extract": 1.5, "fit": 0.2, "write": 0.1}
    render_report(path, cloud=cloud, labels=Classification(labels, None, (11, 33, 55)), stairs=[stair], models=[model],
                  checks=[CHECKS], timings=timings, title="Hand-built U stair", evaluation=evaluate([stair], [stair]))
    text = path.read_text(encoding="utf-8")
    p = _Collect()
    p.feed(text)
    assert p.links == []  # nothing outside the file
    sizes = _pngs(p.imgs)
    assert len(sizes) == 4  # classified cloud, z histogram, flights, model over points
    assert all(w >= 600 and h >= 250 for w, h in sizes)
    assert p.tables >= 7
    assert "<title>Hand-built U stair</title>" in text
    # the per-flight table holds the model's numbers (thesis Tables 9-11 layout)
    for f in model.flights:
        assert f"<td>{f.risers}</td><td>{f.width:.3f}</td><td>{f.treads * f.going:.3f}</td>" in text
    assert re.search(r"Total/Average</td><td>18</td><td></td><td></td><td>2\.880</td><td>0\.1600</td><td>0\.3000</td>", text)
    assert 'class="pass">pass<' in text and 'class="indeterminate">indeterminate<' in text and "0.59..0.65" in text
    for stage, seconds in timings.items():
        assert f"<td class=\"l\">{stage}</td><td>{seconds:.2f}</td>" in text
    assert "Mean error 0.000 m" in text
    assert "landing 2" in text


def test_report_without_cloud_and_validation(tmp_path):
    _, model, cloud, labels, _ = scene(1)
    path = tmp_path / "tables.html"
    render_report(path, models=[model])  # the model's measurement stands in for stairs
    text = path.read_text()
    p = _Collect()
    p.feed(text)
    assert len(p.imgs) == 1 and p.links == []
    assert "No code checks were run." in text
    with pytest.raises(ParameterError):
        render_report(tmp_path / "x.html", cloud=cloud, labels=labels[:-1], models=[model])
    with pytest.raises(ParameterError):
        render_report(tmp_path / "x.html", models=[model], max_points=10)
    assert not (tmp_path / "x.html").exists()


def test_flight_outline_follows_the_flight_convention():
    stair, _ = three_flight_stair()
    f = stair.flights[1]
    treads, risers = figures.flight_outline(f.start, f.direction, f.riser_heights, f.goings, f.width.value)
    assert len(risers) == f.risers and len(treads) == f.treads
    d = np.array(f.direction)
    for i in range(1, f.treads + 1):  # tread i on top of riser i-1, from riser i-1 to riser i
        t = treads[i - 1]
        assert t[:, 2] == pytest.approx(np.full(4, f.start[2] + sum(f.riser_heights[:i])))
        along = (t[:, :2] - np.array(f.start[:2])) @ d
        assert along.min() == pytest.approx(sum(f.goings[: i - 1])) and along.max() == pytest.approx(sum(f.goings[:i]))
        across = (t[:, :2] - np.array(f.start[:2])) @ np.array([-d[1], d[0]])
        assert across.max() - across.min() == pytest.approx(f.width.value)
    top = risers[-1]
    assert top[:, 2].max() == pytest.approx(f.end[2])
    assert ((top[:, :2] - np.array(f.start[:2])) @ d) == pytest.approx(np.full(4, sum(f.goings)))


def test_points_are_split_into_their_flights_and_landings():
    stair, _ = three_flight_stair()
    xyz, truth = sample_stair_points(stair, per_face=200, seed=3)
    xyz = xyz + np.random.default_rng(3).normal(0, 0.003, xyz.shape)
    part = figures.assign_parts(xyz, stair)
    agree = np.mean(part == truth)
    assert agree > 0.95, agree
    for k in range(3):  # every flight's points mostly land in that flight
        assert np.mean(part[truth == k] == k) > 0.93
    assert np.mean(part[truth == -2] == -2) > 0.97
    # the developed elevation: a point on flight b's 3rd tread lies at offset_b + 2.5 goings
    f = stair.flights[1]
    off = figures._walking_offsets(stair.flights)
    assert off[1] == pytest.approx(stair.flights[0].run + np.hypot(f.start[0] - stair.flights[0].end[0], f.start[1] - stair.flights[0].end[1]))
    g = sum(f.goings[:2]) + 0.5 * f.goings[2]
    p = np.array([[f.start[0] + f.direction[0] * g, f.start[1] + f.direction[1] * g, f.start[2] + sum(f.riser_heights[:3])]])
    u = figures.developed_coordinates(p, stair, figures.assign_parts(p, stair))
    assert u[0] == pytest.approx(off[1] + g)


def test_subsample_is_bounded_and_reproducible():
    a = figures.subsample(1_000_000, 200_000, seed=5)
    b = figures.subsample(1_000_000, 200_000, seed=5)
    assert len(a) == 200_000 and np.array_equal(a, b) and np.all(np.diff(a) > 0)
    assert np.array_equal(figures.subsample(10, 200_000), np.arange(10))
