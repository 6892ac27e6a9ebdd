"""Read staircases from any IFC4 / IFC2X3 file: what the file states, and what its geometry shows.

A third-party file states a stair's numbers in two places, the ``IfcStairFlight``
attributes (``NumberOfRisers`` / IFC2X3 ``NumberOfRiser``, ``NumberOfTreads``,
``RiserHeight``, ``TreadLength``) and property sets (``Pset_StairFlightCommon``,
``Pset_StairCommon``, exporter sets such as Revit's ``PSet_Revit_Dimensions``),
and they do not always agree: Revit 2011-2013 writes the flight attributes in
feet whatever the file unit, IfcOpenShell 0.5 wrote metres into a millimetre
file, ArchiCAD writes no numbers at all. So every flight is also *measured*
from its body geometry: the body is tessellated in world coordinates
(``ifcopenshell.geom``, metres), the upward-facing triangles are grouped by
height, faces hidden under a higher face of the stair (ArchiCAD's lower ledge
0.06 m under each tread, Revit's riser-board tops) and slivers are dropped, the
remaining faces are treads and landings (large faces or ``IfcSlab`` parts), and
the treads between two landings or floors form one flight. Riser heights are
the height differences, goings the spacing of the tread nosings (front edges)
along the flight's direction, the width the treads' extent across it.

For each quantity the reader keeps the file's value where it agrees with the
geometry (property set first, then attribute) and the geometry's value where
the file's disagrees or is missing; every comparison is kept as an
:class:`~scan2ifc.rules.checks.Agreement` so that ``model.attributes_agree``
reports it.

Only stair elements are tessellated (``IfcStair`` bodies, ``IfcStairFlight``,
``IfcSlab`` landings aggregated by a stair; never railings, stringers or the
rest of the building), which keeps reading a 4 MB model under a second.
"""

from __future__ import annotations

import logging
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..rules.checks import Agreement
from ..types import Flight, Landing, Measured, StairParameters

log = logging.getLogger(__name__)

FOOT = 0.3048

#: property names (any property set) that state a flight's width
_WIDTH_KEYS = ("Width", "ClearWidth", "Actual Run Width", "RunWidth")
_RISERS_KEYS = ("NumberOfRisers", "NumberOfRiser")


@dataclass(frozen=True)
class FlightRecord:
    """What was read of one flight (metres).

    source : where the riser height came from, "attributes", "pset" or "geometry";
    sources : the same for each of risers, treads, riser_height, going, width;
    element : GlobalId of the IfcStairFlight, or of the stair when its body has no flights.
    """

    risers: int
    treads: int
    riser_height: float
    going: float
    width: float
    source: str
    sources: Mapping[str, str] = field(default_factory=dict)
    element: str = ""

    def to_dict(self) -> dict:
        return {
            "risers": int(self.risers),
            "treads": int(self.treads),
            "riser_height": float(self.riser_height),
            "going": float(self.going),
            "width": float(self.width),
            "source": self.source,
            "sources": dict(self.sources),
            "element": self.element,
        }


@dataclass(frozen=True)
class StairRecord:
    """One staircase read from an IFC file.

    parameters : the stair as :class:`~scan2ifc.types.StairParameters` (what the rules check);
    flights : per flight, the chosen values and where each came from;
    agreements : every stated value beside its measured value;
    headroom : a stated headroom (Pset_StairFlightCommon.Headroom), when the file has one.
    """

    name: str
    global_id: str
    ifc_class: str
    predefined_type: str
    parameters: StairParameters
    flights: tuple[FlightRecord, ...]
    agreements: tuple[Agreement, ...] = ()
    headroom: Measured | None = None
    path: str = ""
    schema: str = ""
    notes: tuple[str, ...] = ()


# --------------------------------------------------------------------------- geometry
@dataclass
class _Face:
    """Upward-facing triangles of one element at one height."""

    z: float
    area: float
    centroid: np.ndarray  # (2,)
    tris: np.ndarray  # (m, 3, 3) world coordinates
    element: int  # index into the body element list
    slab: bool = False
    kind: str = ""  # "tread" | "landing" | "floor"


