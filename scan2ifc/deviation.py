"""Deviation of a fitted stair model from the scan: the signed distance of every
stair point to the model's faces (like CloudCompare's cloud-to-mesh distance),
summarised per tread, riser, landing and floor.

The model is rebuilt here from the :class:`~scan2ifc.types.StairModel` data as
a union of prisms, each an extruded polygon with every face tagged with the
element it belongs to:

* a straight flight: its stepped side profile (treads, risers, nosings and the
  waist below, as the IFC writer draws it) extruded over the width; a tread's
  nosing (its front face and underside) counts with the riser below it;
* a winder flight: one prism per wedge tread (the writer's wedges);
* a landing: its outline extruded down by its thickness;
* the floors the stair starts from and arrives at: a slab ``floor_depth`` deep
  in front of the first riser and behind the top riser (the IFC holds no floor,
  but the top riser is the floor's edge and the scan sees it; without it the
  top riser and the floor points next to the stair would read as deviations of
  the flight).

The signed distance to a prism is exact (the 2-D signed distance to the polygon,
from a compiled kernel, combined with the distance along the extrusion); the
union's is the smallest over the prisms. Outside the solid is positive, inside
negative: a tread scanned 2 cm above the model's reads +0.02. A point is
assigned to the face its distance is measured to; points farther than
``max_distance`` from every face (a wall, a railing post labelled stair) are
counted as *far* and left out of the statistics.

Faces the fit does not measure (stringer sides, the soffit, the landings'
edges and undersides: their thickness is a default) form each flight's and
landing's *side* element; the headline figures are those of the walking
surfaces (treads, risers, landings, floors).

Example
-------
>>> from scan2ifc.deviation import model_deviation          # doctest: +SKIP
>>> dev = model_deviation(stair_xyz, model)
>>> dev.rms, [(e.name, e.rms) for e in dev.elements if e.kind == "tread"]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np

from ._jit import parallel_range
from .constants import Label
from .design.layout import winder_turn
from .design.templates import left_of, winder_geometry
from .errors import check_param
from .types import FlightModel, PointCloud, StairModel, to_dict

#: element kinds; the walking surfaces are those the headline figures sum up
KINDS = ("tread", "riser", "landing", "floor", "side")
WALKING = ("tread", "riser", "landing", "floor")
#: integer code of each kind in the ``--deviation`` cloud's ``part`` field (0: far)
KIND_CODES = {k: i + 1 for i, k in enumerate(KINDS)}
#: the standard deviation of a normal distribution over its median absolute value
MAD_TO_SIGMA = 1.4826


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ElementDeviation:
    """Deviation of one element of a stair model from its scan points (metres).

    kind : "tread", "riser", "landing", "floor" or "side"
    flight : 1-based flight of a tread, riser or flight side; 0 otherwise
    number : tread / riser number within the flight (1 = lowest), landing number,
        floor 1 (below) / 2 (above), 0 for a flight's sides
    count : scan points assigned to it; rms, mean : of their signed distances;
    largest : the signed distance of largest magnitude (NaN without points)
    """

    kind: str
    flight: int
    number: int
    count: int
    rms: float
    mean: float
    largest: float

    @property
    def name(self) -> str:
        if self.kind in ("tread", "riser"):
            return f"flight {self.flight} {self.kind} {self.number}"
        if self.kind == "landing":
            return f"landing {self.number}"
        if self.kind == "floor":
            return "floor below" if self.number == 1 else "floor above"
        if self.flight:
            return f"flight {self.flight} sides"
        return f"landing {self.number} edges"


@dataclass(frozen=True, eq=False)
class StairDeviation:
    """The deviation of one stair model from its scan points.

    index : (n,) int64, the points (indices into the cloud they were taken from)
    distance : (n,) float32 signed distance of each to the model (m, outside +)
    element : (n,) int32 index into ``elements`` of the face it was measured to, -1 when far
    elements : every element of the model, with its statistics
    rms, largest, count : over the walking surfaces' points (treads, risers, landings, floors)
        within ``max_distance``: every such point counts
    far : points farther than ``max_distance`` from every face
    robust_rms : :data:`MAD_TO_SIGMA` x the median absolute distance of the same points: the
        RMS they would have if they spread normally about the model as most of them do. The
        mixed pixels of a scan (returns between a tread's edge and the surface behind it,
        on no surface at all), stray returns and points the classifier took for stair sit in
        the tails: they raise ``rms`` and barely move this. It is not the RMS of the points.
    """

    index: np.ndarray
    distance: np.ndarray
    element: np.ndarray
    elements: tuple[ElementDeviation, ...]
    rms: float
    largest: float
    count: int
    far: int
    max_distance: float
    robust_rms: float = math.nan

    def of(self, kind: str) -> tuple[ElementDeviation, ...]:
        return tuple(e for e in self.elements if e.kind == kind)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no per-point arrays)."""

        return {
            "rms": to_dict(self.rms), "robust_rms": to_dict(self.robust_rms),
            "largest": to_dict(self.largest), "count": int(self.count),
            "far": int(self.far), "max_distance": float(self.max_distance),
            "elements": [dict(to_dict(e), name=e.name) for e in self.elements],
        }

    def ifc_properties(self, flights: int, landings: int) -> dict[str, Any]:
        """Property values of the ``Scan2Ifc_Deviation`` sets, per IFC element:
        ``{"stair": {...}, "flights": [{...}] * flights, "landings": [{...}] * landings}``."""
        stair = {"RMS": self.rms, "RobustRMS": self.robust_rms, "Largest": self.largest, "PointCount": int(self.count),
                 "FarPointCount": int(self.far), "MaxDistance": float(self.max_distance)}
        for e in self.of("floor"):
            key = "FloorBelow" if e.number == 1 else "FloorAbove"
            stair.update({f"{key}.RMS": e.rms, f"{key}.Largest": e.largest, f"{key}.PointCount": e.count})
        fl = []
        for k in range(1, flights + 1):
            mine = [e for e in self.elements if e.flight == k]
            walk = [e for e in mine if e.kind in WALKING]
            props = dict(zip(("RMS", "Largest", "PointCount"), _pool(walk)))
            for e in mine:
                key = f"{e.kind.title()}{e.number}" if e.kind != "side" else "Sides"
                props.update({f"{key}.RMS": e.rms, f"{key}.Largest": e.largest, f"{key}.PointCount": e.count})
            fl.append(props)
        la = []
        for j in range(1, landings + 1):
            props = {}
            for e in self.elements:
                if e.flight == 0 and e.number == j and e.kind in ("landing", "side"):
                    key = "" if e.kind == "landing" else "Edges."
                    props.update({f"{key}RMS": e.rms, f"{key}Largest": e.largest, f"{key}PointCount": e.count})
            la.append(props)
        return {"stair": stair, "flights": fl, "landings": la}


