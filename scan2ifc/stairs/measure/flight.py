"""One flight measured: its levels, run direction, risers, goings and width
(:func:`measure_flight` -> :class:`~scan2ifc.types.Flight` and the
:class:`FlightFrame` the landings and the handrail are measured in)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ...errors import ExtractionError
from ...types import Flight, Measured
from ..geometry import robust_centre, robust_extent, spread_uncertainty
from .flights import FlightNodes
from .lines import fill_linear, frame, noisy_edge, pooled_minor_axis, unit
from .nosing import measure_nosing
from .patches import LONG_RATIO, WELL_SEEN, PatchSet
from .risers import FACING_COS, RiserFaces, Run, find_riser_faces, lower_face, open_risers, settle_risers
from .scene import Scene
from .settings import ExtractionSettings
from .surfaces import edge_xy, free_above, walking_xy

log = logging.getLogger(__name__)

#: the run direction is refined from the riser faces this many times at most
DIRECTION_PASSES = 3
#: riser faces give the run when their pooled spread is this much longer across than along...
FACE_AXIS_RATIO = 20.0
#: ...they have this many points in all...
FACE_AXIS_POINTS = 40
#: ...and it turns the run by at most this (degrees)
MAX_DIRECTION_CHANGE = 15.0
#: the run has converged when it turns by less than this (radians)
CONVERGED = 1e-5
#: the going assumed before the tread edges tell it (metres), and the smallest one believed
DEFAULT_GOING, MIN_PREDICTED_GOING = 0.28, 0.05
#: a walking surface with fewer points gives way to the tread's raw points
MIN_WALKING_POINTS = 10
#: a riser face joins the width within this of its position (metres, plus three of its spreads)...
WIDTH_FACE_REACH = 0.015
#: ...and within this of the treads' side edges (metres)
WIDTH_FACE_BEYOND = 0.04
#: the start and arrival surfaces are measured this far from the first and last riser (metres)
LEVEL_REACH = (0.03, 0.5)
#: ...on the points within this of the patch's elevation (metres), inside this share of the width
LEVEL_BAND, LEVEL_ACROSS = 0.04, 0.45
#: ...when there are this many
LEVEL_MIN_POINTS = 20
#: a going this short (metres), or over twice the largest plausible one, is no flight
MIN_GOING = 0.02
#: smallest spread of a level's points (metres)
MIN_LEVEL_SPREAD = 1e-4
#: the riser height spread assumed for the first riser when no start surface is seen (metres)
DEFAULT_RISER_SPREAD, MIN_RISER_SPREAD = 0.005, 0.003
#: smallest uncertainty of a width from one tread (metres)
MIN_WIDTH_SIGMA = 0.005
#: a tread whose long edge is this far off square to the run is a wedge (degrees)
WINDER_ANGLE = 15.0
#: share of the risers with a face low down that makes a flight closed
CLOSED_FACES = 0.3


@dataclass(frozen=True)
class FlightFrame:
    """The frame a flight was measured in and what the stair's checks need of it (local frame unless said).

    run : the run direction, its left, the centre line across and the width.
    s0, s1 : positions of the first and last riser along the run.
    levels : every level bottom to top (the first and last where the flight meets its start and arrival).
    start_level, end_level : the elevations of the start and arrival surfaces (world).
    faces : riser faces seen; best_cover : the share of a whole tread the best-seen tread covers;
    observed : the share of the treads seen; closed_evidence : riser faces low down on enough risers.
    """

    run: Run
    s0: float
    s1: float
    levels: tuple[float, ...]
    start_level: Measured
    end_level: Measured
    faces: int
    best_cover: float
    observed: float
    closed_evidence: bool


@dataclass(frozen=True)
class _Levels:
    """Every level of a flight bottom to top, with the missing (occluded) treads inferred;
    the tread patch of each level below the top (None: missing, or the start)."""

    levels: tuple[float, ...]
    tread_patch: tuple[int | None, ...]


@dataclass(frozen=True)
class _Pass:
    """One pass of the riser search in the run ``run.d``."""

    run: Run
    fronts: np.ndarray
    widths: np.ndarray
    pred: np.ndarray
    faces: RiserFaces
    riser_pos: np.ndarray
    riser_sigma: np.ndarray


def _levels(ps: PatchSet, f: FlightNodes, h_ref: float, settings: ExtractionSettings, source: str) -> _Levels:
    """The flight's levels: those seen, and between them whole risers of about ``h_ref``."""
    nodes = f.nodes()
    levels_obs = [ps[i].elevation for i in nodes]
    gaps = np.diff(levels_obs)
    m = np.maximum(1, np.round(gaps / h_ref)).astype(int)
    if np.any(m > settings.max_missing + 1):
        raise ExtractionError(f"{source}: an elevation gap of {gaps.max():.3f} m is more than {settings.max_missing} missing treads")
    levels: list[float] = []
    tread_patch: list[int | None] = []  # for tread levels 1..r-1 (index 0 is the start)
    if f.start is None:
        levels.append(levels_obs[0] - h_ref)
        tread_patch.append(None)
    for j, node in enumerate(nodes[:-1]):
        levels.append(levels_obs[j])
        tread_patch.append(node if (j > 0 or f.start is None) else None)
        for k in range(1, m[j]):
            levels.append(levels_obs[j] + gaps[j] * k / m[j])
            tread_patch.append(None)
    levels.append(levels_obs[-1])
    if f.start is None:
        # the first observed level is tread 1
        tread_patch[1] = nodes[0]
    return _Levels(tuple(levels), tuple(tread_patch))


