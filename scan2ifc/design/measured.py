"""A stair written flight by flight as it was measured, when no design describes it or agrees with it."""

from __future__ import annotations

import numpy as np

from ..types import FlightModel, LandingModel, StairModel, StairParameters
from .agreement import _unit, _with_agreement, compare_with_measurement

#: the template name of a stair written flight by flight as it was measured
AS_MEASURED = "AS_MEASURED"

#: plan area (m2) below which a measured landing is written as no slab at all
MIN_LANDING_AREA = 0.01

#: the largest nosing written without a design to bound it (metres; the shipped designs' bound)
MAX_NOSING = 0.06


def model_from_measurement(params: StairParameters, *, warning: str = "") -> StairModel:
    """A :class:`StairModel` made of the measured flights and landings as they are.

    No design constrains it: each flight keeps its own measured riser height,
    going, width, start and direction, each landing its measured outline and
    elevation. Used for layouts no template describes (say six short flights
    round an open well) and for stairs no template agrees with; ``template`` is
    ``"AS_MEASURED"`` and ``warning`` (why) goes to :attr:`StairModel.warnings`. A flight's
    nosing is its measured one within ``[0, MAX_NOSING]`` (none on winders, as the writer draws them).
    """
    flights = tuple(
        FlightModel(risers=f.risers, treads=f.treads, riser_height=float(f.riser_height.value),
                    going=float(f.going.value), width=float(f.width.value), start=tuple(map(float, f.start)),
                    direction=tuple(map(float, _unit(f.direction))), winder=bool(f.winder),
                    nosing=0.0 if f.winder or f.nosing is None else min(max(float(f.nosing.value), 0.0), MAX_NOSING))
        for f in params.flights
    )
    landings = tuple(
        LandingModel(elevation=float(l.elevation.value), outline=tuple((float(x), float(y)) for x, y in l.outline),
                     thickness=float(l.thickness) if l.thickness else 0.2, flight_below=l.flight_below,
                     flight_above=l.flight_above)
        # a landing the scan shows no deeper than its riser lines is no slab (a U without its landing)
        for l in params.landings if len(l.outline) >= 3 and _area(l.outline) >= MIN_LANDING_AREA
    )
    bottom, top = float(params.bottom_elevation.value), float(params.top_elevation.value)
    if not top > bottom:  # storey levels not measured: where the flights start and end
        bottom = float(params.flights[0].start[2])
        top = bottom + sum(f.rise for f in params.flights)
    model = StairModel(
        template=AS_MEASURED,
        stair_type=params.stair_type,
        turn=params.turn,
        flights=flights,
        landings=landings,
        storey_elevations=(bottom, top) if top > bottom else (bottom, bottom + 1e-3),
        handrail_height=None if params.handrail_height is None else float(params.handrail_height.value),
        residuals={},
        measured=params,
        name=params.name,
    )
    return _with_agreement(model, compare_with_measurement(model, params), (warning,) if warning else ())


def _area(outline) -> float:
    o = np.asarray(outline, float).reshape(-1, 2)
    return 0.5 * abs(float(o[:, 0] @ np.roll(o[:, 1], -1) - o[:, 1] @ np.roll(o[:, 0], -1)))


__all__ = ["AS_MEASURED", "MIN_LANDING_AREA", "model_from_measurement"]
