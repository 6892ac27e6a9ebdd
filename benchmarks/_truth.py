"""What a benchmark scene should give: the expected flights, which of them the scan saw, and
how measured flights are matched to them and scored (shared by the family benchmark).

A flight counts when at least half its treads are in view (``seen`` >= 0.5): a tread is in
view when the scan has a few stair points on its top, away from its edges.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

STAIR = 55


@dataclass
class TruthFlight:
    """An expected flight: counts and mean values (metres), its placement in the scan's frame."""

    stair: int
    risers: int
    riser: float
    going: float
    width: float
    start: np.ndarray  # (3,) the first riser's foot, centre line
    end: np.ndarray  # (3,) the arrival nosing, centre line
    direction: np.ndarray  # (2,) unit, up the flight
    riser_heights: tuple = ()
    goings: tuple = ()
    seen: float = 1.0  # share of its treads in view


@dataclass
class TruthStair:
    flights: list
    landings: int
    name: str = ""


@dataclass
class Case:
    """One benchmark scene: the cloud, what it should give, how to match (``positional``: the
    measured flights are in the truth's frame; else the frame is the sensor's and the
    measured flight with the most risers answers the one expected flight)."""

    name: str
    cloud: object
    stairs: list
    labels: np.ndarray | None
    positional: bool = True
    info: dict = field(default_factory=dict)


def truth_from_parameters(stairs) -> list[TruthStair]:
    """Expected stairs from exact :class:`StairParameters` (a simulator's truth)."""
    out = []
    for k, s in enumerate(stairs):
        fl = []
        for f in s.flights:
            fl.append(TruthFlight(k, f.risers, f.riser_height.value, f.going.value, f.width.value,
                                  np.asarray(f.start, float), np.asarray(f.end, float),
                                  np.asarray(f.direction, float), tuple(f.riser_heights), tuple(f.goings)))
        out.append(TruthStair(fl, len(s.landings), s.name))
    return out


def treads_seen(f: TruthFlight, xyz: np.ndarray, labels: np.ndarray, min_points: int = 5) -> float:
    """Share of a flight's treads in view: tread levels with at least ``min_points`` stair
    points within the flight's plan rectangle, from 6.5 cm under the level (a riser-board
    top, the nosing) to 2 cm over it (``xyz`` in the truth's frame). By level rather than by
    place along the flight, so that a model whose flight starts a going early still counts."""
    n_treads = max(f.risers - 1, 1)
    rh = np.asarray(f.riser_heights) if len(f.riser_heights) else np.full(f.risers, f.riser)
    gs = np.asarray(f.goings) if len(f.goings) else np.full(n_treads, f.going)
    d = f.direction / np.linalg.norm(f.direction)
    left = np.array([-d[1], d[0]])
    p = xyz[labels == STAIR]
    rel = p[:, :2] - f.start[:2]
    a, c = rel @ d, rel @ left
    w = f.width if np.isfinite(f.width) else 0.8
    inside = (np.abs(c) < max(w / 2 - 0.05, 0.05)) & (a > -gs.mean()) & (a < gs.sum() + gs.mean())
    z = p[inside, 2]
    tops = f.start[2] + np.cumsum(rh)[:n_treads]
    seen = sum(int(np.count_nonzero((z > t - 0.065) & (z < t + 0.02)) >= min_points) for t in tops)
    return seen / n_treads


def _mid(f) -> np.ndarray:
    return (np.asarray(f.start, float) + np.asarray(f.end, float)) / 2


