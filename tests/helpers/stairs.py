"""Test helpers shared by several test modules (moved from tests/test_export.py)."""

from __future__ import annotations

import numpy as np

from scan2ifc.types import Flight, FlightModel, Landing, LandingModel, Measured, StairModel, StairParameters


# --------------------------------------------------------------------------- a hand-built stair
def three_flight_stair(seed: int = 0, riser=0.16, going=0.30):
    """A U-shaped stair with three flights (+x, -y, -x) and two landings, like TUM-F0.

    Returns (StairParameters measured with per-step scatter, StairModel fitted).
    """
    rng = np.random.default_rng(seed)
    spec = [  # risers, direction, start, width
        (6, (1.0, 0.0), (0.0, 0.0, 0.0), 1.20),
        (8, (0.0, -1.0), (2.1, -0.6, 6 * riser), 1.15),
        (4, (-1.0, 0.0), (1.5, -3.3, 14 * riser), 1.10),
    ]
    flights, models = [], []
    for risers, d, s, w in spec:
        treads = risers - 1
        rh = tuple(float(v) for v in riser + rng.normal(0, 0.002, risers))
        gs = tuple(float(v) for v in going + rng.normal(0, 0.004, treads))
        end = (s[0] + d[0] * sum(gs), s[1] + d[1] * sum(gs), s[2] + sum(rh))
        flights.append(
            Flight(
                risers=risers, treads=treads, riser_heights=rh, goings=gs,
                riser_height=Measured(float(np.mean(rh)), 0.001, risers, 0.002),
                going=Measured(float(np.mean(gs)), 0.002, treads, 0.004),
                width=Measured(w + 0.01, 0.005, 4000, 0.003),
                direction=d, start=s, end=end,
            )
        )
        models.append(FlightModel(risers=risers, treads=treads, riser_height=riser, going=going, width=w, start=s, direction=d))
    land1 = ((1.5, -0.6), (2.7, -0.6), (2.7, 0.6), (1.5, 0.6))
    land2 = ((1.5, -3.9), (2.7, -3.9), (2.7, -2.7), (1.5, -2.7))
    top = 18 * riser
    stair = StairParameters(
        flights=tuple(flights),
        landings=(
            Landing(Measured(6 * riser, 0.002, 900), land1, 0, 1, 0.2),
            Landing(Measured(14 * riser, 0.002, 800), land2, 1, 2, 0.2),
        ),
        bottom_elevation=Measured(0.0, 0.003, 2000),
        top_elevation=Measured(top, 0.003, 1500),
        stair_type="TWO_QUARTER_TURN_STAIR",
        turn="right",
        handrail_height=Measured(0.9, 0.01, 300),
        point_count=12345,
        name="U stair",
    )
    model = StairModel(
        template="three_flight_two_landings",
        stair_type="TWO_QUARTER_TURN_STAIR",
        turn="right",
        flights=tuple(models),
        landings=(
            LandingModel(6 * riser, land1, 0.2, 0, 1),
            LandingModel(14 * riser, land2, 0.2, 1, 2),
        ),
        storey_elevations=(0.0, top + 0.004),  # the top storey sits 4 mm above the stair's top
        handrail_height=0.9,
        residuals={"rms": 0.0031},
        measured=stair,
        name="U stair",
    )
    return stair, model


CHECKS = [
    {"rule_id": "riser_height_max", "status": "pass", "actual": 0.16, "uncertainty": 0.001, "limit": 0.19, "unit": "m", "message": "riser 0.160 <= 0.190"},
    {"rule_id": "blondel", "status": "indeterminate", "actual": 0.62, "uncertainty": 0.004, "limit": (0.59, 0.65), "unit": "m", "message": "2R+G within"},
]
