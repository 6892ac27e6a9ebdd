"""Test helpers shared by several test modules (moved from tests/test_fit_fallback.py)."""

from __future__ import annotations

import dataclasses

from scan2ifc.types import Flight, Landing, Measured, StairParameters


def _flight(start, direction, risers, h, g, w):
    treads = risers - 1
    end = (start[0] + direction[0] * g * treads, start[1] + direction[1] * g * treads, start[2] + h * risers)
    return Flight(risers=risers, treads=treads, riser_heights=(h,) * risers, goings=(g,) * treads,
                  riser_height=Measured(h, 0.001, 100), going=Measured(g, 0.002, 100), width=Measured(w, 0.01, 100),
                  direction=direction, start=start, end=end)


# --------------------------------------------------------------------------- a fit answers to the measurement
def _half_turn(x0, y0, z0, n, h, g, w, well=0.2, depth=1.4):
    """Two flights of ``n`` risers turning left at a half landing; the flights and that landing."""
    f1 = _flight((x0, y0, z0), (1.0, 0.0), n, h, g, w)
    zl = f1.end[2]
    f2 = _flight((f1.end[0], y0 + w + well, zl), (-1.0, 0.0), n, h, g, w)
    outline = ((f1.end[0], y0 - w / 2), (f1.end[0] + depth, y0 - w / 2),
               (f1.end[0] + depth, y0 + 1.5 * w + well), (f1.end[0], y0 + 1.5 * w + well))
    return f1, f2, Landing(Measured(zl, 0.002, 500), outline)


def _stacked():
    """Two half-turn stairs, one per storey, measured as one four-flight chain (issue 21's building):
    9 + 9 risers of 178.9 mm at a going of 277 mm, then 11 + 11 of 177.3 mm at 270 mm, 1.29 m wide."""
    w, well = 1.29, 0.2
    a1, a2, la = _half_turn(0.0, 0.0, 0.0, 9, 0.1789, 0.277, w, well)
    storey = a2.end[2]
    b1, b2, lb = _half_turn(0.0, 0.0, storey, 11, 0.1773, 0.270, w, well)
    # the storey's floor at the head of the lower stair, flush with the floor beside the stairwell
    x = a2.end[0]
    floor = Landing(Measured(storey, 0.002, 2000), ((x - 1.5, -w / 2), (x, -w / 2), (x, 1.5 * w + well), (x - 1.5, 1.5 * w + well)),
                    flight_below=1, flight_above=2)
    landings = (dataclasses.replace(la, flight_below=0, flight_above=1), floor,
                dataclasses.replace(lb, flight_below=2, flight_above=3))
    top = b2.end[2]
    p = StairParameters(flights=(a1, a2, b1, b2), landings=landings, bottom_elevation=Measured(0.0, 0.002, 1000),
                        top_elevation=Measured(top, 0.002, 1000), stair_type="NOTDEFINED", turn="left", name="well")
    return p, (0.0, storey, top)
