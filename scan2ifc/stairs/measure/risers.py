"""Riser faces and every riser's plan position.

:func:`find_riser_faces` looks for the face of each riser (vertical points
facing along the run, low down in the riser's elevation band, near where the
tread edges predict it); :func:`settle_risers` places every riser from its
face or the nosing of the tread above it, on a robust line of the flight's
spacing; :func:`open_risers` tells an open flight (tread plates, no risers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import Patch, plan_overlap, robust_centre, robust_extent
from .lines import edge_quantile, theil_sen
from .patches import PatchSet
from .scene import Scene
from .surfaces import edge_xy

#: riser faces point along the run within this cosine
FACING_COS = 0.8
#: faces are looked for within this share of the flight's width of its centre line
LATERAL_SHARE = 0.42
#: ... and within this share of a going of the predicted position along the run
SEARCH_SHARE = 0.45
#: the riser's face low down starts this share of the riser above the level below...
FACE_FROM_BELOW = 0.15
#: ...and stops this share under the level above: a nosing bar's front face stands
#: proud of the riser there (the top of the face, seen alone, is a nosing line)
NOSING_BAND = 0.4
#: the top of the face stops this share of the riser under the level above
FACE_TOP_MARGIN = 0.05
#: a face's points within this many of its spreads of its centre are its own
FACE_SPREADS = 3.0
#: smallest spread of a face's position (metres)
MIN_FACE_SPREAD = 1e-3
#: uncertainty of a riser placed where the tread edges predict it, without a face (metres)
PREDICTED_SIGMA = 0.004
#: uncertainty of a riser placed by the robust line alone (metres)
LINE_SIGMA = 0.02
#: uncertainty of a riser placed at the nosing of the tread above (metres)
EDGE_SIGMA = 0.006
#: a tread with this many points gives its front edge as a nosing line
EDGE_MIN_SUPPORT = 20
#: an arrival surface's front edge needs this many points
ARRIVAL_MIN_POINTS = 20
#: the arrival surface's nosing may stand this far before and behind the line of the treads' (metres)
ARRIVAL_SHIFT = (-0.01, 0.06)
#: a face or edge within this share of the going (at least LINE_TOLERANCE_MIN) of the line counts
LINE_TOLERANCE_SHARE, LINE_TOLERANCE_MIN = 0.05, 0.012
#: strong faces (low down, this many points) set the line alone when there are three
STRONG_SUPPORT = 30
#: open risers: at most this share of the risers show a face low down...
OPEN_MAX_FACES = 0.3
#: ... and at most this share with the plates' front faces seen at this share of the risers
OPEN_FEW_FACES, OPEN_PLATE_FACES = 0.1, 0.5
#: the floor seen on under this share of the first treads' plan
OPEN_FLOOR_UNDER = 0.3
#: a plate's underside lies this far under its tread (metres)...
PLATE_GAP = (0.015, 0.1)
#: ... is at least this share of its area and covers this share of it
PLATE_AREA, PLATE_COVER = 0.4, 0.5


@dataclass(frozen=True)
class Run:
    """A flight's frame in plan (local): the run ``d``, ``n`` to its left, the
    flight's centre line ``t_mid`` across the run and its ``width`` (metres)."""

    d: np.ndarray
    n: np.ndarray
    t_mid: float
    width: float


@dataclass(frozen=True)
class RiserFaces:
    """What was seen of each riser's face, per riser bottom to top.

    pos, sigma : (r,) position along the run and its uncertainty (the prediction where no face was seen).
    support : (r,) points of the face (0: none seen). upper : (r,) only the face's top was seen (a nosing line).
    groups : plan points of the faces seen (the first search's, then the second's), for the run direction.
    """

    pos: np.ndarray
    sigma: np.ndarray
    support: np.ndarray
    upper: np.ndarray
    groups: tuple[np.ndarray, ...]

    @property
    def lower_found(self) -> int:
        """Faces seen low down: the riser itself."""
        return int(np.count_nonzero((self.support > 0) & ~self.upper))

    @property
    def upper_found(self) -> int:
        """Faces seen only at their top."""
        return int(np.count_nonzero((self.support > 0) & self.upper))


