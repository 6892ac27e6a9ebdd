"""Add the scanned stairs to the user's own IFC model (IFC2X3, IFC4 or IFC4X3).

``scan2ifc scan.ply --into building.ifc -o building+stair.ifc``: the staircase
goes into the model the surveyor already has, and nothing else of it changes.

How:

1. **Recognise** the stairs the model already has (read as ``scan2ifc check``
   reads them, :func:`scan2ifc.ifc.read.read_ifc_stairs`, in the scan's
   coordinates through the model's ``IfcMapConversion``). A scanned stair whose
   plan footprint overlaps one of them by half the smaller footprint, with
   bottoms within ``same_level`` of each other, is *reported*, not added: its
   GlobalId and name, and whether its risers, riser height and going agree
   with the scan (the reader's tolerances: risers exactly, lengths within
   max(5 mm, 2 %)).
2. **Place** each other stair in the model's engineering coordinates: the scan's
   (projected) coordinates mapped back through the model's ``IfcMapConversion``
   (``local = R^T (world - offset) / scale``), in the model's length unit
   (:func:`ifcopenshell.util.unit.calculate_unit_scale`). It goes on the storey
   whose elevation matches its bottom within ``storey_tolerance``; where none
   does, a new ``IfcBuildingStorey`` is aggregated under the model's building by
   a new ``IfcRelAggregates``.
3. **Build** it with the IFC writer (:func:`scan2ifc.ifc.writer.build_ifc`) into a
   scratch model in IFC4 (IFC4X3 for an IFC4X3 model), and **copy** the stair's
   entity graph (stair, flights, landings, railings, their geometry, property
   and quantity sets, aggregation and connection relationships) into the
   user's model with IfcOpenShell's schema ``Migrator`` (which also rewrites
   IFC4 entities into IFC2X3: ``PredefinedType`` -> ``ShapeType``,
   ``NumberOfRisers`` -> ``NumberOfRiser``). The scratch model's storey
   placement, representation contexts and owner history are mapped onto the
   user's (its storey's placement, its ``Body`` / ``Axis`` or ``Model``
   contexts, a new ``IfcOwnerHistory`` of scan2ifc with ChangeAction ADDED),
   so no scratch project, site, building or context is copied.
4. **Contain** the stair in the storey by a new
   ``IfcRelContainedInSpatialStructure``: the model's own relationships are
   never edited, so every original entity keeps every attribute.

The output is written atomically; the input file is only read.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import ifcopenshell
import ifcopenshell.guid
import ifcopenshell.util.element
import ifcopenshell.util.placement
import ifcopenshell.util.representation
import ifcopenshell.util.schema
import ifcopenshell.util.unit
import numpy as np

from .._version import __version__
from ..atomic import atomic_path
from ..errors import ParameterError, ReadError, WriteError, check_param
from ..types import StairModel
from .locate import StairTarget
from .read import _agrees, _map_conversion, _open, _parts, read_ifc_stairs
from .writer import build_ifc

log = logging.getLogger(__name__)

SCHEMAS = ("IFC2X3", "IFC4", "IFC4X3")
_NAMESPACE = uuid.UUID("3d6f1f52-2b1c-5e8a-9c0d-5ca2f1c1a70e")
#: the owner history's date (seconds since 1970) when SOURCE_DATE_EPOCH is not set: 2000-01-01, the writer's
_FIXED_EPOCH = 946684800
#: metres; a stair farther than this from the model's origin is probably in other coordinates than the model
_FAR = 2000.0
#: measure types scaled from metres into the model's units, by the unit type that scales them
_MEASURES = {"IfcLengthMeasure": "LENGTHUNIT", "IfcPositiveLengthMeasure": "LENGTHUNIT",
             "IfcNonNegativeLengthMeasure": "LENGTHUNIT", "IfcAreaMeasure": "AREAUNIT",
             "IfcVolumeMeasure": "VOLUMEUNIT"}


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Comparison:
    """One quantity of a stair the model already has, beside the scan's (metres; risers a count)."""

    quantity: str
    model: float
    scan: float
    agrees: bool


@dataclass(frozen=True)
class RecognisedStair:
    """A scanned stair (``index`` into the models) the model already has: reported, not added."""

    index: int
    global_id: str
    name: str
    ifc_class: str
    comparisons: tuple[Comparison, ...]

    @property
    def agrees(self) -> bool:
        return all(c.agrees for c in self.comparisons)


