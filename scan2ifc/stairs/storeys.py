"""One stair per storey pair: a measured stair climbing through several storeys is cut at each storey level.

A stairwell's stairs, one above the other, are one chain of treads and
landings to the extraction; a BIM model has one ``IfcStair`` per storey pair,
each on its own ``IfcBuildingStorey``. The storey levels come from the floors
beside the stairwell (:func:`floor_levels`: the Floor-labelled points around
the stair's plan footprint, clustered by elevation); a measured landing flush
with one of them (within ``tolerance``) is that storey's floor, and the stair is
cut there (:func:`split_at_storeys`). The tolerance is less than a riser but
more than a screed: a stairwell's storey landing may lie a floor finish below
the corridor beside it (the public Revit "Office Building" has its stairwell
landings 0.12 m under the 0.12 m screed of the floors around them), and a
landing a whole riser off the floor is a step, not the floor. The landing itself belongs to neither
part: it is the storey's floor, the top of the part below and the bottom of the
part above. A cut must leave each part at least ``min_storey_height`` high, so
that a half landing a classifier took for floor does not cut a storey in two.

Each part is a :class:`~scan2ifc.types.StairParameters` of its own (its flights,
its landings re-indexed, its storey levels, its stair type and turn) before the
template fit.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from ..constants import Label
from ..errors import check_param
from ..types import Measured, PointCloud, StairParameters
from .stair_type import ifc_stair_type

log = logging.getLogger(__name__)


def _footprint(params: StairParameters, step: float) -> np.ndarray:
    """(m, 2) plan points covering the stair's flights and landings, ``step`` apart."""
    pts = []
    for f in params.flights:
        d = np.asarray(f.direction, float)[:2]
        d = d / (np.linalg.norm(d) or 1.0)
        n = np.array([-d[1], d[0]])
        run = max(float(np.linalg.norm(np.subtract(f.end[:2], f.start[:2]))), f.run)
        w = float(f.width.value)
        s = np.linspace(0.0, run, max(int(run / step) + 2, 2))
        t = np.linspace(-w / 2, w / 2, max(int(w / step) + 2, 2))
        S, T = np.meshgrid(s, t)
        pts.append(np.asarray(f.start[:2], float) + S.reshape(-1, 1) * d + T.reshape(-1, 1) * n)
    for l in params.landings:
        if len(l.outline) >= 3:
            o = np.asarray(l.outline, float)
            lo, hi = o.min(axis=0), o.max(axis=0)
            X, Y = np.meshgrid(np.arange(lo[0], hi[0] + step, step), np.arange(lo[1], hi[1] + step, step))
            pts.append(np.c_[X.ravel(), Y.ravel()])
    return np.vstack(pts) if pts else np.zeros((0, 2))


def floor_levels(cloud: PointCloud, labels: np.ndarray | None, params: StairParameters, *,
                 buffer: float = 1.0, gap: float = 0.05, min_points: int = 50) -> tuple[float, ...]:
    """Elevations of the floors beside the stairwell, bottom to top.

    Floor-labelled points within ``buffer`` (metres, in plan) of the stair's
    footprint but not on it (the stair's own landings are no storey floor), split into levels where their sorted elevations jump by more
    than ``gap``; a level needs ``min_points`` points; its elevation is the
    median. Without labels there is no floor to read: ``()``.
    """
    check_param(buffer > 0, "buffer", "floor_levels", "a float in (0, inf)", buffer)
    if labels is None or not len(cloud) or not params.flights:
        return ()
    floor = np.flatnonzero(np.asarray(labels) == int(Label.FLOOR))
    if not len(floor):
        return ()
    step = min(0.25, buffer / 2)
    foot = _footprint(params, step)
    xyz = cloud.xyz[floor]
    d, _ = cKDTree(foot).query(xyz[:, :2], k=1, distance_upper_bound=buffer)
    # beside the stairwell, not on the stair: Floor-labelled points on its own landings and treads (a
    # classifier calls a half landing floor) are no storey; a storey's floor runs on past the stair
    # (within the samples' half diagonal of one is on the footprint)
    z = np.sort(xyz[np.isfinite(d) & (d > 0.75 * step), 2])
    if not len(z):
        return ()
    cuts = np.flatnonzero(np.diff(z) > gap) + 1
    levels = [float(np.median(c)) for c in np.split(z, cuts) if len(c) >= min_points]
    return tuple(levels)


