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
from .patches import WELL_SEEN, PatchSet, bbox, bbox_gap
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
            if bbox_gap(boxes[a], boxes[b]) > gap_max:
                continue
            if gap(P[a], P[b]) > gap_max:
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