def _initial_direction(ps: PatchSet, f: FlightNodes, tread_ids: list[int], tread_pts: list, prev_dir) -> np.ndarray:
    """The run direction: the shortest axis of the treads pooled about their own
    centres (else from tread to tread, the previous flight's, towards the
    arrival), pointing up the flight."""
    d = pooled_minor_axis(tread_pts)
    cents = np.array([ps[i].centroid for i in tread_ids])
    if d is None:
        if len(cents) >= 2:
            d = unit(cents[-1] - cents[0])
        elif prev_dir is not None:
            d = prev_dir
        else:
            d = unit(ps[f.arrival].centroid - cents[0])
    if len(cents) >= 2:
        sign = np.dot(cents[-1] - cents[0], d)
    elif ps.kind(ps[f.arrival]) != "floor":
        sign = np.dot(ps[f.arrival].centroid - cents[0], d)
    else:
        sign = np.dot(cents[0] - ps[f.start].centroid, d) if f.start is not None else 1.0
    return d if sign >= 0 else -d


def _tread_edges(tread_patch, raw_tread: dict, walk_tread: dict, d: np.ndarray, n: np.ndarray):
    """Per tread level (1..r-1): the front and back edges along the run and the width
    across it (NaN where the tread is missing)."""
    fronts, backs, lefts, rights = [], [], [], []
    for tp in tread_patch[1:]:
        if tp is None:
            fronts.append(np.nan), backs.append(np.nan), lefts.append(np.nan), rights.append(np.nan)
            continue
        a, b = robust_extent(raw_tread[tp] @ d)
        left, right = robust_extent(walk_tread[tp] @ n)
        fronts.append(a), backs.append(b), lefts.append(left), rights.append(right)
    return np.array(fronts), np.array(backs), np.array(rights) - np.array(lefts)