def split_at_storeys(params: StairParameters, storey_levels: Sequence[float] = (), *,
                     tolerance: float = 0.15, min_storey_height: float = 2.0) -> tuple[StairParameters, ...]:
    """The stair cut at every landing flush with a storey level: one part per storey pair.

    Parameters
    ----------
    params : the measured stair.
    storey_levels : elevations of the floors beside the stairwell (:func:`floor_levels`),
        metres; none: the stair is returned whole.
    tolerance : a landing within this of a storey level is that storey's floor (metres).
    min_storey_height : each storey is at least this high (metres): a cut less than this above the
        storey level under the stair's foot (or the foot itself) or below the stair's top is not made.

    Returns
    -------
    tuple of StairParameters, bottom to top (``(params,)`` when nothing is cut).
    """
    func = "split_at_storeys"
    check_param(isinstance(params, StairParameters), "params", func, "a StairParameters", type(params).__name__)
    check_param(tolerance >= 0, "tolerance", func, "a float in [0, inf)", tolerance)
    check_param(min_storey_height >= 0, "min_storey_height", func, "a float in [0, inf)", min_storey_height)
    levels = sorted(float(z) for z in storey_levels)
    if not levels:
        return (params,)
    params = _foot_on_storey(params, levels, tolerance)
    if len(params.flights) < 2:
        return (params,)
    bottom, top = _ends(params)
    # landings flush with a storey level, bottom to top
    flush = []
    for l in params.landings:
        fb, fa = l.flight_below, l.flight_above
        if fb is None or fa is None or fa != fb + 1 or not 0 <= fb < len(params.flights) - 1:
            continue
        z = float(l.elevation.value)
        riser = min(params.flights[fb].riser_height.value, params.flights[fa].riser_height.value)
        if any(abs(z - s) <= _flush(tolerance, riser) for s in levels):
            flush.append((z, l))
    flush.sort(key=lambda x: x[0])
    cuts = []
    # the storey the stair stands on: the floor under its foot (a chain that lost its first
    # flights starts on a half landing, and the part below a cut is still a storey high)
    below = max((s for s in levels if s <= bottom + tolerance), default=bottom)
    below = min(below, bottom)
    for z, l in flush:
        # each part at least a storey high: the one below this cut, and the rest above it
        if z - below >= min_storey_height and top - z >= min_storey_height:
            cuts.append(l)
            below = z
    if not cuts:
        return (params,)
    parts = []
    first = 0
    lower = params.bottom_elevation
    for k, l in enumerate(cuts + [None]):
        last = l.flight_below if l is not None else len(params.flights) - 1
        upper = l.elevation if l is not None else params.top_elevation
        parts.append(_part(params, first, last, lower, upper, k, len(cuts) + 1))
        if l is not None:
            first, lower = l.flight_above, l.elevation
    log.info("%s: cut at %d storey level(s) into %d stairs (%s m)", params.name or "stair", len(cuts), len(parts),
             ", ".join(f"{float(l.elevation.value):.3f}" for l in cuts))
    return tuple(parts)


#: a landing or tread flush with a floor lies within this share of a riser of it (and within the
#: tolerance): a floor finish above the landing is less than a riser, a whole riser off is a step
FLUSH_SHARE = 0.75
#: at most this many risers below a storey's floor can be what the chain took from below it
MAX_FOOT_RISERS = 2


def _flush(tolerance: float, riser: float) -> float:
    return min(tolerance, FLUSH_SHARE * riser) if riser > 0 else tolerance


def _foot_on_storey(params: StairParameters, levels: Sequence[float], tolerance: float) -> StairParameters:
    """The stair from the storey its first flight leaves, when its measured foot is on no floor.

    Stacked stairs overlap in plan: the chain of the upper one may start on the
    lower one's last tread, or on the underside of its own first landing,
    one or two risers below the storey's floor. When the foot is flush with
    no floor beside the stairwell and a tread of the first flight, at most
    ``MAX_FOOT_RISERS`` up, is flush with one, the risers below that tread are not this stair's.
    """
    if not params.flights:
        return params
    f = params.flights[0]
    if len(f.riser_heights) != f.risers or len(f.goings) != f.treads:
        return params
    z0, h = float(f.start[2]), float(f.riser_height.value)
    tol = _flush(tolerance, h)
    if any(abs(z0 - s) <= tol for s in levels):
        return params
    tops = z0 + np.cumsum(f.riser_heights)
    for k in range(1, min(MAX_FOOT_RISERS, f.treads - 1) + 1):
        if any(abs(tops[k - 1] - s) <= tol for s in levels):
            return _without_first_risers(params, k)
    return params


def _without_first_risers(params: StairParameters, k: int) -> StairParameters:
    f = params.flights[0]
    d = np.asarray(f.direction, float)[:2]
    d = d / (np.linalg.norm(d) or 1.0)
    run, rise = float(sum(f.goings[:k])), float(sum(f.riser_heights[:k]))
    start = (f.start[0] + run * d[0], f.start[1] + run * d[1], f.start[2] + rise)
    hs, gs = f.riser_heights[k:], f.goings[k:]
    trimmed = dataclasses.replace(
        f, risers=f.risers - k, treads=f.treads - k, riser_heights=hs, goings=gs, start=start,
        riser_height=dataclasses.replace(f.riser_height, value=float(np.mean(hs)), residual=float(np.std(hs))),
        going=dataclasses.replace(f.going, value=float(np.mean(gs))) if gs else f.going,
    )
    log.info("%s: the first %d riser(s) lie below the storey floor at %.3f m: not this stair's", params.name or "stair",
             k, start[2])
    return dataclasses.replace(params, flights=(trimmed,) + params.flights[1:],
                               bottom_elevation=dataclasses.replace(params.bottom_elevation, value=float(start[2])))


def _ends(params: StairParameters) -> tuple[float, float]:
    b, t = float(params.bottom_elevation.value), float(params.top_elevation.value)
    if t > b:
        return b, t
    z0 = float(params.flights[0].start[2])
    return z0, z0 + sum(f.rise for f in params.flights)


def _part(params: StairParameters, first: int, last: int, lower: Measured, upper: Measured,
          k: int, n: int) -> StairParameters:
    flights = params.flights[first:last + 1]
    landings = tuple(
        dataclasses.replace(l, flight_below=l.flight_below - first, flight_above=l.flight_above - first)
        for l in params.landings
        if l.flight_below is not None and l.flight_above is not None
        and first <= l.flight_below and l.flight_above <= last
    )
    stair_type, turn = ifc_stair_type(flights, landings)
    total = max(params.risers, 1)
    return dataclasses.replace(
        params,
        flights=flights,
        landings=landings,
        bottom_elevation=lower,
        top_elevation=upper,
        stair_type=stair_type,
        turn=turn,
        point_count=int(round(params.point_count * sum(f.risers for f in flights) / total)),
        name=f"{params.name} ({k + 1}/{n})" if params.name else "",
    )


__all__ = ["floor_levels", "split_at_storeys"]
