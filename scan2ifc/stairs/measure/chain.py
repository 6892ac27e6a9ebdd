"""The chain of treads: the longest path up through the patches, kept to
whole risers, closed at its ends by the storey levels only riser faces show.

A chain is a list of indices into a :class:`~.patches.PatchSet`, bottom to top.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import Patch, PlanGaps, plan_overlap
from .patches import WELL_SEEN, PatchSet, bbox, bbox_gap, reliable
from .scene import Scene
from .settings import ExtractionSettings

log = logging.getLogger(__name__)

#: a node weighs its area against this share of the 3rd-quartile tread area
REF_AREA_SHARE = 0.5
#: ...the tread area of this quantile
REF_AREA_QUANTILE = 0.75
#: each riser skipped over a missing tread costs this much of a node's weight
SKIP_COST = 0.05
#: a step's misfit to whole risers beyond this share of a riser is free (a floor finish)...
RISER_MISFIT_FREE = 0.15
#: ...and beyond it costs this many node weights per riser of misfit
RISER_MISFIT_COST = 2.0
#: two patches closer in elevation than this share of a riser: one sits between steps
BETWEEN_STEPS = 0.6
#: an end face is looked for this many risers beyond the chain's end
END_FACE_REACH_RISERS = 1.3
#: an end face stands within this of the patch's edge in plan (metres)
END_FACE_REACH = 0.08
#: the face's own points lie within this of its vertical points in plan (metres)
END_FACE_ON = 0.012
#: a first or last riser differs from the others by a floor finish at most: this share of a riser
END_RISER_TOLERANCE = 0.25
#: how far past an end face a wall or post beside it would go on (metres)
END_FACE_BEYOND = (0.02, 0.25)
#: an end face's points lie at least this far beyond the patch's elevation (metres)...
END_CLEARANCE = 0.01
#: ...its own points within this beyond its vertical ones' elevation band (metres)
END_FACE_MARGIN = 0.03
#: the end of the face: these quantiles of its points' elevations (below, above)
END_QUANTILES = (0.01, 0.99)
#: a wall or post beside the end has this share of the face's points beyond it
END_GOES_ON = 0.3
#: the face's edge: its points within this of its end (metres)
END_EDGE = 0.02
#: an end face's elevation is known to this at best (metres)
MIN_END_SIGMA = 0.003
#: the patches of a chain's points are padded by this, below them more (metres)
CHAIN_PAD, CHAIN_PAD_BELOW = 0.05, 0.3
#: two treads in line: long axes parallel within this (degrees)...
IN_LINE_ANGLE = 10.0
#: ...the upper one's centre within this share of the shorter tread's length of the lower one's line...
IN_LINE_ACROSS = 0.25
#: ...and at most this far from it along the run (metres: a landing of a straight stair and the treads next to it)
IN_LINE_REACH = 3.0


def in_line(a: Patch, b: Patch) -> bool:
    """Whether tread ``b`` lies on tread ``a``'s line up the run, however far
    along it: parallel, well seen, centred on the same line. Between them the
    scan may have missed a landing of a straight stair (a person stood on it,
    a gap in the data), which leaves more plan between two treads than the
    adjacency allows for the risers skipped; what the gap holds (treads on the
    pitch or a landing) is told when the chain is cut into flights."""
    if a.floor or b.floor or not (reliable(a) and reliable(b)):
        return False
    if abs(float(a.axes[0] @ b.axes[0])) < math.cos(math.radians(IN_LINE_ANGLE)):
        return False
    off = b.centroid - a.centroid
    return (abs(float(off @ a.axes[0])) <= IN_LINE_ACROSS * min(a.major, b.major)
            and abs(float(off @ a.axes[1])) <= IN_LINE_REACH)


def typical_riser(gaps, settings: ExtractionSettings) -> float | None:
    """Median of the elevation steps that are riser-sized (None if none is)."""
    gaps = np.asarray(gaps, float)
    plausible = gaps[(gaps >= settings.min_riser) & (gaps <= settings.max_riser)]
    return float(np.median(plausible)) if len(plausible) else None


def _weights(ps: PatchSet, active: list[int]) -> dict[int, float]:
    """Each node's weight: its area against a well-seen tread's (clutter and stray
    strips weigh little, so the chain prefers real treads to more nodes)."""
    tread_areas = [ps[i].area for i in active if ps.kind(ps[i]) == "tread" and ps[i].support >= WELL_SEEN]
    ref_area = REF_AREA_SHARE * float(np.quantile(tread_areas, REF_AREA_QUANTILE)) if tread_areas else 1.0
    # (a floor-labelled scrap weighs by its area too: at full weight it would
    # pull the chain off the tread it lies on)
    return {i: (1.0 if ps.kind(ps[i]) != "tread" and not ps.small_floor(ps[i]) else min(1.0, ps[i].area / ref_area))
            for i in active}


def longest_chain(ps: PatchSet, settings: ExtractionSettings, active: list[int], riser: float | None = None) -> list[int]:
    """Longest path (by node weight) through the patches ``active``, upward in elevation.

    With ``riser`` (the typical riser of a first chain), a step that is no
    whole number of risers costs in proportion to its misfit beyond 15 %:
    a stray plane next to a step (a ceiling under the arrival slab, a
    stringer top) otherwise weighs as much as the tread it competes with.
    The 15 % leave first and last risers that differ by a floor finish free.
    """
    s = settings
    P = ps.patches
    weight = _weights(ps, active)
    max_dz = s.max_riser * (s.max_missing + 1)
    order = sorted(active, key=lambda i: P[i].elevation)
    best = {i: weight[i] for i in order}
    prev: dict[int, int | None] = {i: None for i in order}
    boxes = {i: bbox(P[i], s.cell) for i in order}
    gap = PlanGaps(s.cell)
    for bi, b in enumerate(order):
        zb = P[b].elevation
        for a in order[:bi]:
            dz = zb - P[a].elevation
            if dz < s.min_riser or dz > max_dz:
                continue
            if P[a].floor and P[b].floor:
                continue
            gap_max = s.adjacency + s.skip_slope * max(0.0, dz - s.min_riser)
            near = bbox_gap(boxes[a], boxes[b]) <= gap_max and gap(P[a], P[b]) <= gap_max
            if not near and not (dz >= 2 * s.min_riser and in_line(P[a], P[b])):
                continue
            # (a floor may run on under an open stair)
            if not P[a].floor and (plan_overlap(P[b], P[a]) > s.max_overlap or plan_overlap(P[a], P[b]) > s.max_overlap):
                continue
            # prefer real steps to skips over missing treads
            score = best[a] + weight[b] - SKIP_COST * max(0, round(dz / s.max_riser))
            if riser:
                k = max(1.0, round(dz / riser))
                score -= RISER_MISFIT_COST * max(0.0, abs(dz / riser - k) - RISER_MISFIT_FREE)
            if score > best[b]:
                best[b], prev[b] = score, a
    if not order:
        return []
    end = max(order, key=lambda i: best[i])
    path = [end]
    while prev[path[-1]] is not None:
        path.append(prev[path[-1]])
    return path[::-1]


def regular(ps: PatchSet, path: list[int], settings: ExtractionSettings) -> list[int]:
    """Drop the patches that sit between steps: a stair rises by
    whole risers, so a patch closer than 0.6 riser to its neighbour (a
    stringer top, a soffit, a shelf, a scrap of ceiling taken for floor) is
    the one of the two that fits the grid of whole risers worse."""
    P = ps.patches
    path = list(path)
    for _ in range(len(path)):
        z = np.array([P[i].elevation for i in path])
        gaps = np.diff(z)
        h = typical_riser(gaps, settings)
        if h is None:
            return path
        close = np.flatnonzero(gaps < BETWEEN_STEPS * h)
        if len(close) == 0:
            return path
        j = int(close[0])
        # (a landing or a floor too: a plane off the grid of whole risers is
        # no landing, whatever its size or label; a ceiling seen from below
        # is as big as one)
        cands = [k for k in (j, j + 1) if 0 < k < len(path) - 1]
        if not cands:
            return path
        # judged against the patches near the pair, not the chain's foot
        # (over a dozen risers a millimetre's error in h adds up to a good
        # part of the gap between the two), by the median over them: one
        # of those may sit between steps too
        refs = [z[r] for r in range(max(0, j - 3), min(len(z), j + 5)) if r not in (j, j + 1)] or [z[0]]

        def misfit(k, z=z, h=h, refs=refs):
            r = np.array([(z[k] - zr) / h for zr in refs])
            return (float(np.median(np.abs(r - np.round(r)))), -P[path[k]].support)

        drop = max(cands, key=misfit)
        log.debug("patch at %.3f m sits between steps: dropped", z[drop])
        del path[drop]
    return path


def _end_face_points(scene: Scene, p: Patch, below: bool, h_ref: float, settings: ExtractionSettings):
    """The vertical points at the patch's edge one riser beyond it and the face's
    own points' elevations, or None when too few; with the patch's plan tree."""
    z = scene.pts[:, 2]
    vert = scene.vertical & ~scene.is_floor
    reach = END_FACE_REACH_RISERS * h_ref
    lo, hi = (p.elevation - reach, p.elevation - END_CLEARANCE) if below else (p.elevation + END_CLEARANCE, p.elevation + reach)
    cand = np.flatnonzero(vert & (z > lo) & (z < hi))
    if len(cand) < settings.riser_min_points or p.support == 0:
        log.debug("end face %s %.3f: %d candidates", below, p.elevation, len(cand))
        return None
    tree = cKDTree(scene.pts[p.index, :2])
    # the face stands at the patch's edge
    dist, _ = tree.query(scene.pts[cand, :2], distance_upper_bound=END_FACE_REACH)
    face = cand[np.isfinite(dist)]
    if len(face) < settings.riser_min_points:
        return None
    # the face's own points whatever their normals: normals lean off the
    # vertical in the last centimetres before an edge, positions do not
    on = np.flatnonzero(~scene.is_floor & (z > lo - END_FACE_MARGIN) & (z < hi + END_FACE_MARGIN))
    d_on, _ = cKDTree(scene.pts[face, :2]).query(scene.pts[on, :2], distance_upper_bound=END_FACE_ON)
    ez = z[on[np.isfinite(d_on)]]
    ez = ez[(ez < p.elevation - END_CLEARANCE) if below else (ez > p.elevation + END_CLEARANCE)]
    return face, ez, tree


def end_face(scene: Scene, p: Patch, below: bool, h_ref: float, settings: ExtractionSettings):
    """The storey level beyond an end of the chain that no surface showed,
    from the riser face there: a cloud cropped to the stair (or a classifier
    that took the lowest and highest treads for floor) leaves the first
    riser's face standing on a floor that is not in the cloud, and the last
    one rising to it. The face runs from the patch's edge down (or up) one
    riser and stops; a wall or post would go on. Returns (elevation,
    uncertainty, plan centre) or None."""
    s = settings
    found = _end_face_points(scene, p, below, h_ref, settings)
    if found is None:
        return None
    face, ez, tree = found
    z = scene.pts[:, 2]
    vert = scene.vertical & ~scene.is_floor
    end = float(np.quantile(ez, END_QUANTILES[0] if below else END_QUANTILES[1]))
    rise = abs(end - p.elevation)
    # one riser of this stair (a first or last riser differs from the rest by a
    # floor finish at most: a few centimetres)
    if not (s.min_riser <= rise <= s.max_riser) or abs(rise - h_ref) > END_RISER_TOLERANCE * h_ref:
        log.debug("end face %s %.3f: rise %.3f", below, p.elevation, rise)
        return None
    # a face covers its height, not a few centimetres of it (a stringer's edge, a nosing)
    occupied = np.histogram(ez, bins=5, range=(min(end, p.elevation), max(end, p.elevation)))[0] > 0
    if occupied.sum() < 4:
        log.debug("end face %s %.3f: covers %d/5", below, p.elevation, occupied.sum())
        return None
    # and it stops: a wall or a post beside the end goes on beyond it
    near, far = END_FACE_BEYOND
    blo, bhi = (end - far, end - near) if below else (end + near, end + far)
    cand2 = np.flatnonzero(vert & (z > blo) & (z < bhi))
    if len(cand2):
        d2, _ = tree.query(scene.pts[cand2, :2], distance_upper_bound=END_FACE_REACH)
        if np.isfinite(d2).sum() > END_GOES_ON * len(face):
            log.debug("end face %s %.3f: goes on", below, p.elevation)
            return None
    edge = ez[(ez < end + END_EDGE) if below else (ez > end - END_EDGE)]
    unc = max(float(np.std(edge)) / math.sqrt(max(len(edge), 1)), MIN_END_SIGMA)
    return end, unc, scene.pts[face, :2].mean(axis=0)


def close_ends(scene: Scene, ps: PatchSet, path: list[int], settings: ExtractionSettings) -> list[int]:
    """Add the storey levels beyond the chain's ends that only riser faces show (see :func:`end_face`)."""
    P = ps.patches
    # only among labelled stair points: in a whole unlabelled frame the vertical
    # points beyond a chain's end are walls and clutter as often as a riser
    if len(path) < 3 or scene.strict:
        return path
    z = np.array([P[i].elevation for i in path])
    h = typical_riser(np.diff(z), settings)
    if h is None:
        return path
    path = list(path)

    def small(p):
        # a tread, or a floor-labelled patch no deeper than one (a big floor is a floor)
        return ps.kind(p) == "tread" or (p.floor and p.minor < settings.landing_min_depth)

    for below in (True, False):
        p = P[path[0] if below else path[-1]]
        if not small(p):
            continue
        found = end_face(scene, p, below, h, settings)
        if found is None:
            continue
        elevation, unc, centre = found
        virtual = Patch(
            index=np.zeros(0, np.int64), elevation=float(elevation), sigma=float(unc), cells=np.zeros(0, np.int64),
            centroid=np.asarray(centre, float), axes=np.eye(2), major=0.0, minor=0.0, area=0.0, floor=True,
        )
        if p.floor:
            ps.demote(p)
        added = ps.add(virtual)
        log.info("storey level not seen %s the stair: %.3f m from the riser face", "below" if below else "above", elevation)
        if below:
            path.insert(0, added)
        else:
            path.append(added)
    return path


