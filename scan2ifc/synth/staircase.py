"""Staircase designs: random sampling within building practice, the plan layout
of flights and landings, and the solid geometry (steps, landings, railings).

Everything here is in the staircase's own frame: the first flight starts at the
origin and runs along +x, the bottom storey's floor is at z = 0. The scene
module places the staircase in the building and the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import Label
from ..errors import check_param
from ..types import Flight, Landing, Measured, StairParameters
from ._mesh import MeshBuilder

#: stair_type argument -> (IfcStairTypeEnum name, number of flights, landing kind)
STAIR_KINDS = {
    "straight": ("STRAIGHT_RUN_STAIR", 1, None),
    "two_straight": ("TWO_STRAIGHT_RUN_STAIR", 2, "straight"),
    "quarter_turn": ("QUARTER_TURN_STAIR", 2, "quarter"),
    "half_turn": ("HALF_TURN_STAIR", 2, "half"),
    "two_quarter_turn": ("TWO_QUARTER_TURN_STAIR", 3, "quarter"),
    "three_quarter_turn": ("THREE_QUARTER_TURN_STAIR", 4, "quarter"),
}

#: limits of the random designs (building practice, see the issue)
RISER_RANGE = (0.14, 0.20)
GOING_RANGE = (0.22, 0.34)
WIDTH_RANGE = (0.8, 2.0)
RISERS_PER_FLIGHT = (3, 18)
STOREY_RANGE = (2.6, 4.5)


@dataclass(frozen=True)
class StairDesign:
    """The design of one staircase (lengths in metres).

    riser_heights[k] / goings[k] are flight k's per-riser heights (len risers)
    and per-tread goings (len risers - 1).
    """

    stair_type: str  # a key of STAIR_KINDS
    turn: str  # "left" | "right" | "none"
    riser_heights: tuple[tuple[float, ...], ...]
    goings: tuple[tuple[float, ...], ...]
    width: float
    landing_depth: float
    well: float  # plan gap between the flights of a half turn
    nosing: float
    open_risers: bool
    waist: float  # thickness of the concrete flight under the pitch line
    landing_thickness: float
    tread_thickness: float  # open-riser treads
    handrail_height: float
    balusters: bool  # balusters at every tread, else posts only
    wall_handrail: bool  # a second handrail on the wall side
    material: str | None = None  # a key of STAIR_COLORS; None: drawn when built
    open_side: bool = False  # the first flight's outer side stands free, with a railing (turned stairs)

    @property
    def ifc_type(self) -> str:
        return STAIR_KINDS[self.stair_type][0]

    @property
    def storey_height(self) -> float:
        return float(sum(sum(r) for r in self.riser_heights))


def _split_risers(rng, total: int, flights: int, kind: str) -> list[int] | None:
    lo, hi = RISERS_PER_FLIGHT
    if flights == 1:
        counts = [total]
    elif kind == "half_turn" or kind == "two_straight":
        a = (total + 1) // 2 if rng.random() < 0.7 else int(round(total * rng.uniform(0.4, 0.6)))
        counts = [a, total - a]
    elif flights == 2:
        a = int(round(total * rng.uniform(0.35, 0.65)))
        counts = [a, total - a]
    elif flights == 3:
        # like TUM-F0: two long flights around a shorter middle one
        mid = max(lo, int(round(total * rng.uniform(0.15, 0.3))))
        a = (total - mid + 1) // 2
        counts = [a, mid, total - mid - a]
    else:
        base = total // flights
        counts = [base] * flights
        for i in range(total - base * flights):
            counts[i] += 1
    if min(counts) < lo or max(counts) > hi:
        return None
    return counts


def sample_design(rng: np.random.Generator, stair_type: str, turn: str | None = None, *,
                  storey_height: float | None = None, riser_height: float | None = None,
                  going: float | None = None, width: float | None = None,
                  riser_counts=None, nosing: float | None = None, open_risers: bool | None = None,
                  step_irregularity: float = 0.0, handrail_height: float | None = None,
                  well: float | None = None, landing_depth: float | None = None) -> StairDesign:
    """Draw a staircase design within building practice.

    Risers are equal within the staircase (storey height / total risers), as
    real buildings are built; ``step_irregularity`` (metres, 1 sigma) adds a
    per-step construction error to riser heights and goings, keeping each
    flight's rise so the landings stay at their design elevations.
    Any argument given fixes that value instead of drawing it.
    """
    check_param(stair_type in STAIR_KINDS, "stair_type", "sample_design", f"one of {sorted(STAIR_KINDS)}", stair_type)
    check_param(turn in (None, "left", "right", "none"), "turn", "sample_design", "'left', 'right' or None", turn)
    ifc, n_flights, _ = STAIR_KINDS[stair_type]
    if n_flights == 1 or stair_type == "two_straight":
        turn = "none"
    elif turn in (None, "none"):
        turn = "left" if rng.random() < 0.5 else "right"
    for _ in range(1000):
        if riser_counts is not None:
            counts = [int(c) for c in riser_counts]
            check_param(len(counts) == n_flights, "riser_counts", "sample_design",
                        f"a list of {n_flights} counts for {stair_type}", riser_counts)
            total = sum(counts)
            if storey_height is not None:
                r = storey_height / total
            else:
                r = riser_height if riser_height is not None else rng.uniform(*RISER_RANGE)
        else:
            h = storey_height if storey_height is not None else rng.uniform(*STOREY_RANGE)
            r0 = riser_height if riser_height is not None else rng.uniform(*RISER_RANGE)
            total = max(1, int(round(h / r0)))
            r = h / total
            if riser_height is None and not (RISER_RANGE[0] <= r <= RISER_RANGE[1]):
                continue
            counts = _split_risers(rng, total, n_flights, stair_type)
            if counts is None:
                continue
        break
    else:
        check_param(False, "storey_height", "sample_design",
                    f"a height a {stair_type} stair can climb with 3-18 risers per flight", storey_height)
    # Blondel's rule 2 r + g = 0.63 m, with a spread, inside the practical range
    g = going if going is not None else float(np.clip(0.63 - 2 * r + rng.uniform(-0.035, 0.035), *GOING_RANGE))
    w = width if width is not None else float(rng.uniform(*WIDTH_RANGE))
    risers, goings = [], []
    for c in counts:
        rh = np.full(c, r)
        gs = np.full(c - 1, g)
        if step_irregularity > 0:
            e = rng.normal(0.0, step_irregularity, c)
            rh = rh + e - e.mean()  # the flight's rise (landing elevation) is kept
            gs = gs + rng.normal(0.0, step_irregularity, c - 1)
        risers.append(tuple(float(x) for x in rh))
        goings.append(tuple(float(x) for x in gs))
    is_open = open_risers if open_risers is not None else bool(rng.random() < 0.2)
    nos = nosing if nosing is not None else (0.0 if rng.random() < 0.4 else float(rng.uniform(0.015, 0.04)))
    return StairDesign(
        stair_type=stair_type,
        turn=turn,
        riser_heights=tuple(risers),
        goings=tuple(goings),
        width=float(w),
        landing_depth=float(landing_depth if landing_depth is not None else w * rng.uniform(1.0, 1.25)),
        well=float(well if well is not None else rng.uniform(0.05, 0.5)),
        nosing=float(nos),
        open_risers=is_open,
        waist=float(rng.uniform(0.12, 0.2)),
        landing_thickness=float(max(rng.uniform(0.18, 0.26), r + 0.04)),
        tread_thickness=float(rng.uniform(0.04, 0.07)),
        handrail_height=float(handrail_height if handrail_height is not None else rng.uniform(0.9, 1.1)),
        balusters=bool(rng.random() < 0.6),
        wall_handrail=bool(rng.random() < 0.4),
    )


# ---------------------------------------------------------------------- layout
def _rot90(d, sign):
    """Plan vector ``d`` turned by 90 degrees counter-clockwise (sign=+1) or clockwise."""
    return np.array([-sign * d[1], sign * d[0]])


@dataclass(frozen=True)
class FlightLayout:
    start: np.ndarray  # (3,) centre line at the first riser face, walking surface below
    direction: np.ndarray  # (2,) unit, up the flight
    riser_heights: tuple[float, ...]
    goings: tuple[float, ...]
    width: float

    @property
    def left(self) -> np.ndarray:
        return _rot90(self.direction, 1)

    @property
    def run(self) -> float:
        return float(sum(self.goings))

    @property
    def rise(self) -> float:
        return float(sum(self.riser_heights))

    @property
    def end(self) -> np.ndarray:
        p = self.start[:2] + self.direction * self.run
        return np.array([p[0], p[1], self.start[2] + self.rise])

    def plan_rect(self) -> np.ndarray:
        """(4, 2) counter-clockwise plan corners of the flight (riser face to top riser)."""
        s, d, n, h = self.start[:2], self.direction, self.left, self.width / 2
        e = s + d * self.run
        return np.array([s - n * h, e - n * h, e + n * h, s + n * h])


@dataclass(frozen=True)
class LandingLayout:
    outline: np.ndarray  # (4, 2) counter-clockwise
    elevation: float
    thickness: float
    flight_below: int
    flight_above: int


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return poly if area > 0 else poly[::-1].copy()


def layout(design: StairDesign) -> tuple[list[FlightLayout], list[LandingLayout]]:
    """Plan layout of the flights and landings in the staircase frame."""
    _, n_flights, landing_kind = STAIR_KINDS[design.stair_type]
    sign = 1 if design.turn == "left" else -1
    w, L = design.width, design.landing_depth
    p = np.zeros(2)
    d = np.array([1.0, 0.0])
    z = 0.0
    flights, landings = [], []
    for k in range(n_flights):
        f = FlightLayout(np.array([p[0], p[1], z]), d.copy(), design.riser_heights[k], design.goings[k], w)
        flights.append(f)
        if k == n_flights - 1:
            break
        e = f.end
        e2, z = e[:2], e[2]
        n = f.left
        if landing_kind == "straight":
            a, b = e2 - n * w / 2, e2 + d * L + n * w / 2
            outline = np.array([a, e2 + d * L - n * w / 2, b, e2 + n * w / 2])
            p = e2 + d * L
        elif landing_kind == "quarter":
            d2 = _rot90(d, sign)
            outline = np.array([e2 - n * w / 2, e2 + d * L - n * w / 2, e2 + d * L + n * w / 2, e2 + n * w / 2])
            p = e2 + d * (L - w / 2) + d2 * (w / 2)
            d = d2
        else:  # half turn: the landing spans both flights and the well between them
            side = sign * n
            far = w / 2 + design.well + w
            outline = np.array([e2 - side * w / 2, e2 + d * L - side * w / 2, e2 + d * L + side * far, e2 + side * far])
            p = e2 + side * (w + design.well)
            d = -d
        landings.append(LandingLayout(_ccw(outline), float(z), design.landing_thickness, k, k + 1))
    return flights, landings


def footprint(flights, landings) -> np.ndarray:
    """(xmin, ymin, xmax, ymax) of the flights and landings in plan."""
    pts = np.vstack([f.plan_rect() for f in flights] + [l.outline for l in landings])
    return np.concatenate([pts.min(axis=0), pts.max(axis=0)])


def parameters(design: StairDesign, flights, landings, *, bottom: float = 0.0, name: str = "") -> StairParameters:
    """The truth :class:`StairParameters` of a design in its layout's frame."""
    out = []
    for f in flights:
        n = len(f.riser_heights)
        rh = np.asarray(f.riser_heights)
        gs = np.asarray(f.goings)
        out.append(Flight(
            risers=n,
            treads=n - 1,
            riser_heights=tuple(float(x) for x in rh),
            goings=tuple(float(x) for x in gs),
            riser_height=Measured(float(rh.mean()), 0.0, n, float(rh.std())),
            going=Measured(float(gs.mean()) if len(gs) else 0.0, 0.0, len(gs), float(gs.std()) if len(gs) else 0.0),
            width=Measured(float(f.width), 0.0, n),
            direction=(float(f.direction[0]), float(f.direction[1])),
            start=tuple(float(x) for x in f.start),
            end=tuple(float(x) for x in f.end),
            winder=False,
            open_risers=bool(design.open_risers),
        ))
    lands = tuple(
        Landing(
            elevation=Measured(float(l.elevation)),
            outline=tuple((float(x), float(y)) for x, y in l.outline),
            flight_below=l.flight_below,
            flight_above=l.flight_above,
            thickness=float(l.thickness),
        )
        for l in landings
    )
    return StairParameters(
        flights=tuple(out),
        landings=lands,
        bottom_elevation=Measured(float(bottom)),
        top_elevation=Measured(float(bottom + design.storey_height)),
        stair_type=design.ifc_type,
        turn=design.turn,
        handrail_height=Measured(float(design.handrail_height)),
        point_count=0,
        method="synthetic",
        name=name,
    )