def _pool(elements: Sequence[ElementDeviation]) -> tuple[float, float, int]:
    """RMS, largest and count of the union of some elements' points."""
    n = sum(e.count for e in elements)
    if not n:
        return math.nan, math.nan, 0
    ss = sum(e.count * e.rms**2 for e in elements if e.count)
    big = max((e.largest for e in elements if e.count), key=abs)
    return math.sqrt(ss / n), float(big), int(n)


# --------------------------------------------------------------------------- the kernel
@nb.njit(cache=True, nogil=True)
def _polygon_sdf(lo, hi, a, b, va, vb, dist, edge):  # pragma: no cover - compiled
    """Signed distance of the points ``lo:hi`` of (a, b) to the closed polygon (va, vb) (negative
    inside, even-odd rule) and the index of the nearest edge (edge j runs from vertex j to j + 1).

    Serial over a range, run on threads by :func:`scan2ifc._jit.parallel_range`: numba's
    ``parallel=True`` cost about a second more to compile on a first run."""
    m = va.shape[0]
    for i in range(lo, hi):
        px = a[i]
        py = b[i]
        best = np.inf
        be = -1
        inside = False
        for j in range(m):
            k = j + 1 if j + 1 < m else 0
            x0 = va[j]
            y0 = vb[j]
            ex = va[k] - x0
            ey = vb[k] - y0
            l2 = ex * ex + ey * ey
            t = ((px - x0) * ex + (py - y0) * ey) / l2 if l2 > 0.0 else 0.0
            t = min(max(t, 0.0), 1.0)
            dx = px - (x0 + t * ex)
            dy = py - (y0 + t * ey)
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
                be = j
            if (y0 > py) != (vb[k] > py):
                if px < x0 + (py - y0) * ex / ey:
                    inside = not inside
        d = math.sqrt(best)
        dist[i] = -d if inside else d
        edge[i] = be