@dataclass(frozen=True)
class AddedStair:
    """A scanned stair added to the model, on ``storey`` (a new one when ``new_storey``)."""

    index: int
    global_id: str
    name: str
    storey_global_id: str
    storey_name: str
    storey_elevation: float  # metres, in the model's engineering coordinates
    new_storey: bool


@dataclass(frozen=True)
class MergeResult:
    """What :func:`merge_into` did; ``targets`` name, per scanned stair, the model's element for it."""

    source: str
    output: str
    schema: str
    unit_scale: float
    georeferenced: bool
    added: tuple[AddedStair, ...]
    recognised: tuple[RecognisedStair, ...]
    targets: tuple[StairTarget, ...]

    def summary_lines(self) -> list[str]:
        geo = ", georeferenced" if self.georeferenced else ""
        lines = [f"  into {Path(self.source).name} ({self.schema}, 1 unit = {self.unit_scale:g} m{geo}) -> {self.output}"]
        for r in self.recognised:
            parts = []
            for c in r.comparisons:
                if c.quantity == "risers":
                    parts.append(f"risers {c.model:.0f} / scan {c.scan:.0f}")
                else:
                    parts.append(f"{c.quantity.replace('_', ' ')} {c.model * 1000:.1f} / scan {c.scan * 1000:.1f} mm")
                parts[-1] += " agree" if c.agrees else " DISAGREE"
            lines.append(f"    stair {r.index + 1}: already in the model as {r.ifc_class} {r.global_id} "
                         f"'{r.name}', not added: {', '.join(parts)}")
        for a in self.added:
            lines.append(f"    stair {a.index + 1}: added as IfcStair {a.global_id} on "
                         f"{'new ' if a.new_storey else ''}storey '{a.storey_name}' ({a.storey_elevation:+.3f} m)")
        return lines


# --------------------------------------------------------------------------- the verb
def merge_into(
    model: str | os.PathLike,
    models: Sequence[StairModel],
    output: str | os.PathLike,
    *,
    checks: Sequence[Sequence[Mapping[str, Any]]] | None = None,
    guid_seed: str = "",
    storey_tolerance: float = 0.10,
    same_level: float = 0.5,
    min_overlap: float = 0.5,
) -> MergeResult:
    """Add the stairs ``models`` to the IFC model ``model``; write the result to ``output``.

    Parameters
    ----------
    model : the user's IFC2X3 / IFC4 / IFC4X3 file (only read).
    models : fitted stairs, in the scan's coordinates (metres; projected coordinates
        where the model has an ``IfcMapConversion``).
    output : the IFC file to write (atomically); must not be ``model``.
    checks : per model, code-check rows as :func:`scan2ifc.ifc.write_ifc` takes them.
    guid_seed : text that identifies the scan; the new GlobalIds derive from it.
    storey_tolerance : metres; a stair goes on the storey whose elevation is within
        this of its bottom (the nearest one), else on a new storey.
    same_level, min_overlap : a model's stair is the scanned one when their bottoms are
        within ``same_level`` metres and their plan footprints overlap by ``min_overlap``
        of the smaller one.

    Returns
    -------
    MergeResult : the stairs added (GlobalId, storey) and recognised (GlobalId, name,
        agreement of risers, riser height and going).

    Raises
    ------
    ReadError : ``model`` is not a readable IFC of a supported schema.
    ParameterError : bad settings, or ``output`` is ``model``.
    WriteError : ``output`` cannot be written.

    Example
    -------
    >>> result = merge_into("building.ifc", [stair], "building+stair.ifc")  # doctest: +SKIP
    >>> result.added[0].storey_name
    """
    func = "merge_into"
    models = list(models)
    check_param(len(models) > 0, "models", func, "a non-empty sequence of StairModel", models)
    for m in models:
        check_param(isinstance(m, StairModel), "models", func, "a sequence of StairModel", type(m).__name__)
    if checks is not None:
        check_param(len(checks) == len(models), "checks", func, f"a sequence of {len(models)} lists", len(checks))
    check_param(storey_tolerance > 0, "storey_tolerance", func, "a float in (0, inf)", storey_tolerance)
    src, out = Path(model), Path(output)
    if src.exists() and out.exists() and out.resolve() == src.resolve():
        raise ParameterError(f"The 'output' parameter of {func} must be another file than the model "
                             f"(the model itself is never changed). Got {str(output)!r} instead.")
    f = _open(src)
    schema = f.schema
    if schema not in SCHEMAS:
        raise ReadError(f"{model}: schema {schema} is not supported; give an IFC2X3, IFC4 or IFC4X3 model")
    scale = float(ifcopenshell.util.unit.calculate_unit_scale(f)) or 1.0
    conv = _map_conversion(f, scale)

    existing = _existing_stairs(f, src)
    found = _recognise(models, existing, src, same_level=same_level, min_overlap=min_overlap)
    targets, to_add = found.targets, found.to_add
    added: list[AddedStair] = []
    if to_add:
        added = _add(f, [models[i] for i in to_add], to_add,
                     None if checks is None else [checks[i] for i in to_add],
                     conv=conv, scale=scale, seed=guid_seed, storey_tolerance=storey_tolerance, targets=targets)
    try:
        with atomic_path(out, suffix=".ifc") as tmp:
            f.write(str(tmp))
    except OSError as exc:
        raise WriteError(f"{output}: cannot write the IFC ({exc})") from None
    return MergeResult(str(src), str(out), schema, scale, conv is not None, tuple(added), tuple(found.recognised),
                       tuple(targets))


