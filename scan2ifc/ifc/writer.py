"""Build and write the IFC of fitted stair models.

What goes into the file (IFC4 by default, IFC4X3 on request):

* ``IfcProject > IfcSite > IfcBuilding > IfcBuildingStorey`` (one storey per
  distinct level of the models' ``storey_elevations``), SI units with metres
  set explicitly (``unit.assign_unit()`` without arguments gives millimetres).
* per :class:`~scan2ifc.types.StairModel` one ``IfcStair`` (PredefinedType from
  the template, ``USERDEFINED`` + ObjectType for designs IFC does not name),
  contained in the storey at its bottom level and decomposed
  (``IfcRelAggregates``) into ``IfcStairFlight`` (STRAIGHT / WINDER, with
  NumberOfRisers, NumberOfTreads, RiserHeight, TreadLength), ``IfcSlab``
  LANDING and, where a handrail height is known, ``IfcRailing`` HANDRAIL;
  flights and the landings / flights they meet are joined by
  ``IfcRelConnectsElements``.
* geometry: a flight's Body is its stepped profile with the waist below
  (``IfcArbitraryClosedProfileDef``) extruded over the width; a winder flight's
  Body is one extruded wedge per winder tread; landings are extruded slabs whose
  top is the landing level; railings are swept disks along the right-hand side
  (walking up) at the handrail height above the pitch line; every flight has an
  Axis (walking line, Curve2D) representation.
* placements: world coordinates of the file equal the model's coordinates in
  metres. Models far from the origin (``|x|`` or ``|y|`` beyond
  ``far_from_origin``) are written in local coordinates ``world - offset``
  with an ``IfcMapConversion`` carrying the offset (Eastings, Northings,
  OrthogonalHeight); the building's ElevationOfRefHeight is the height offset.
* properties: ``Pset_StairCommon``, ``Pset_StairFlightCommon`` (``NumberOfRiser``
  singular, as the standard spells it), ``Pset_SlabCommon``,
  ``Pset_RailingCommon`` (Status = EXISTING), base quantities
  (``Qto_StairFlightBaseQuantities``, ``Qto_SlabBaseQuantities``,
  ``Qto_RailingBaseQuantities``).

  IFC has no standard *width* of a stair or flight, so we carry it twice: as an
  ``IfcQuantityLength`` "Width" in our quantity sets ``Scan2Ifc_StairFlightQuantities``
  (beside Run and Rise) and ``Scan2Ifc_StairQuantities`` (beside TotalRise,
  WalkingLineLength, GrossVolume), and as "Width" in our property sets
  ``Scan2Ifc_StairFlight`` / ``Scan2Ifc_Stair`` (which also hold the template,
  turn and going). Measurement quality goes in ``Scan2Ifc_MeasurementQuality``
  (per measured parameter ``<Name>Value``, ``<Name>Uncertainty``,
  ``<Name>Support``, ``<Name>Residual``), the template fit's residuals in
  ``Scan2Ifc_FitResiduals`` and code-check results in ``Scan2Ifc_CodeChecks``
  (per rule ``<rule>.Status``, ``.Actual``, ``.Uncertainty``, ``.Limit``,
  ``.Unit``, ``.Message``).
* the design as types, a material on every element, and the rules of the design
  and of the checked codes as IFC constraints (``IfcStairType`` /
  ``IfcStairFlightType`` / ``IfcSlabType`` / ``IfcRailingType``,
  ``IfcRelAssociatesMaterial``, ``IfcObjective`` + ``IfcMetric`` +
  ``IfcRelAssociatesConstraint``): see :mod:`scan2ifc.ifc.parametric`. The
  derived values those rules bound are in the psets above:
  ``Scan2Ifc_StairFlight`` StepRule (2R + G), Pitch, OpenRisers (when
  measured); ``Scan2Ifc_Stair`` RiserSum, FlightAngle<a>To<b>;
  ``Scan2Ifc_Landing`` Width and Depth (across and along the flight below) and,
  for a half-space landing, Well.
* GlobalIds are ``uuid5(guid_seed + element path)``, the header time stamp is
  fixed: the same models and seed give a byte-identical file.
"""

from __future__ import annotations

import logging
import math
import os
import uuid
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import ifcopenshell
import ifcopenshell.api.aggregate
import ifcopenshell.api.context
import ifcopenshell.api.geometry
import ifcopenshell.api.georeference
import ifcopenshell.api.project
import ifcopenshell.api.pset
import ifcopenshell.api.root
import ifcopenshell.api.spatial
import ifcopenshell.api.unit
import ifcopenshell.guid
import numpy as np

from .._version import __version__
from ..atomic import atomic_path
from ..design.layout import winder_turn
from ..design.templates import IFC_STAIR_TYPES, left_of, winder_geometry
from ..errors import WriteError, check_param
from ..types import FlightModel, LandingModel, Measured, StairModel
from .parametric import (
    MATERIALS,
    Parametric,
    code_rules,
    design_rules,
    flight_angle,
    flight_angle_pairs,
    requested_codes,
    template_of,
    write_rules,
)
from .parametric import prop_name as _prop_name

log = logging.getLogger(__name__)

SCHEMAS = ("IFC4", "IFC4X3")
_NAMESPACE = uuid.UUID("6f1c0d1e-3b5a-5d0e-9a51-5ca2f1c0ffee")
#: header time stamp: fixed so that the same input gives the same bytes
TIMESTAMP = "2000-01-01T00:00:00"


# --------------------------------------------------------------------------- small helpers
def _guid(seed: str, path: str) -> str:
    return ifcopenshell.guid.compress(uuid.uuid5(_NAMESPACE, f"{seed}\x1f{path}").hex)


def _f(x) -> float:
    """A plain float with negative zero folded (so the text never says -0.)."""
    return float(x) + 0.0


