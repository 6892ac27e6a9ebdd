"""The chain cut into flights: at the landings and floors it passes, and where
the treads turn without a landing seen (then a landing is placed where the
riser faces stop facing the lower flight: :func:`virtual_landing`)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ...errors import ExtractionError
from ..geometry import Patch, plan_gap
from .lines import pooled_minor_axis
from .patches import WELL_SEEN, PatchSet, reliable
from .scene import Scene
from .settings import ExtractionSettings

log = logging.getLogger(__name__)

#: treads whose long axes cross at more than this turn the flight (degrees)
TURN_ANGLE = 35.0
#: a tread this many flight widths beside the flight's line is past a turn
TURN_OFFSET = 0.75
#: a landing seen in part is at least this many times deeper than the flight's treads
LANDING_DEPTH_RATIO = 2.0
#: a landing is square to a flight within this (degrees)
SQUARE_ANGLE = 15.0
#: a landing between two treads lies within this of both in plan (metres)
LANDING_REACH = 1.0
#: riser faces of a flight point along its run within this cosine...
FACING_COS = 0.8
#: ...lie within this share of a tread's length of its centre across the run, within this along it (metres)
FACING_ACROSS, FACING_ALONG = 0.4, 1.5
#: the part of a riser's height band its face is counted in (shares of a riser from the level below)
FACE_BAND = (0.2, 0.8)
#: an unseen landing's elevation is known to this share of a riser
VIRTUAL_SIGMA = 0.25
#: two treads of a straight run farther apart than their risers' goings by this many goings have a landing between
LANDING_EXCESS_GOINGS = 1.5
#: a riser face is counted within this share of a going of where the pitch puts it
PITCH_REACH = 0.4


@dataclass(frozen=True)
class FlightNodes:
    """One flight of a chain: the patch it starts from (None when no surface was
    seen below it), its tread patches bottom to top, the patch it arrives on."""

    start: int | None
    treads: tuple[int, ...]
    arrival: int

    def nodes(self) -> list[int]:
        """The flight's patches bottom to top."""
        return ([self.start] if self.start is not None else []) + list(self.treads) + [self.arrival]


def split_at_levels(ps: PatchSet, path: list[int], strict: bool) -> list[FlightNodes]:
    """The chain cut at its floors and landings (before the turns)."""
    kinds = [ps.kind(ps[i]) for i in path]
    out = []
    # the chain's first patch is the surface the stair starts from unless it
    # is just another tread (no floor seen below the stair); without labels
    # the chain starts on the floor (a floor cut into strips by the stair's
    # shadow may look no bigger than a tread)
    first_is_start = kinds[0] != "tread" or strict
    start = path[0] if first_is_start else None
    treads: list[int] = []
    for i, k in zip(path[1:] if start is not None else path, kinds[1:] if start is not None else kinds, strict=True):
        if k == "tread":
            treads.append(i)
        else:
            out.append(FlightNodes(start, tuple(treads), i))
            start, treads = i, []
    if treads:
        # the chain ends on a tread-sized patch: nothing above it was seen, so it is the arrival
        arrival = treads.pop()
        out.append(FlightNodes(start, tuple(treads), arrival))
    return out


def reference_riser(ps: PatchSet, flights: list[FlightNodes], settings: ExtractionSettings, source: str) -> float:
    """The riser height of the stair: median of the single-step elevation gaps."""
    gaps = []
    for f in flights:
        z = [ps[i].elevation for i in f.nodes()]
        gaps.extend(np.diff(z))
    gaps = np.asarray([g for g in gaps if g > 0])
    if len(gaps) == 0:
        raise ExtractionError(f"{source}: no rise between the patches")
    # the typical single step: the median of the plausible gaps (a stray
    # half-height patch must not set the unit)
    plausible = gaps[(gaps >= settings.min_riser) & (gaps <= settings.max_riser)]
    h = float(np.median(plausible)) if len(plausible) else float(np.median(gaps))
    # refine with every gap divided by its whole number of risers
    m = np.maximum(1, np.round(gaps / h))
    return float(gaps.sum() / m.sum())