# ---------------------------------------------------------------------- geometry
STAIR_COLORS = {
    "concrete": (168, 164, 156),
    "stone": (196, 190, 178),
    "wood": (150, 104, 62),
    "steel": (92, 96, 104),
}


def _frame_point(f: FlightLayout, along, across, z):
    s, d, n = f.start[:2], f.direction, f.left
    p = s + d * along + n * across
    return (p[0], p[1], z)


def _frame_hex(f: FlightLayout, a0, a1, c0, c1, zb0, zb1, zt0, zt1):
    """Hexahedron over the flight-frame rectangle [a0, a1] x [c0, c1]; bottom z
    zb0 at a0 and zb1 at a1 (an inclined soffit), top z zt0 / zt1."""
    P = lambda a, c, z: _frame_point(f, a, c, z)  # noqa: E731
    return [P(a0, c0, zb0), P(a1, c0, zb1), P(a1, c1, zb1), P(a0, c1, zb0),
            P(a0, c0, zt0), P(a1, c0, zt1), P(a1, c1, zt1), P(a0, c1, zt0)]


def build_flight(mb: MeshBuilder, design: StairDesign, f: FlightLayout, *, base_depth: float,
                 instance: int, color) -> None:
    """Steps of one flight as closed solids.

    Closed risers: one solid per step from the tread down to the inclined soffit
    (a concrete flight); with a nosing, a nosing bar overhangs each riser.
    Open risers: tread plates between two stringers.
    """
    rh = np.asarray(f.riser_heights)
    gs = np.asarray(f.goings)
    n = len(rh)
    a = np.concatenate([[0.0], np.cumsum(gs)])  # riser i stands at a[i]
    zt = f.start[2] + np.cumsum(rh)  # tread i+1 top (zt[n-1] is the arrival level)
    z0 = f.start[2]
    h = f.width / 2
    lab = Label.STAIR
    if not design.open_risers:
        # soffit parallel to the pitch line, "waist" below the inner corners of the steps
        # (the riser-tread junctions at (a[i], z0 + sum(rh[:i])))
        slope = (zt[n - 2] - z0) / max(a[n - 1], 1e-6) if n > 1 else 0.0
        drop = design.waist * math.sqrt(1.0 + slope * slope)

        def soffit(x):
            return max(z0 + x * slope - drop, z0 - base_depth)

        for i in range(n - 1):
            mb.hexahedron(_frame_hex(f, a[i], a[i + 1], -h, h, soffit(a[i]), soffit(a[i + 1]), zt[i], zt[i]),
                          lab, instance, color)
            if design.nosing > 0:
                t = min(0.04, rh[i] * 0.4)
                mb.hexahedron(_frame_hex(f, a[i] - design.nosing, a[i], -h, h, zt[i] - t, zt[i] - t, zt[i], zt[i]),
                              lab, instance, color)
        # under the top riser the soffit runs into the slab above
        top_len = 0.25
        mb.hexahedron(_frame_hex(f, a[n - 1], a[n - 1] + top_len, -h, h, soffit(a[n - 1]), soffit(a[n - 1] + top_len),
                                 zt[n - 1] - design.landing_thickness, zt[n - 1] - design.landing_thickness),
                      lab, instance, color)
    else:
        tt = design.tread_thickness
        for i in range(n - 1):
            mb.hexahedron(_frame_hex(f, a[i] - design.nosing, a[i + 1], -h, h, zt[i] - tt, zt[i] - tt, zt[i], zt[i]),
                          lab, instance, color)
        # stringers: inclined boards just outside the treads
        sw, sd = 0.05, 0.28
        x0, x1 = -0.15, a[-1] + 0.05
        slope = (zt[-1] - z0) / max(a[-1] + gs.mean() if len(gs) else 1.0, 1e-6)
        zb = lambda x: z0 + (x + (gs.mean() if len(gs) else 0.3)) * slope - sd * 0.9  # noqa: E731
        for c0, c1 in ((-h - sw, -h), (h, h + sw)):
            b0, b1 = max(zb(x0), z0), zb(x1)
            mb.hexahedron(_frame_hex(f, x0, x1, c0, c1, b0, b1, max(b0 + sd, z0 + 0.1), b1 + sd), lab, instance, color)


