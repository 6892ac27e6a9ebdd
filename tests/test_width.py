"""Flight width: the treads' side edges, not the walls beside them."""

import numpy as np

from scan2ifc.constants import Label
from scan2ifc.stairs import extract_stairs
from scan2ifc.synth import simulate
from scan2ifc.types import stair_parameters_from_dict


def _wall_called_stair(scan, flight, reach=0.12):
    """Labels with the wall beside the flight (within ``reach`` of its sides) called
    stair, as a classifier does at the seam."""
    lab = np.array(scan.cloud.attributes["label"], copy=True)
    d = np.array(flight.direction)
    n = np.array([-d[1], d[0]])
    rel = scan.cloud.xyz[:, :2] - np.array(flight.start[:2])
    a, t = rel @ d, rel @ n
    run = float(sum(flight.goings))
    z = scan.cloud.xyz[:, 2]
    near = (np.abs(np.abs(t) - flight.width.value / 2) < reach) & (a > 0) & (a < run)
    near &= (z > flight.start[2]) & (z < flight.end[2])
    lab[near & (lab == int(Label.WALL))] = int(Label.STAIR)
    return lab


def test_width_ignores_wall_labelled_stair():
    scan = simulate(stair_type="straight", seed=1, rotation=0.0, n_points=300_000, noise=0.003)
    truth = stair_parameters_from_dict(scan.truth["stairs"][0])
    tf = truth.flights[0]
    lab = _wall_called_stair(scan, tf)
    assert np.count_nonzero(lab != scan.cloud.attributes["label"]) > 100
    found = extract_stairs(scan.cloud, lab)
    assert len(found) == 1 and len(found[0].flights) == 1
    assert abs(found[0].flights[0].width.value - tf.width.value) < 0.012
