"""The geometry a stair design generates, walking up its layout part by part.

A layout (see :mod:`scan2ifc.design.templates`) is a row of straight flights,
landings and winders; :func:`walk_up` places each one where the part below left
the walking line, at the elevation its risers reached. :func:`winder_geometry`
is the plan of a winder flight's wedges, fanning from the corner's inner pivot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..types import FlightModel, LandingModel, StairModel


@dataclass(frozen=True)
class Part:
    kind: str  # "flight", "landing" or "winder"
    turn: float = 0.0  # degrees, + = left (counter-clockwise walking up)


def rot(d: np.ndarray, deg: float) -> np.ndarray:
    """Plan vector ``d`` turned by ``deg`` degrees counter-clockwise (exact for multiples of 90)."""
    q = deg / 90.0
    if abs(q - round(q)) < 1e-12:
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][int(round(q)) % 4]
    else:
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])


def left_of(d) -> np.ndarray:
    return np.array([-d[1], d[0]], dtype=float)


def winder_geometry(flight: FlightModel, turn: float) -> dict[str, Any]:
    """Plan geometry of a winder flight turning ``turn`` degrees (+ left).

    Returns ``pivot`` (2,), ``region`` (m, 2) the outline it covers (CCW),
    ``wedges`` list of k (p, 2) tread outlines (CCW) bottom to top,
    ``exit`` (2,) centre of the exit edge and ``direction_out`` (2,).
    """
    d = np.asarray(flight.direction, float)
    d = d / np.linalg.norm(d)
    s = 1.0 if turn > 0 else -1.0
    side = s * left_of(d)
    w = flight.width
    p0 = np.asarray(flight.start[:2], float)
    pivot = p0 + side * w / 2
    if abs(turn) == 90:
        region = [pivot, pivot - side * w, pivot - side * w + d * w, pivot + d * w]
        exit_ = pivot + d * w / 2
    elif abs(turn) == 180:
        region = [pivot - side * w, pivot - side * w + d * w, pivot + side * w + d * w, pivot + side * w]
        exit_ = pivot + side * w / 2
        region = [pivot] + region
    else:
        raise ParameterError(f"The 'turn' parameter of winder_geometry must be ±90 or ±180. Got {turn!r} instead.")
    region = np.array(region)
    k = flight.treads
    a0 = math.atan2(-side[1], -side[0])
    angles = [a0 + s * math.radians(abs(turn)) * j / k for j in range(k + 1)]

    def hit(a: float) -> np.ndarray:
        # ray from the pivot to the region boundary (the pivot lies on it)
        u = np.array([math.cos(a), math.sin(a)])
        best = None
        m = len(region)
        for i in range(m):
            p, q = region[i], region[(i + 1) % m]
            e = q - p
            den = u[0] * (-e[1]) - u[1] * (-e[0])
            if abs(den) < 1e-12:
                continue
            r = p - pivot
            t = (r[0] * (-e[1]) - r[1] * (-e[0])) / den
            v = (u[0] * r[1] - u[1] * r[0]) / den
            if t > 1e-9 and -1e-9 <= v <= 1 + 1e-9 and (best is None or t < best):
                best = t
        return pivot + u * best

    # region corners by angle around the pivot, measured from a0 in the turning sense
    corners = []
    for c in region:
        r = c - pivot
        if np.linalg.norm(r) < 1e-9:
            continue
        ang = (s * (math.atan2(r[1], r[0]) - a0)) % (2 * math.pi)
        if ang > 2 * math.pi - 1e-9:
            ang = 0.0
        corners.append((ang, c))
    wedges = []
    for j in range(k):
        lo, hi = abs(angles[j] - a0), abs(angles[j + 1] - a0)
        pts = [pivot, hit(angles[j])]
        pts += [c for ang, c in sorted(corners, key=lambda x: x[0]) if lo + 1e-9 < ang < hi - 1e-9]
        pts.append(hit(angles[j + 1]))
        poly = np.array(pts)
        if s < 0:  # keep counter-clockwise
            poly = poly[::-1]
        wedges.append(poly)
    return {
        "pivot": pivot,
        "region": region if s > 0 else region[::-1],
        "wedges": wedges,
        "exit": exit_,
        "direction_out": rot(d, turn),
        "angles": angles,
    }


def flight_end(flight: FlightModel, turn: float = 0.0) -> tuple[float, float, float]:
    """Plan centre and elevation where the walking line leaves the flight.

    Straight flights: :attr:`FlightModel.end`. Winder flights: the centre of the
    exit edge at the last wedge's elevation.
    """
    if not flight.winder:
        return flight.end
    g = winder_geometry(flight, turn)
    z = flight.start[2] + flight.risers * flight.riser_height
    return (float(g["exit"][0]), float(g["exit"][1]), float(z))


def _rect(p0, d, side_lo: float, side_hi: float, depth: float, left) -> list[tuple[float, float]]:
    """Rectangle from the line through ``p0`` across ``d``: lateral [side_lo, side_hi] along ``left``, ``depth`` along d; CCW."""
    a = p0 + left * side_lo
    b = p0 + left * side_hi
    # (d, left) is a right-handed plan frame: (0, lo) -> (depth, lo) -> (depth, hi) -> (0, hi) is CCW
    pts = [a, a + d * depth, b + d * depth, b]
    return [(float(x), float(y)) for x, y in pts]


def riser_counts(layout: Sequence[Part], v: Mapping[str, float]) -> list[int]:
    """Risers of every flight walking up (a winder: its steps - 1)."""
    counts = []
    k = 0
    for p in layout:
        if p.kind == "flight":
            k += 1
            counts.append(int(round(v[f"risers_{k}"])))
        elif p.kind == "winder":
            k += 1
            counts.append(int(round(v[f"winder_steps_{k}"])) - 1)
    return counts


@dataclass(frozen=True)
class _WalkingLine:
    """Where the walking line stands between two parts: plan position, plan direction, elevation."""

    pos: np.ndarray
    d: np.ndarray
    z: float


def _straight_flight(at: _WalkingLine, n: int, h: float, v: Mapping[str, float]) -> tuple[FlightModel, _WalkingLine]:
    w, g = v["width"], v["going"]
    pos, d, z = at.pos, at.d, at.z
    f = FlightModel(
        risers=n, treads=n - 1, riser_height=h, going=g, width=w,
        start=(float(pos[0]), float(pos[1]), z), direction=(float(d[0]), float(d[1])),
        nosing=v["nosing"], waist=v["waist"],
    )
    return f, _WalkingLine(pos=pos + d * (n - 1) * g, d=d, z=z + n * h)


def _winder_flight(at: _WalkingLine, p: Part, steps: int, h: float,
                   v: Mapping[str, float]) -> tuple[FlightModel, _WalkingLine]:
    w = v["width"]
    pos, d, z = at.pos, at.d, at.z
    radius = w / 2
    going_w = radius * math.radians(abs(p.turn)) / steps
    f = FlightModel(
        risers=steps - 1, treads=steps, riser_height=h, going=going_w, width=w,
        start=(float(pos[0]), float(pos[1]), z), direction=(float(d[0]), float(d[1])),
        winder=True, nosing=0.0, waist=v["waist"],
    )
    geo = winder_geometry(f, p.turn)
    return f, _WalkingLine(pos=geo["exit"], d=geo["direction_out"], z=z + (steps - 1) * h)


def _landing(at: _WalkingLine, p: Part, j: int, v: Mapping[str, float],
             below: int, above: int) -> tuple[LandingModel, _WalkingLine]:
    w = v["width"]
    pos, d, z = at.pos, at.d, at.z
    left = left_of(d)
    if p.turn == 0:
        L = v[f"landing_length_{j}"]
        outline = _rect(pos, d, -w / 2, w / 2, L, left)
        new_pos, new_d = pos + d * L, d
    elif abs(p.turn) == 90:
        # at least as deep as the flight above is wide; the flight above leaves
        # from the landing's far end (its last ``width``)
        L = max(v.get(f"landing_length_{j}", w), w)
        outline = _rect(pos, d, -w / 2, w / 2, L, left)
        new_d = rot(d, p.turn)
        new_pos = pos + d * (L - w / 2) + new_d * w / 2
    else:
        s = 1.0 if p.turn > 0 else -1.0
        L, gap = v[f"landing_length_{j}"], v[f"well_{j}"]
        lo, hi = (-w / 2, 1.5 * w + gap) if s > 0 else (-1.5 * w - gap, w / 2)
        outline = _rect(pos, d, lo, hi, L, left)
        new_pos, new_d = pos + s * left * (w + gap), -d
    landing = LandingModel(
        elevation=z, outline=tuple(outline), thickness=v["landing_thickness"],
        flight_below=below, flight_above=above,
    )
    return landing, _WalkingLine(pos=new_pos, d=new_d, z=z)


def walk_up(layout: Sequence[Part], v: Mapping[str, float], counts: Sequence[int], *, origin: Sequence[float],
            direction: np.ndarray, riser_height: float) -> tuple[list[FlightModel], list[LandingModel]]:
    """The flights and landings of ``layout`` with values ``v``, from ``origin`` heading ``direction``."""
    at = _WalkingLine(pos=np.array([float(origin[0]), float(origin[1])]), d=direction, z=float(origin[2]))
    flights: list[FlightModel] = []
    landings: list[LandingModel] = []
    k = j = 0
    for p in layout:
        if p.kind == "flight":
            f, at = _straight_flight(at, counts[k], riser_height, v)
            k += 1
            flights.append(f)
        elif p.kind == "winder":
            f, at = _winder_flight(at, p, counts[k] + 1, riser_height, v)
            k += 1
            flights.append(f)
        else:
            j += 1
            landing, at = _landing(at, p, j, v, len(flights) - 1, len(flights))
            landings.append(landing)
    return flights, landings


__all__ = ["Part", "flight_end", "left_of", "riser_counts", "rot", "walk_up", "winder_geometry"]


def _unit_plan(d) -> np.ndarray:
    v = np.asarray(d, float)[:2]
    return v / (np.linalg.norm(v) or 1.0)


def winder_turn(model: StairModel, index: int) -> float:
    """Signed plan turn (degrees, + left) of winder flight ``index`` of ``model`` (the IFC writer's
    and the deviation's reading: towards the next flight, else the stair type's whole turn)."""
    f = model.flights[index]
    if index + 1 < len(model.flights):
        a, b = _unit_plan(f.direction), _unit_plan(model.flights[index + 1].direction)
        ang = math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], float(a @ b)))
        return 90.0 * round(ang / 90.0) if abs(abs(ang) - 180) > 1e-6 else (180.0 if model.turn != "right" else -180.0)
    sign = -1.0 if model.turn == "right" else 1.0
    return sign * (180.0 if "HALF" in model.stair_type else 90.0)
