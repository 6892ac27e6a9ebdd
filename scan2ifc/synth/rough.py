"""A rough survey of a scene: what a surveyor's scan has and our clean scans lack.

* one or two stations near the stair (on the floor at its foot, a landing, the arrival),
  not the full station layout;
* people: human-sized bodies standing on treads and landings or walking up a flight,
  each present during part of one station's panorama only (a TLS head sweeps in
  azimuth), a walker seen at several places along the path (smeared);
* one rectangular window of missing data across a flight (an occluder that was there
  but not modelled, a dropout);
* stray returns and mixed pixels come from the ``rough`` scanner model
  (:data:`scan2ifc.synth.scanner.SCANNERS`), overridable here.

Every random choice derives from the seed; every ingredient is one setting of
:class:`RoughSettings`, so tests can turn them on one by one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import Label
from ..errors import check_param
from ._mesh import MeshBuilder
from .scanner import GapBox, Mover

#: the label of people's points (the project has no clutter class: unclassified)
PERSON_LABEL = int(Label.UNCLASSIFIED)


@dataclass(frozen=True)
class RoughSettings:
    """The ingredients of a rough survey (None: drawn from the seed).

    stations : number of stations near the stair (1 or 2; None: either)
    people : number of people (None: 2-4); ``walkers`` of them walk up a flight
    walkers : how many of the people walk (None: about half)
    gap : one window of missing data across a flight
    outliers : share of stray returns (None: 5-10 %)
    mixed_pixels : probability of a mixed pixel at a depth edge (None: the model's 0.9)
    """

    stations: int | None = None
    people: int | None = None
    walkers: int | None = None
    gap: bool = True
    outliers: float | None = None
    mixed_pixels: float | None = None


def _settings(rough) -> RoughSettings:
    if rough is None:
        return RoughSettings()
    if isinstance(rough, RoughSettings):
        return rough
    return RoughSettings(**dict(rough))


def _frame(f):
    d = np.asarray(f.direction, float)
    d /= np.linalg.norm(d)
    left = np.array([-d[1], d[0]])
    return np.asarray(f.start, float), d, left


def tread_point(f, i: int, across: float = 0.0) -> np.ndarray:
    """(3,) the middle of tread ``i`` (0 = the first tread above the floor) of a truth flight, at
    ``across`` metres left of its centre line, on the tread's surface."""
    s, d, left = _frame(f)
    a = float(np.sum(f.goings[:i])) + 0.5 * float(f.goings[min(i, len(f.goings) - 1)])
    z = s[2] + float(np.sum(f.riser_heights[:i + 1]))
    p = s[:2] + d * a + left * across
    return np.array([p[0], p[1], z])


def person_mesh(foot, facing, height: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """A standing person (vertices, triangles): two legs, a torso 0.45 x 0.3 m, arms, a head,
    ``height`` metres tall, feet at ``foot`` (3,), facing the plan direction ``facing``."""
    f = np.asarray(facing, float)
    f = f / np.linalg.norm(f)
    side = np.array([-f[1], f[0]])
    foot = np.asarray(foot, float)
    mb = MeshBuilder()

    def block(c_across, c_along, z0, z1, w, dpt):
        corners = []
        for z in (z0, z1):
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = foot[:2] + side * (c_across + a * w / 2) + f * (c_along + b * dpt / 2)
                corners.append((p[0], p[1], foot[2] + z))
        # the bottom must run counter-clockwise seen from above: reverse when (side, f) is left-handed
        if side[0] * f[1] - side[1] * f[0] < 0:
            corners = corners[:4][::-1] + corners[4:][::-1]
        mb.hexahedron(corners, PERSON_LABEL)

    leg = 0.47 * height
    stride = rng.uniform(-0.12, 0.12)
    block(-0.11, stride, 0.0, leg, 0.15, 0.2)
    block(0.11, -stride, 0.0, leg, 0.15, 0.2)
    neck = 0.86 * height
    block(0.0, 0.0, leg, neck, 0.45, 0.3)
    block(-0.27, 0.0, leg + 0.1 * height, neck - 0.02, 0.09, 0.12)
    block(0.27, 0.0, leg + 0.1 * height, neck - 0.02, 0.09, 0.12)
    block(0.0, 0.0, neck, height, 0.19, 0.23)
    v, t, *_ = mb.arrays()
    return v, t


def near_stations(scene, count: int, rng) -> np.ndarray:
    """``count`` stations near the first staircase: drawn from those on the floor at its foot,
    at its arrival and on its landings, moved a little (a surveyor sets up where there is room)."""
    if not scene.stairs:
        return scene.stations[:count]
    n = 2 + len(scene.stairs[0].landings)
    pool = scene.stations[:n]
    pick = rng.choice(len(pool), size=min(count, len(pool)), replace=False)
    out = pool[np.sort(pick)].copy()
    out[:, :2] += rng.uniform(-0.15, 0.15, (len(out), 2))
    return out


def _azimuth(station, p) -> float:
    return math.atan2(p[1] - station[1], p[0] - station[0])


def people(scene, stations: np.ndarray, count: int, walkers: int, rng) -> tuple[list[Mover], list[dict]]:
    """People on the first staircase's treads and landings: movers for :func:`scan_mesh` and
    their description for the truth."""
    movers, info = [], []
    if not scene.stairs or count <= 0:
        return movers, info
    stair = scene.stairs[0]
    for j in range(count):
        walking = j < walkers
        height = float(rng.uniform(1.6, 1.9))
        on_landing = bool(stair.landings) and not walking and rng.random() < 0.35
        if on_landing:
            lnd = stair.landings[int(rng.integers(len(stair.landings)))]
            c = np.mean(np.asarray(lnd.outline, float), axis=0) + rng.uniform(-0.25, 0.25, 2)
            path = [np.array([c[0], c[1], lnd.elevation.value])]
            ang = rng.uniform(0, 2 * math.pi)
            facing = [np.array([math.cos(ang), math.sin(ang)])]
        else:
            f = stair.flights[int(rng.integers(len(stair.flights)))]
            n_treads = len(f.goings)
            if n_treads < 1:
                continue
            span = max(0.0, f.width.value / 2 - 0.3)
            across = float(rng.uniform(-span, span))
            if walking:
                steps = int(rng.integers(2, 5))
                i0 = int(rng.integers(0, max(1, n_treads - steps)))
                idx = range(i0, min(n_treads, i0 + steps + 1))
            else:
                idx = [int(rng.integers(n_treads))]
            path = [tread_point(f, i, across) for i in idx]
            d = np.asarray(f.direction, float)
            facing = [d if walking or rng.random() < 0.6 else -d] * len(path)
        poses = tuple(person_mesh(p, fc, height, rng) for p, fc in zip(path, facing))
        for k, st in enumerate(stations):
            if rng.random() < 0.2:
                continue  # not there at all while this station turned
            az = np.array([_azimuth(st, p) for p in path])
            c = math.atan2(np.mean(np.sin(az)), np.mean(np.cos(az)))
            half = float(np.max(np.abs(np.angle(np.exp(1j * (az - c)))))) if len(az) > 1 else 0.0
            # the interval may cut through the body: the person stepped in or out mid-sweep
            a0 = c - half - rng.uniform(-0.05, 0.6)
            a1 = c + half + rng.uniform(-0.05, 0.6)
            movers.append(Mover(station=k, az0=float(a0), az1=float(a1), poses=poses, label=PERSON_LABEL))
        info.append({"walking": bool(walking), "height": height,
                     "path": [[float(v) for v in p] for p in path]})
    return movers, info


def flight_gap(scene, rng) -> tuple[GapBox | None, dict | None]:
    """One window of missing data across a flight of the first staircase, 1.5-2.5 goings long,
    the flight's width plus 3 cm each side, from 0.5 m below to 2 m above the walking line."""
    if not scene.stairs:
        return None, None
    stair = scene.stairs[0]
    cand = [f for f in stair.flights if len(f.goings) >= 4]
    if not cand:
        return None, None
    f = cand[int(rng.integers(len(cand)))]
    s, d, left = _frame(f)
    g = float(np.mean(f.goings))
    run = float(np.sum(f.goings))
    length = g * rng.uniform(1.5, 2.5)
    a_mid = rng.uniform(0.3 * run, 0.7 * run)
    z_mid = s[2] + (a_mid / max(run, 1e-6)) * float(np.sum(f.riser_heights[:-1])) + 0.75
    p = s[:2] + d * a_mid
    axes = ((float(d[0]), float(d[1]), 0.0), (float(left[0]), float(left[1]), 0.0), (0.0, 0.0, 1.0))
    box = GapBox(center=(float(p[0]), float(p[1]), float(z_mid)), axes=axes,
                 half=(length / 2, f.width.value / 2 + 0.03, 1.25))
    k = stair.flights.index(f)
    return box, {"flight": int(k), "center": list(box.center), "axes": [list(a) for a in axes],
                 "half": [float(v) for v in box.half]}


def rough_survey(scene, rough=None, seed: int = 0):
    """Stations, movers, gaps and scanner overrides of a rough survey of ``scene``.

    Returns (stations (k, 3), scan_mesh keyword arguments, info dict for the truth).
    """
    r = _settings(rough)
    check_param(r.stations is None or r.stations >= 1, "stations", "RoughSettings", "a positive int or None",
                r.stations)
    rng = np.random.default_rng([int(seed), 0x2006])
    n_st = r.stations if r.stations is not None else int(rng.integers(1, 3))
    st = near_stations(scene, n_st, rng)
    n_people = r.people if r.people is not None else int(rng.integers(2, 5))
    n_walk = r.walkers if r.walkers is not None else n_people // 2
    movers, people_info = people(scene, st, n_people, min(n_walk, n_people), rng)
    gaps, gap_info = [], None
    if r.gap:
        box, gap_info = flight_gap(scene, rng)
        if box is not None:
            gaps.append(box)
    out = r.outliers if r.outliers is not None else float(rng.uniform(0.05, 0.10))
    kw = {"movers": movers, "gaps": gaps, "outliers": out}
    if r.mixed_pixels is not None:
        kw["mixed_pixels"] = r.mixed_pixels
    info = {"people": people_info, "gap": gap_info, "outliers": out,
            "mixed_pixels": r.mixed_pixels if r.mixed_pixels is not None else None}
    return st, kw, info
