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