def turns(scene: Scene, ps: PatchSet, flight: list[int], b: Patch) -> bool:
    """Whether the flight (its treads so far) turns before tread ``b``: the
    long axes cross, or ``b`` lies beside the flight's line rather than on it."""
    a = ps[flight[-1]]
    good = [ps[i] for i in flight if reliable(ps[i])]
    if reliable(b) and good:
        cosang = abs(float(good[-1].axes[0] @ b.axes[0]))
        if cosang < math.cos(math.radians(TURN_ANGLE)):
            return True
    if not good:
        return False
    # the flight's line: the run direction pooled over its reliable treads
    d = pooled_minor_axis([scene.pts[p.index, :2] for p in good])
    if d is None:
        return False
    n = np.array([-d[1], d[0]])
    width = float(np.median([p.major for p in good]))
    return abs(float((b.centroid - a.centroid) @ n)) > TURN_OFFSET * width


def landing_at_turn(ps: PatchSet, flight: list[int], b: Patch) -> bool:
    """Whether the flight's last "tread", after which it turns towards ``b``,
    is the landing: at least twice as deep as the flight's other treads and
    square to the flight below or the one above (a rectangle seen in part;
    a winder is a wedge, skew to both). Its depth is the plane's own extent,
    whatever its points were labelled."""
    if len(flight) < 3:
        return False
    p = ps[flight[-1]]
    rest = [ps[i] for i in flight[:-1] if ps[i].support >= WELL_SEEN]
    if len(rest) < 2 or p.support < WELL_SEEN:
        return False
    if p.minor < LANDING_DEPTH_RATIO * float(np.median([q.minor for q in rest])):
        return False
    refs = [q for q in (rest[-1], b) if reliable(q)]
    square = math.cos(math.radians(SQUARE_ANGLE))
    return any(abs(float(p.axes[0] @ q.axes[0])) >= square or abs(float(p.axes[1] @ q.axes[0])) >= square for q in refs)


def landing_between(ps: PatchSet, a: Patch, b: Patch, used: set, settings: ExtractionSettings) -> int | None:
    """The biggest unchained patch between treads ``a`` and ``b`` in elevation and near both in plan."""
    best, best_area = None, 0.0
    for i, p in enumerate(ps.patches):
        if i in used or p.floor:
            continue
        if not (a.elevation + settings.min_riser <= p.elevation <= b.elevation - settings.min_riser):
            continue
        if plan_gap(a, p, settings.cell) > LANDING_REACH or plan_gap(p, b, settings.cell) > LANDING_REACH:
            continue
        if p.area > best_area:
            best, best_area = i, p.area
    return best


def _run_dir(p: Patch, nxt: np.ndarray) -> np.ndarray:
    """A tread's short axis, pointing towards ``nxt``."""
    d = p.axes[1]
    return d if float((nxt - p.centroid) @ d) >= 0 else -d


def _facing(scene: Scene, p: Patch, d: np.ndarray, ahead: bool) -> np.ndarray:
    """Mask of the riser-face points ahead of (or behind) tread ``p`` facing along ``d``."""
    xy = scene.pts[:, :2]
    vert = scene.vertical & ~scene.is_floor
    sv = (xy - p.centroid) @ d
    tv = (xy - p.centroid) @ p.axes[0]
    side = sv > 0 if ahead else sv < 0
    return (vert & (np.abs(scene.normals[:, :2] @ d) > FACING_COS) & (np.abs(tv) < FACING_ACROSS * p.major) & side
            & (np.abs(sv) < FACING_ALONG))


def virtual_landing(scene: Scene, ps: PatchSet, below: list[int], above: list[int], h_ref: float) -> int | None:
    """A landing nobody saw, between the last tread of one flight and the first
    of the next: its elevation is the level where the riser faces stop facing
    the lower flight's run and start facing the upper one's. Added to the
    patches (no points) and its index returned."""
    a, b = ps[below[-1]], ps[above[0]]
    m = int(round((b.elevation - a.elevation) / h_ref))
    if m < 2:
        return None
    da = _run_dir(ps[below[-2]], a.centroid) if len(below) >= 2 else _run_dir(a, b.centroid)
    db = _run_dir(b, ps[above[1]].centroid) if len(above) >= 2 else _run_dir(b, b.centroid + (b.centroid - a.centroid))
    z = scene.pts[:, 2]
    fa, fb = _facing(scene, a, da, True), _facing(scene, b, db, False)
    ca, cb = np.zeros(m), np.zeros(m)
    lo, hi = FACE_BAND
    for j in range(m):
        band = (z > a.elevation + (j + lo) * h_ref) & (z < a.elevation + (j + hi) * h_ref)
        ca[j], cb[j] = np.count_nonzero(fa & band), np.count_nonzero(fb & band)
    scores = [ca[:k].sum() + cb[k:].sum() for k in range(1, m)]
    return _add_virtual(ps, a, b, 1 + int(np.argmax(scores)), m, h_ref)