# --------------------------------------------------------------------------- the model as prisms
@dataclass(frozen=True, eq=False)
class Prism:
    """A polygon in the plane of ``axes[0], axes[1]`` through ``origin``, extruded along
    ``axes[2]`` over ``[c0, c1]``; ``edge_faces[j]`` is the face of edge j (vertex j to
    j + 1), ``low_face`` / ``high_face`` those of the two caps (indices into the faces)."""

    origin: np.ndarray
    axes: np.ndarray
    polygon: np.ndarray
    c0: float
    c1: float
    edge_faces: np.ndarray
    low_face: int
    high_face: int


class _Faces:
    def __init__(self):
        self.keys: list[tuple[str, int, int]] = []

    def __call__(self, kind: str, flight: int = 0, number: int = 0) -> int:
        key = (kind, flight, number)
        if key not in self.keys:
            self.keys.append(key)
        return self.keys.index(key)


def _unit2(d) -> np.ndarray:
    d = np.asarray(d, float)[:2]
    return d / np.linalg.norm(d)


def _ccw(poly: np.ndarray, faces: np.ndarray | None = None):
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    if area >= 0:
        return poly, faces
    # reversed vertex order: edge j (j -> j+1) becomes edge m-2-j of the reversed ring
    rev = poly[::-1].copy()
    if faces is None:
        return rev, None
    m = len(poly)
    return rev, np.array([faces[(m - 2 - j) % m] for j in range(m)])


