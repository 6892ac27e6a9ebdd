"""Flight width: the treads' side edges, not the walls beside them."""

import numpy as np

from scan2ifc.constants import Label
from scan2ifc.stairs import extract_stairs
from scan2ifc.stairs.measure.lines import noisy_edge
from scan2ifc.stairs.measure.surfaces import run_into_structure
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


def test_a_tread_running_into_a_wall_keeps_its_rim_a_tread_short_of_it_does_not():
    rng = np.random.default_rng(0)
    wall = 1.0 + rng.normal(0, 0.002, 200)  # the wall's own points at the tread's level
    # flush: tread points right up to the wall; the last 5 mm have the wall over them
    tread = rng.uniform(0.0, 1.0, 3000)
    t = np.r_[tread, wall]
    keep = np.r_[tread < 0.995, np.zeros(len(wall), bool)]
    out = run_into_structure(t, keep)
    assert abs(t[out].max() - 1.0) < 0.003  # to the wall's face, not 5 mm short, not into the wall
    assert out[: len(tread)][tread < 0.995].all()
    # a 3 cm gap to the wall: the wall's points stay out
    tread = rng.uniform(0.0, 0.97, 3000)
    t = np.r_[tread, wall]
    keep = np.r_[np.ones(len(tread), bool), np.zeros(len(wall), bool)]
    assert np.array_equal(run_into_structure(t, keep), keep)


def _rim(rng, n, noise, thin=0.0):
    """Points across a 1 m surface ending at 1.0, blurred by ``noise``; ``thin``: the share of
    points lost towards the edge (linearly over the outer 10 cm, as a shaded rim)."""
    t = rng.uniform(0.0, 1.0, n)
    if thin:
        keep = rng.random(n) > thin * np.clip((t - 0.9) / 0.1, 0, 1)
        t = t[keep]
    return t + rng.normal(0.0, noise, len(t)) if noise else t


def test_a_noisy_edge_is_where_the_surface_ends_not_its_noise_tail():
    rng = np.random.default_rng(3)
    t = _rim(rng, 20_000, 0.01)
    assert np.sort(t)[-2] > 1.02  # the outermost points are the noise's tail
    e, sigma = noisy_edge(t, 0.01)
    assert abs(e - 1.0) < 0.004 and sigma < 0.01
    # without noise, on a sparse rim: the outermost points
    t = _rim(rng, 300, 0.0)
    e, _ = noisy_edge(t, 0.0005)
    assert abs(e - np.sort(t)[-2]) < 1e-9


def test_the_edge_uncertainty_covers_its_error():
    rng = np.random.default_rng(4)
    hits = []
    for k in range(40):
        noise = (0.002, 0.006, 0.012)[k % 3]
        t = _rim(rng, int(rng.integers(2_000, 20_000)), noise, thin=(0.0, 0.7)[k % 2])
        e, sigma = noisy_edge(t, noise)
        hits.append(abs(e - 1.0) <= 2 * sigma + 0.001)
    assert np.mean(hits) >= 0.9


def test_a_flight_off_its_walls_measures_its_tread_not_the_gap():
    scan = simulate(mode="tls", stair_type="straight", seed=2, variety=True, n_points=300_000)
    gaps = scan.truth["scene"]["designs"][0]["wall_gaps"]
    assert min(gaps["-y"], gaps["+y"]) > 0.03  # 3.6 and 6.1 cm to the walls either side
    tw = stair_parameters_from_dict(scan.truth["stairs"][0]).flights[0].width.value
    f = extract_stairs(scan.cloud, scan.cloud.attributes["label"])[0].flights[0]
    assert abs(f.width.value - tw) < 0.006
    assert abs(f.width.value - tw) <= 2 * f.width.uncertainty + 0.001


def test_a_mobile_scan_states_a_width_uncertainty_that_covers_its_error():
    scan = simulate(mode="mobile", stair_type="straight", seed=2, variety=True, n_points=300_000)
    tw = stair_parameters_from_dict(scan.truth["stairs"][0]).flights[0].width.value
    f = extract_stairs(scan.cloud, scan.cloud.attributes["label"])[0].flights[0]
    assert abs(f.width.value - tw) <= 2 * f.width.uncertainty + 0.001


def test_a_few_points_beyond_a_void_are_strays_not_the_rim():
    rng = np.random.default_rng(5)
    t = np.r_[_rim(rng, 3_000, 0.002), 1.045, 1.05]  # two strays 4.5 cm out, over the gap to a wall
    e, _ = noisy_edge(t, 0.002)
    assert abs(e - 1.0) < 0.003