def lower_face(zv: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Mask of the elevations ``zv`` in the lower part of a riser face between levels ``lo`` and ``hi``."""
    return (zv > lo + FACE_FROM_BELOW * (hi - lo)) & (zv < hi - NOSING_BAND * (hi - lo))


@dataclass(frozen=True)
class _Hit:
    pos: float
    sigma: float
    support: int
    points: np.ndarray


@dataclass(frozen=True, eq=False)
class _FaceSearch:
    """The candidate face points of a flight (facing along the run, inside its width)."""

    xy: np.ndarray
    sv: np.ndarray
    zv: np.ndarray
    candidates: np.ndarray
    reach: float
    min_points: int

    def at(self, lo: float, hi: float, centre: float) -> tuple[bool, _Hit | None]:
        """The face between levels ``lo`` and ``hi`` near ``centre``: whether only its top
        was looked at, and what was found (None: too few points)."""
        sv, zv = self.sv, self.zv
        # the lower part of the riser face first: a nosing bar's front
        # face stands proud of the riser in the top few centimetres. Seen
        # from below, only the top part shows; it is then a nosing line
        # (like a tread's front edge) until the nosing is known
        near = self.candidates & (np.abs(sv - centre) < self.reach)
        sel = np.flatnonzero(near & lower_face(zv, lo, hi))
        upper = len(sel) < self.min_points
        if upper:
            sel = np.flatnonzero(near & (zv >= hi - NOSING_BAND * (hi - lo)) & (zv < hi - FACE_TOP_MARGIN * (hi - lo)))
        if len(sel) < self.min_points:
            return upper, None
        c, sig, sup = robust_centre(sv[sel])
        spread = max(sig, MIN_FACE_SPREAD)
        return upper, _Hit(c, spread / math.sqrt(sup), sup, self.xy[sel[np.abs(sv[sel] - c) <= FACE_SPREADS * spread]])


def find_riser_faces(scene: Scene, run: Run, levels, pred: np.ndarray, g_pred: float, min_points: int) -> RiserFaces:
    """Each riser's face near its predicted position ``pred``; where two or more
    were found, the missing ones again where the found ones say they should be
    (the tread edges place risers badly on sparse treads)."""
    xy = scene.pts[:, :2]
    sv, tv = xy @ run.d, xy @ run.n
    facing = scene.vertical & (np.abs(scene.normals[:, :2] @ run.d) > FACING_COS) & ~scene.is_floor
    lateral = np.abs(tv - run.t_mid) < LATERAL_SHARE * run.width
    search = _FaceSearch(xy, sv, scene.pts[:, 2], facing & lateral, SEARCH_SHARE * g_pred, min_points)
    risers = len(pred)
    results = {i: search.at(levels[i], levels[i + 1], pred[i]) for i in range(risers)}
    first = [i for i in range(risers) if results[i][1] is not None]
    second = []
    if len(first) >= 2 and len(first) < risers:
        idx = np.arange(risers)
        line = np.polyfit(idx[first], np.array([results[i][1].pos for i in first]), 1)
        for i in idx[~np.isin(idx, first)]:
            results[i] = search.at(levels[i], levels[i + 1], np.polyval(line, i))
            if results[i][1] is not None:
                second.append(int(i))
    pos, sigma = pred.copy(), np.full(risers, PREDICTED_SIGMA)
    support, upper = np.zeros(risers, int), np.zeros(risers, bool)
    for i, (up, hit) in results.items():
        upper[i] = up
        if hit is not None:
            pos[i], sigma[i], support[i] = hit.pos, hit.sigma, hit.support
    return RiserFaces(pos, sigma, support, upper, tuple(results[i][1].points for i in first + second))


def _arrival_edge(scene: Scene, arrival: Patch, run: Run, last_pred: float, g: float) -> float:
    """The front edge of the arrival surface along the run (NaN when too little of it is seen)."""
    if not arrival.support:
        return np.nan
    axy = edge_xy(scene, arrival)
    a_s, a_t = axy @ run.d, axy @ run.n
    near = (np.abs(a_t - run.t_mid) < LATERAL_SHARE * run.width) & (a_s > last_pred - 0.5 * g)
    if near.sum() < ARRIVAL_MIN_POINTS:
        return np.nan
    return robust_extent(a_s[near], edge_quantile(near.sum()))[0]


def _nosing(face, fronts, edge, arrival_edge, found, nose, good, idx) -> float:
    """How far a tread's front edge stands proud of the riser under it, from the
    faces seen with their treads; without faces, from the top riser (the
    arrival's edge has no nosing) against the treads' spacing."""
    risers = len(face)
    nosing = [face[i] - fronts[i] for i in idx[found] if good[i]]
    if not nosing and found.any() and nose.any():
        # faces low down on some risers and only at the top on others
        line = np.polyfit(idx[found], face[found], 1) if len(np.unique(idx[found])) >= 2 else None
        if line is not None:
            nosing = list(np.polyval(line, idx[nose]) - face[nose])
    shift = float(np.median(nosing)) if nosing else 0.0
    ok_edge = np.isfinite(edge)
    if not nosing and np.isfinite(arrival_edge) and len(np.unique(idx[ok_edge])) >= 2:
        top = np.polyval(np.polyfit(idx[ok_edge], edge[ok_edge], 1), risers - 1)
        if ARRIVAL_SHIFT[0] <= arrival_edge - top <= ARRIVAL_SHIFT[1]:
            shift = float(arrival_edge - top)
    return shift


def _reference(idx, face, edge, seen, strong, pred, tol) -> np.ndarray:
    """The riser positions on the line: through the strong faces when there are
    enough, else through everything seen (Theil-Sen, then least squares on the
    points near it); without two risers, what was seen of each."""
    if strong.sum() >= 3:
        xi, xv = idx[strong], face[strong]
    else:
        xi = np.r_[idx[seen], idx[np.isfinite(edge)]]
        xv = np.r_[face[seen], edge[np.isfinite(edge)]]
    if len(np.unique(xi)) < 2:
        return np.where(seen, face, np.where(np.isfinite(edge), edge, pred))
    # Theil-Sen: one riser found in the wrong place must not tilt the line
    line = theil_sen(xi, xv)
    keep = np.abs(xv - np.polyval(line, xi)) <= tol
    if len(np.unique(xi[keep])) >= 2:
        line = np.polyfit(xi[keep], xv[keep], 1)
    return np.polyval(line, idx)


def settle_risers(scene: Scene, ps: PatchSet, faces: RiserFaces, *, pred: np.ndarray, fronts: np.ndarray,
                  tread_patch: list, arrival: int, run: Run, g: float) -> tuple[np.ndarray, np.ndarray]:
    """Every riser's plan position from what was seen of it.

    Two kinds of evidence: the riser's face (vertical points facing the run),
    and the front edge (nosing) of the tread above it, shifted by the nosing
    measured where both are seen (for the top riser, the front edge of the
    arrival surface). A robust line through them gives the flight's regular
    spacing; a face or an edge far off that line is something else (a
    tread seen in part, a stray vertical surface) and the line stands in.

    Returns the positions along the run and their standard uncertainties.
    """
    risers = len(faces.pos)
    idx = np.arange(risers)
    face = np.array(faces.pos, float)
    seen = faces.support > 0
    found = seen & ~faces.upper  # faces seen low down: the riser itself
    nose = seen & faces.upper  # only their tops: possibly a nosing bar's front
    good = [i < risers - 1 and tread_patch[i + 1] is not None and ps[tread_patch[i + 1]].support >= EDGE_MIN_SUPPORT
            and np.isfinite(fronts[i]) for i in idx]
    strong = found & (faces.support >= STRONG_SUPPORT)
    edge = np.array([fronts[i] if good[i] else np.nan for i in idx])
    arrival_edge = _arrival_edge(scene, ps[arrival], run, pred[-1], g)
    shift = _nosing(face, fronts, edge, arrival_edge, found, nose, good, idx)
    edge = edge + shift
    # the tops of riser faces are nosing lines too
    face[nose] += shift
    edge[-1] = arrival_edge
    tol = max(LINE_TOLERANCE_SHARE * g, LINE_TOLERANCE_MIN)
    ref = _reference(idx, face, edge, seen, strong, pred, tol)
    out = ref.copy()
    sigma = np.full(risers, LINE_SIGMA)
    for i in idx:
        if seen[i] and abs(face[i] - ref[i]) <= tol:
            out[i], sigma[i] = face[i], faces.sigma[i]
        elif np.isfinite(edge[i]) and abs(edge[i] - ref[i]) <= tol:
            out[i], sigma[i] = edge[i], EDGE_SIGMA
    return out, sigma


def open_risers(ps: PatchSet, tread_ids: list[int], lower_faces: int, upper_faces: int, risers: int,
                start: int | None) -> bool:
    """Open risers: hardly any riser face seen low down, and either the
    plates' front faces seen where risers would end, a plate's bottom face a
    few centimetres under most treads, or the floor seen on under the first
    treads (a closed flight hides the floor it stands on)."""
    if not tread_ids or lower_faces > OPEN_MAX_FACES * risers:
        return False
    if lower_faces <= OPEN_FEW_FACES * risers and upper_faces >= OPEN_PLATE_FACES * risers:
        return True
    if start is not None and ps[start].support:
        under = [plan_overlap(ps[i], ps[start]) for i in tread_ids[:2]]
        if max(under) >= OPEN_FLOOR_UNDER:
            return True
    plates = 0
    for i in tread_ids:
        t = ps[i]
        for u in ps.undersides:
            under = PLATE_GAP[0] < t.elevation - u.elevation < PLATE_GAP[1]
            if under and u.area >= PLATE_AREA * t.area and plan_overlap(u, t) > PLATE_COVER:
                plates += 1
                break
    return plates >= 0.5 * len(tread_ids)