def match_flights(truth: list[TruthStair], found, positional: bool = True, max_dist: float = 0.8):
    """Pairs (truth flight, measured flight, measured stair index) and the measured flights
    left over (invented). Positional: greedy by the distance of the flights' middles
    (directions within 45 degrees); else the one expected flight gets the measured flight
    with the most risers."""
    meas = [(k, f) for k, s in enumerate(found) for f in s.flights]
    tfl = [f for s in truth for f in s.flights]
    pairs, used = [], set()
    if not positional:
        if tfl and meas:
            j = max(range(len(meas)), key=lambda i: meas[i][1].risers)
            pairs.append((tfl[0], meas[j][1], meas[j][0]))
            used.add(j)
        return pairs, len(meas) - len(used)
    cand = []
    for i, t in enumerate(tfl):
        for j, (_k, m) in enumerate(meas):
            dot = float(np.dot(t.direction, np.asarray(m.direction, float)))
            d = float(np.linalg.norm(_mid(t) - _mid(m)))
            if dot > math.cos(math.radians(45)) and d < max_dist + 0.25 * t.going * t.risers:
                cand.append((d, i, j))
    taken_t = set()
    for _d, i, j in sorted(cand):
        if i in taken_t or j in used:
            continue
        taken_t.add(i)
        used.add(j)
        pairs.append((tfl[i], meas[j][1], meas[j][0]))
    return pairs, len(meas) - len(used)


class FamilyTally:
    """The figures of one family and one method."""

    def __init__(self):
        self.n = defaultdict(int)
        self.v = defaultdict(list)
        self.time = 0.0
        self.width_bias = defaultdict(list)  # stair style -> signed width errors (measured - true)

    def add(self, case: Case, found, seconds: float) -> None:
        self.time += seconds
        n, v = self.n, self.v
        n["scenes"] += 1
        counted = [f for s in case.stairs for f in s.flights if f.seen >= 0.5]
        n["stairs"] += sum(1 for s in case.stairs if any(f.seen >= 0.5 for f in s.flights))
        pairs, invented = match_flights(case.stairs, found, case.positional)
        n["invented"] += invented
        n["flights"] += len(counted)
        found_stairs = {t.stair for t, _, _ in pairs if t.seen >= 0.5}
        n["found"] += len(found_stairs)
        by_truth = {id(t): (m, k) for t, m, k in pairs}
        for t in counted:
            hit = by_truth.get(id(t))
            v["risers_exact"].append(hit is not None and hit[0].risers == t.risers)
            v["flight_found"].append(hit is not None)
            if hit is None:
                continue
            m = hit[0]
            for key, tv, mv in (("riser", t.riser, m.riser_height), ("going", t.going, m.going),
                                ("width", t.width, m.width)):
                if not np.isfinite(tv):
                    continue  # not known (a model without a measurable width)
                err = abs(mv.value - tv)
                v[key].append(err)
                v[key + "_cov"].append(err <= 2 * mv.uncertainty + 0.001)
            styles = case.info.get("styles", [])
            if np.isfinite(t.width) and t.stair < len(styles) and styles[t.stair]:
                self.width_bias[styles[t.stair]].append(m.width.value - t.width)
        if case.positional:
            for k, s in enumerate(case.stairs):
                ks = {mk for t, _, mk in pairs if t.stair == k}
                if len(s.flights) > 1 and ks:
                    got = found[min(ks)]
                    v["landings_ok"].append(len(got.landings) == s.landings)

    def bias_cell(self, style: str) -> str:
        """Mean signed width error of one stair style, millimetres (flights)."""
        b = self.width_bias.get(style)
        return f"{1000 * np.mean(b):+.1f} ({len(b)})" if b else "n/a"

    def cells(self) -> dict:
        n, v = self.n, self.v

        def pct(key):
            return f"{100 * np.mean(v[key]):.0f}%" if v[key] else "n/a"

        def mm(key):
            return f"{1000 * np.mean(v[key]):.1f}" if v[key] else "n/a"

        return {
            "scenes": str(n["scenes"]),
            "staircases found": f"{n['found']}/{n['stairs']}",
            "flights counted (>= half seen)": str(n["flights"]),
            "flights found": pct("flight_found"),
            "flights invented": str(n["invented"]),
            "risers exact (% of flights)": pct("risers_exact"),
            "riser MAE [mm]": mm("riser"),
            "going MAE [mm]": mm("going"),
            "width MAE [mm]": mm("width"),
            "landings right": pct("landings_ok"),
            "coverage riser (2s+1mm)": pct("riser_cov"),
            "coverage going": pct("going_cov"),
            "coverage width": pct("width_cov"),
            "extraction time [s]": f"{self.time:.0f}",
        }