def _pooled_width(sides: list[np.ndarray], noise: float, faces: list[np.ndarray] = (),
                  noise_sigma: float = 0.0) -> tuple[float, float, float]:
    """Width, centre line and width uncertainty from the points across the run of
    every surface of the flight, pooled: the outermost of thousands of points
    are far steadier than of hundreds (railings and balusters shade the outer
    centimetres of the treads, so quantile edges that assume even cover would
    cut it off), less the reach of the scan's ``noise`` beyond the edge
    (:func:`~.lines.noisy_edge`; the riser faces' points ``faces`` witness it;
    ``noise_sigma``: the uncertainty of ``noise``)."""
    pooled_t = np.concatenate(list(sides) + list(faces))
    face_t = np.concatenate(faces) if len(faces) else None
    t_hi, s_hi = noisy_edge(pooled_t, noise, face_t, noise_sigma)
    t_lo, s_lo = noisy_edge(-pooled_t, noise, None if face_t is None else -face_t, noise_sigma)
    t_lo = -t_lo
    width_v, t_mid = t_hi - t_lo, 0.5 * (t_lo + t_hi)
    return width_v, t_mid, float(np.hypot(s_lo, s_hi))


def _tread_noise(ps: PatchSet, tread_ids: list[int]) -> float:
    """The scan's noise on the treads (their planes' spread), a stand-in where no riser face was seen."""
    return float(np.median([ps[i].sigma for i in tread_ids])) if tread_ids else 0.0


def _face_noise(faces: RiserFaces, fallback: float) -> float:
    """The scan's noise across a vertical face: the spread of the riser faces'
    points about their planes (range noise at the grazing angles the sides of
    the treads are seen at, and the registration between stations, both show
    there); ``fallback`` where no face was seen."""
    seen = faces.support > 0
    if not seen.any():
        return fallback
    return float(np.median(faces.sigma[seen] * np.sqrt(faces.support[seen])))


def _predicted_risers(fronts: np.ndarray, backs: np.ndarray, risers: int) -> tuple[np.ndarray, float]:
    """Riser positions from the tread edges, and the going they give: riser i stands
    under the front edge (nosing) of tread i + 1; a tread's back edge, often
    hidden under the next nosing, only where there is no front edge."""
    pred = np.full(risers, np.nan)
    for i in range(risers):
        if i + 1 <= risers - 1 and np.isfinite(fronts[i]):
            pred[i] = fronts[i]
        elif i >= 1 and np.isfinite(backs[i - 1]):
            pred[i] = backs[i - 1]
    pred = fill_linear(pred)
    g_pred = float(np.nanmedian(np.diff(pred))) if risers >= 2 else DEFAULT_GOING
    g_pred = g_pred if np.isfinite(g_pred) and g_pred > MIN_PREDICTED_GOING else DEFAULT_GOING
    return pred, g_pred


def _riser_pass(scene: Scene, ps: PatchSet, settings: ExtractionSettings, f: FlightNodes, lv: _Levels,
                tread_ids: list[int], raw_tread: dict, walk_tread: dict, d: np.ndarray) -> _Pass:
    """Tread edges, width, predicted risers, riser faces and settled risers in the run ``d``."""
    d, n = frame(d)
    fronts, backs, widths = _tread_edges(lv.tread_patch, raw_tread, walk_tread, d, n)
    width_v, t_mid, _ = _pooled_width([walk_tread[i] @ n for i in tread_ids], _tread_noise(ps, tread_ids))
    log.debug("width %.3f from the treads (per tread %s)", width_v, np.round(widths[np.isfinite(widths)], 3).tolist())
    pred, g_pred = _predicted_risers(fronts, backs, len(lv.levels) - 1)
    run = Run(d, n, t_mid, width_v)
    faces = find_riser_faces(scene, run, lv.levels, pred, g_pred, settings.riser_min_points)
    pos, sigma = settle_risers(scene, ps, faces, pred=pred, fronts=fronts, tread_patch=lv.tread_patch,
                               arrival=f.arrival, run=run, g=g_pred)
    return _Pass(run, fronts, widths, pred, faces, pos, sigma)


def _face_direction(groups, d: np.ndarray) -> np.ndarray | None:
    """The run as the riser faces give it (their normal, pooled), or None when they
    are too few, too round, or turn it too far from ``d``."""
    groups = list(groups)
    if sum(len(g) for g in groups) < FACE_AXIS_POINTS or len(groups) < 2:
        return None
    d_new = pooled_minor_axis(groups, min_ratio=FACE_AXIS_RATIO)
    if d_new is None:
        return None
    d_new = d_new if d_new @ d >= 0 else -d_new
    if np.degrees(np.arccos(np.clip(d_new @ d, -1, 1))) > MAX_DIRECTION_CHANGE:
        return None
    return d_new