@dataclass(frozen=True)
class _Recognition:
    """Which of the scanned stairs the model already has, and which are to be added (their indices)."""

    recognised: list[RecognisedStair]
    targets: list[StairTarget | None]
    to_add: list[int]


def _recognise(models: list[StairModel], existing, src: Path, *, same_level: float, min_overlap: float) -> _Recognition:
    recognised: list[RecognisedStair] = []
    targets: list[StairTarget | None] = [None] * len(models)
    to_add = []
    for i, m in enumerate(models):
        rec = _same_stair(m, existing, same_level=same_level, min_overlap=min_overlap)
        if rec is None:
            to_add.append(i)
            continue
        recognised.append(RecognisedStair(i, rec.global_id, rec.name, rec.ifc_class, _compare(m, rec)))
        targets[i] = StairTarget(rec.global_id, rec.name, tuple(fr.element for fr in rec.flights))
        log.info("%s: stair %d is %s %s '%s' of the model; not added", src, i + 1, rec.ifc_class, rec.global_id, rec.name)
    return _Recognition(recognised=recognised, targets=targets, to_add=to_add)


# --------------------------------------------------------------------------- recognising
def _existing_stairs(f, path) -> list:
    if not f.by_type("IfcStair") and not f.by_type("IfcStairFlight"):
        return []
    # stairs only: their railings' heights play no part in telling where a stair is
    return read_ifc_stairs(path, railings=False)


def _box(corners: list) -> tuple[float, float, float, float] | None:
    if not corners:
        return None
    a = np.asarray(corners, float).reshape(-1, 2)
    return float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 0].max()), float(a[:, 1].max())


def _rect(start, direction, run: float, width: float) -> list:
    s = np.asarray(start[:2], float)
    d = np.asarray(direction[:2], float)
    d = d / (np.linalg.norm(d) or 1.0)
    n = np.array([-d[1], d[0]]) * width / 2
    e = s + d * run
    return [s + n, s - n, e + n, e - n]


def _footprint_model(m: StairModel):
    corners = []
    for fl in m.flights:
        corners += _rect(fl.start, fl.direction, max(fl.treads, 1) * fl.going, fl.width)
    for lm in m.landings:
        corners += [tuple(p) for p in lm.outline]
    return _box(corners)


def _footprint_record(rec):
    p = rec.parameters
    corners = []
    for fl in p.flights:
        run = math.dist(fl.start[:2], fl.end[:2]) or fl.run
        corners += _rect(fl.start, fl.direction, run, fl.width.value)
    for lm in p.landings:
        corners += [tuple(q) for q in lm.outline]
    return _box(corners)