def _add_virtual(ps: PatchSet, a: Patch, b: Patch, k: int, m: int, h_ref: float) -> int:
    """Add a landing nobody saw ``k`` of the ``m`` risers from tread ``a`` up to tread ``b``; its index."""
    elevation = a.elevation + k * (b.elevation - a.elevation) / m
    patch = Patch(
        index=np.zeros(0, np.int64), elevation=float(elevation), sigma=float(VIRTUAL_SIGMA * h_ref),
        cells=np.zeros(0, np.int64), centroid=0.5 * (a.centroid + b.centroid), axes=np.eye(2), major=0.0, minor=0.0,
        area=0.0, floor=False,
    )
    added = ps.add(patch)
    log.info("landing not seen: placed at %.3f m (%d of %d risers below it)", elevation, k, m)
    return added


def _pitch(scene: Scene, ps: PatchSet, flight: list[int], h_ref: float) -> tuple[np.ndarray, float] | None:
    """The run direction of a flight's treads so far and its going: the median plan
    step per riser between its well-seen treads (None when no two are: a tread's
    depth is no going where the scan saw strips of treads)."""
    good = [ps[i] for i in flight if reliable(ps[i])]
    if not good:
        return None
    d = pooled_minor_axis([scene.pts[p.index, :2] for p in good])
    if d is None:
        return None
    steps = []
    for i, j in zip(flight[:-1], flight[1:], strict=True):
        p, q = ps[i], ps[j]
        m = round((q.elevation - p.elevation) / h_ref)
        if m >= 1 and reliable(p) and reliable(q):
            steps.append(abs(float((q.centroid - p.centroid) @ d)) / m)
    return (d, float(np.median(steps))) if steps else None


def landing_in_line(scene: Scene, ps: PatchSet, flight: list[int], t: int, h_ref: float) -> float | None:
    """The flight's going when a landing nobody saw lies between the flight's last tread and
    tread ``t`` straight ahead: more plan between them than the goings of the risers
    between them take, by over a going and a half. Treads missing on the
    flight's regular pitch (a gap in the data, a person) leave just those goings;
    a landing leaves its own depth besides. None when there is none (or the
    flight's pitch is not known)."""
    a, b = ps[flight[-1]], ps[t]
    m = round((b.elevation - a.elevation) / h_ref)
    if m < 2 or not reliable(b):
        return None
    pitch = _pitch(scene, ps, flight, h_ref)
    if pitch is None:
        return None
    d, g = pitch
    return g if abs(float((b.centroid - a.centroid) @ d)) > (m + LANDING_EXCESS_GOINGS) * g else None


def landing_along_run(scene: Scene, ps: PatchSet, flight: list[int], t: int, nxt: int | None, h_ref: float) -> bool:
    """Whether patch ``t``, next after the flight's treads, is a landing seen as a
    strip along the run (its sides, the rest hidden by a person or a gap): long
    along the flight's run, over twice the flight's going, where a tread is long
    across it, and the tread after it (``nxt``) square to the run again (a straight
    stair: after a turn, winders and the next flight's treads all lie along the old run)."""
    p = ps[t]
    if nxt is None or not reliable(p) or not reliable(ps[nxt]):
        return False
    pitch = _pitch(scene, ps, flight, h_ref)
    if pitch is None:
        return False
    d, g = pitch
    square = math.cos(math.radians(TURN_ANGLE))
    return (abs(float(p.axes[0] @ d)) >= square and p.major > LANDING_DEPTH_RATIO * g
            and abs(float(ps[nxt].axes[1] @ d)) >= square)