def _final_width(scene: Scene, p: _Pass, d: np.ndarray, levels, tread_ids, walk_tread,
                 noise: float) -> tuple[float, float, float]:
    """The width once more in the final frame, from the treads and the riser
    faces together: balusters and walls shade the ends of the treads from
    a scanner, while it sees the risers across their whole width."""
    d, n = frame(d)
    pts = scene.pts
    xy = pts[:, :2]
    sv, tv, zv = xy @ d, xy @ n, pts[:, 2]
    facing = scene.vertical & (np.abs(scene.normals[:, :2] @ d) > FACING_COS) & ~scene.is_floor
    side = [walk_tread[i] @ n for i in tread_ids]
    faces = []
    support, pos, sigma = p.faces.support, p.riser_pos, p.riser_sigma
    # (not the first and top risers: there the face may run on into a
    # landing's edge, wider than the flight)
    for i in np.flatnonzero(support[1:-1] > 0) + 1:
        lo, hi = levels[i], levels[i + 1]
        sel = np.flatnonzero(
            facing & lower_face(zv, lo, hi)
            & (np.abs(sv - pos[i]) < WIDTH_FACE_REACH + 3 * sigma[i] * math.sqrt(max(support[i], 1)))
            & (np.abs(tv - p.run.t_mid) < 0.5 * p.run.width + WIDTH_FACE_BEYOND)
        )
        if len(sel):
            # (a wall a classifier called stair, seen beside the riser, runs on up
            # past the tread above; the riser stops under it)
            rxy = scene.raw_xy(sel)
            faces.append(rxy[free_above(scene, rxy, hi, d)] @ n)
    # (the treads' own noise, where it differs, says how well the faces' tells it)
    face_noise = _face_noise(p.faces, noise)
    return _pooled_width(side, face_noise, faces, abs(face_noise - noise))


def local_level(scene: Scene, ps: PatchSet, node: int | None, run: Run, s_lo: float, s_hi: float,
                horizontal_angle: float) -> Measured | None:
    """Elevation of a start/arrival surface right at the flight (inside its
    width, within ``[s_lo, s_hi]`` along the run): a floor's elevation at
    its centroid metres away is not the floor the first riser stands on."""
    if node is None:
        return None
    p = ps[node]
    pts = scene.pts
    xy = pts[:, :2]
    sv, tv = xy @ run.d, xy @ run.n
    horiz = np.abs(scene.normals[:, 2]) >= math.cos(horizontal_angle)
    m = (horiz & (np.abs(pts[:, 2] - p.elevation) < LEVEL_BAND) & (np.abs(tv - run.t_mid) < LEVEL_ACROSS * run.width)
         & (sv > s_lo) & (sv < s_hi))
    if m.sum() < LEVEL_MIN_POINTS:
        return Measured(p.elevation, p.sigma / math.sqrt(max(p.support, 1)), p.support, p.sigma)
    c, sig, sup = robust_centre(pts[m, 2])
    return Measured(c, max(sig, MIN_LEVEL_SPREAD) / math.sqrt(sup), sup, sig)


def _is_winder(ps: PatchSet, tread_ids: list[int], d: np.ndarray) -> bool:
    """Winders: treads whose long edges are not square to the run (wedges
    turning the flight); at least two clearly oriented treads must say so."""
    skew = 0
    for i in tread_ids:
        p = ps[i]
        if p.support < WELL_SEEN or p.major < LONG_RATIO * p.minor:
            continue
        if abs(float(p.axes[0] @ d)) > math.sin(math.radians(WINDER_ANGLE)):
            skew += 1
    return skew >= 2


def _world(m: Measured, dz: float) -> Measured:
    return Measured(m.value + dz, m.uncertainty, m.support, m.residual)