def _overlap(a, b) -> float:
    """Intersection area over the smaller area of two plan boxes (xmin, ymin, xmax, ymax)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    area = lambda r: max((r[2] - r[0]) * (r[3] - r[1]), 1e-6)
    return w * h / min(area(a), area(b))


def _same_stair(m: StairModel, records, *, same_level: float, min_overlap: float):
    mine = _footprint_model(m)
    best, best_overlap = None, 0.0
    for rec in records:
        p = rec.parameters
        if p.total_rise <= 0:  # stated values only, no geometry: the reader cannot say where it is
            continue
        if abs(p.bottom_elevation.value - m.storey_elevations[0]) > same_level:
            continue
        theirs = _footprint_record(rec)
        if mine is None or theirs is None:
            continue
        ov = _overlap(mine, theirs)
        if ov >= min_overlap and ov > best_overlap:
            best, best_overlap = rec, ov
    return best


def _mean(values, weights) -> float:
    w = np.asarray(weights, float)
    return float(np.average(np.asarray(values, float), weights=w)) if w.sum() > 0 else float(np.mean(values))


def _compare(m: StairModel, rec) -> tuple[Comparison, ...]:
    """Risers, riser height and going of the model's stair beside the scan's (measured where known)."""
    if m.measured is not None and len(m.measured.flights) == len(m.flights):
        scan = [(f.risers, f.treads, f.riser_height.value, f.going.value) for f in m.measured.flights]
    else:
        scan = [(f.risers, f.treads, f.riser_height, f.going) for f in m.flights]
    theirs = [(f.risers, f.treads, f.riser_height, f.going) for f in rec.flights]
    out = []
    for q, pick in (("risers", None), ("riser_height", 2), ("going", 3)):
        if q == "risers":
            a, b = float(sum(t[0] for t in theirs)), float(sum(t[0] for t in scan))
        else:
            weight = 0 if q == "riser_height" else 1
            a = _mean([t[pick] for t in theirs], [t[weight] for t in theirs])
            b = _mean([t[pick] for t in scan], [t[weight] for t in scan])
        out.append(Comparison(q, a, b, bool(_agrees(q, a, b))))
    return tuple(out)


# --------------------------------------------------------------------------- adding
def _guid(seed: str, path: str) -> str:
    return ifcopenshell.guid.compress(uuid.uuid5(_NAMESPACE, f"{seed}\x1f{path}").hex)


def _to_local(m: StairModel, conv) -> StairModel:
    """The model in the IFC's engineering coordinates (metres): the map conversion undone."""
    if conv is None:
        return m
    off, cos, sin, k = conv

    def xy(x, y):
        dx, dy = (x - off[0]) / k, (y - off[1]) / k
        return (cos * dx + sin * dy, -sin * dx + cos * dy)

    def direction(d):
        return (cos * d[0] + sin * d[1], -sin * d[0] + cos * d[1])

    flights = tuple(replace(fl, start=(*xy(fl.start[0], fl.start[1]), fl.start[2] - off[2]),
                            direction=direction(fl.direction)) for fl in m.flights)
    landings = tuple(replace(lm, elevation=lm.elevation - off[2], outline=tuple(xy(*q) for q in lm.outline))
                     for lm in m.landings)
    return replace(m, flights=flights, landings=landings,
                   storey_elevations=tuple(e - off[2] for e in m.storey_elevations))


def _world(placement) -> np.ndarray:
    return ifcopenshell.util.placement.get_local_placement(placement) if placement is not None else np.eye(4)


def _storeys(f, scale: float) -> list[tuple[float, Any]]:
    """(elevation in metres, storey) of every storey: its placement's height, else its Elevation."""
    out = []
    for s in f.by_type("IfcBuildingStorey"):
        if s.ObjectPlacement is not None:
            z = float(_world(s.ObjectPlacement)[2, 3])
        elif s.Elevation is not None:
            z = float(s.Elevation)
        else:
            continue
        out.append((z * scale, s))
    return out


def _when() -> int:
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    return int(epoch) if epoch.isdigit() else _FIXED_EPOCH


def _owner_history(f):
    """scan2ifc's IfcOwnerHistory in ``f`` (ChangeAction ADDED), valid in IFC2X3 and IFC4."""
    when = _when()
    org = f.create_entity("IfcOrganization", Name="scan2ifc")
    person = f.create_entity("IfcPerson", FamilyName="scan2ifc")  # IFC2X3 asks for a family or given name
    user = f.create_entity("IfcPersonAndOrganization", ThePerson=person, TheOrganization=org)
    app = f.create_entity("IfcApplication", ApplicationDeveloper=org, Version=str(__version__),
                          ApplicationFullName="scan2ifc", ApplicationIdentifier="scan2ifc")
    # IFC4 asks for a LastModifiedDate beside ChangeAction ADDED
    return f.create_entity("IfcOwnerHistory", OwningUser=user, OwningApplication=app, ChangeAction="ADDED",
                           LastModifiedDate=when, CreationDate=when)


