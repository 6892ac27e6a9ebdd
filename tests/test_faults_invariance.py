"""A translation must not change a stair: the half-turn sample moved to a local origin (its minimum
subtracted, still float64) keeps its 11 + 10 risers.

The cause was the levelling: a labelled scan moved to its minimum lies in one octant seen from
(0, 0, 0), its floor-, ceiling- and tread-labelled points passed for a depth-camera frame, and the
scan was levelled on its "floor" upside down (landing one riser low, flights 10 + 11).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.stairs import extract_stairs, level_cloud
from scan2ifc.types import PointCloud

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "half_turn.laz"


@pytest.fixture(scope="module")
def sample():
    return io.read(SAMPLE)


def _moved(cloud: PointCloud, shift) -> PointCloud:
    shift = np.asarray(shift, float)
    return PointCloud(cloud.xyz - shift, cloud.attributes, np.round(cloud.offset - shift), cloud.source)


@pytest.mark.parametrize("where", ["minimum", "minimum, whole metres", "centre"])
def test_levelling_a_labelled_scan_does_not_depend_on_the_origin(sample, where):
    lo = sample.xyz.min(axis=0)
    shift = {"minimum": lo, "minimum, whole metres": np.floor(lo),
             "centre": 0.5 * (lo + sample.xyz.max(axis=0))}[where]
    _, rot = level_cloud(_moved(sample, shift), sample.labels)
    _, rot0 = level_cloud(sample, sample.labels)
    np.testing.assert_allclose(np.asarray(rot), np.asarray(rot0), atol=1e-6)
    assert np.asarray(rot)[2, 2] > 0.99  # never upside down


def test_the_half_turn_sample_at_a_local_origin_keeps_its_risers(sample):
    import json

    truth = json.loads(SAMPLE.with_suffix("").with_suffix(".truth.json").read_text())
    want = [f["risers"] for f in truth["stairs"][0]["flights"]]
    got = {}
    for name, cloud in (("own", sample), ("local", _moved(sample, sample.xyz.min(axis=0)))):
        (stair,) = extract_stairs(cloud, sample.labels)
        got[name] = [f.risers for f in stair.flights]
    assert got["own"] == got["local"] == want


def _rotated(cloud: PointCloud, degrees: float) -> PointCloud:
    """The cloud turned about the vertical through its centre (a rigid motion: the same building)."""
    a = np.radians(degrees)
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    c = 0.5 * (cloud.xyz.min(axis=0) + cloud.xyz.max(axis=0))
    return PointCloud((cloud.xyz - c) @ R.T + c, cloud.attributes, cloud.offset, cloud.source)


def _bare(cloud: PointCloud) -> PointCloud:
    """The same points without colour or intensity (a file that carries xyz only)."""
    keep = {k: v for k, v in cloud.attributes.items() if k not in ("red", "green", "blue", "rgb", "intensity")}
    return PointCloud(cloud.xyz, keep, cloud.offset, cloud.source)


@pytest.mark.slow
def test_the_whole_pipeline_gives_the_same_stair_moved_rotated_or_without_colour(sample):
    """Translation, a 37 degree turn about the vertical, and dropping the colour and intensity
    fields change neither the risers nor, beyond their stated uncertainty, the riser height or going."""
    from scan2ifc.pipeline import run_pipeline

    assert {"intensity", "rgb"} <= set(sample.attributes)  # so that dropping them is a change
    runs = {name: run_pipeline(cloud).stairs for name, cloud in (
        ("own", sample), ("local origin", _moved(sample, sample.xyz.min(axis=0))),
        ("turned 37 deg", _rotated(sample, 37.0)), ("no colour or intensity", _bare(sample)))}
    ref = runs["own"]
    assert [[f.risers for f in s.flights] for s in ref] == [[11, 10]]
    for name, stairs in runs.items():
        assert [[f.risers for f in s.flights] for s in stairs] == [[11, 10]], name
        for f, g in zip(stairs[0].flights, ref[0].flights):
            for q in ("riser_height", "going"):
                a, b = getattr(f, q), getattr(g, q)
                assert abs(a.value - b.value) <= 2 * np.hypot(a.uncertainty, b.uncertainty) + 1e-3, (name, q, a, b)