#: the run's last treads are those parallel to its end tread within this (degrees)
WALK_PARALLEL = 10.0
#: a riser face walked to is looked for within this share of a going of where the pitch puts it...
WALK_REACH = 0.45
#: ...within this share of the tread's length of its centre line
WALK_ACROSS = 0.42
#: a face goes on past its level (a wall, a door) with points within this share of a going of it
WALK_ON = 0.2
#: riser faces standing on from the chain's end: at least this many before they count
WALK_MIN_FACES = 2
#: the part of a riser's height a face is looked for in: this share of it off either level
FACE_MARGIN_SHARE = 0.2
#: a chain's end level placed from riser faces is known to this share of a riser
VIRTUAL_SIGMA = 0.25
#: riser faces point along the run within this cosine
FACING_COS = 0.8


def _run_end(ps: PatchSet, path: list[int], top: bool, h: float) -> tuple[Patch, Patch, np.ndarray, float] | None:
    """The tread at one end of the chain, the well-seen tread nearest it that
    gives the flight's line there, the run direction away from the chain and the
    going: the plan step per riser between the parallel well-seen treads next to
    the end (None unless the end is a tread and that pitch is known)."""
    order = path[::-1] if top else path
    end = ps[order[0]]
    if ps.kind(end) != "tread":
        return None
    cos = math.cos(math.radians(WALK_PARALLEL))
    run: list[Patch] = []
    for i in order:
        p = ps[i]
        if ps.kind(p) != "tread":
            break
        if not reliable(p):
            # (the end tread may be a strip seen edge-on: its line is the flight's)
            if run:
                break
            continue
        if run and abs(float(p.axes[0] @ run[0].axes[0])) < cos:
            break
        run.append(p)
    if len(run) < 2:
        return None
    ref = run[0]
    d = ref.axes[1] if float((ref.centroid - run[1].centroid) @ ref.axes[1]) >= 0 else -ref.axes[1]
    steps = [abs(float((a.centroid - b.centroid) @ d)) / max(1, round(abs(a.elevation - b.elevation) / h))
             for a, b in zip(run[:-1], run[1:], strict=True)]
    # the line across: the widest tread's (the end ones may be seen in part)
    return end, max(run, key=lambda p: p.major), d, float(np.median(steps))