def _context(f, identifier: str, view: str):
    """The model's 3D context for ``identifier`` (Body, Axis): its sub-context, else its Model context."""
    get = ifcopenshell.util.representation.get_context
    ctx = get(f, "Model", identifier, view) or get(f, "Model", identifier) or get(f, "Model")
    if ctx is None:
        ctx = next((c for c in f.by_type("IfcGeometricRepresentationContext", include_subtypes=False)
                    if c.CoordinateSpaceDimension == 3), None)
    if ctx is None:
        raise ReadError("the model has no 3D representation context to add a stair's geometry to")
    return ctx


def _axis2(f, matrix: np.ndarray):
    m = np.asarray(matrix, float)
    pt = f.create_entity("IfcCartesianPoint", Coordinates=[float(v) + 0.0 for v in m[:3, 3]])
    axis = f.create_entity("IfcDirection", DirectionRatios=[float(v) + 0.0 for v in m[:3, 2]])
    ref = f.create_entity("IfcDirection", DirectionRatios=[float(v) + 0.0 for v in m[:3, 0]])
    return f.create_entity("IfcAxis2Placement3D", Location=pt, Axis=axis, RefDirection=ref)


def _placement(f, matrix: np.ndarray, relative_to):
    return f.create_entity("IfcLocalPlacement", PlacementRelTo=relative_to, RelativePlacement=_axis2(f, matrix))


def _measure_type(attr_type) -> str | None:
    for name in _MEASURES:
        if ifcopenshell.util.unit.is_attr_type(attr_type, name, include_select_types=False):
            return name
    return None


def _scale_measures(f, factors: Mapping[str, float]) -> None:
    """Multiply every length, area and volume value of ``f`` by its unit type's factor."""
    schema = ifcopenshell.ifcopenshell_wrapper.schema_by_name(f.schema_identifier)

    def mul(v, k):
        return tuple(mul(x, k) for x in v) if isinstance(v, tuple) else float(v) * k

    def wrapped(v):
        name = v.is_a()
        return f.create_entity(name, mul(v.wrappedValue, factors[_MEASURES[name]])) if name in _MEASURES else v

    for el in list(f):
        decl = schema.declaration_by_name(el.is_a()).as_entity()
        for i, (attr, derived) in enumerate(zip(decl.all_attributes(), decl.derived())):
            if derived:
                continue
            v = el[i]
            if v is None:
                continue
            if isinstance(v, ifcopenshell.entity_instance):
                if v.id() == 0 and v.is_a() in _MEASURES:
                    el[i] = wrapped(v)
                continue
            if isinstance(v, tuple) and v and isinstance(v[0], ifcopenshell.entity_instance):
                if any(x.id() == 0 and x.is_a() in _MEASURES for x in v):
                    el[i] = [wrapped(x) if x.id() == 0 else x for x in v]
                continue
            kind = _measure_type(attr.type_of_attribute())
            if kind is not None and isinstance(v, (float, int, tuple)) and not isinstance(v, bool):
                el[i] = mul(v, factors[_MEASURES[kind]])