def _matrix(origin, x_axis=(1.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    dx, dy = float(x_axis[0]), float(x_axis[1])
    n = math.hypot(dx, dy)
    dx, dy = dx / n, dy / n
    m[:3, 0] = (dx, dy, 0.0)
    m[:3, 1] = (-dy, dx, 0.0)
    m[:3, 3] = [_f(v) for v in origin]
    return m


def _unit(d) -> np.ndarray:
    d = np.asarray(d, float)[:2]
    return d / np.linalg.norm(d)


def _polygon_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def flight_profile(f: FlightModel) -> np.ndarray:
    """Stepped side profile of a straight flight in its own frame.

    ``u`` runs along the flight from the face of the first riser, ``v`` up from
    the walking surface it starts on. The profile holds the ``treads``
    treads (tread ``i`` at ``v = i * riser_height``) and ends at the top riser's
    plane ``u = treads * going`` (the landing or floor above carries the top
    step). The soffit runs parallel to the pitch at ``waist`` (square to it)
    below the steps' inner corners and meets the floor. Nosings project
    ``nosing`` over the riser below (thickness ``min(0.04, riser / 3)``).

    Returns (m, 2) float, counter-clockwise, not closed.
    """
    _n, g, h = f.risers, f.going, f.riser_height
    run = f.treads * g
    alpha = math.atan2(h, g)
    # soffit: v = u * tan(alpha) - waist / cos(alpha); meets v = 0 at u0
    drop = f.waist / math.cos(alpha)
    u0 = drop / math.tan(alpha)
    pts: list[tuple[float, float]] = [(0.0, 0.0)]
    top_inner = f.treads * h  # inner corner of the top riser at u = run
    if u0 < run:
        pts += [(u0, 0.0), (run, top_inner - drop)]
    else:
        pts += [(run, 0.0)]
    pts.append((run, top_inner))
    tn = min(0.04, h / 3.0)
    for i in range(f.treads, 0, -1):  # tread i at v = i h from u = (i-1) g to i g
        u = (i - 1) * g
        if f.nosing > 0:
            pts += [(u - f.nosing, i * h), (u - f.nosing, i * h - tn), (u, i * h - tn)]
        else:
            pts.append((u, i * h))
        if i > 1:
            pts.append((u, (i - 1) * h))
    return np.array(pts, dtype=float)




# --------------------------------------------------------------------------- builder
class _Builder:
    def __init__(self, schema: str, seed: str):
        self.file = ifcopenshell.api.project.create_file(version=schema)
        self.seed = seed
        self.paths: dict[int, str] = {}

    def root(self, ifc_class: str, path: str, predefined_type: str | None = None, name: str | None = None):
        ent = ifcopenshell.api.root.create_entity(
            self.file, ifc_class=ifc_class, predefined_type=predefined_type, name=name
        )
        self.paths[ent.id()] = path
        return ent

    # geometry ----------------------------------------------------------------
    def pt(self, *c):
        return self.file.createIfcCartesianPoint([_f(v) for v in c])

    def dirn(self, *c):
        return self.file.createIfcDirection([_f(v) for v in c])

    def polyline(self, pts, closed=False):
        ps = [self.pt(*p) for p in pts]
        if closed:
            ps.append(ps[0])
        return self.file.createIfcPolyline(ps)

    def profile(self, pts, name=None):
        return self.file.createIfcArbitraryClosedProfileDef("AREA", name, self.polyline(pts, closed=True))

    def extrusion(self, profile, depth, location=(0.0, 0.0, 0.0), axis=None, ref=None, direction=(0.0, 0.0, 1.0)):
        pos = self.file.createIfcAxis2Placement3D(
            self.pt(*location),
            self.dirn(*axis) if axis is not None else None,
            self.dirn(*ref) if ref is not None else None,
        )
        return self.file.createIfcExtrudedAreaSolid(profile, pos, self.dirn(*direction), _f(depth))

    def shape(self, context, identifier, rep_type, items):
        return self.file.createIfcShapeRepresentation(context, identifier, rep_type, list(items))

    def assign(self, product, *reps):
        for rep in reps:
            ifcopenshell.api.geometry.assign_representation(self.file, product=product, representation=rep)

    def place(self, product, matrix):
        ifcopenshell.api.geometry.edit_object_placement(self.file, product=product, matrix=matrix, is_si=True)

    # properties -------------------------------------------------------------
    def pset(self, product, name, props: Mapping[str, Any]):
        props = {k: v for k, v in props.items() if v is not None}
        if not props:
            return None
        pset = ifcopenshell.api.pset.add_pset(self.file, product=product, name=name)
        ifcopenshell.api.pset.edit_pset(self.file, pset=pset, properties=props)
        return pset

    def qto(self, product, name, props: Mapping[str, float]):
        props = {k: _f(v) for k, v in props.items() if v is not None and math.isfinite(v)}
        qto = ifcopenshell.api.pset.add_qto(self.file, product=product, name=name)
        ifcopenshell.api.pset.edit_qto(self.file, qto=qto, properties=props)
        return qto

    def typed_qto(self, product, name, lengths=(), areas=(), volumes=()):
        """A quantity set not in the standard templates, with explicit quantity classes."""
        f = self.file
        qs = [f.createIfcQuantityLength(k, None, None, _f(v)) for k, v in lengths]
        qs += [f.createIfcQuantityArea(k, None, None, _f(v)) for k, v in areas]
        qs += [f.createIfcQuantityVolume(k, None, None, _f(v)) for k, v in volumes]
        qto = ifcopenshell.api.pset.add_qto(self.file, product=product, name=name)
        qto.Quantities = qs
        return qto

    # guids ---------------------------------------------------------------------
    def finish_guids(self) -> None:
        """Give every rooted entity a GlobalId derived from the seed and its path."""
        used: dict[str, int] = {}

        def p(ent) -> str:
            return self.paths.get(ent.id(), f"{ent.is_a()}#{ent.id()}")

        def uniq(path: str) -> str:
            n = used.get(path, 0)
            used[path] = n + 1
            return path if n == 0 else f"{path}#{n}"

        # the api verbs gather related objects in sets: restore creation order for stable bytes
        for rel in self.file.by_type("IfcRelAggregates"):
            rel.RelatedObjects = sorted(rel.RelatedObjects, key=lambda e: e.id())
        for rel in self.file.by_type("IfcRelContainedInSpatialStructure"):
            rel.RelatedElements = sorted(rel.RelatedElements, key=lambda e: e.id())
        for cls in ("IfcRelDefinesByProperties", "IfcRelDefinesByType", "IfcRelAssociatesMaterial",
                    "IfcRelAssociatesConstraint", "IfcRelDeclares"):
            for rel in self.file.by_type(cls):
                attr = "RelatedDefinitions" if cls == "IfcRelDeclares" else "RelatedObjects"
                setattr(rel, attr, sorted(getattr(rel, attr), key=lambda e: e.id()))
        defined_by: dict[int, str] = {}
        for rel in self.file.by_type("IfcRelDefinesByProperties"):
            defined_by[rel.RelatingPropertyDefinition.id()] = p(rel.RelatedObjects[0])
        for t in self.file.by_type("IfcTypeObject"):
            for ps in t.HasPropertySets or ():
                defined_by[ps.id()] = p(t)
        for ent in sorted(self.file.by_type("IfcRoot"), key=lambda e: e.id()):
            if ent.id() in self.paths:
                path = self.paths[ent.id()]
            elif ent.is_a("IfcRelDefinesByProperties"):
                path = f"{p(ent.RelatedObjects[0])}/{ent.RelatingPropertyDefinition.Name}/defines"
            elif ent.is_a("IfcPropertySetDefinition"):
                path = f"{defined_by.get(ent.id(), '?')}/{ent.Name}"
            elif ent.is_a("IfcRelAggregates"):
                path = f"{p(ent.RelatingObject)}/aggregates"
            elif ent.is_a("IfcRelContainedInSpatialStructure"):
                path = f"{p(ent.RelatingStructure)}/contains"
            elif ent.is_a("IfcRelConnectsElements"):
                path = f"{p(ent.RelatingElement)}->{p(ent.RelatedElement)}"
            elif ent.is_a("IfcRelDefinesByType"):
                path = f"{p(ent.RelatingType)}/types"
            elif ent.is_a("IfcRelAssociatesMaterial"):
                path = f"{p(ent.RelatedObjects[0])}/material"
            elif ent.is_a("IfcRelDeclares"):
                path = f"{p(ent.RelatingContext)}/declares"
            else:
                path = f"{ent.is_a()}#{ent.id()}"
            ent.GlobalId = _guid(self.seed, uniq(path))


def _choose_offset(models: Sequence[StairModel], far: float) -> np.ndarray:
    pts = []
    for m in models:
        pts += [f.start for f in m.flights]
        pts += [(x, y, l.elevation) for l in m.landings for x, y in l.outline]
    a = np.asarray(pts, float).reshape(-1, 3)
    off = np.zeros(3)
    if np.abs(a[:, :2]).max() > far:
        # rounded to 1 m so the offset itself reads well and the local coordinates stay exact
        off[:2] = np.round(a[:, :2].min(axis=0))
    if np.abs(a[:, 2]).max() > far:
        off[2] = np.round(a[:, 2].min())
    return off


def _storeys(models: Sequence[StairModel]) -> list[float]:
    levels: list[float] = []
    for m in models:
        for e in m.storey_elevations:
            if not any(abs(e - l) < 5e-4 for l in levels):
                levels.append(float(e))
    return sorted(levels)


def _check_value(v):
    """A property value IFC can carry: numbers as IfcReal, text as IfcText."""
    if v is None:
        return None
    if isinstance(v, bool):
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, (list, tuple)):
        return ", ".join(str(x) for x in v)
    return str(v)


def build_ifc(
    models: Sequence[StairModel],
    *,
    schema: str = "IFC4",
    project_name: str = "scan2ifc",
    site_name: str = "Site",
    building_name: str = "Building",
    storey_names: Sequence[str] | None = None,
    guid_seed: str = "",
    checks: Sequence[Sequence[Mapping[str, Any]]] | None = None,
    far_from_origin: float = 1e4,
    offset: Sequence[float] | None = None,
    crs_name: str = "UNKNOWN",
    railing_diameter: float = 0.04,
    material: str = "auto",
    constraints: bool = True,
    constraint_codes: Sequence[str] | None = None,
    author: str = "",
    organization: str = "",
    timestamp: str = TIMESTAMP,
    deviations: Sequence[Mapping[str, Any] | None] | None = None,
) -> ifcopenshell.file:
    """The IFC model of ``models``, in memory (see the module docstring).

    Parameters
    ----------
    models : fitted stairs (one ``IfcStair`` each).
    schema : "IFC4" or "IFC4X3".
    storey_names : one name per distinct level, bottom to top (default "Level <elevation>").
    guid_seed : text that identifies the scan (e.g. its file name and size); GlobalIds
        are derived from it and each element's path.
    checks : per model, the code-check results as mappings with keys
        ``rule, status, actual, uncertainty, limit, unit, message``.
    far_from_origin : metres; beyond this ``|x|`` or ``|y|`` the model is written in
        local coordinates with an ``IfcMapConversion``.
    offset : (3,) force the local origin's world coordinates (metres).
    crs_name : name of the projected CRS the map conversion targets (e.g. "EPSG:25832").
    railing_diameter : metres, of the handrail's swept disk.
    deviations : per model (or None), the model's deviation from the scan as property values
        ``{"stair": {...}, "flights": [{...}, ...], "landings": [{...}, ...]}`` (see
        :meth:`scan2ifc.deviation.StairDeviation.ifc_properties`), written as a
        ``Scan2Ifc_Deviation`` set on the stair, each flight and each landing.
    material : the stairs' construction: ``auto`` (concrete for a waist slab, steel for
        stringers with open risers, as measured), ``concrete``, ``steel`` or ``timber``.
    constraints : write the design's and the codes' rules as IFC constraints
        (``IfcObjective`` / ``IfcMetric``, see :mod:`scan2ifc.ifc.parametric`).
    constraint_codes : the stair codes written as CODECOMPLIANCE constraints; None: the
        codes ``checks`` were checked against (the model's own code aside).
    """
    models = list(models)
    _check_build_arguments(models, schema=schema, checks=checks, deviations=deviations,
                           far_from_origin=far_from_origin, railing_diameter=railing_diameter, material=material,
                           constraint_codes=constraint_codes)
    b = _Builder(schema, guid_seed)
    f = b.file
    off = np.asarray(offset, float).reshape(3) if offset is not None else _choose_offset(models, far_from_origin)
    project, ctx = _project(b, project_name)
    if np.any(off != 0):
        _georeference(f, off, crs_name)
    levels = _storeys(models)
    storeys = _spatial_structure(b, project, off, levels, site_name=site_name, building_name=building_name,
                                 storey_names=storey_names)
    par = Parametric(b, material)
    for mi, m in enumerate(models):
        bottom = min(range(len(levels)), key=lambda i: abs(levels[i] - m.storey_elevations[0]))
        rows = None if checks is None else checks[mi]
        _stair(b=b, m=m, mi=mi, storey=storeys[bottom], off=off, body_ctx=ctx.body, axis_ctx=ctx.axis,
            rail_d=railing_diameter, checks=rows, par=par,
            codes=requested_codes(rows, constraint_codes) if constraints else None)
    if par.types:
        ifcopenshell.api.project.assign_declaration(f, definitions=list(par.types.values()), relating_context=project)
    if deviations is not None:
        _deviation_psets(b, deviations)

    b.finish_guids()
    _header(f, timestamp=timestamp, author=author, organization=organization)
    return f


def _check_build_arguments(models: list, *, schema, checks, deviations, far_from_origin, railing_diameter, material,
                           constraint_codes) -> None:
    func = "build_ifc"
    check_param(len(models) > 0, "models", func, "a non-empty sequence of StairModel", models)
    for m in models:
        check_param(isinstance(m, StairModel), "models", func, "a sequence of StairModel", type(m).__name__)
        check_param(len(m.flights) > 0, "models", func, "stair models with at least one flight", m.name)
    check_param(schema in SCHEMAS, "schema", func, f"one of {SCHEMAS}", schema)
    if checks is not None:
        check_param(len(checks) == len(models), "checks", func, f"a sequence of {len(models)} lists", len(checks))
    if deviations is not None:
        check_param(len(deviations) == len(models), "deviations", func, f"a sequence of {len(models)} mappings",
                    len(deviations))
    check_param(far_from_origin > 0, "far_from_origin", func, "a float in (0, inf)", far_from_origin)
    check_param(railing_diameter > 0, "railing_diameter", func, "a float in (0, inf)", railing_diameter)
    check_param(material in MATERIALS, "material", func, f"one of {MATERIALS}", material)
    if constraint_codes is not None:
        check_param(not isinstance(constraint_codes, str), "constraint_codes", func, "a sequence of code names",
                    constraint_codes)


@dataclass(frozen=True)
class _Contexts:
    """The representation contexts every shape goes in: the Body (solids) and the Axis (walking lines)."""

    body: Any
    axis: Any


def _project(b: _Builder, project_name: str) -> tuple[Any, _Contexts]:
    """The IfcProject with SI units in metres and the Body and Axis contexts."""
    f = b.file
    project = b.root("IfcProject", "project", name=project_name)
    length = ifcopenshell.api.unit.add_si_unit(f, unit_type="LENGTHUNIT")  # no prefix: metre
    area = ifcopenshell.api.unit.add_si_unit(f, unit_type="AREAUNIT")
    volume = ifcopenshell.api.unit.add_si_unit(f, unit_type="VOLUMEUNIT")
    angle = ifcopenshell.api.unit.add_si_unit(f, unit_type="PLANEANGLEUNIT")
    ifcopenshell.api.unit.assign_unit(f, units=[length, area, volume, angle])
    # assign_unit collects the units in a set: fix their order for byte-identical output
    project.UnitsInContext.Units = [length, area, volume, angle]
    model_ctx = ifcopenshell.api.context.add_context(f, context_type="Model")
    body_ctx = ifcopenshell.api.context.add_context(
        f, context_type="Model", context_identifier="Body", target_view="MODEL_VIEW", parent=model_ctx
    )
    axis_ctx = ifcopenshell.api.context.add_context(
        f, context_type="Model", context_identifier="Axis", target_view="GRAPH_VIEW", parent=model_ctx
    )
    return project, _Contexts(body=body_ctx, axis=axis_ctx)


def _georeference(f: ifcopenshell.file, off: np.ndarray, crs_name: str) -> None:
    """An IfcMapConversion carrying the local origin's world coordinates."""
    ifcopenshell.api.georeference.add_georeferencing(f, name=crs_name)
    ifcopenshell.api.georeference.edit_georeferencing(
        f,
        coordinate_operation={
            "Eastings": _f(off[0]), "Northings": _f(off[1]), "OrthogonalHeight": _f(off[2]),
            "XAxisAbscissa": 1.0, "XAxisOrdinate": 0.0, "Scale": 1.0,
        },
    )


def _spatial_structure(b: _Builder, project, off: np.ndarray, levels: list[float], *, site_name: str,
                       building_name: str, storey_names: Sequence[str] | None) -> list:
    """Site, building and one storey per level (bottom to top) under the project."""
    f = b.file
    site = b.root("IfcSite", "site", name=site_name)
    building = b.root("IfcBuilding", "building", name=building_name)
    ifcopenshell.api.aggregate.assign_object(f, products=[site], relating_object=project)
    ifcopenshell.api.aggregate.assign_object(f, products=[building], relating_object=site)
    b.place(site, np.eye(4))
    b.place(building, np.eye(4))
    building.ElevationOfRefHeight = _f(off[2])
    if storey_names is not None:
        check_param(len(storey_names) == len(levels), "storey_names", "build_ifc", f"{len(levels)} names", storey_names)
    storeys = []
    for i, e in enumerate(levels):
        name = storey_names[i] if storey_names is not None else f"Level {e:+.3f}"
        st = b.root("IfcBuildingStorey", f"storey/{e:.4f}", name=name)
        st.Elevation = _f(e - off[2])
        storeys.append(st)
    ifcopenshell.api.aggregate.assign_object(f, products=storeys, relating_object=building)
    for st, e in zip(storeys, levels):
        b.place(st, _matrix((0.0, 0.0, e - off[2])))
    return storeys


def _header(f: ifcopenshell.file, *, timestamp: str, author: str, organization: str) -> None:
    hdr = f.header
    hdr.file_name.time_stamp = timestamp
    hdr.file_name.author = (author,)
    hdr.file_name.organization = (organization,)
    hdr.file_name.preprocessor_version = f"IfcOpenShell {ifcopenshell.version}"
    hdr.file_name.originating_system = f"scan2ifc {__version__}"
    hdr.file_name.authorization = ""
    hdr.file_description.description = ("ViewDefinition [DesignTransferView]",)


@dataclass(frozen=True)
class _StairParts:
    """A stair's entities: the stair, its flights and landings, and its handrails as (flight index, railing)."""

    stair: Any
    flights: list
    landings: list
    railings: list


def _stair(b: _Builder, m: StairModel, mi: int, storey, off, body_ctx, axis_ctx, rail_d, checks, par, codes):
    f = b.file
    tpl = template_of(m)
    sp = f"stair/{mi}"
    parts = _stair_parts(b, m, sp, storey, off)
    stair, flights, landings, railings = parts.stair, parts.flights, parts.landings, parts.railings
    volumes = [_flight(b, m, k, fl, ent, off, body_ctx, axis_ctx) for k, (fl, ent) in enumerate(zip(m.flights, flights))]

    turns = [p.turn for p in tpl.layout if p.kind == "landing"] if tpl is not None else []
    for j, (lm, ent) in enumerate(zip(m.landings, landings)):
        _landing(b, m, lm, ent, off, body_ctx, half=j < len(turns) and abs(turns[j]) == 180)
    for k, ent in railings:
        _railing(b, m.flights[k], ent, off, m.handrail_height, rail_d, body_ctx)
    _connections(f, m, flights, landings)
    _stair_props(b, m, tpl, stair, volumes)
    if checks:
        _code_checks(b, stair, flights, checks)
    rails = [r for _, r in railings]
    par.stair(m, tpl, stair, flights, landings, rails, rail_d)
    if codes is not None:
        rules = design_rules(f, m, tpl, stair, flights, landings) + code_rules(f, m, codes, checks, stair, flights, rails)
        write_rules(b, rules, sp)


def _stair_parts(b: _Builder, m: StairModel, sp: str, storey, off) -> _StairParts:
    """The IfcStair in its storey, decomposed into its flights, landings and handrails."""
    f = b.file
    if m.stair_type in IFC_STAIR_TYPES and m.stair_type != "USERDEFINED":
        stair = b.root("IfcStair", sp, predefined_type=m.stair_type, name=m.name or m.template)
    else:  # a design IFC does not name: USERDEFINED, and the design's name says which
        stair = b.root("IfcStair", sp, predefined_type="USERDEFINED", name=m.name or m.template)
        stair.ObjectType = m.template or m.stair_type
    stair.Description = f"Template {m.template}, turn {m.turn}"
    ifcopenshell.api.spatial.assign_container(f, products=[stair], relating_structure=storey)
    f0 = m.flights[0]
    b.place(stair, _matrix(np.asarray(f0.start) - off))

    flights = []
    for k, fl in enumerate(m.flights):
        ent = b.root("IfcStairFlight", f"{sp}/flight/{k}", predefined_type="WINDER" if fl.winder else "STRAIGHT",
                     name=f"Flight {k + 1}")
        ent.NumberOfRisers = int(fl.risers)
        ent.NumberOfTreads = int(fl.treads)
        ent.RiserHeight = _f(fl.riser_height)
        ent.TreadLength = _f(fl.going)
        flights.append(ent)
    landings = [b.root("IfcSlab", f"{sp}/landing/{j}", predefined_type="LANDING", name=f"Landing {j + 1}")
                for j in range(len(m.landings))]
    railings = []
    if m.handrail_height is not None:
        for k, fl in enumerate(m.flights):
            if not fl.winder and fl.treads > 0:
                railings.append((k, b.root("IfcRailing", f"{sp}/railing/{k}", predefined_type="HANDRAIL",
                                           name=f"Handrail {k + 1}")))
    parts = flights + landings + [r for _, r in railings]
    ifcopenshell.api.aggregate.assign_object(f, products=parts, relating_object=stair)
    return _StairParts(stair=stair, flights=flights, landings=landings, railings=railings)


def _flight(b: _Builder, m: StairModel, k: int, fl: FlightModel, ent, off, body_ctx, axis_ctx) -> float:
    """Flight ``k``'s placement, geometry, quantities and properties; returns its body volume (m3)."""
    f = b.file
    d = _unit(fl.direction)
    b.place(ent, _matrix(np.asarray(fl.start) - off, d))
    vol = _flight_geometry(b, m, k, fl, ent, body_ctx, axis_ctx)
    length = fl.treads * fl.going
    b.qto(ent, "Qto_StairFlightBaseQuantities", {"Length": length, "GrossVolume": vol, "NetVolume": vol})
    b.typed_qto(ent, "Scan2Ifc_StairFlightQuantities",
                lengths=[("Width", fl.width), ("Run", length), ("Rise", fl.risers * fl.riser_height)])
    b.pset(ent, "Pset_StairFlightCommon", {
        "Status": ["EXISTING"], "NumberOfRiser": int(fl.risers), "NumberOfTreads": int(fl.treads),
        "RiserHeight": _f(fl.riser_height), "TreadLength": _f(fl.going),
        "NosingLength": _f(fl.nosing), "WaistThickness": _f(fl.waist),
        "WalkingLineOffset": _f(fl.width / 2),
    })
    derived: dict[str, Any] = {}
    if fl.treads > 0 and fl.going > 0:
        # derived values some rules bound (their formulas: parametric.FORMULA_STEP_RULE, FORMULA_PITCH)
        derived["StepRule"] = f.createIfcLengthMeasure(_f(2 * fl.riser_height + fl.going))
        derived["Pitch"] = f.createIfcPlaneAngleMeasure(_f(math.atan(fl.riser_height / fl.going)))
    if m.measured is not None and len(m.measured.flights) == len(m.flights):
        derived["OpenRisers"] = bool(m.measured.flights[k].open_risers)
    b.pset(ent, "Scan2Ifc_StairFlight", {
        "Width": _f(fl.width), "Going": _f(fl.going), "Winder": bool(fl.winder), "Index": k + 1, **derived,
    })
    if m.measured is not None and len(m.measured.flights) == len(m.flights):
        mf = m.measured.flights[k]
        props = {"MeasuredRisers": int(mf.risers), "MeasuredTreads": int(mf.treads)}
        for nm, meas in (("RiserHeight", mf.riser_height), ("Going", mf.going), ("Width", mf.width)):
            props.update(_measured_props(nm, meas))
        b.pset(ent, "Scan2Ifc_MeasurementQuality", props)
    return vol


def _railing(b: _Builder, fl: FlightModel, ent, off, height: float, rail_d: float, body_ctx) -> None:
    b.place(ent, _matrix(np.asarray(fl.start) - off, _unit(fl.direction)))
    rl = _railing_geometry(b, fl, ent, height, rail_d, body_ctx)
    b.pset(ent, "Pset_RailingCommon", {"Status": ["EXISTING"], "Height": _f(height),
                                       "Diameter": _f(rail_d)})
    b.qto(ent, "Qto_RailingBaseQuantities", {"Length": rl})


def _connections(f: ifcopenshell.file, m: StairModel, flights: list, landings: list) -> None:
    """A flight to the landings it meets, and consecutive flights joined without a landing."""
    for lm, ent in zip(m.landings, landings):
        if lm.flight_below is not None and 0 <= lm.flight_below < len(flights):
            ifcopenshell.api.geometry.connect_element(f, relating_element=flights[lm.flight_below],
                                                      related_element=ent, description="FlightBelow")
        if lm.flight_above is not None and 0 <= lm.flight_above < len(flights):
            ifcopenshell.api.geometry.connect_element(f, relating_element=ent,
                                                      related_element=flights[lm.flight_above], description="FlightAbove")
    joined = {(lm.flight_below, lm.flight_above) for lm in m.landings}
    for k in range(len(flights) - 1):
        if (k, k + 1) not in joined and (m.flights[k].winder or m.flights[k + 1].winder):
            ifcopenshell.api.geometry.connect_element(f, relating_element=flights[k],
                                                      related_element=flights[k + 1], description="FlightAbove")


def _stair_props(b: _Builder, m: StairModel, tpl, stair, volumes: list[float]) -> None:
    """The stair's common, quantity, design, measurement and fit property sets."""
    f = b.file
    straight = [fl for fl in m.flights if not fl.winder] or list(m.flights)
    total_r = sum(fl.risers for fl in m.flights)
    total_t = sum(fl.treads for fl in m.flights)
    b.pset(stair, "Pset_StairCommon", {
        "Status": ["EXISTING"], "NumberOfRiser": int(total_r), "NumberOfTreads": int(total_t),
        "RiserHeight": _f(m.flights[0].riser_height), "TreadLength": _f(straight[0].going),
        "NosingLength": _f(straight[0].nosing), "WaistThickness": _f(straight[0].waist),
    })
    bottom, top = m.storey_elevations[0], m.storey_elevations[-1]
    # along the flights' walking lines (a winder's going is its walking-line going); landings excluded
    walking = sum(fl.treads * fl.going for fl in m.flights)
    b.typed_qto(stair, "Scan2Ifc_StairQuantities",
                lengths=[("Width", straight[0].width), ("TotalRise", top - bottom), ("WalkingLineLength", walking)],
                volumes=[("GrossVolume", float(sum(volumes)))])
    b.pset(stair, "Scan2Ifc_Stair", {
        "Template": m.template, "StairType": m.stair_type, "TurnDirection": m.turn,
        "Width": _f(straight[0].width), "Going": _f(straight[0].going),
        "RiserHeight": _f(m.flights[0].riser_height), "TotalRise": _f(top - bottom),
        "BottomElevation": _f(bottom), "TopElevation": _f(top),
        "HandrailHeight": None if m.handrail_height is None else _f(m.handrail_height),
        "SchemaVersion": m.schema_version,
        # derived values the design's rules bound
        "RiserSum": f.createIfcLengthMeasure(_f(sum(fl.risers * fl.riser_height for fl in m.flights))),
        **{f"FlightAngle{a}To{c}": f.createIfcPlaneAngleMeasure(_f(flight_angle(m, a - 1, c - 1)))
           for a, c in flight_angle_pairs(m, tpl) if 0 < a <= len(m.flights) and 0 < c <= len(m.flights)},
        "FitWarnings": "; ".join(m.warnings) or None,
    })
    if m.measured is not None:
        p = m.measured
        props: dict[str, Any] = {"PointCount": int(p.point_count), "Method": p.method or None,
                                 "MeasuredStairType": p.stair_type, "MeasuredTurn": p.turn}
        props.update(_measured_props("BottomElevation", p.bottom_elevation))
        props.update(_measured_props("TopElevation", p.top_elevation))
        if p.handrail_height is not None:
            props.update(_measured_props("HandrailHeight", p.handrail_height))
        b.pset(stair, "Scan2Ifc_MeasurementQuality", props)
    if m.residuals:
        b.pset(stair, "Scan2Ifc_FitResiduals",
               {_prop_name(k): _check_value(v) for k, v in sorted(m.residuals.items())})


def _deviation_psets(b: _Builder, deviations) -> None:
    """``Scan2Ifc_Deviation`` on each stair, flight and landing (found by their element paths)."""
    by_path = {path: b.file.by_id(i) for i, path in b.paths.items()}
    for mi, dev in enumerate(deviations):
        if not dev:
            continue
        targets = [(f"stair/{mi}", dev.get("stair"))]
        targets += [(f"stair/{mi}/flight/{k}", p) for k, p in enumerate(dev.get("flights") or ())]
        targets += [(f"stair/{mi}/landing/{j}", p) for j, p in enumerate(dev.get("landings") or ())]
        for path, props in targets:
            ent = by_path.get(path)
            if ent is not None and props:
                b.pset(ent, "Scan2Ifc_Deviation", {_prop_name(k): _check_value(v) for k, v in props.items()})


def _camel(key: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in str(key).split("_"))


def _code_checks(b: _Builder, stair, flights, checks) -> None:
    """Rule results as properties ``<rule>.<Key>``: rows naming a flight (1-based ``flight``)
    go to that flight's ``Scan2Ifc_CodeChecks``, the others to the stair's, which also
    counts every row by status."""
    per: dict[int, dict[str, Any]] = {}
    counts: Counter = Counter()
    for c in checks:
        rule = _prop_name(str(c.get("rule", "rule")))
        fl = c.get("flight")
        target = int(fl) if isinstance(fl, (int, np.integer)) and 1 <= int(fl) <= len(flights) else 0
        props = per.setdefault(target, {})
        counts[str(c.get("status", "unknown"))] += 1
        for key, value in c.items():
            if key in ("rule", "flight"):
                continue
            if isinstance(value, Mapping):
                for k2, v2 in value.items():
                    props[f"{rule}.{_camel(key)}{_camel(k2)}"] = _check_value(v2)
            else:
                props[f"{rule}.{_camel(key)}"] = _check_value(value)
    stair_props = per.get(0, {})
    stair_props.update({f"Summary.{_camel(k)}": n for k, n in sorted(counts.items())})
    b.pset(stair, "Scan2Ifc_CodeChecks", stair_props)
    for k, props in sorted(per.items()):
        if k:
            b.pset(flights[k - 1], "Scan2Ifc_CodeChecks", props)


def _measured_props(name: str, meas: Measured | None) -> dict[str, Any]:
    if meas is None:
        return {}
    return {
        f"{name}Value": _check_value(meas.value),
        f"{name}Uncertainty": _check_value(meas.uncertainty),
        f"{name}Support": int(meas.support),
        f"{name}Residual": _check_value(meas.residual),
    }


def _flight_geometry(b: _Builder, m: StairModel, k: int, fl: FlightModel, ent, body_ctx, axis_ctx) -> float:
    """Body and Axis of flight ``k`` in its own placement; returns the body volume (m3)."""
    if not fl.winder and fl.treads == 0:
        # a one-riser flight: its only tread is the landing or floor above; draw the riser as
        # a block one nosing-free step deep so the flight still has a body
        depth = min(fl.going, 0.3) if fl.going > 0 else 0.25
        prof = np.array([(0.0, 0.0), (depth, 0.0), (depth, fl.riser_height), (0.0, fl.riser_height)])
        solid = b.extrusion(b.profile(prof), fl.width, location=(0.0, fl.width / 2, 0.0),
                            axis=(0.0, -1.0, 0.0), ref=(1.0, 0.0, 0.0))
        axis = b.shape(axis_ctx, "Axis", "Curve2D", [b.polyline([(0.0, 0.0), (depth, 0.0)])])
        b.assign(ent, b.shape(body_ctx, "Body", "SweptSolid", [solid]), axis)
        return depth * fl.riser_height * fl.width
    if not fl.winder:
        prof = flight_profile(fl)
        # profile in the (u, v) = (along, up) plane; extruded from y = +w/2 towards -y over the width
        solid = b.extrusion(b.profile(prof), fl.width, location=(0.0, fl.width / 2, 0.0),
                            axis=(0.0, -1.0, 0.0), ref=(1.0, 0.0, 0.0))
        body = b.shape(body_ctx, "Body", "SweptSolid", [solid])
        axis = b.shape(axis_ctx, "Axis", "Curve2D", [b.polyline([(0.0, 0.0), (fl.treads * fl.going, 0.0)])])
        b.assign(ent, body, axis)
        return abs(_polygon_area(prof)) * fl.width
    turn = winder_turn(m, k)
    geo = winder_geometry(fl, turn)
    d = _unit(fl.direction)
    origin = np.asarray(fl.start[:2], float)
    to_local = np.array([d, left_of(d)])  # rows: local x, local y

    def loc(p):
        return to_local @ (np.asarray(p, float) - origin)

    items, vol = [], 0.0
    h = fl.riser_height
    for j, wedge in enumerate(geo["wedges"]):
        pts = np.array([loc(p) for p in wedge])
        depth = h + fl.waist
        # wedge j's tread is at j * h above the flight's start (see scan2ifc.design.templates)
        items.append(b.extrusion(b.profile(pts), depth, location=(0.0, 0.0, j * h - depth)))
        vol += abs(_polygon_area(pts)) * depth
    body = b.shape(body_ctx, "Body", "SweptSolid", items)
    piv = loc(geo["pivot"])
    a0 = math.atan2(*(loc(fl.start[:2]) - piv)[::-1])
    s = 1.0 if turn > 0 else -1.0
    r = fl.width / 2
    arc = [(piv[0] + r * math.cos(a0 + s * math.radians(abs(turn)) * t / 16),
            piv[1] + r * math.sin(a0 + s * math.radians(abs(turn)) * t / 16)) for t in range(17)]
    axis = b.shape(axis_ctx, "Axis", "Curve2D", [b.polyline(arc)])
    b.assign(ent, body, axis)
    return vol


def _landing(b: _Builder, m: StairModel, lm: LandingModel, ent, off, body_ctx, half: bool = False) -> None:
    f = b.file
    pts = np.asarray(lm.outline, float)
    if _polygon_area(pts) < 0:
        pts = pts[::-1]
    # place the slab at a rounded corner near its outline so profile coordinates stay small
    ref = np.round(pts.min(axis=0) - off[:2], 3)
    b.place(ent, _matrix((ref[0], ref[1], lm.elevation - off[2])))
    local = pts - off[:2] - ref
    solid = b.extrusion(b.profile(local), lm.thickness, location=(0.0, 0.0, -lm.thickness))
    b.assign(ent, b.shape(body_ctx, "Body", "SweptSolid", [solid]))
    # Length along the flight below, Width across it
    fb = m.flights[lm.flight_below] if lm.flight_below is not None and lm.flight_below < len(m.flights) else m.flights[0]
    d = _unit(fb.direction)
    along = pts @ d
    across = pts @ left_of(d)
    area = abs(_polygon_area(pts))
    perim = float(np.sum(np.linalg.norm(pts - np.roll(pts, -1, axis=0), axis=1)))
    b.qto(ent, "Qto_SlabBaseQuantities", {
        "Length": float(along.max() - along.min()), "Width": float(across.max() - across.min()),
        "Depth": lm.thickness, "Perimeter": perim, "GrossArea": area, "NetArea": area,
        "GrossVolume": area * lm.thickness, "NetVolume": area * lm.thickness,
    })
    b.pset(ent, "Pset_SlabCommon", {"Status": ["EXISTING"]})
    b.pset(ent, "Scan2Ifc_Landing", {
        "Elevation": _f(lm.elevation), "Thickness": _f(lm.thickness),
        # extents the design's landing rule bounds
        "Depth": f.createIfcPositiveLengthMeasure(_f(along.max() - along.min())),
        "Width": f.createIfcPositiveLengthMeasure(_f(across.max() - across.min())),
        # a half-space landing spans both flights and the well between them
        "Well": f.createIfcLengthMeasure(_f(across.max() - across.min() - 2 * fb.width)) if half else None,
    })


def _railing_geometry(b: _Builder, fl: FlightModel, ent, height: float, diameter: float, body_ctx) -> float:
    """A handrail on the right-hand side walking up, ``height`` above the pitch line (nosings)."""
    run = fl.treads * fl.going
    y = -fl.width / 2 + diameter
    p0 = (0.0, y, fl.riser_height + height)
    p1 = (run, y, fl.risers * fl.riser_height + height)
    curve = b.polyline([p0, p1])
    solid = b.file.createIfcSweptDiskSolid(curve, _f(diameter / 2), None, None, None)
    b.assign(ent, b.shape(body_ctx, "Body", "AdvancedSweptSolid", [solid]))
    return float(math.dist(p0, p1))


def write_ifc(
    models: Sequence[StairModel],
    path: str | os.PathLike,
    *,
    schema: str = "IFC4",
    project_name: str = "scan2ifc",
    site_name: str = "Site",
    building_name: str = "Building",
    storey_names: Sequence[str] | None = None,
    guid_seed: str = "",
    checks: Sequence[Sequence[Mapping[str, Any]]] | None = None,
    far_from_origin: float = 1e4,
    offset: Sequence[float] | None = None,
    crs_name: str = "UNKNOWN",
    railing_diameter: float = 0.04,
    material: str = "auto",
    constraints: bool = True,
    constraint_codes: Sequence[str] | None = None,
    author: str = "",
    organization: str = "",
    timestamp: str = TIMESTAMP,
    deviations: Sequence[Mapping[str, Any] | None] | None = None,
) -> None:
    """Build the IFC of ``models`` and write it to ``path`` atomically.

    The keywords are those of :func:`build_ifc`. The file appears complete or
    not at all (temporary file + rename); a failure raises
    :class:`~scan2ifc.errors.WriteError` and leaves an existing ``path`` untouched.

    Example
    -------
    >>> from scan2ifc.design.templates import load_template     # doctest: +SKIP
    >>> model = load_template("HALF_TURN_STAIR_LEFT").build()
    >>> write_ifc([model], "stair.ifc", guid_seed="scan.ply")
    """
    f = build_ifc(
        models, schema=schema, project_name=project_name, site_name=site_name, building_name=building_name,
        storey_names=storey_names, guid_seed=guid_seed, checks=checks, far_from_origin=far_from_origin,
        offset=offset, crs_name=crs_name, railing_diameter=railing_diameter, material=material,
        constraints=constraints, constraint_codes=constraint_codes, author=author,
        organization=organization, timestamp=timestamp, deviations=deviations,
    )
    f.header.file_name.name = os.path.basename(os.fspath(path))
    try:
        with atomic_path(path, suffix=".ifc") as tmp:
            f.write(str(tmp))
    except OSError as exc:
        raise WriteError(f"{path}: cannot write the IFC ({exc})") from None