def _run_direction_and_risers(scene, ps, settings, f, lv, tread_ids, prev_dir) -> tuple[np.ndarray, _Pass, dict]:
    """The run direction, refined from the riser faces, and the last riser pass;
    with the treads' walking surfaces."""
    tread_pts = [scene.pts[ps[i].index, :2] for i in tread_ids]
    d = _initial_direction(ps, f, tread_ids, tread_pts, prev_dir)
    raw_tread = {i: edge_xy(scene, ps[i]) for i in tread_ids}
    # the side edges from the treads' walking surfaces (free above: no wall,
    # stringer or baluster at the tread's level), whatever the points' labels
    walk_tread = {i: walking_xy(scene, ps[i], d=d) for i in tread_ids}
    walk_tread = {i: w if len(w) >= MIN_WALKING_POINTS else raw_tread[i] for i, w in walk_tread.items()}
    for _ in range(DIRECTION_PASSES):
        p = _riser_pass(scene, ps, settings, f, lv, tread_ids, raw_tread, walk_tread, d)
        d_new = _face_direction(p.faces.groups, p.run.d)
        if d_new is None:
            break
        converged = np.arccos(np.clip(d_new @ d, -1, 1)) < CONVERGED
        d = d_new
        if converged:
            break
    return d, p, walk_tread


def _heights_and_goings(levels: list, riser_pos: np.ndarray, nodes: list[int], ps: PatchSet, p: _Pass,
                        settings: ExtractionSettings, source: str) -> tuple[Measured, Measured]:
    """The flight's riser height and going, with their uncertainties."""
    heights = np.diff(levels)
    goings = np.diff(riser_pos)
    risers = len(heights)
    if risers >= 2 and (np.any(goings <= MIN_GOING) or np.any(goings > 2 * settings.max_going)):
        raise ExtractionError(f"{source}: goings {np.round(goings, 3).tolist()} m are not a flight")
    level_sigma = [ps[i].sigma / math.sqrt(max(ps[i].support, 1)) for i in nodes]
    h_unc = spread_uncertainty(heights, floor=float(np.sqrt(2) * np.mean(level_sigma)))
    riser_height = Measured(float(np.mean(heights)), h_unc, int(risers), float(np.std(heights)))
    if not len(goings):
        return riser_height, Measured(float("nan"), float("nan"), 0, 0.0)
    going = Measured(
        float(np.mean(goings)),
        spread_uncertainty(goings, floor=float(np.sqrt(2) * np.mean(p.riser_sigma))),
        int(len(goings)),
        float(np.std(goings)),
    )
    return riser_height, going


def _width(width_v: float, width_sigma: float, widths: np.ndarray, spacing: float) -> Measured:
    """The width: the pooled edges, their uncertainty (:func:`_pooled_width`) with
    the points' ``spacing`` (a grid's cell: an edge lies anywhere within one);
    the spread of the treads' own widths (partly seen treads are narrower) as its residual."""
    w_ok = widths[np.isfinite(widths)]
    sigma = width_sigma if np.isfinite(width_sigma) else MIN_WIDTH_SIGMA
    return Measured(
        width_v,
        float(np.hypot(sigma, spacing / math.sqrt(12.0))),
        int(len(w_ok)),
        float(np.std(w_ok)) if len(w_ok) >= 2 else 0.0,
    )


def _spacing(ps: PatchSet, tread_ids: list[int], walk_tread: dict) -> float:
    """The typical spacing of the treads' points (metres): the root of the area per point."""
    per = [math.sqrt(ps[i].area / len(walk_tread[i])) for i in tread_ids if len(walk_tread[i])]
    return float(np.median(per)) if per else 0.0