def _add(f, models, indices, checks, *, conv, scale, seed, storey_tolerance, targets) -> list[AddedStair]:
    local = [_to_local(m, conv) for m in models]
    _warn_far_from_origin(indices, local, conv)
    scratch = _scratch_model(f, local, seed, checks)
    existing_guids = {e.GlobalId for e in f.by_type("IfcRoot")}
    owner = _owner_history(f)
    migrator = ifcopenshell.util.schema.Migrator()
    _map_owner_and_contexts(f, scratch, owner, migrator)

    storeys = _storeys(f, scale)
    buildings = f.by_type("IfcBuilding")
    new_storeys: dict[float, Any] = {}
    contained: dict[int, list] = {}
    added = []
    placed = []
    for i, m, stair in zip(indices, local, scratch.by_type("IfcStair")):
        bottom = m.storey_elevations[0]
        near = min(storeys, key=lambda s: abs(s[0] - bottom), default=None)
        if near is not None and abs(near[0] - bottom) <= storey_tolerance:
            elevation, storey, new = near[0], near[1], False
        else:
            elevation, new = bottom, True
            key = round(bottom, 4)
            if key not in new_storeys:
                if not buildings:
                    raise ReadError("the model has no IfcBuilding to add a storey for the stair to")
                new_storeys[key] = _new_storey(f, buildings[0], bottom, scale, seed, owner)
                log.info("no storey of the model at %+.3f m (within %.2f m): a new storey is added",
                         bottom, storey_tolerance)
            storey = new_storeys[key]
        _anchor_on_storey(scratch, stair, storey, migrator)
        placed.append((i, stair, storey, elevation, new))
    for i, stair, storey, elevation, new in placed:
        new_stair = _copy_new_stair(scratch, stair, f, migrator, existing_guids)
        contained.setdefault(storey.id(), []).append(new_stair)
        flights = sorted((p for p in _parts(stair) if p.is_a("IfcStairFlight")),
                         key=lambda p: ifcopenshell.util.element.get_pset(p, "Scan2Ifc_StairFlight", "Index") or 0)
        targets[i] = StairTarget(str(new_stair.GlobalId), str(new_stair.Name or ""),
                                 tuple(str(p.GlobalId) for p in flights))
        added.append(AddedStair(i, str(new_stair.GlobalId), str(new_stair.Name or ""), str(storey.GlobalId),
                                str(storey.Name or ""), float(elevation), new))
    for sid, elements in contained.items():
        storey = f.by_id(sid)
        f.create_entity("IfcRelContainedInSpatialStructure", GlobalId=_guid(seed, f"into/{storey.GlobalId}/contains"),
                        OwnerHistory=owner, RelatedElements=elements, RelatingStructure=storey)
    return added


def _warn_far_from_origin(indices, local: list[StairModel], conv) -> None:
    for i, m in zip(indices, local):
        far = float(np.hypot(*m.flights[0].start[:2]))
        if far > _FAR:
            how = ("its IfcMapConversion does not bring the scan near it" if conv is not None else
                   "it has no IfcMapConversion to map the scan's survey coordinates")
            log.warning("stair %d lands %.0f m from the model's origin: is the scan in the model's coordinates? "
                        "(%s)", i + 1, far, how)


def _scratch_model(f, local: list[StairModel], seed: str, checks):
    """The stairs built on their own in the model's schema and units, to be copied into the model."""
    schema = f.schema
    scratch = build_ifc(local, schema="IFC4X3" if schema == "IFC4X3" else "IFC4", offset=(0.0, 0.0, 0.0),
                        guid_seed=f"{seed}\x1finto", checks=checks)
    factors = {unit: 1.0 / (float(ifcopenshell.util.unit.calculate_unit_scale(f, unit)) or 1.0)
               for unit in ("LENGTHUNIT", "AREAUNIT", "VOLUMEUNIT")}
    if any(abs(k - 1.0) > 1e-12 for k in factors.values()):
        _scale_measures(scratch, factors)
    return scratch


def _map_owner_and_contexts(f, scratch, owner, migrator) -> None:
    """The scratch model's contexts and owner history are the user's: nothing of them is copied."""
    scratch_owner = scratch.create_entity("IfcOwnerHistory")
    for ent in scratch.by_type("IfcRoot"):
        ent.OwnerHistory = scratch_owner
    migrator.migrated_ids[scratch_owner.id()] = owner.id()
    for sub in scratch.by_type("IfcGeometricRepresentationSubContext"):
        view = "GRAPH_VIEW" if sub.ContextIdentifier == "Axis" else "MODEL_VIEW"
        migrator.migrated_ids[sub.id()] = _context(f, sub.ContextIdentifier, view).id()


def _anchor_on_storey(scratch, stair, storey, migrator) -> None:
    """Place ``stair`` relative to the model's ``storey``.

    The scratch model's storey stands at the stair's bottom; the stair gets an anchor
    of its own that stands for the model storey's placement. Every stair is anchored
    before any is copied, as a relationship shared by several stairs (a type, a
    material) brings the others' parts along with the first.
    """
    pl = stair.ObjectPlacement
    world = _world(pl)
    if storey.ObjectPlacement is not None:
        rel = np.linalg.solve(_world(storey.ObjectPlacement), world)
        anchor = scratch.create_entity("IfcLocalPlacement", RelativePlacement=_axis2(scratch, np.eye(4)))
        pl.PlacementRelTo = anchor
        migrator.migrated_ids[anchor.id()] = storey.ObjectPlacement.id()
    else:
        rel, pl.PlacementRelTo = world, None
    pl.RelativePlacement = _axis2(scratch, rel)


