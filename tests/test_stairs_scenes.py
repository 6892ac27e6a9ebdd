"""Checks of the analytic stair scene generator (tests/helpers/stair_scenes.py)."""

from __future__ import annotations

import math

import numpy as np
from helpers.stair_scenes import make_scene

from scan2ifc.constants import Label


def test_generator_truth_follows_the_flight_convention():
    cloud, truth = make_scene("half_turn", "left", risers=(6,), rotation_deg=30)
    for f in truth.flights:
        plan = math.hypot(f.end[0] - f.start[0], f.end[1] - f.start[1])
        assert math.isclose(plan, sum(f.goings), abs_tol=1e-9)
        assert math.isclose(f.end[2] - f.start[2], sum(f.riser_heights), abs_tol=1e-9)
    assert truth.flights[1].start[2] == truth.landings[0].elevation.value
    d0, d1 = truth.flights[0].direction, truth.flights[1].direction
    assert math.isclose(d0[0] * d1[0] + d0[1] * d1[1], -1.0, abs_tol=1e-9)
    assert set(np.unique(cloud.labels)) == {int(Label.STAIR), int(Label.FLOOR), int(Label.RAILING)}