def walk_faces(scene: Scene, ps: PatchSet, path: list[int], settings: ExtractionSettings) -> list[int]:
    """The chain carried on past an end tread along the riser faces that stand on
    beyond it on the flight's pitch: seen from its foot, a flight shows its riser
    faces far higher up than its treads (seen edge-on), and seen from above the
    reverse. Face after face, one going further along the run and one riser
    further in elevation, each looked for where the one before puts it; the
    level the last face reaches is the flight's end, a patch nobody saw (the
    treads between are missing treads on the pitch). A wall or a post stands
    at one place and so gives one face at most."""
    if len(path) < 3 or scene.strict:
        return path
    h = typical_riser(np.diff([ps[i].elevation for i in path]), settings)
    if h is None:
        return path
    xy, z = scene.pts[:, :2], scene.pts[:, 2]
    path = list(path)
    for top in (True, False):
        found = _run_end(ps, path, top, h)
        if found is None:
            continue
        end, ref, d, g = found
        facing = (scene.vertical & ~scene.is_floor & (np.abs(scene.normals[:, :2] @ d) > FACING_COS)
                  & (np.abs((xy - ref.centroid) @ ref.axes[0]) < WALK_ACROSS * ref.major))
        sv = (xy - ref.centroid) @ d
        sign = 1.0 if top else -1.0
        # the first face stands at the end tread's edge, the end's centre on the pitch
        at = float((end.centroid - ref.centroid) @ d) + 0.5 * g
        faces = _walk(z, facing, sv, end.elevation, sign, at, h, g, settings)
        if faces < WALK_MIN_FACES:
            continue
        at = 0.5 * g + float((end.centroid - ref.centroid) @ d) + (faces - 0.5) * g
        level = Patch(
            index=np.zeros(0, np.int64), elevation=float(end.elevation + sign * faces * h), sigma=float(VIRTUAL_SIGMA * h),
            cells=np.zeros(0, np.int64), centroid=ref.centroid + d * (at - g), axes=np.eye(2), major=0.0, minor=0.0,
            area=0.0, floor=not top,
        )
        added = ps.add(level)
        log.info("%d riser faces on %s the chain's end: the flight %s at %.3f m", faces, "above" if top else "below",
                 "arrives" if top else "starts", level.elevation)
        if top:
            path.append(added)
        else:
            path.insert(0, added)
    return path