def _copy_new_stair(scratch, stair, f, migrator, existing_guids: set):
    """The stair copied into the model; a GlobalId the model already has means this scan was added before."""
    copied = _copy_stair(scratch, stair, f, migrator)
    clash = [g for g in copied if g in existing_guids]
    if clash:
        raise WriteError(f"the model already has an element with GlobalId {clash[0]}; "
                         "was this scan added to it before?")
    return f.by_id(migrator.migrated_ids[stair.id()])


def _new_storey(f, building, elevation: float, scale: float, seed: str, owner):
    """A storey at ``elevation`` (metres, engineering), aggregated under ``building`` by a new relationship."""
    z = elevation / scale
    target = np.eye(4)
    target[2, 3] = z
    rel_to = building.ObjectPlacement
    matrix = np.linalg.solve(_world(rel_to), target) if rel_to is not None else target
    storey = f.create_entity(
        "IfcBuildingStorey", GlobalId=_guid(seed, f"into/storey/{elevation:.4f}"), OwnerHistory=owner,
        Name=f"Level {elevation:+.3f}", Description="added by scan2ifc for a scanned stair",
        ObjectPlacement=_placement(f, matrix, rel_to), CompositionType="ELEMENT", Elevation=float(z),
    )
    f.create_entity("IfcRelAggregates", GlobalId=_guid(seed, f"into/storey/{elevation:.4f}/aggregated"),
                    OwnerHistory=owner, RelatingObject=building, RelatedObjects=[storey])
    return storey


def _copyable(scratch, rel, f, migrator) -> bool:
    """Can ``rel`` go into ``f`` whole: nothing of the scratch model's spatial structure in it,
    and every class of it known to ``f``'s schema (directly or through the Migrator's table)?"""
    schema = ifcopenshell.ifcopenshell_wrapper.schema_by_name(f.schema_identifier)
    for e in scratch.traverse(rel):
        if e.is_a("IfcSpatialElement") or e.is_a("IfcSpatialStructureElement") or e.is_a("IfcProject"):
            return False  # the containment, declarations: the model's own structure takes their place
        if e.id() in migrator.migrated_ids:
            continue
        try:
            schema.declaration_by_name(e.is_a())
        except RuntimeError:
            if not (f.schema == "IFC2X3" and migrator.class_4_to_2x3.get(e.is_a())):
                log.info("%s has no %s: %s of the stair is not copied", f.schema, e.is_a(), rel.is_a())
                return False
    return True


def _copy_stair(scratch, stair, f, migrator) -> list[str]:
    """Copy ``stair``, its parts and their relationships (not its containment) into ``f``; their GlobalIds.

    Every relationship of the stair and its parts is copied (aggregation, property and
    quantity sets, connections, and types or materials where the writer makes them)
    unless it reaches the scratch model's spatial structure or a class the model's
    schema lacks (an IfcStairType in IFC2X3).
    """
    members = {stair.id()} | {p.id() for p in _parts(stair)}
    rels = {}
    for mid in members:
        for inv in scratch.get_inverse(scratch.by_id(mid)):
            if inv.is_a("IfcRelationship") and inv.id() not in rels and _copyable(scratch, inv, f, migrator):
                rels[inv.id()] = inv
    roots = [stair] + [rels[k] for k in sorted(rels)]
    # the Migrator reports attributes it cannot map on stdout; the few it cannot are set below
    with contextlib.redirect_stdout(io.StringIO()):
        for ent in roots:
            migrator.migrate(ent, f)
    if f.schema == "IFC2X3":
        for mid in members:
            old, new = scratch.by_id(mid), f.by_id(migrator.migrated_ids[mid])
            # an IFC4 occurrence leaves its PredefinedType to its type, if it has one; IFC2X3 needs it here
            kind = ifcopenshell.util.element.get_predefined_type(old)
            if old.is_a("IfcStairFlight"):
                new.NumberOfRiser = old.NumberOfRisers
                new.ObjectType = new.ObjectType or kind  # IFC2X3 flights have no PredefinedType
            elif old.is_a("IfcStair"):
                new.ShapeType = new.ShapeType or kind or "NOTDEFINED"
    return [str(f.by_id(migrator.migrated_ids[e.id()]).GlobalId)
            for e in scratch.by_type("IfcRoot") if e.id() in migrator.migrated_ids]