def straight_landing(scene: Scene, ps: PatchSet, a: Patch, b: Patch, h_ref: float, g: float) -> int:
    """A landing nobody saw between treads ``a`` and ``b`` of a straight run:
    below it the risers stand on the lower flight's pitch ahead of ``a``, above
    it on the upper flight's pitch behind ``b`` (going ``g``); it is placed at the
    level that puts the most riser faces where their flight's pitch says. Added to the patches."""
    m = round((b.elevation - a.elevation) / h_ref)
    d = _run_dir(a, b.centroid)
    xy, z = scene.pts[:, :2], scene.pts[:, 2]
    face = (scene.vertical & ~scene.is_floor & (np.abs(scene.normals[:, :2] @ d) > FACING_COS)
            & (np.abs((xy - a.centroid) @ a.axes[0]) < FACING_ACROSS * a.major))
    s = (xy - a.centroid) @ d
    sb = float((b.centroid - a.centroid) @ d)
    lo, hi = FACE_BAND
    below, above = np.zeros(m), np.zeros(m)
    for j in range(m):
        band = face & (z > a.elevation + (j + lo) * h_ref) & (z < a.elevation + (j + hi) * h_ref)
        # riser j+1 above a: a's front riser and those after it, or those before b
        below[j] = np.count_nonzero(band & (np.abs(s - (0.5 + j) * g) < PITCH_REACH * g))
        above[j] = np.count_nonzero(band & (np.abs(s - (sb - (m - j - 0.5) * g)) < PITCH_REACH * g))
    scores = [below[:k].sum() + above[k:].sum() for k in range(1, m)]
    return _add_virtual(ps, a, b, 1 + int(np.argmax(scores)), m, h_ref)


def split_turns(scene: Scene, ps: PatchSet, flights: list[FlightNodes], path: list[int], h_ref: float,
                settings: ExtractionSettings) -> list[FlightNodes]:
    """The flights cut again where their treads turn: at the landing seen in
    part as a deep "tread", at a patch between the two, or at a landing nobody saw."""
    used = set(path)
    out = []
    for f in flights:
        cur_start, cur = f.start, []
        for ti, t in enumerate(f.treads):
            nxt = f.treads[ti + 1] if ti + 1 < len(f.treads) else None
            if cur and landing_along_run(scene, ps, cur, t, nxt, h_ref):
                out.append(FlightNodes(cur_start, tuple(cur), t))
                cur_start, cur = t, []
                continue
            g = landing_in_line(scene, ps, cur, t, h_ref) if cur and not turns(scene, ps, cur, ps[t]) else None
            if g is not None:
                # a straight run with a landing nobody saw (in part: seen, it would have cut the chain)
                landing = landing_between(ps, ps[cur[-1]], ps[t], used, settings)
                if landing is None:
                    landing = straight_landing(scene, ps, ps[cur[-1]], ps[t], h_ref, g)
                used.add(landing)
                out.append(FlightNodes(cur_start, tuple(cur), landing))
                cur_start, cur = landing, [t]
                continue
            if cur and turns(scene, ps, cur, ps[t]):
                if landing_at_turn(ps, cur, ps[t]):
                    # the flight turns right after a "tread" deeper than its
                    # treads: that patch is the landing, seen only in part
                    # (a classifier calls the rest floor or misses it)
                    out.append(FlightNodes(cur_start, tuple(cur[:-1]), cur[-1]))
                    cur_start, cur = cur[-1], [t]
                    continue
                landing = landing_between(ps, ps[cur[-1]], ps[t], used, settings)
                if landing is None:
                    landing = virtual_landing(scene, ps, cur, list(f.treads[ti:]), h_ref)
                if landing is not None:
                    used.add(landing)
                    out.append(FlightNodes(cur_start, tuple(cur), landing))
                    cur_start, cur = landing, [t]
                    continue
            cur.append(t)
        out.append(FlightNodes(cur_start, tuple(cur), f.arrival))
    return out


def split_flights(scene: Scene, ps: PatchSet, path: list[int], settings: ExtractionSettings
                  ) -> tuple[list[FlightNodes], float]:
    """The flights of a chain and the stair's reference riser height.

    A flight must have a tread to give it a direction; one made only of a
    riser between two landings is folded into its neighbour's storey levels."""
    flights = split_at_levels(ps, path, scene.strict)
    flights = split_turns(scene, ps, flights, path, reference_riser(ps, flights, settings, scene.source), settings)
    flights = [f for f in flights if f.treads or f.start is None]
    if not flights or not any(f.treads for f in flights):
        raise ExtractionError(f"{scene.source}: no tread between the storey levels")
    return flights, reference_riser(ps, flights, settings, scene.source)