def flight_profile(f: FlightModel, face, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Stepped side profile of straight flight ``k`` (1-based) in its (along, up) frame,
    as :func:`scan2ifc.ifc.writer.flight_profile` draws it, with the face of every edge.

    Returns (m, 2) vertices counter-clockwise and (m,) face indices (edge j: vertex j to j + 1).
    """
    g, h, T = f.going, f.riser_height, f.treads
    side = face("side", k)
    if T == 0:  # a one-riser flight: a block one step deep, its top is the floor above
        depth = min(g, 0.3) if g > 0 else 0.25
        pts = [(0.0, 0.0), (depth, 0.0), (depth, h), (0.0, h)]
        return np.array(pts), np.array([side, side, side, face("riser", k, 1)])
    run = T * g
    alpha = math.atan2(h, g)
    drop = f.waist / math.cos(alpha)
    u0 = drop / math.tan(alpha)
    pts: list[tuple[float, float]] = [(0.0, 0.0)]
    tags: list[int] = []
    if u0 < run:
        pts += [(u0, 0.0), (run, T * h - drop)]
        tags += [side, side]
    else:
        pts.append((run, 0.0))
        tags.append(side)
    pts.append((run, T * h))
    tags.append(side)  # the end face under the landing or floor above
    tn = min(0.04, h / 3.0)
    for i in range(T, 0, -1):  # tread i at v = i h from u = (i-1) g to i g, on riser i at u = (i-1) g
        u = (i - 1) * g
        tread, riser = face("tread", k, i), face("riser", k, i)
        if f.nosing > 0:
            pts += [(u - f.nosing, i * h), (u - f.nosing, i * h - tn), (u, i * h - tn)]
            # top, the nosing's front, its underside: the scan sees the nosing as the top of the riser's
            # face, and a tread's own statistics stay those of its walking surface, nosing or none
            tags += [tread, riser, riser]
        else:
            pts.append((u, i * h))
            tags.append(tread)
        if i > 1:
            pts.append((u, (i - 1) * h))
            tags.append(riser)
    tags.append(face("riser", k, 1))  # closing edge: the first riser down to the start
    return np.array(pts, float), np.array(tags)




def _plan_prism(outline, top: float, thickness: float, edge_faces, low: int, high: int) -> Prism:
    poly, faces = _ccw(np.asarray(outline, float), np.asarray(edge_faces))
    return Prism(np.zeros(3), np.eye(3), poly, top - thickness, top, faces, low, high)


def model_prisms(model: StairModel, *, floor_depth: float = 0.3, floor_thickness: float = 0.3):
    """The model as prisms and the ``(kind, flight, number)`` key of every face index."""
    face = _Faces()
    prisms: list[Prism] = []
    up = np.array([0.0, 0.0, 1.0])
    below = {lm.flight_above for lm in model.landings}
    above = {lm.flight_below for lm in model.landings}
    for k0, f in enumerate(model.flights):
        k = k0 + 1
        d = _unit2(f.direction)
        if f.winder:
            geo = winder_geometry(f, winder_turn(model, k0))
            h, depth = f.riser_height, f.riser_height + f.waist
            for j, wedge in enumerate(geo["wedges"]):
                w = np.asarray(wedge, float)
                tags = np.full(len(w), face("side", k))
                tags[0] = face("riser", k, j + 1)  # pivot -> the wedge's front corner: its riser
                prisms.append(_plan_prism(w, f.start[2] + j * h, depth, tags, face("side", k), face("tread", k, j + 1)))
        else:
            poly, tags = flight_profile(f, face, k)
            axes = np.array([[d[0], d[1], 0.0], up, [*left_of(d), 0.0]])
            poly, tags = _ccw(poly, tags)
            prisms.append(Prism(np.asarray(f.start, float), axes, poly, -f.width / 2, f.width / 2, tags,
                                face("side", k), face("side", k)))
        start = np.asarray(f.start[:2], float)
        n = left_of(d) * f.width / 2
        if k0 == 0 and k0 not in below:  # the floor in front of the first riser
            rect = [start - d * floor_depth - n, start - n, start + n, start - d * floor_depth + n]
            # only its top is the floor: its edges and underside are the slab's, which the fit does not measure
            fl, side = face("floor", 0, 1), face("side", k)
            prisms.append(_plan_prism(rect, f.start[2], floor_thickness, [side] * 4, side, fl))
        if k0 == len(model.flights) - 1 and k0 not in above and not f.winder:
            end = start + d * f.treads * f.going
            rect = [end - n, end + d * floor_depth - n, end + d * floor_depth + n, end + n]
            fl, side = face("floor", 0, 2), face("side", k)
            tags = [side, side, side, face("riser", k, f.risers)]  # its front edge is the top riser
            prisms.append(_plan_prism(rect, f.end[2], max(floor_thickness, f.riser_height + 0.05), tags, side, fl))
    for j, lm in enumerate(model.landings, 1):
        out = np.asarray(lm.outline, float)
        if len(out) < 3:
            continue
        out, _ = _ccw(out)
        edges = np.full(len(out), face("side", 0, j))
        if lm.flight_below is not None and 0 <= lm.flight_below < len(model.flights):
            fb = model.flights[lm.flight_below]
            if not fb.winder:
                d = _unit2(fb.direction)
                end = np.asarray(fb.start[:2], float) + d * fb.treads * fb.going
                for e in range(len(out)):
                    p, q = out[e], out[(e + 1) % len(out)]
                    t = q - p
                    L = float(np.hypot(*t))
                    # the edge square to the flight below at its top riser line, facing down the flight
                    normal = np.array([t[1], -t[0]]) / max(L, 1e-12)
                    if L > 0 and float(normal @ d) < -0.9 and abs(float(((p + q) / 2 - end) @ d)) < 0.05:
                        edges[e] = face("riser", lm.flight_below + 1, fb.risers)
        prisms.append(Prism(np.zeros(3), np.eye(3), out, lm.elevation - lm.thickness, lm.elevation, edges,
                            face("side", 0, j), face("landing", 0, j)))
    return prisms, face.keys


def signed_distance(xyz: np.ndarray, model: StairModel, *, floor_depth: float = 0.3) -> tuple[np.ndarray, np.ndarray, list]:
    """Signed distance of every point to the model (m, outside positive) and the face
    it is measured to.

    Parameters
    ----------
    xyz : (n, 3) float64, in the model's frame (the levelled scan's)

    Returns
    -------
    distance : (n,) float64; face : (n,) int32 index into keys; keys : ``(kind, flight, number)`` per face
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    prisms, keys = model_prisms(model, floor_depth=floor_depth)
    n = len(xyz)
    best = np.full(n, np.inf)
    best_face = np.full(n, -1, dtype=np.int32)
    d2 = np.empty(n)
    edge = np.empty(n, dtype=np.int64)
    for p in prisms:
        local = (xyz - p.origin) @ p.axes.T
        poly = np.ascontiguousarray(p.polygon, dtype=np.float64)
        parallel_range(_polygon_sdf, n, a=np.ascontiguousarray(local[:, 0]), b=np.ascontiguousarray(local[:, 1]),
                       va=np.ascontiguousarray(poly[:, 0]), vb=np.ascontiguousarray(poly[:, 1]), dist=d2, edge=edge)
        c = local[:, 2]
        dc = np.maximum(p.c0 - c, c - p.c1)
        inside = (d2 <= 0) & (dc <= 0)
        sdf = np.where(inside, np.maximum(d2, dc), np.hypot(np.maximum(d2, 0.0), np.maximum(dc, 0.0)))
        cap = np.where(c > 0.5 * (p.c0 + p.c1), p.high_face, p.low_face)
        fc = np.where(d2 >= dc, p.edge_faces[edge], cap)
        # the union's signed distance is the smallest (a point inside one prism is inside the stair)
        closer = sdf < best
        best = np.where(closer, sdf, best)
        best_face = np.where(closer, fc, best_face).astype(np.int32)
    return best, best_face, keys