def build_landing(mb: MeshBuilder, landing: LandingLayout, *, instance: int, color) -> None:
    poly = landing.outline
    mb.prism(poly, landing.elevation - landing.thickness, landing.elevation, Label.STAIR, instance, color)


RAIL_COLOR = (60, 62, 66)


def build_flight_railing(mb: MeshBuilder, design: StairDesign, f: FlightLayout, side: float, *,
                         instance: int, balusters: bool, posts_only_wall: bool = False) -> tuple:
    """A railing along one side of a flight (side = +1 left, -1 right).

    Returns the plan/elevation of the handrail's two ends for joining rails.
    """
    rh = np.asarray(f.riser_heights)
    gs = np.asarray(f.goings)
    n = len(rh)
    a = np.concatenate([[0.0], np.cumsum(gs)])
    zt = f.start[2] + np.cumsum(rh)
    hr = design.handrail_height
    across = side * (f.width / 2 - 0.05)
    lab = Label.RAILING
    # the handrail's axis runs ``hr`` above the nosing line: nosing i+1 at (a[i], zt[i]),
    # up to the arrival edge (a[n-1], zt[n-1])
    p0 = np.array(_frame_point(f, a[0], across, zt[0] + hr))
    p1 = np.array(_frame_point(f, a[n - 1], across, zt[n - 1] + hr))
    size = 0.045
    if posts_only_wall:
        # wall handrail on brackets, about 8 cm in front of the wall the flight stands against
        mb.beam(p0, p1, 0.04, lab, instance, RAIL_COLOR)
        out = np.array([*(f.left * side * 0.12), 0.0])
        for t in np.linspace(0.1, 0.9, max(2, int(np.linalg.norm(p1 - p0) / 1.2) + 1)):
            q = p0 + (p1 - p0) * t - [0, 0, 0.03]
            mb.beam(q, q + out, 0.015, lab, instance, RAIL_COLOR)
        return p0, p1
    mb.beam(p0, p1, size, lab, instance, RAIL_COLOR)
    # posts at the bottom and the top step, balusters between
    for i in (0, n - 2):
        q = np.array(_frame_point(f, a[i] + 0.5 * gs[min(i, len(gs) - 1)], across, zt[i]))
        mb.beam(q, q + [0, 0, hr + 0.05], 0.06, lab, instance, RAIL_COLOR)
    if balusters:
        for i in range(n - 1):
            for t in (0.25, 0.75):
                x = a[i] + gs[i] * t
                q = np.array(_frame_point(f, x, across, zt[i]))
                top = zt[0] + hr + (x - a[0]) * (zt[n - 2] - zt[0]) / max(a[n - 2] - a[0], 1e-6) if n > 2 else zt[0] + hr
                mb.beam(q, q + [0, 0, top - zt[i]], 0.02, lab, instance, RAIL_COLOR)
    else:
        # a knee rail and posts every ~1.2 m
        k0 = p0 - [0, 0, hr * 0.5]
        k1 = p1 - [0, 0, hr * 0.5]
        mb.beam(k0, k1, 0.025, lab, instance, RAIL_COLOR)
        m = max(2, int(np.linalg.norm(p1 - p0) / 1.2))
        for t in np.linspace(0, 1, m + 1)[1:-1]:
            x = a[0] + (a[n - 2] - a[0]) * t
            i = int(np.searchsorted(a, x, side="right") - 1)
            i = min(max(i, 0), n - 2)
            q = np.array(_frame_point(f, x, across, zt[i]))
            top = zt[0] + hr + (x - a[0]) * (zt[n - 2] - zt[0]) / max(a[n - 2] - a[0], 1e-6)
            mb.beam(q, q + [0, 0, top - zt[i]], 0.04, lab, instance, RAIL_COLOR)
    return p0, p1