def _tessellate(ifc_file, element, settings):
    import ifcopenshell.geom

    try:
        shape = ifcopenshell.geom.create_shape(settings, element)
    except Exception as exc:  # a broken body is not a reason to stop reading the file
        log.info("%s %s: no body geometry (%s)", element.is_a(), element.GlobalId, exc)
        return None
    geom = shape.geometry
    verts = np.asarray(geom.verts, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
    if not len(faces):
        return None
    return verts[faces]  # (n, 3, 3)


def _upward_faces(tris: np.ndarray, element: int, slab: bool, *, min_nz: float = 0.985,
                  z_gap: float = 0.004) -> list[_Face]:
    """Group a body's upward-facing triangles into horizontal faces by height."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    norm = np.linalg.norm(n, axis=1)
    area = 0.5 * norm
    up = (area > 1e-7) & (n[:, 2] > min_nz * np.maximum(norm, 1e-300))
    if not np.any(up):
        return []
    t, a = tris[up], area[up]
    z = t[:, :, 2].mean(axis=1)
    order = np.argsort(z)
    t, a, z = t[order], a[order], z[order]
    breaks = np.flatnonzero(np.diff(z) > z_gap) + 1
    out = []
    for idx in np.split(np.arange(len(z)), breaks):
        w = a[idx]
        cen = (t[idx, :, :2].mean(axis=1) * w[:, None]).sum(0) / w.sum()
        out.append(_Face(float((z[idx] * w).sum() / w.sum()), float(w.sum()), cen, t[idx], element, slab))
    return out


def _inside_any(point: np.ndarray, tris: np.ndarray, eps: float = 1e-9) -> bool:
    """Is a plan point inside any of the triangles (their xy)?"""
    a, b, c = tris[:, 0, :2], tris[:, 1, :2], tris[:, 2, :2]

    def cross(o, p, q):
        return (p[:, 0] - o[:, 0]) * (q[1] - o[:, 1]) - (p[:, 1] - o[:, 1]) * (q[0] - o[:, 0])

    d1, d2, d3 = cross(a, b, point), cross(b, c, point), cross(c, a, point)
    neg = (d1 < -eps) | (d2 < -eps) | (d3 < -eps)
    pos = (d1 > eps) | (d2 > eps) | (d3 > eps)
    return bool(np.any(~(neg & pos)))


def _visible(faces: list[_Face], *, max_below: float = 0.35) -> list[_Face]:
    """Drop faces hidden under a higher face of the stair within ``max_below`` metres.

    A tread's lower ledge (ArchiCAD), a riser board's top (Revit) or the seat of
    a landing slab lie under the face one walks on; the walked-on face of a
    straight flight is never under the next tread, which is one going further.
    """
    keep = []
    for f in faces:
        hidden = False
        for g in faces:
            if g is f:
                continue
            dz = g.z - f.z
            if 0.004 < dz <= max_below and _inside_any(f.centroid, g.tris):
                hidden = True
                break
        if not hidden:
            keep.append(f)
    return keep


def _hull(points: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Counter-clockwise convex hull of plan points (monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 6))))
    if len(pts) < 3:
        return tuple(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return tuple((float(x), float(y)) for x, y in lower[:-1] + upper[:-1])


@dataclass
class _GeomFlight:
    treads: list[_Face]
    below: _Face | float | None  # landing face, or a floor elevation
    above: _Face | float | None
    element: int = -1
    risers: int = 0
    riser_heights: tuple = ()
    goings: tuple = ()
    riser_height: Measured = Measured(0.0)
    going: Measured = Measured(0.0)
    width: Measured = Measured(0.0)
    direction: tuple = (1.0, 0.0)
    start: tuple = (0.0, 0.0, 0.0)
    end: tuple = (0.0, 0.0, 0.0)
    winder: bool = False


def _snap(z: float, levels: list[float], tol: float) -> float:
    if levels:
        k = int(np.argmin([abs(z - l) for l in levels]))
        if abs(levels[k] - z) <= tol:
            return float(levels[k])
    return float(z)


def _at_level(z: float, levels: list[float], tol: float = 0.01) -> bool:
    return any(abs(z - l) <= tol for l in levels)


def _sem(values) -> float:
    v = np.asarray(values, float)
    return float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) >= 2 else 0.0


def _measure_flight(gf: _GeomFlight, storeys: list[float]) -> None:
    """Fill a geometric flight's numbers from its tread faces (in place)."""
    zs = np.array([t.z for t in gf.treads])
    dz = np.diff(zs)
    rh = float(np.median(dz)) if len(dz) else None

    def level(end, default):
        if isinstance(end, _Face):
            return end.z
        if isinstance(end, float):
            return end
        return default

    bottom = level(gf.below, None)
    top = level(gf.above, None)
    if bottom is None:
        guess = zs[0] - (rh if rh else (top - zs[-1] if top is not None else 0.0))
        bottom = _snap(guess, storeys, 0.35 * (rh or 0.2))
    if top is None:
        guess = zs[-1] + (rh if rh else zs[0] - bottom)
        top = _snap(guess, storeys, 0.35 * (rh or 0.2))
    heights = np.concatenate([[zs[0] - bottom], dz, [top - zs[-1]]])
    gf.risers = len(heights)
    gf.riser_heights = tuple(float(h) for h in heights)
    gf.riser_height = Measured(float(np.median(heights)), _sem(heights), support=len(heights),
                               residual=float(heights.std()))
    cen = np.array([t.centroid for t in gf.treads])
    # direction up the flight: principal axis of the tread centroids, else the tread's short axis
    if len(cen) >= 2 and np.linalg.norm(cen[-1] - cen[0]) > 1e-6:
        c0 = cen - cen.mean(0)
        _, _, vt = np.linalg.svd(c0, full_matrices=False)
        d = vt[0]
        if np.dot(d, cen[-1] - cen[0]) < 0:
            d = -d
    else:
        pts = gf.treads[0].tris[:, :, :2].reshape(-1, 2)
        _, _, vt = np.linalg.svd(pts - pts.mean(0), full_matrices=False)
        d = vt[1]
    d = d / np.linalg.norm(d)
    nrm = np.array([-d[1], d[0]])
    steps = np.diff(cen, axis=0)
    if len(steps):
        lens = np.linalg.norm(steps, axis=1)
        cosang = (steps @ d) / np.maximum(lens, 1e-12)
        gf.winder = bool(np.any(cosang < math.cos(math.radians(15.0))))
    front = np.array([(t.tris[:, :, :2].reshape(-1, 2) @ d).min() for t in gf.treads])
    across = [t.tris[:, :, :2].reshape(-1, 2) @ nrm for t in gf.treads]
    widths = np.array([a.max() - a.min() for a in across])
    middle = float(np.median([(a.max() + a.min()) / 2 for a in across]))
    if gf.winder:  # a winder has no straight axis: walk the treads' midpoints (the centre walking line)
        axes = [_tread_axis(t) for t in gf.treads]
        mids = np.array([m for m, _ in axes])
        inner = list(np.linalg.norm(np.diff(mids, axis=0), axis=1))
        widths = np.array([w for _, w in axes])
    else:
        inner = list(np.diff(front))
    if inner:
        g_med = float(np.median(inner))
    else:  # one tread: its depth stands in for the going
        g_med = float(np.ptp(gf.treads[0].tris[:, :, :2].reshape(-1, 2) @ d))
    # the last going reaches the arrival's front edge when the arrival is a face of the stair
    last = g_med
    if isinstance(gf.above, _Face) and not gf.winder:
        edge = (gf.above.tris[:, :, :2].reshape(-1, 2) @ d).min() - front[-1]
        if abs(edge - g_med) <= 0.25 * g_med:
            last = float(edge)
    goings = np.array(inner + [last])
    gf.goings = tuple(float(g) for g in goings)
    gf.going = Measured(g_med, _sem(inner) if len(inner) >= 2 else 0.0, support=len(inner),
                        residual=float(np.std(inner)) if inner else 0.0)
    gf.width = Measured(float(np.median(widths)), _sem(widths), support=len(widths))
    s0 = front[0] * d + middle * nrm
    s1 = s0 + goings.sum() * d
    gf.direction = (float(d[0]), float(d[1]))
    gf.start = (float(s0[0]), float(s0[1]), float(bottom))
    gf.end = (float(s1[0]), float(s1[1]), float(top))


def _on_grid(gf: _GeomFlight, *, tol: float = 0.2) -> _GeomFlight:
    """Drop tread faces off the flight's riser grid ``z0 + k * riser``.

    Exporters leave stray upward faces between two steps (a top platform piece
    0.09 m under the last tread, a winder's split nosing); the treads of a flight
    are equally spaced in height, so a face more than ``tol`` risers off the grid
    that most faces sit on is not a tread.
    """
    zs = np.array([t.z for t in gf.treads])
    if len(zs) < 3:
        return gf
    rh = float(np.median(np.diff(zs)))
    if rh <= 0:
        return gf
    best, best_in = None, -1
    for z0 in zs:  # the anchor that puts most faces on the grid
        k = np.round((zs - z0) / rh)
        inl = np.abs(zs - z0 - k * rh) <= tol * rh
        if inl.sum() > best_in:
            best, best_in = inl, int(inl.sum())
    if best_in == len(zs):
        return gf
    gf.treads = [t for t, ok in zip(gf.treads, best) if ok]
    return gf


def _tread_axis(tread: _Face) -> tuple[np.ndarray, float]:
    """Midpoint (plan) and length of a tread along its own long axis (a winder's width)."""
    pts = tread.tris[:, :, :2].reshape(-1, 2)
    c = pts.mean(0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    along = (pts - c) @ vt[0]
    across = (pts - c) @ vt[1]
    mid = c + vt[0] * (along.max() + along.min()) / 2 + vt[1] * (across.max() + across.min()) / 2
    return mid, float(along.max() - along.min())


def _geometry_flights(faces: list[_Face], storeys: list[float], *, min_tread_area: float = 0.03,
                      landing_ratio: float = 2.0) -> tuple[list[_GeomFlight], list[_Face]]:
    """Split a stair's visible upward faces into treads, landings and flights."""
    faces = [f for f in _visible(faces) if f.area >= min_tread_area or f.slab]
    if not faces:
        return [], []
    ref = float(np.median([f.area for f in faces if not f.slab] or [f.area for f in faces]))
    faces = [f for f in faces if f.slab or f.area >= 0.3 * ref]
    treads = [f for f in faces if not f.slab and f.area <= landing_ratio * ref]
    ref = float(np.median([f.area for f in treads])) if treads else ref
    for f in faces:
        f.kind = "landing" if (f.slab or f.area > landing_ratio * ref) else "tread"
    faces.sort(key=lambda f: f.z)
    # the floors the stair departs from and arrives at are not treads
    if faces and faces[0].kind == "tread" and _at_level(faces[0].z, storeys):
        faces = faces[1:]
    if len(faces) > 1 and faces[-1].kind == "tread" and _at_level(faces[-1].z, storeys):
        faces[-1].kind = "floor"
    landings = [f for f in faces if f.kind == "landing"]
    flights: list[_GeomFlight] = []
    run: list[_Face] = []
    below: _Face | float | None = None
    tread_z = [f.z for f in faces if f.kind == "tread"]
    typical = float(np.median(np.diff(tread_z))) if len(tread_z) >= 2 else None
    for f in faces:
        if f.kind == "tread":
            if run and typical and f.z - run[-1].z > 1.6 * typical:  # a missing landing splits flights
                flights.append(_GeomFlight(run, below, None))
                run, below = [], None
            run.append(f)
        else:
            if run:
                flights.append(_GeomFlight(run, below, f if f.kind == "landing" else float(f.z)))
                run = []
            below = f if f.kind == "landing" else below
    if run:
        flights.append(_GeomFlight(run, below, None))
    flights = [gf for gf in (_on_grid(gf) for gf in flights) if gf.treads]
    for gf in flights:
        counts = {}
        for t in gf.treads:
            counts[t.element] = counts.get(t.element, 0) + 1
        gf.element = max(counts, key=counts.get)
        _measure_flight(gf, storeys)
    return flights, landings


# --------------------------------------------------------------------------- file values
def _psets(element) -> dict:
    import ifcopenshell.util.element as ue

    try:
        return ue.get_psets(element)
    except Exception:  # a malformed property set must not stop the reader
        return {}


def _first(psets: Mapping, names, keys) -> tuple[object, str] | tuple[None, None]:
    for pname in names:
        props = psets.get(pname) or {}
        for k in keys:
            v = props.get(k)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                return v, f"{pname}.{k}"
    return None, None


def _any_pset(psets: Mapping, keys) -> tuple[object, str] | tuple[None, None]:
    return _first(psets, sorted(psets), keys)


def _stated(flight_el, stair_el, scale: float, schema: str, single_flight: bool) -> dict:
    """What the file states of one flight: {quantity: [(source_kind, label, value_m, feet)]}."""
    out: dict[str, list] = {q: [] for q in ("risers", "treads", "riser_height", "going", "width")}
    fp = _psets(flight_el) if flight_el is not None else {}
    sp = _psets(stair_el) if stair_el is not None else {}
    # property sets: the flight's own, then the stair's (whose counts hold only for a one-flight stair)
    sets = [(fp, "Pset_StairFlightCommon", True)]
    if single_flight or flight_el is None:
        sets.append((sp, "Pset_StairCommon", single_flight))
    for ps, name, counts_ok in sets:
        if counts_ok:
            v, lab = _first(ps, [name], _RISERS_KEYS)
            if v is not None:
                out["risers"].append(("pset", lab, float(int(round(v))), None))
            v, lab = _first(ps, [name], ("NumberOfTreads",))
            if v is not None:
                out["treads"].append(("pset", lab, float(int(round(v))), None))
        v, lab = _first(ps, [name], ("RiserHeight",))
        if v is not None:
            out["riser_height"].append(("pset", lab, float(v) * scale, None))
        v, lab = _first(ps, [name], ("TreadLength",))
        if v is not None:
            out["going"].append(("pset", lab, float(v) * scale, None))
    for ps in (fp, sp):
        v, lab = _any_pset(ps, _WIDTH_KEYS)
        if v is not None:
            out["width"].append(("pset", lab, float(v) * scale, None))
            break
    if flight_el is not None:
        cls = flight_el.is_a()
        for attr, q in (("NumberOfRisers", "risers"), ("NumberOfRiser", "risers"), ("NumberOfTreads", "treads"),
                        ("RiserHeight", "riser_height"), ("TreadLength", "going")):
            if not hasattr(flight_el, attr):
                continue
            v = getattr(flight_el, attr)
            if v is None or not isinstance(v, (int, float)) or v <= 0:
                continue
            if q in ("risers", "treads"):
                out[q].append(("attributes", f"{cls}.{attr}", float(v), None))
            else:
                out[q].append(("attributes", f"{cls}.{attr}", float(v) * scale, float(v) * FOOT))
    return out


def _agrees(quantity: str, stated: float, measured: float) -> bool:
    if quantity in ("risers", "treads"):
        return int(round(stated)) == int(round(measured))
    if quantity == "width":
        return abs(stated - measured) <= 0.10
    return abs(stated - measured) <= max(0.005, 0.02 * abs(measured))


# --------------------------------------------------------------------------- the reader
_STEP_MAGIC = b"ISO-10303-21;"
_STEP_END = b"END-ISO-10303-21;"
_UNRESOLVED = re.compile(r"Instance reference (#\d+) used by instance (#\d+)[^\n]*not found")


def _check_complete(path, p: Path) -> None:
    """Refuse a STEP file that was cut short: it must end with its ``END-ISO-10303-21;`` trailer
    (ifcopenshell reads a truncated file as if whole, with the entities it got)."""
    with open(p, "rb") as fh:
        head = fh.read(64).lstrip(b"\xef\xbb\xbf \t\r\n")
        if not head.startswith(_STEP_MAGIC):
            return  # not a STEP file (ifcXML, ifcZIP): ifcopenshell judges it
        fh.seek(max(0, p.stat().st_size - 4096))
        tail = fh.read().rstrip(b" \t\r\n\x00\x1a")
    if not tail.endswith(_STEP_END):
        raise ReadError(f"{path}: truncated or damaged IFC (it does not end with END-ISO-10303-21;)")


def _open(path):
    import ifcopenshell

    p = Path(path)
    if p.is_dir():
        raise ReadError(f"{path}: is a directory, not an IFC file")
    if not p.is_file():
        raise ReadError(f"{path}: no such file")
    if p.stat().st_size == 0:
        raise ReadError(f"{path}: the file is empty")
    try:
        _check_complete(path, p)
    except OSError as exc:
        raise ReadError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    try:
        ifcopenshell.get_log()  # drain: what is logged next is this file's
    except Exception:  # pragma: no cover - older ifcopenshell
        pass
    try:
        f = ifcopenshell.open(str(p))
    except Exception as exc:
        raise ReadError(f"{path}: not a readable IFC file ({type(exc).__name__}: {exc})") from None
    try:
        log_text = ifcopenshell.get_log()
    except Exception:  # pragma: no cover
        log_text = ""
    missing = _UNRESOLVED.search(log_text or "")
    if missing:
        raise ReadError(f"{path}: truncated or damaged IFC (entity {missing.group(1)}, used by "
                        f"{missing.group(2)}, is missing)")
    return f


def _storey_levels(f, scale: float) -> list[float]:
    import ifcopenshell.util.placement as up

    levels = set()
    for s in f.by_type("IfcBuildingStorey"):
        if s.Elevation is not None:
            levels.add(round(float(s.Elevation) * scale, 6))
        if s.ObjectPlacement is not None:
            try:
                levels.add(round(float(up.get_local_placement(s.ObjectPlacement)[2, 3]) * scale, 6))
            except Exception:
                pass
    return sorted(levels)


def _parts(element) -> list:
    import ifcopenshell.util.element as ue

    return list(ue.get_decomposition(element) or [])


def _stair_type(el, schema: str) -> str:
    for attr in ("PredefinedType", "ShapeType"):
        v = getattr(el, attr, None) if hasattr(el, attr) else None
        if v:
            return str(v)
    return "NOTDEFINED"


def read_ifc_stairs(path: str | os.PathLike, *, geometry: bool = True, railings: bool = True,
                    headroom: bool = False, world: bool = True) -> list[StairRecord]:
    """Read every staircase of an IFC4 / IFC2X3 file.

    Parameters
    ----------
    path : path of the ``.ifc`` file.
    geometry : measure the stair bodies (default). Without it only the file's
        stated values are read (no cross-check, no per-step values).
    railings : also tessellate the stair's railings to measure the handrail's
        height above the pitch line and confirm ``Pset_RailingCommon.Height``
        (about 0.15 s per Revit railing with balusters). Without it the stated
        heights of the railings the stair aggregates are used as they are.
    headroom : also measure each flight's headroom: the vertical clearance from
        its pitch line (the nosings) to the undersides of the slabs, beams,
        coverings, roofs, members and other stairs above it. This tessellates
        those elements of the whole model once (0.3 to 2 s for the public
        samples), so it is off by default.
    world : map the coordinates through the file's ``IfcMapConversion`` (if it has
        one), so a georeferenced model comes back in the same projected
        coordinates as the scan it was made from. False: the file's own
        (engineering) coordinates.

    Returns
    -------
    list of StairRecord, one per ``IfcStair`` and one per ``IfcStairFlight``
    that no stair aggregates, in file order.

    Raises
    ------
    ReadError
        The file is missing, not IFC, or holds no IfcStair / IfcStairFlight.
    """
    import ifcopenshell.geom
    import ifcopenshell.util.element as ue
    import ifcopenshell.util.unit as uu

    f = _open(path)
    schema = f.schema
    try:
        scale = float(uu.calculate_unit_scale(f))
    except Exception:
        scale = 1.0
    storeys = _storey_levels(f, scale)
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)

    stairs = list(f.by_type("IfcStair"))
    lone = [fl for fl in f.by_type("IfcStairFlight")
            if not (ue.get_aggregate(fl) is not None and ue.get_aggregate(fl).is_a("IfcStair"))]
    if not stairs and not lone:
        raise ReadError(f"{path}: the file holds no IfcStair or IfcStairFlight")
    loose = [r for r in f.by_type("IfcRailing")
             if not (ue.get_aggregate(r) is not None and ue.get_aggregate(r).is_a("IfcStair"))]
    rail_cache: dict = {}
    undersides = _undersides(f, settings) if geometry and headroom else None
    records = []
    for top in stairs + lone:
        parts = _parts(top) if top.is_a("IfcStair") else []
        flight_els, body = _flight_elements_and_body(top, parts)
        gflights: list[_GeomFlight] = []
        glandings: list[_Face] = []
        box = None
        if geometry and body:
            gflights, glandings, box = _measure_body(f, body, settings, storeys)
        own = [p for p in parts if p.is_a("IfcRailing")]
        rails = _railings(f, own, settings, scale, box, rail_cache, geometry and railings, own=True)
        if not rails and geometry and railings and box is not None:
            # free-standing railings count only where their geometry follows a flight (see _record)
            rails = _railings(f, loose, settings, scale, box, rail_cache, geometry, own=False)
        overhead = None
        if undersides is not None and box is not None:
            overhead = _overhead(undersides, top, parts)
        records.append(_record(path, schema, scale, top, flight_els, body, gflights, glandings, rails, overhead))
    conv = _map_conversion(f, scale) if world else None
    if conv is not None:
        from dataclasses import replace

        records = [replace(r, parameters=_to_world(r.parameters, *conv)) for r in records]
    return records


def _flight_elements_and_body(top, parts: list) -> tuple[list, list]:
    """The flight elements of a stair (or the lone flight itself) and the elements whose bodies are measured."""
    flight_els = [p for p in parts if p.is_a("IfcStairFlight")] if top.is_a("IfcStair") else [top]
    body = ([top] if top.Representation is not None else []) if top.is_a("IfcStair") else []
    body += [p for p in parts if (p.is_a("IfcStairFlight") or p.is_a("IfcSlab")) and p.Representation is not None]
    if not top.is_a("IfcStair") and top.Representation is not None:
        body = [top]
    return flight_els, body


def _measure_body(f, body: list, settings, storeys: list[float]) -> tuple[list[_GeomFlight], list[_Face], tuple | None]:
    """Flights and landings measured from the upward faces of ``body``, and the bodies' bounding box."""
    faces = []
    box = None
    for k, el in enumerate(body):
        tris = _tessellate(f, el, settings)
        if tris is not None:
            faces.extend(_upward_faces(tris, k, slab=el.is_a("IfcSlab")))
            pts = tris.reshape(-1, 3)
            lo, hi = pts.min(0), pts.max(0)
            box = (lo, hi) if box is None else (np.minimum(box[0], lo), np.maximum(box[1], hi))
    gflights, glandings = _geometry_flights(faces, storeys)
    return gflights, glandings, box


def _overhead(undersides: dict[int, np.ndarray], top, parts: list) -> np.ndarray:
    """The undersides of every obstacle that is not the stair itself or one of its parts."""
    mine = {top.id()} | {p.id() for p in parts}
    near = [t for i, t in undersides.items() if i not in mine and len(t)]
    return np.concatenate(near) if near else np.zeros((0, 3, 3))


def _map_conversion(f, scale: float):
    """(offset (3,), cos, sin, map scale) of the file's IfcMapConversion, or None."""
    try:
        convs = f.by_type("IfcMapConversion")
    except RuntimeError:  # IFC2X3 has no such entity
        return None
    if not convs:
        return None
    c = convs[0]
    ax, ay = float(c.XAxisAbscissa or 1.0), float(c.XAxisOrdinate or 0.0)
    norm = math.hypot(ax, ay) or 1.0
    off = np.array([float(c.Eastings or 0.0), float(c.Northings or 0.0), float(c.OrthogonalHeight or 0.0)])
    # the offset is in the map's units, which IFC4 takes as the project's length unit unless a CRS says otherwise
    off = off * scale
    k = float(c.Scale) if c.Scale is not None else 1.0
    if not off.any() and ax / norm == 1.0 and k == 1.0:
        return None
    return off, ax / norm, ay / norm, k


def _to_world(p: StairParameters, off, cos, sin, k) -> StairParameters:

    def xy(x, y):
        return (off[0] + k * (cos * x - sin * y), off[1] + k * (sin * x + cos * y))

    def xyz(q):
        return (*xy(q[0], q[1]), off[2] + q[2])

    def direction(d):
        return (cos * d[0] - sin * d[1], sin * d[0] + cos * d[1])

    def shift(m: Measured) -> Measured:
        return replace(m, value=m.value + off[2])

    flights = tuple(replace(fl, start=xyz(fl.start), end=xyz(fl.end), direction=direction(fl.direction))
                    for fl in p.flights)
    landings = tuple(replace(l, elevation=shift(l.elevation), outline=tuple(xy(*q) for q in l.outline))
                     for l in p.landings)
    return replace(p, flights=flights, landings=landings, bottom_elevation=shift(p.bottom_elevation),
                   top_elevation=shift(p.top_elevation))


#: classes whose undersides can limit a stair's headroom
_OBSTACLES = ("IfcSlab", "IfcBeam", "IfcCovering", "IfcRoof", "IfcStair", "IfcStairFlight", "IfcRamp",
              "IfcRampFlight", "IfcMember", "IfcPlate")


def _undersides(f, settings) -> dict[int, np.ndarray]:
    """Downward-facing triangles (world, metres) of every element that can be above a stair, by entity id."""
    import ifcopenshell.geom

    seen, els = set(), []
    for cls in _OBSTACLES:
        try:
            found = f.by_type(cls)
        except RuntimeError:  # a class the schema lacks
            continue
        for e in found:
            if e.id() not in seen and e.Representation is not None:
                seen.add(e.id())
                els.append(e)
    out: dict[int, np.ndarray] = {}
    if not els:
        return out
    try:
        it = ifcopenshell.geom.iterator(settings, f, 1, include=els)
        ok = it.initialize()
    except Exception as exc:  # no headroom rather than no stairs
        log.info("headroom: the geometry iterator failed (%s)", exc)
        return out
    while ok:
        shape = it.get()
        g = shape.geometry
        v = np.asarray(g.verts, dtype=np.float64).reshape(-1, 3)
        fc = np.asarray(g.faces, dtype=np.int64).reshape(-1, 3)
        if len(fc):
            tris = v[fc]
            nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            norm = np.linalg.norm(nrm, axis=1)
            down = (norm > 2e-6) & (nrm[:, 2] < -0.3 * np.maximum(norm, 1e-300))
            out[int(shape.id)] = tris[down]
        ok = it.next()
    return out


def _headroom(fl: Flight, tris: np.ndarray, *, step: float = 0.05, edge: float = 0.1,
              min_gap: float = 0.05) -> tuple[float, int] | None:
    """Smallest vertical clearance above a straight flight's pitch line.

    The pitch line joins the nosings (riser ``k``'s top front edge, at plan
    distance ``sum(goings[:k])`` and height ``sum(riser_heights[:k + 1])``, up
    to the arrival edge). It is sampled every ``step`` metres along the flight
    on the centre line and ``edge`` metres inside either side; above each
    sample the lowest underside higher than ``min_gap`` counts. Returns
    (clearance, samples with something above) or None when nothing is above.
    """
    if fl.winder or fl.treads < 1 or not len(tris) or fl.width.value <= 0:
        return None
    d = np.asarray(fl.direction, float)
    d = d / (np.linalg.norm(d) or 1.0)
    n = np.array([-d[1], d[0]])
    goings = np.asarray(fl.goings, float)
    heights = np.asarray(fl.riser_heights, float)
    if len(goings) != fl.treads or len(heights) != fl.risers:
        return None
    s_k = np.concatenate([[0.0], np.cumsum(goings)])
    z_k = fl.start[2] + np.cumsum(heights)[: len(s_k)]
    if len(z_k) < len(s_k):
        return None
    s = np.arange(0.0, s_k[-1] + 1e-9, step)
    half = max(fl.width.value / 2 - edge, 0.0)
    t = np.array([-half, 0.0, half])
    p0 = np.asarray(fl.start[:2], float)
    pts = (p0 + s[:, None, None] * d + t[None, :, None] * n).reshape(-1, 2)
    zp = np.repeat(np.interp(s, s_k, z_k), len(t))
    # only triangles over the flight's plan box and above its lowest nosing
    lo, hi = pts.min(0) - 0.01, pts.max(0) + 0.01
    xy = tris[:, :, :2]
    keep = ((xy.max(1) >= lo).all(1) & (xy.min(1) <= hi).all(1) & (tris[:, :, 2].max(1) > zp.min() + min_gap))
    tris = tris[keep]
    if not len(tris):
        return None
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    v0, v1 = b[:, :2] - a[:, :2], c[:, :2] - a[:, :2]
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    ok = np.abs(det) > 1e-12
    a, b, c, v0, v1, det = a[ok], b[ok], c[ok], v0[ok], v1[ok], det[ok]
    w = pts[:, None, :] - a[None, :, :2]  # (m, T, 2)
    u = (w[..., 0] * v1[:, 1] - w[..., 1] * v1[:, 0]) / det
    v = (v0[:, 0] * w[..., 1] - v0[:, 1] * w[..., 0]) / det
    inside = (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
    z = a[:, 2] + u * (b[:, 2] - a[:, 2]) + v * (c[:, 2] - a[:, 2])
    gap = np.where(inside & (z > zp[:, None] + min_gap), z - zp[:, None], np.inf).min(axis=1)
    hit = np.isfinite(gap)
    if not np.any(hit):
        return None
    return float(gap[hit].min()), int(hit.sum())


def _railings(f, candidates, settings, scale, box, cache, geometry, *, own: bool) -> list[tuple]:
    """Railings of a stair: (element, stated height in m or None, world triangles or None, own).

    A stair's own railings are the ones it aggregates; where it aggregates none
    (ArchiCAD), the free-standing railings whose bounding box meets the stair's.
    """
    out = []
    for r in candidates:
        v, _ = _first(_psets(r), ["Pset_RailingCommon"], ("Height",))
        stated = float(v) * scale if v is not None else None
        tris = None
        if geometry:
            if r.id() not in cache:
                cache[r.id()] = _tessellate(f, r, settings) if r.Representation is not None else None
            tris = cache[r.id()]
        if box is not None and tris is not None:
            pts = tris.reshape(-1, 3)
            lo, hi = pts.min(0), pts.max(0)
            if np.any(lo > box[1] + 0.3) or np.any(hi < box[0] - 0.3):
                continue  # another stair's railing
        elif not own and tris is None:
            continue
        out.append((r, stated, tris, own))
    return out


def _rail_height(tris: np.ndarray, fl: Flight, *, bin_size: float = 0.1) -> tuple[float, int] | None:
    """Height of a railing's top above a straight flight's pitch line (the nosing line).

    The railing's vertices beside the flight (along it between its first and last
    nosing, across it within half the width plus 0.35 m) are binned along the
    flight; in each bin the highest vertex is the rail's top; the median over the
    bins of top minus pitch line is the height. Returns (height, bins) or None.
    """
    if fl.winder or fl.treads < 2 or fl.going.value <= 0:
        return None
    d = np.asarray(fl.direction, float)
    d = d / (np.linalg.norm(d) or 1.0)
    n = np.array([-d[1], d[0]])
    p0 = np.asarray(fl.start[:2], float)
    # points along every triangle edge: a swept rail has vertices only at its ends
    a, b = tris, np.roll(tris, -1, axis=1)
    fr = np.linspace(0.0, 1.0, 21)[None, None, :, None]
    pts = (a[:, :, None, :] * (1 - fr) + b[:, :, None, :] * fr).reshape(-1, 3)
    s = (pts[:, :2] - p0) @ d
    t = (pts[:, :2] - p0) @ n
    run = fl.run
    side = np.abs(t) <= fl.width.value / 2 + 0.35
    inside = side & (s >= 0.1) & (s <= run - fl.going.value - 0.1)
    if np.count_nonzero(inside) < 3:
        return None
    slope = fl.riser_height.value / fl.going.value
    pitch = fl.start[2] + fl.riser_height.value + s[inside] * slope
    h = pts[inside, 2] - pitch
    k = np.floor(s[inside] / bin_size).astype(int)
    tops = np.array([h[k == b].max() for b in np.unique(k)])
    if len(tops) < 3:
        return None
    q1, q3 = np.percentile(tops, [25, 75])
    if q3 - q1 > 0.1:  # the top does not follow the pitch: a guard along the floor above, not a handrail
        return None
    return float(np.median(tops)), len(tops)


def _record(path, schema, scale, top, flight_els, body, gflights, glandings, rails=(), overhead=None) -> StairRecord:
    stair_el = top if top.is_a("IfcStair") else None
    notes = []
    pairs = _pair_flights(gflights, flight_els, body, stair_el)
    single = len(pairs) == 1
    flights, frecs, agreements = [], [], []
    headroom = None
    for i, (el, gf) in enumerate(pairs):
        stated = _stated(el, stair_el, scale, schema, single)
        if el is not None:
            v, _ = _first(_psets(el), ["Pset_StairFlightCommon"], ("Headroom",))
            if v is not None:
                headroom = Measured(float(v) * scale)
        choice = _choose_values(i, stated, gf)
        agreements += choice.agreements
        notes += choice.notes
        flight, frec = _flight_of(el, gf, choice, top)
        flights.append(flight)
        frecs.append(frec)
    landings = []
    for face in glandings:
        z = face.z
        below = next((k for k, fl in enumerate(flights) if abs(fl.end[2] - z) <= 0.02), None)
        above = next((k for k, fl in enumerate(flights) if abs(fl.start[2] - z) <= 0.02), None)
        landings.append(Landing(Measured(z), _hull(face.tris[:, :, :2].reshape(-1, 2)), below, above))
    handrail = _handrail(rails, flights, pairs, agreements)
    if overhead is not None:
        headroom = _measured_headroom(overhead, flights, pairs, headroom, agreements)
    has_geom = any(gf is not None for _, gf in pairs)
    bottom = Measured(flights[0].start[2]) if flights and has_geom else Measured(0.0)
    topz = Measured(flights[-1].end[2]) if flights and has_geom else Measured(0.0)
    params = StairParameters(
        flights=tuple(flights),
        landings=tuple(landings),
        bottom_elevation=bottom,
        top_elevation=topz,
        stair_type=_stair_type(top, schema) if stair_el is not None else "NOTDEFINED",
        handrail_height=handrail,
        method="ifc",
        name=str(top.Name or ""),
    )
    for n in notes:
        log.info("%s: %s: %s", path, top.Name, n)
    return StairRecord(
        name=str(top.Name or ""),
        global_id=str(top.GlobalId),
        ifc_class=top.is_a(),
        predefined_type=params.stair_type,
        parameters=params,
        flights=tuple(frecs),
        agreements=tuple(agreements),
        headroom=headroom,
        path=str(path),
        schema=schema,
        notes=tuple(notes),
    )


def _pair_flights(gflights, flight_els, body, stair_el) -> list[tuple[object, _GeomFlight | None]]:
    """Geometric flights with their flight elements (by the element the treads came from), bottom to top."""
    pairs: list[tuple[object, _GeomFlight | None]] = []
    used = set()
    for gf in gflights:
        el = body[gf.element] if 0 <= gf.element < len(body) else None
        if el is not None and el.is_a("IfcStairFlight") and el.id() not in used:
            used.add(el.id())
            pairs.append((el, gf))
        else:
            pairs.append((None, gf))
    for el in flight_els:  # flights whose body gave no treads: stated values only
        if el.id() not in used:
            pairs.append((el, None))
    if not gflights and not flight_els and stair_el is not None:
        pairs.append((None, None))
    # order bottom to top
    def z_of(p):
        return p[1].treads[0].z if p[1] is not None else 0.0

    pairs.sort(key=z_of)
    return pairs


@dataclass(frozen=True)
class _FlightChoice:
    """A flight's values, each the stated one that agrees with the geometry, else the geometry's.

    sources : per quantity, where its value came from (``"pset"``, a quantity, ``"geometry"``).
    agreements, notes : each stated value against the measured one, and what disagreed.
    """

    chosen: dict[str, float]
    sources: dict[str, str]
    agreements: tuple[Agreement, ...]
    notes: tuple[str, ...]


def _choose_values(i: int, stated: dict, gf: _GeomFlight | None) -> _FlightChoice:
    measured = {}
    if gf is not None:
        measured = {"risers": float(gf.risers), "treads": float(len(gf.treads)),
                    "riser_height": gf.riser_height.value, "going": gf.going.value, "width": gf.width.value}
    chosen, sources, agreements, notes = {}, {}, [], []
    for q in ("risers", "treads", "riser_height", "going", "width"):
        cands = sorted(stated[q], key=lambda c: 0 if c[0] == "pset" else 1)
        if q in measured:
            for _kind, label, value, feet in cands:
                agreements.append(Agreement(i, q, label, value, measured[q], feet))
            ok = [c for c in cands if _agrees(q, c[2], measured[q])]
            if ok:
                chosen[q], sources[q] = ok[0][2], ok[0][0]
            else:
                chosen[q], sources[q] = measured[q], "geometry"
                if cands:
                    notes.append(f"flight {i + 1}: {q} stated {cands[0][2]:.4g} ({cands[0][1]}) disagrees with "
                                 f"the geometry {measured[q]:.4g}; the geometry is used")
        elif cands:
            chosen[q], sources[q] = cands[0][2], cands[0][0]
            if len({round(c[2], 6) for c in cands}) > 1:
                notes.append(f"flight {i + 1}: {q} is stated differently by {', '.join(c[1] for c in cands)}; "
                             f"{cands[0][1]} is used")
    return _FlightChoice(chosen=chosen, sources=sources, agreements=tuple(agreements), notes=tuple(notes))


def _flight_of(el, gf: _GeomFlight | None, choice: _FlightChoice, top) -> tuple[Flight, FlightRecord]:
    """The measured flight (per-step values from the geometry where their counts agree) and its record."""
    chosen, sources = choice.chosen, dict(choice.sources)
    risers = int(round(chosen.get("risers", 0)))
    treads = int(round(chosen.get("treads", max(risers - 1, 0))))
    if "treads" not in chosen:
        sources["treads"] = sources.get("risers", "")
    rh = float(chosen.get("riser_height", 0.0))
    going = float(chosen.get("going", 0.0))
    width = float(chosen.get("width", 0.0))

    def meas(q, value):
        if sources.get(q) == "geometry" and gf is not None:
            return getattr(gf, q)
        return Measured(value)

    if gf is not None:
        riser_heights, goings = gf.riser_heights, gf.goings
        start, end, direction, winder = gf.start, gf.end, gf.direction, gf.winder
        if len(riser_heights) != risers:  # the file's count wins; the steps then are the stated ones
            riser_heights = (rh,) * risers
        if len(goings) != treads:
            goings = (going,) * treads
    else:
        riser_heights, goings = (rh,) * risers, (going,) * treads
        start, end, direction, winder = (0.0, 0.0, 0.0), (treads * going, 0.0, risers * rh), (1.0, 0.0), False
    flight = Flight(risers=risers, treads=treads, riser_heights=tuple(riser_heights), goings=tuple(goings),
        riser_height=meas("riser_height", rh), going=meas("going", going),
        width=meas("width", width), direction=direction, start=start, end=end, winder=winder)
    frec = FlightRecord(risers, treads, rh, going, width, sources.get("riser_height", "geometry"),
                        sources, (el or top).GlobalId)
    return flight, frec


def _handrail(rails, flights: list[Flight], pairs, agreements: list) -> Measured | None:
    """The lowest handrail height (the one a minimum height binds), stated or measured; appends the agreements."""
    handrail = None
    for rail, stated, tris, own in rails:
        geo = None
        if tris is not None:
            fits = [(k, _rail_height(tris, fl)) for k, fl in enumerate(flights) if pairs[k][1] is not None]
            fits = [(k, m) for k, m in fits if m is not None and 0.3 <= m[0] <= 2.0]
            if fits:
                k, (geo, bins) = max(fits, key=lambda km: km[1][1])
                geo = Measured(geo, 0.0, support=bins)
        if not own and geo is None:
            continue  # a railing near the stair that does not run along a flight (a guard at the floor opening)
        label = f"IfcRailing {rail.Name or rail.GlobalId} Pset_RailingCommon.Height"
        if stated is not None and geo is not None:
            agreements.append(Agreement(k, "handrail_height", label, stated, geo.value))
            value = Measured(stated) if abs(stated - geo.value) <= 0.05 else geo
        else:
            value = geo if geo is not None else (Measured(stated) if stated is not None else None)
        if value is not None and (handrail is None or value.value < handrail.value):
            handrail = value  # the lowest rail: the one a minimum height binds
    return handrail


def _measured_headroom(overhead: np.ndarray, flights: list[Flight], pairs, headroom: Measured | None,
                       agreements: list) -> Measured | None:
    """The least clearance over the measured flights where it differs from the stated one; appends the agreement."""
    clear = [(k, _headroom(fl, overhead)) for k, fl in enumerate(flights) if pairs[k][1] is not None]
    clear = [(k, c) for k, c in clear if c is not None]
    if clear:
        k, (value, support) = min(clear, key=lambda kc: kc[1][0])
        if headroom is not None:
            agreements.append(Agreement(k, "headroom", "Pset_StairFlightCommon.Headroom", headroom.value, value))
        if headroom is None or abs(headroom.value - value) > 0.05:
            headroom = Measured(value, 0.0, support=support)
    return headroom