def stair_points(xyz: np.ndarray, labels: np.ndarray | None, model: StairModel, *, margin: float = 0.3) -> np.ndarray:
    """Indices of the points a model is compared with: the Stair-labelled points (all
    points without labels) inside the model's box grown by ``margin``."""
    prisms, _ = model_prisms(model)
    corners = []
    for p in prisms:
        for c in (p.c0, p.c1):
            loc = np.c_[p.polygon, np.full(len(p.polygon), c)]
            corners.append(p.origin + loc @ p.axes)
    allc = np.vstack(corners)
    lo, hi = allc.min(axis=0) - margin, allc.max(axis=0) + margin
    mask = np.all((xyz >= lo) & (xyz <= hi), axis=1)
    if labels is not None:
        mask &= np.asarray(labels) == int(Label.STAIR)
    return np.flatnonzero(mask)


def model_deviation(
    xyz: np.ndarray,
    model: StairModel,
    *,
    index: np.ndarray | None = None,
    max_distance: float = 0.05,
    floor_depth: float = 0.3,
) -> StairDeviation:
    """The deviation of ``model`` from the points ``xyz[index]`` (all points by default).

    Parameters
    ----------
    xyz : (n, 3) float64, in the model's frame
    model : the fitted stair
    index : (m,) int, the stair's points (see :func:`stair_points`)
    max_distance : metres; points farther from every face are *far*, outside the statistics
        (like CloudCompare's maximum distance): the railing posts, floor edges and stray
        returns a classifier calls stair. On a clean simulated scan labelled by the shipped
        classifier, 0.5 % of the points lie beyond 5 cm and take the RMS from 3 to 6 mm; a
        stair element truly off by more shows as many far points, which the report counts.
    floor_depth : metres of floor modelled in front of the first and behind the top riser
    """
    func = "model_deviation"
    check_param(isinstance(model, StairModel), "model", func, "a StairModel", type(model).__name__)
    check_param(max_distance > 0, "max_distance", func, "a float in (0, inf)", max_distance)
    check_param(floor_depth >= 0, "floor_depth", func, "a float in [0, inf)", floor_depth)
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    index = np.arange(len(xyz)) if index is None else np.asarray(index, dtype=np.int64)
    dist, fc, keys = signed_distance(xyz[index], model, floor_depth=floor_depth)
    near = np.abs(dist) <= max_distance
    fc = np.where(near, fc, -1).astype(np.int32)
    # elements in a reading order: per flight its risers and treads bottom to top, then the rest
    order = sorted(range(len(keys)), key=lambda i: (
        {"floor": 0, "riser": 1, "tread": 1, "landing": 2, "side": 3}[keys[i][0]],
        keys[i][1], keys[i][2], keys[i][0] == "tread"))
    remap = np.full(len(keys) + 1, -1, dtype=np.int32)
    elements = []
    for new, old in enumerate(order):
        remap[old] = new
        d = dist[fc == old]
        kind, flight, number = keys[old]
        if len(d):
            big = float(d[np.argmax(np.abs(d))])
            elements.append(ElementDeviation(kind, flight, number, len(d), float(np.sqrt(np.mean(d * d))),
                                             float(d.mean()), big))
        else:
            elements.append(ElementDeviation(kind, flight, number, 0, math.nan, math.nan, math.nan))
    element = remap[fc]  # -1 maps through the spare last slot
    walking = np.isin(fc, [i for i, key in enumerate(keys) if key[0] in WALKING])
    dw = dist[walking]
    rms = float(np.sqrt(np.mean(dw * dw))) if len(dw) else math.nan
    robust = MAD_TO_SIGMA * float(np.median(np.abs(dw))) if len(dw) else math.nan
    largest = float(dw[np.argmax(np.abs(dw))]) if len(dw) else math.nan
    return StairDeviation(index=index, distance=dist.astype(np.float32), element=element, elements=tuple(elements),
                          rms=rms, largest=largest, count=int(len(dw)), far=int((~near).sum()),
                          max_distance=float(max_distance), robust_rms=robust)