def _walk(z, facing, sv, z0, sign, at, h, g, settings: ExtractionSettings) -> int:
    """How many risers the faces beyond a chain's end climb: face after face on
    the pitch, each looked for where the one before puts it; a run of missing
    faces (a gap in the data, a person) is bridged by the pitch when at least
    two faces in a row stand on beyond it, at most ``max_missing`` of them."""
    found: list[int] = []
    missed = 0
    for j in range(2 * (settings.max_missing + 1)):
        lo, hi = sorted((z0 + sign * j * h, z0 + sign * (j + 1) * h))
        sel = facing & (np.abs(sv - at) < WALK_REACH * g) & lower_face_band(z, lo, hi)
        # (on the pitch the window is narrow: a far face needs fewer points)
        need = settings.riser_min_points if len(found) < WALK_MIN_FACES else settings.riser_min_points // 2
        # a riser's face stops at its level; a wall or a door at that place goes on past it
        lo2, hi2 = sorted((z0 + sign * (j + 1) * h, z0 + sign * (j + 2) * h))
        on = float(np.median(sv[sel])) if sel.any() else at
        goes_on = np.count_nonzero(facing & (np.abs(sv - on) < WALK_ON * g) & lower_face_band(z, lo2, hi2))
        if np.count_nonzero(sel) >= need and goes_on <= END_GOES_ON * np.count_nonzero(sel):
            found.append(j)
            missed = 0
            at = on + g
            continue
        missed += 1
        at += g
        if missed > settings.max_missing or (not found and missed > 0):
            break
    # the faces count up to the last one that began a run of two (a lone face past a gap is no step)
    while len(found) >= 2 and found[-1] - found[-2] > 1:
        found.pop()
    if len(found) == 1 or (found and found[0] != 0):
        return 0
    return found[-1] + 1 if found else 0


