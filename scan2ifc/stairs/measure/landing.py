"""A landing's outline and elevation, in the frames of the flights it joins."""

from __future__ import annotations

import math

import numpy as np

from ...types import Landing, Measured
from ..geometry import Patch, robust_extent
from .flight import FlightFrame
from .scene import Scene
from .surfaces import edge_xy

#: a landing's own points give its extent when there are this many
MIN_LANDING_POINTS = 10


def measure_landing(scene: Scene, p: Patch, frame: FlightFrame, frame_above: FlightFrame, below: int,
                    above: int) -> Landing:
    """A landing's outline: the rectangle, square to the flight below, that
    holds what was seen of it and the two riser lines it joins (a landing
    seen only in part still spans from one flight to the next)."""
    xy = edge_xy(scene, p) if p.support else np.zeros((0, 2))
    d, n = frame.run.d, frame.run.n
    s0, s1 = robust_extent(xy @ d) if len(xy) >= MIN_LANDING_POINTS else (np.inf, -np.inf)
    t0, t1 = robust_extent(xy @ n) if len(xy) >= MIN_LANDING_POINTS else (np.inf, -np.inf)
    ends = []
    for fr, s_at in ((frame, frame.s1), (frame_above, frame_above.s0)):
        for side in (-0.5, 0.5):
            ends.append(s_at * fr.run.d + (fr.run.t_mid + side * fr.run.width) * fr.run.n)
    ends = np.array(ends)
    s0, s1 = min(s0, float((ends @ d).min())), max(s1, float((ends @ d).max()))
    t0, t1 = min(t0, float((ends @ n).min())), max(t1, float((ends @ n).max()))
    corners = [s0 * d + t0 * n, s1 * d + t0 * n, s1 * d + t1 * n, s0 * d + t1 * n]  # CCW: (d, n) is right-handed
    o = scene.origin
    outline = tuple((float(c[0] + o[0]), float(c[1] + o[1])) for c in corners)
    return Landing(
        elevation=Measured(p.elevation + o[2], p.sigma / math.sqrt(max(p.support, 1)), p.support, p.sigma),
        outline=outline,
        flight_below=below,
        flight_above=above,
    )
