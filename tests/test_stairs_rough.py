"""Flights on rough scans (issue 24): a landing nobody saw in a straight run,
treads seen only by their riser faces, a gap in the data across a flight.
Scenes from the analytic generator (tests/helpers/stair_scenes.py), thinned
where a rough survey would have seen nothing; the truth is the layout's."""

from __future__ import annotations

import numpy as np
from helpers.stair_scenes import make_scene

from scan2ifc.constants import Label
from scan2ifc.stairs import extract_stairs
from scan2ifc.types import PointCloud


def _without(cloud: PointCloud, drop: np.ndarray) -> PointCloud:
    keep = ~drop
    return PointCloud(cloud.xyz[keep], {k: v[keep] for k, v in cloud.attributes.items()},
                      offset=cloud.offset, source=cloud.source)


def _along(cloud, flight):
    """Each point's position along the flight's run from its first riser, and its elevation over the flight's start."""
    d = np.asarray(flight.direction)
    return (cloud.xyz[:, :2] - np.asarray(flight.start[:2])) @ d, cloud.xyz[:, 2] - flight.start[2]


def test_a_landing_nobody_saw_between_two_straight_flights_cuts_them():
    # two straight flights of 7 risers in line; the landing between them (1.2 m
    # deep) has no points but at its sides: someone stood there, or a gap in the data
    cloud, truth = make_scene("two_straight", risers=(7,), landing_depth=1.2, rotation_deg=25.0, railing=False, seed=3)
    f1 = truth.flights[0]
    s, z = _along(cloud, f1)
    run = (f1.risers - 1) * f1.going.value
    t = (cloud.xyz[:, :2] - np.asarray(f1.start[:2])) @ np.array([-f1.direction[1], f1.direction[0]])
    landing = ((np.abs(z - f1.risers * f1.riser_height.value) < 0.02) & (s > run + 0.01) & (s < run + 1.2 - 0.01)
               & (np.abs(t) < 0.42))
    found = extract_stairs(_without(cloud, landing))
    assert len(found) == 1
    assert [f.risers for f in found[0].flights] == [7, 7]
    assert len(found[0].landings) == 1
    assert abs(found[0].landings[0].elevation.value - (truth.bottom_elevation.value + 7 * 0.17)) < 0.03


def test_a_flight_seen_from_its_foot_counts_the_risers_whose_faces_it_saw():
    # a scanner at the foot sees the upper treads edge-on (no tops) and the
    # storey above not at all, but every riser face
    risers = 12
    cloud, truth = make_scene("straight", risers=(risers,), rotation_deg=-35.0, railing=False, seed=5,
                              occlude=tuple((0, i) for i in range(6, risers)))
    top = (cloud.attributes["label"] == int(Label.FLOOR)) & (cloud.xyz[:, 2] > truth.bottom_elevation.value + 1.0)
    found = extract_stairs(_without(cloud, top))
    assert len(found) == 1 and len(found[0].flights) == 1
    assert found[0].flights[0].risers == risers
    assert abs(found[0].top_elevation.value - truth.top_elevation.value) < 0.05


def test_a_gap_across_a_flight_seen_from_its_foot_keeps_it_one_flight():
    # as above, and a window of missing data across the flight hides two riser
    # faces (the handrail over it keeps the stair one instance)
    risers, going = 12, 0.28
    cloud, truth = make_scene("straight", risers=(risers,), going=going, rotation_deg=10.0, railing=True, seed=8,
                              occlude=tuple((0, i) for i in range(5, risers)))
    s, z = _along(cloud, truth.flights[0])
    top = (cloud.attributes["label"] == int(Label.FLOOR)) & (z > 1.0)
    gap = (s > 6.5 * going) & (s < 8.5 * going) & (cloud.attributes["label"] == int(Label.STAIR))
    found = extract_stairs(_without(cloud, top | gap))
    assert len(found) == 1 and len(found[0].flights) == 1
    assert found[0].flights[0].risers == risers


def test_riser_faces_that_stop_add_no_risers():
    # the same flight with its upper riser faces out of view too: what was seen is
    # all that is reported (the flight ends where the faces and treads end)
    risers = 12
    cloud, truth = make_scene("straight", risers=(risers,), rotation_deg=0.0, railing=False, seed=9,
                              occlude=tuple((0, i) for i in range(6, risers)))
    s, z = _along(cloud, truth.flights[0])
    top = (cloud.attributes["label"] == int(Label.FLOOR)) & (z > 1.0)
    hidden = z > 7 * 0.17 + 0.005
    found = extract_stairs(_without(cloud, top | hidden))
    assert len(found) == 1
    assert found[0].flights[0].risers <= 7
