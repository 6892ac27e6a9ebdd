"""Test helpers shared by several test modules (moved from tests/test_deviation.py)."""

from __future__ import annotations

from scan2ifc.types import FlightModel, LandingModel, StairModel

H, G, W = 0.17, 0.28, 1.0


def half_turn_model():
    """Two flights up +x then -x with a landing between them (left turn)."""
    f1 = FlightModel(risers=6, treads=5, riser_height=H, going=G, width=W, start=(0.0, 0.0, 0.0), direction=(1.0, 0.0))
    run = 5 * G
    f2 = FlightModel(risers=6, treads=5, riser_height=H, going=G, width=W, start=(run, 1.1, 6 * H), direction=(-1.0, 0.0))
    landing = LandingModel(6 * H, ((run, -W / 2), (run + 1.0, -W / 2), (run + 1.0, 1.1 + W / 2), (run, 1.1 + W / 2)),
                           0.2, 0, 1)
    return StairModel("t", "HALF_TURN_STAIR", "left", (f1, f2), (landing,), (0.0, 12 * H))