def lower_face_band(z: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Points of a riser face between levels ``lo`` and ``hi``, away from its edges (a nosing, a floor's rim)."""
    h = hi - lo
    return (z > lo + FACE_MARGIN_SHARE * h) & (z < hi - FACE_MARGIN_SHARE * h)


def stair_up(scene: Scene, ps: PatchSet, path: list[int]) -> np.ndarray:
    """The stair's own up direction: the mean normal of the planes fitted to
    its treads and landings (weighted by their points). Point normals of a
    noisy RGB-D frame scatter too much to give it; whole-patch planes do not."""
    acc = np.zeros(3)
    for i in path:
        p = ps[i]
        if p.floor or p.support < WELL_SEEN:
            continue
        pts = scene.pts[p.index]
        c = pts.mean(axis=0)
        A = np.column_stack([np.ones(len(pts)), pts[:, 0] - c[0], pts[:, 1] - c[1]])
        coef, *_ = np.linalg.lstsq(A, pts[:, 2], rcond=None)
        nrm = np.array([-coef[1], -coef[2], 1.0])
        acc += len(pts) * nrm / np.linalg.norm(nrm)
    if not acc.any():
        return np.array([0.0, 0.0, 1.0])
    return acc / np.linalg.norm(acc)


def chain_points(scene: Scene, ps: PatchSet, path: list[int]) -> np.ndarray:
    """Indices into the cloud of the points near the chain (for the thesis baseline without labels)."""
    pts = np.vstack([scene.pts[ps[i].index] for i in path if not ps[i].floor])
    lo = pts.min(axis=0) - [CHAIN_PAD, CHAIN_PAD, CHAIN_PAD_BELOW]
    hi = pts.max(axis=0) + [CHAIN_PAD, CHAIN_PAD, CHAIN_PAD]
    local = scene.cloud.xyz - scene.origin
    return np.flatnonzero(np.all((local >= lo) & (local <= hi), axis=1))