def _end_levels(scene, ps, f, run: Run, levels: list, riser_pos, settings) -> tuple[Measured, Measured]:
    """The start and arrival surfaces measured where the flight meets them; ``levels``'
    first and last set to them (the first stays one riser below tread 1 when no start was seen)."""
    near, far = LEVEL_REACH
    start_level = local_level(scene, ps, f.start, run, riser_pos[0] - far, riser_pos[0] - near, settings.horizontal_angle)
    end_level = local_level(scene, ps, f.arrival, run, riser_pos[-1] + near, riser_pos[-1] + far, settings.horizontal_angle)
    if start_level is not None:
        levels[0] = start_level.value
    else:
        h_spread = float(np.std(np.diff(levels[1:]))) if len(levels) > 2 else DEFAULT_RISER_SPREAD
        start_level = Measured(levels[0], max(h_spread, MIN_RISER_SPREAD), 0, 0.0)
    levels[-1] = end_level.value
    return start_level, end_level


def measure_flight(scene: Scene, ps: PatchSet, f: FlightNodes, settings: ExtractionSettings, *, h_ref: float,
                   prev_dir: np.ndarray | None) -> tuple[Flight, FlightFrame]:
    """One flight measured (world coordinates) and the frame it was measured in.

    ``h_ref`` is the stair's riser height (missing treads are whole risers of
    it); ``prev_dir`` the run of the flight below (for a flight of one tread)."""
    lv = _levels(ps, f, h_ref, settings, scene.source)
    risers = len(lv.levels) - 1
    tread_ids = [tp for tp in lv.tread_patch[1:] if tp is not None]
    d, p, walk_tread = _run_direction_and_risers(scene, ps, settings, f, lv, tread_ids, prev_dir)
    levels = list(lv.levels)
    width_v, t_mid, width_sigma = _final_width(scene, p, d, levels, tread_ids, walk_tread, _tread_noise(ps, tread_ids))
    d, n = frame(d)
    run = Run(d, n, t_mid, width_v)
    riser_pos = p.riser_pos
    log.debug("riser positions %s (predicted %s, support %s)", np.round(riser_pos, 3).tolist(),
              np.round(p.pred, 3).tolist(), p.faces.support.tolist())
    start_level, end_level = _end_levels(scene, ps, f, run, levels, riser_pos, settings)
    riser_height, going = _heights_and_goings(levels, riser_pos, f.nodes(), ps, p, settings, scene.source)
    start_xy = riser_pos[0] * d + t_mid * n
    end_xy = riser_pos[-1] * d + t_mid * n
    o = scene.origin
    heights, goings = np.diff(levels), np.diff(riser_pos)
    lower_found, upper_found = p.faces.lower_found, p.faces.upper_found
    flight = Flight(
        risers=int(risers),
        treads=int(risers - 1),
        riser_heights=tuple(float(h) for h in heights),
        goings=tuple(float(g) for g in goings),
        riser_height=riser_height,
        going=going,
        width=_width(width_v, width_sigma, p.widths, _spacing(ps, tread_ids, walk_tread)),
        direction=(float(d[0]), float(d[1])),
        start=(float(start_xy[0] + o[0]), float(start_xy[1] + o[1]), float(levels[0] + o[2])),
        end=(float(end_xy[0] + o[0]), float(end_xy[1] + o[1]), float(levels[-1] + o[2])),
        winder=_is_winder(ps, tread_ids, d),
        open_risers=open_risers(ps, tread_ids, lower_found, upper_found, risers, f.start),
        nosing=measure_nosing(p.faces, p.fronts, lv.tread_patch, ps),
    )
    # the share of a whole tread (width by going) that the best-seen tread covers
    tread_area = width_v * float(np.mean(goings)) if len(goings) else float("nan")
    best_cover = max((ps[i].area for i in tread_ids), default=0.0) / tread_area if tread_area > 0 else 0.0
    return flight, FlightFrame(
        run=run, s0=riser_pos[0], s1=riser_pos[-1], levels=tuple(levels),
        start_level=_world(start_level, o[2]), end_level=_world(end_level, o[2]),
        faces=lower_found + upper_found, best_cover=float(best_cover),
        observed=len(tread_ids) / max(risers - 1, 1), closed_evidence=lower_found > CLOSED_FACES * risers,
    )
