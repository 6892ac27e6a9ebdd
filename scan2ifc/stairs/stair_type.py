"""The IFC stair type (``IfcStairTypeEnum``) and turn of a staircase, from its flights' directions."""

from __future__ import annotations

import math
import warnings

import numpy as np


def ifc_stair_type(flights, landings=()) -> tuple[str, str]:
    """IFC stair type and turn ("left", "right", "none") from the flight directions.

    Turns between consecutive flights are rounded to quarter turns:
    one flight: straight; two flights: 0 -> two straight, 90 -> quarter turn,
    180 -> half turn; three flights turning 90 twice -> two quarter turn;
    four flights turning 90 three times -> three quarter turn. A winder flight
    (no landing, treads not rectangles) makes it a winding stair.

    >>> from scan2ifc.types import Flight, Measured
    >>> m = Measured(0.17, 0.001, 8, 0.0)
    >>> def fl(d): return Flight(8, 7, (0.17,) * 8, (0.28,) * 7, m, m, m, d, (0, 0, 0), (1, 0, 1))
    >>> ifc_stair_type([fl((1.0, 0.0)), fl((0.0, 1.0))])
    ('QUARTER_TURN_STAIR', 'left')
    """
    if not flights:
        return "NOTDEFINED", "none"
    turns = []
    for a, b in zip(flights[:-1], flights[1:], strict=True):
        da, db = np.array(a.direction), np.array(b.direction)
        turns.append(math.degrees(math.atan2(da[0] * db[1] - da[1] * db[0], float(da @ db))))
    quarters = [int(round(t / 90.0)) for t in turns]
    for i, q in enumerate(quarters):
        if abs(q) == 2:
            # a half turn has no angular sense: the next flight lies to the left or right
            a, b = flights[i], flights[i + 1]
            da = np.array(a.direction)
            off = np.array(b.start[:2]) - np.array(a.end[:2])
            quarters[i] = 2 if da[0] * off[1] - da[1] * off[0] >= 0 else -2
    total = sum(quarters)
    turn = "none" if total == 0 else ("left" if total > 0 else "right")
    if any(f.winder for f in flights):
        return ("QUARTER_WINDING_STAIR" if abs(total) <= 1 else "HALF_WINDING_STAIR"), turn
    n = len(flights)
    mags = [abs(q) for q in quarters]
    if n == 1:
        return "STRAIGHT_RUN_STAIR", "none"
    if n == 2:
        return {0: "TWO_STRAIGHT_RUN_STAIR", 1: "QUARTER_TURN_STAIR", 2: "HALF_TURN_STAIR"}.get(mags[0], "NOTDEFINED"), turn
    same_sign = len({q > 0 for q in quarters if q}) <= 1
    if n == 3 and mags == [1, 1] and same_sign:
        return "TWO_QUARTER_TURN_STAIR", turn
    if n == 4 and mags == [1, 1, 1] and same_sign:
        return "THREE_QUARTER_TURN_STAIR", turn
    if all(m == 0 for m in mags):
        return "TWO_STRAIGHT_RUN_STAIR", "none"
    return "NOTDEFINED", turn


def classify_stair(flights, landings=()) -> tuple[str, str]:
    """Deprecated name of :func:`ifc_stair_type` (it collided with the classify stage)."""

    warnings.warn("classify_stair is deprecated: use scan2ifc.stairs.ifc_stair_type", DeprecationWarning, stacklevel=2)
    return ifc_stair_type(flights, landings)