def build_staircase(mb: MeshBuilder, design: StairDesign, *, instance: int, rng: np.random.Generator,
                    bottom_depth: float) -> tuple[list[FlightLayout], list[LandingLayout]]:
    """All solids of one staircase in its own frame; returns its layout."""
    flights, landings = layout(design)
    material = ("wood" if rng.random() < 0.5 else "steel") if design.open_risers else (
        "concrete" if rng.random() < 0.6 else "stone")
    material = design.material or material
    base = np.array(STAIR_COLORS[material], float)
    color = tuple(int(c) for c in np.clip(base + rng.normal(0, 8, 3), 0, 255))
    for k, f in enumerate(flights):
        build_flight(mb, design, f, base_depth=bottom_depth if k == 0 else design.landing_thickness,
                     instance=instance, color=color)
    for l in landings:
        build_landing(mb, l, instance=instance, color=color)
    # railings: the inner (turn) side of turned stairs faces the well; straight
    # stairs get theirs on the open side chosen by the scene (+1 = left here)
    inner = 1.0 if design.turn == "left" else -1.0
    ends = []
    for k, f in enumerate(flights):
        ends.append(build_flight_railing(mb, design, f, inner, instance=instance, balusters=design.balusters))
        if design.open_side and k == 0:
            build_flight_railing(mb, design, f, -inner, instance=instance, balusters=design.balusters)
        elif design.wall_handrail:
            build_flight_railing(mb, design, f, -inner, instance=instance, balusters=False, posts_only_wall=True)
    # join the inner handrails across the landings; level extensions at the bottom and the top
    for k in range(len(ends) - 1):
        mb.beam(ends[k][1], ends[k + 1][0], 0.045, Label.RAILING, instance, RAIL_COLOR)
    d0 = np.array([*flights[0].direction, 0.0])
    d1 = np.array([*flights[-1].direction, 0.0])
    mb.beam(ends[0][0] - d0 * 0.3, ends[0][0], 0.045, Label.RAILING, instance, RAIL_COLOR)
    mb.beam(ends[-1][1], ends[-1][1] + d1 * 0.25, 0.045, Label.RAILING, instance, RAIL_COLOR)
    return flights, landings