def deviation_cloud(cloud, deviations: Sequence[StairDeviation]):
    """The stair points of every model with their ``deviation`` (m, float32), ``stair``
    (1-based) and ``part`` (:data:`KIND_CODES`, 0 far) fields, for a point-cloud file."""

    idx = np.concatenate([d.index for d in deviations]) if deviations else np.zeros(0, np.int64)
    dev = np.concatenate([d.distance for d in deviations]) if deviations else np.zeros(0, np.float32)
    stair = np.concatenate([np.full(len(d.index), i + 1, np.int32) for i, d in enumerate(deviations)]) if deviations else np.zeros(0, np.int32)
    part = []
    for d in deviations:
        codes = np.array([KIND_CODES[e.kind] for e in d.elements] + [0], dtype=np.int32)
        part.append(codes[d.element])  # element -1 picks the trailing 0
    part = np.concatenate(part) if part else np.zeros(0, np.int32)
    attrs = {"deviation": dev.astype(np.float32), "stair": stair, "part": part}
    if cloud.rgb is not None:
        attrs["rgb"] = cloud.rgb[idx]
    return PointCloud(cloud.xyz[idx], attrs, cloud.offset, cloud.source)


def stair_deviations(xyz: np.ndarray, labels: np.ndarray | None, models: Sequence[StairModel], *,
                     max_distance: float = 0.05, floor_depth: float = 0.3) -> tuple[StairDeviation, ...]:
    """The deviation of every model from its points (:func:`stair_points`); where the
    labels name no stair point in a model's box (the stair was found by geometry
    alone), every point of the box."""
    out = []
    for m in models:
        idx = stair_points(xyz, labels, m)
        if labels is not None and not len(idx):
            idx = stair_points(xyz, None, m)
        out.append(model_deviation(xyz, m, index=idx, max_distance=max_distance, floor_depth=floor_depth))
    return tuple(out)
