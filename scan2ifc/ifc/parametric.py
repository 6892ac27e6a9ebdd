"""What makes the written stair parametric: its types, materials and constraints.

A Revit stair is a *system family*: a stair type holding the design (riser,
going, width, landing rule) and the rules its instances keep. This module
writes the same in open IFC, beside the measured instances the writer builds:

* **types**, bound with ``IfcRelDefinesByType``: one ``IfcStairType`` per
  distinct design (template and its designed riser, going, width, nosing,
  waist and material), one ``IfcStairFlightType`` per distinct flight (two
  identical flights share one), one ``IfcSlabType`` LANDING per landing build-up
  (thickness, material) and one ``IfcRailingType`` HANDRAIL per handrail. Each
  type carries the design at type level (``Scan2Ifc_StairType``,
  ``Scan2Ifc_StairFlightType``, ``Scan2Ifc_LandingType``,
  ``Scan2Ifc_RailingType``); the instances keep their own values. The
  instances keep their PredefinedType too (``assign_type`` clears it): it
  agrees with the type's, and readers that do not follow the type (the IDS,
  viewers) still see it.
* **materials**, through ``IfcRelAssociatesMaterial`` on every type and every
  instance: concrete for a flight on a waist slab, steel for stringers with
  open risers (the measurement says which), or what ``material`` names. A
  waist-slab flight type has a one-layer ``IfcMaterialLayerSet`` (the waist), a
  landing type the slab's layer (its thickness; the slab gets the
  ``IfcMaterialLayerSetUsage``, layers downwards from its top), a handrail
  type an ``IfcMaterialProfileSet`` with the swept disk's circle.
* **constraints**, IFC's constraint resource: every rule of the design (the
  template's ``constraints``, and the range ``[min, max]`` of each of its
  parameters, on the property that shows it: ``risers_2`` on flight 2's
  ``NumberOfRiser``, ``landing_length_1`` on landing 1's
  ``Scan2Ifc_Landing.Depth``) as an ``IfcObjective`` DESIGNINTENT, and every
  rule of each requested stair code as an ``IfcObjective`` CODECOMPLIANCE,
  both HARD. Each objective holds one ``IfcMetric`` per bound
  (GREATERTHANOREQUALTO min, LESSTHANOREQUALTO max, EQUALTO) whose DataValue
  is the limit (in the file's units) and whose ReferencePath names the
  property it bounds, ``Pset_StairFlightCommon.RiserHeight``, as
  ``ifcopenshell.api.constraint.add_metric_reference`` spells it (one
  ``IfcReference`` per dot-separated step). A rule that is not one property's
  bound (2R + G, the pitch) bounds a derived property
  (``Scan2Ifc_StairFlight.StepRule``) and states its formula in the
  objective's Description (``formula: <pset.prop> = <expression>``), which
  ``scan2ifc check`` recomputes from the current values. Rules measured step
  by step (tolerances, uniformity) bound the check's stored actual value
  (``Scan2Ifc_CodeChecks.<rule>.Actual``). ``IfcRelAssociatesConstraint``
  attaches each objective to the elements it governs.

IFC4 and IFC4X3 hold all of this the same way (the writer writes no IFC2X3).
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import ifcopenshell.api.constraint
import ifcopenshell.api.material
import ifcopenshell.api.pset
import ifcopenshell.api.type
import numpy as np

from ..constants import DEFAULT_TOLERANCES
from ..errors import Scan2IfcError
from ..types import StairModel

log = logging.getLogger(__name__)

#: the ``material`` settings: ``auto`` reads the construction off the measurement
MATERIALS = ("auto", "concrete", "steel", "timber")
#: name and IFC material category (IfcMaterial.Category's suggested values)
_MATERIAL = {"concrete": ("Concrete", "concrete"), "steel": ("Steel", "steel"), "timber": ("Timber", "wood")}

#: a design's equal values (risers, goings, widths) are equal within this, metres; it
#: survives a BIM tool's millimetre rounding
DESIGN_TOLERANCE = 0.0005
#: parallel / perpendicular flights within this, degrees
ANGLE_TOLERANCE = 1.0
#: the code the check adds on its own; the design's objectives stand for it
_MODEL_CODE = "model"

FORMULA_STEP_RULE = ("Scan2Ifc_StairFlight.StepRule = 2 * Pset_StairFlightCommon.RiserHeight"
                     " + Pset_StairFlightCommon.TreadLength")
FORMULA_PITCH = "Scan2Ifc_StairFlight.Pitch = atan(Pset_StairFlightCommon.RiserHeight / Pset_StairFlightCommon.TreadLength)"

# code check -> (elements it governs, property set, property, formula of a derived property)
_CODE_PROPERTY: dict[str, tuple[str, str, str, str]] = {
    "riser_height": ("flights", "Pset_StairFlightCommon", "RiserHeight", ""),
    "going": ("treaded", "Pset_StairFlightCommon", "TreadLength", ""),
    "width": ("flights", "Scan2Ifc_StairFlight", "Width", ""),
    "step_rule": ("treaded", "Scan2Ifc_StairFlight", "StepRule", FORMULA_STEP_RULE),
    "pitch": ("treaded", "Scan2Ifc_StairFlight", "Pitch", FORMULA_PITCH),
    "risers_per_flight": ("flights", "Pset_StairFlightCommon", "NumberOfRiser", ""),
    "headroom": ("flights", "Pset_StairFlightCommon", "Headroom", ""),
    "handrail_height": ("railings", "Pset_RailingCommon", "Height", ""),
    "open_risers": ("flights", "Scan2Ifc_StairFlight", "OpenRisers", ""),
}


def prop_name(text: str) -> str:
    """A property name from any text (rule ids as ``neufert.step_rule``)."""
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", text).strip("_") or "value"


def stair_material(m: StairModel, material: str = "auto") -> str:
    """The stair's construction material: ``material`` unless ``auto``; then steel for
    stringers with open risers (any measured flight shows them), else concrete (a waist slab)."""
    if material != "auto":
        return material
    if m.measured is not None and any(f.open_risers for f in m.measured.flights):
        return "steel"
    return "concrete"


def template_of(m: StairModel):
    """The model's design file, or None when it cannot be found (a design file moved away)."""
    from ..design.templates import load_template

    if m.template in ("", "MEASURED"):  # fitted without a design (see fit_template)
        return None
    try:
        return load_template(m.template)
    except Scan2IfcError as exc:
        log.warning("%s: the design %r cannot be read (%s); writing its generic rules", m.name or "stair",
                    m.template, exc)
        return None


def landing_rule(tpl) -> str:
    """The template's landing rule in words (``""`` when it has no landing)."""
    if tpl is None:
        return ""
    words = []
    for p in tpl.layout:
        if p.kind != "landing":
            continue
        if p.turn == 0:
            w = "straight landing: the flight's width wide, landing_length long"
        elif abs(p.turn) == 90:
            w = "quarter-space landing: the flight's width wide and at least that deep"
        else:
            w = "half-space landing: landing_length deep, 2 x width + well wide"
        if w not in words:
            words.append(w)
    return "; ".join(words) or "no landing"


# --------------------------------------------------------------------------- types and materials
class Parametric:
    """Types, materials and constraints of one file; shares equal types across its stairs."""

    def __init__(self, b, material: str = "auto"):
        self.b = b
        self.f = b.file
        self.material = material
        self.types: dict[tuple, Any] = {}
        self.materials: dict[str, Any] = {}
        self.sets: dict[tuple, Any] = {}

    # -- helpers
    def _mat(self, kind: str):
        if kind not in self.materials:
            name, category = _MATERIAL[kind]
            self.materials[kind] = ifcopenshell.api.material.add_material(self.f, name=name, category=category)
        return self.materials[kind]

    def _type(self, key: tuple, ifc_class: str, predefined: str, name: str, props_name: str,
              props: Mapping[str, Any], material=None):
        """A type for ``key``, created once (the path names its creation order: deterministic)."""
        t = self.types.get(key)
        if t is None:
            t = self.b.root(ifc_class, f"type/{ifc_class}/{len(self.types)}", predefined_type=predefined, name=name)
            self.b.pset(t, props_name, props)
            if material is not None:
                ifcopenshell.api.material.assign_material(self.f, products=[t], type=material.is_a(),
                                                          material=material)
            self.types[key] = t
        return t

    def _bind(self, t, occurrences: Sequence) -> None:
        keep = [(o, o.PredefinedType, getattr(o, "ObjectType", None)) for o in occurrences]
        ifcopenshell.api.type.assign_type(self.f, related_objects=list(occurrences), relating_type=t,
                                          should_map_representations=False)
        for o, predefined, object_type in keep:  # assign_type clears them; see the module docstring
            o.PredefinedType = predefined
            if object_type is not None:
                o.ObjectType = object_type

    def _layer_set(self, kind: str, name: str, thickness: float):
        key = ("layers", kind, name, round(thickness, 4))
        if key not in self.sets:
            s = ifcopenshell.api.material.add_material_set(self.f, name=f"{_MATERIAL[kind][0]} {name} "
                                                           f"{thickness * 1000:.0f} mm", set_type="IfcMaterialLayerSet")
            layer = ifcopenshell.api.material.add_layer(self.f, layer_set=s, material=self._mat(kind), name=name)
            ifcopenshell.api.material.edit_layer(self.f, layer=layer, attributes={"LayerThickness": float(thickness)})
            self.sets[key] = s
        return self.sets[key]

    def _profile_set(self, kind: str, diameter: float):
        key = ("profile", kind, round(diameter, 4))
        if key not in self.sets:
            s = ifcopenshell.api.material.add_material_set(self.f, name=f"{_MATERIAL[kind][0]} handrail "
                                                           f"{diameter * 1000:.0f} mm", set_type="IfcMaterialProfileSet")
            circle = self.f.createIfcCircleProfileDef("AREA", f"D{diameter * 1000:.0f}", None, float(diameter / 2))
            ifcopenshell.api.material.add_profile(self.f, profile_set=s, material=self._mat(kind), profile=circle,
                                                  name="Handrail")
            self.sets[key] = s
        return self.sets[key]

    def _assign(self, products: Sequence, kind: str) -> None:
        for p in products:  # one call each: the api gathers products in sets, whose order is not ours
            ifcopenshell.api.material.assign_material(self.f, products=[p], type="IfcMaterial", material=self._mat(kind))

    # -- one stair
    def stair(self, m: StairModel, tpl, stair, flights: Sequence, landings: Sequence, railings: Sequence,
              rail_d: float) -> str:
        """Type and material every element of one stair; returns the material used."""
        kind = stair_material(m, self.material)

        def r4(x):  # types are equal to 0.1 mm
            return round(float(x), 4)

        straight = [fl for fl in m.flights if not fl.winder] or list(m.flights)
        s0 = straight[0]
        design = {
            "Template": m.template, "StairType": m.stair_type, "TurnDirection": m.turn,
            "RiserHeight": float(m.flights[0].riser_height), "Going": float(s0.going), "Width": float(s0.width),
            "NosingLength": float(s0.nosing), "WaistThickness": float(s0.waist),
            "LandingRule": landing_rule(tpl) or None, "Material": _MATERIAL[kind][0],
            "Description": (tpl.description or None) if tpl is not None else None,
        }
        key = ("stair", m.template, m.stair_type, m.turn, r4(design["RiserHeight"]), r4(s0.going), r4(s0.width),
               r4(s0.nosing), r4(s0.waist), kind)
        predefined = m.stair_type if m.stair_type not in ("", "NOTDEFINED") else "USERDEFINED"
        st = self._type(key, "IfcStairType", predefined, m.template or m.stair_type, "Scan2Ifc_StairType", design,
                        self._mat(kind))
        if predefined == "USERDEFINED" and not st.ElementType:
            st.ElementType = m.template or m.stair_type
        self._bind(st, [stair])
        self._assign([stair], kind)

        waist_slab = kind == "concrete"  # stringers (steel, timber) carry the treads of the others
        for fl, ent in zip(m.flights, flights):
            pre = "WINDER" if fl.winder else "STRAIGHT"
            key = ("flight", pre, fl.risers, fl.treads, r4(fl.riser_height), r4(fl.going), r4(fl.width),
                   r4(fl.nosing), r4(fl.waist), kind, waist_slab)
            mat = self._layer_set(kind, "Waist", fl.waist) if waist_slab else self._mat(kind)
            name = f"{pre.title()} flight {fl.risers} x {fl.riser_height * 1000:.1f} / {fl.going * 1000:.0f} mm"
            t = self._type(key, "IfcStairFlightType", pre, name, "Scan2Ifc_StairFlightType", {
                "Winder": bool(fl.winder), "NumberOfRisers": int(fl.risers), "NumberOfTreads": int(fl.treads),
                "RiserHeight": float(fl.riser_height), "Going": float(fl.going), "Width": float(fl.width),
                "NosingLength": float(fl.nosing), "WaistThickness": float(fl.waist),
                "Construction": "waist slab" if waist_slab else "stringers", "Material": _MATERIAL[kind][0],
            }, mat)
            self._bind(t, [ent])
            if waist_slab:
                ifcopenshell.api.material.assign_material(self.f, products=[ent], type="IfcMaterialLayerSetUsage",
                                                          material=mat)
            else:
                self._assign([ent], kind)

        for lm, ent in zip(m.landings, landings):
            s = self._layer_set(kind, "Landing slab", lm.thickness)
            t = self._type(("landing", r4(lm.thickness), kind), "IfcSlabType", "LANDING",
                           f"Landing {lm.thickness * 1000:.0f} mm", "Scan2Ifc_LandingType", {
                               "Thickness": float(lm.thickness), "Material": _MATERIAL[kind][0],
                               "LandingRule": landing_rule(tpl) or None}, s)
            self._bind(t, [ent])
            ifcopenshell.api.material.assign_material(self.f, products=[ent], type="IfcMaterialLayerSetUsage",
                                                      material=s)
            for rel in ent.HasAssociations:
                usage = rel.RelatingMaterial
                if usage.is_a("IfcMaterialLayerSetUsage"):
                    # the slab's body is extruded downwards from its top (the landing level)
                    usage.LayerSetDirection, usage.DirectionSense, usage.OffsetFromReferenceLine = "AXIS3", "NEGATIVE", 0.0

        rail_kind = "timber" if kind == "timber" else "steel"
        for ent in railings:
            s = self._profile_set(rail_kind, rail_d)
            t = self._type(("railing", r4(m.handrail_height or 0.0), r4(rail_d), rail_kind), "IfcRailingType",
                           "HANDRAIL", f"Handrail {rail_d * 1000:.0f} mm", "Scan2Ifc_RailingType", {
                               "Height": None if m.handrail_height is None else float(m.handrail_height),
                               "Diameter": float(rail_d), "Material": _MATERIAL[rail_kind][0]}, s)
            self._bind(t, [ent])
            ifcopenshell.api.material.assign_material(self.f, products=[ent], type="IfcMaterialProfileSetUsage",
                                                      material=s)
        return kind


# --------------------------------------------------------------------------- constraints
@dataclass(frozen=True)
class Bound:
    """One metric: ``<pset>.<prop> <benchmark> value`` (value in the file's units)."""

    pset: str
    prop: str
    benchmark: str
    value: Any  # an IFC value (entity instance)
    text: str


@dataclass(frozen=True)
class Rule:
    """One objective and what it governs."""

    name: str
    qualifier: str  # DESIGNINTENT or CODECOMPLIANCE
    description: str
    bounds: tuple[Bound, ...]
    products: tuple
    source: str = ""


def _measure(f, unit: str, v):
    if unit == "m":
        return f.create_entity("IfcLengthMeasure", float(v))
    if unit == "deg":
        return f.create_entity("IfcPlaneAngleMeasure", math.radians(float(v)))
    if unit == "rad":
        return f.create_entity("IfcPlaneAngleMeasure", float(v))
    if unit == "1" and float(v) == int(v):
        return f.create_entity("IfcCountMeasure", int(v))
    if unit == "bool":
        return f.create_entity("IfcBoolean", bool(v))
    return f.create_entity("IfcReal", float(v))


def _fmt(v, unit: str) -> str:
    if unit == "m":
        return f"{float(v) * 1000:.1f} mm"
    if unit in ("deg", "rad"):
        return f"{math.degrees(float(v)) if unit == 'rad' else float(v):.1f} deg"
    if unit == "bool":
        return str(bool(v)).lower()
    return f"{float(v):g}"


def _range(f, pset: str, prop: str, unit: str, lo=None, hi=None) -> tuple[Bound, ...]:
    ref = f"{pset}.{prop}"
    if lo is not None and hi is not None and lo == hi:
        return (Bound(pset, prop, "EQUALTO", _measure(f, unit, lo), f"{ref} = {_fmt(lo, unit)}"),)
    out = []
    if lo is not None:
        out.append(Bound(pset, prop, "GREATERTHANOREQUALTO", _measure(f, unit, lo), f"{ref} >= {_fmt(lo, unit)}"))
    if hi is not None:
        out.append(Bound(pset, prop, "LESSTHANOREQUALTO", _measure(f, unit, hi), f"{ref} <= {_fmt(hi, unit)}"))
    return tuple(out)


def flight_angle(m: StairModel, a: int, b: int) -> float:
    """Unsigned plan angle between flights ``a`` and ``b`` (0-based) directions, radians."""
    da = np.asarray(m.flights[a].direction, float)
    db = np.asarray(m.flights[b].direction, float)
    c = float(da @ db) / (np.linalg.norm(da) * np.linalg.norm(db))
    return math.acos(max(-1.0, min(1.0, c)))


_GENERIC = ({"kind": "equal_risers", "rule": "riser_height = storey_height / number_of_risers"},
            {"kind": "storey_height", "rule": "number_of_risers * riser_height = top_elevation - bottom_elevation"},
            {"kind": "equal_goings"}, {"kind": "equal_widths"})


def design_constraints(m: StairModel, tpl) -> tuple[dict, ...]:
    """The design's rules: the template's ``constraints`` (generic ones when it cannot be read)."""
    if tpl is not None:
        return tuple(tpl.constraints)
    extra = ({"kind": "landing_width_equals_flight_width"},) if m.landings else ()
    return _GENERIC + extra


def flight_angle_pairs(m: StairModel, tpl) -> list[tuple[int, int]]:
    """The (a, b) 1-based flight pairs the design's direction constraints name."""
    return [tuple(int(i) for i in c["flights"]) for c in design_constraints(m, tpl)
            if c.get("kind") in ("perpendicular", "parallel", "antiparallel")]


def design_rules(f, m: StairModel, tpl, stair, flights, landings) -> list[Rule]:
    """Every rule of the design as a DESIGNINTENT objective: the template's constraints, then
    its parameters' ranges (see the module docstring)."""
    tol = DESIGN_TOLERANCE
    bottom, top = m.storey_elevations[0], m.storey_elevations[-1]
    n = sum(fl.risers for fl in m.flights)
    storey = top - bottom
    h = storey / n if n else m.flights[0].riser_height
    straight = [(fl, e) for fl, e in zip(m.flights, flights) if not fl.winder and fl.treads > 0]
    going = straight[0][0].going if straight else m.flights[0].going
    width = max(fl.width for fl in m.flights)
    rules = []
    for c in design_constraints(m, tpl):
        kind = str(c.get("kind"))
        words = "; ".join(str(c[k]) for k in ("rule", "description") if c.get(k))
        name = f"{m.template}.{kind}"
        if kind == "equal_risers":
            rules.append(Rule(name, "DESIGNINTENT", f"{words}: {storey:.4f} m / {n} = {h * 1000:.2f} mm, "
                              f"within {tol * 1000:.1f} mm",
                              _range(f, "Pset_StairFlightCommon", "RiserHeight", "m", h - tol, h + tol), tuple(flights)))
        elif kind == "storey_height":
            t = DEFAULT_TOLERANCES.storey_height
            rules.append(Rule(name, "DESIGNINTENT", f"{words}: Scan2Ifc_Stair.RiserSum (sum over the flights of "
                              f"NumberOfRiser x RiserHeight) = {storey:.4f} m within {t * 1000:.0f} mm",
                              _range(f, "Scan2Ifc_Stair", "RiserSum", "m", storey - t, storey + t), (stair,)))
        elif kind == "equal_goings" and straight:
            rules.append(Rule(name, "DESIGNINTENT", f"{words or 'all straight steps have the same going'}: "
                              f"{going * 1000:.1f} mm within {tol * 1000:.1f} mm",
                              _range(f, "Pset_StairFlightCommon", "TreadLength", "m", going - tol, going + tol),
                              tuple(e for _, e in straight)))
        elif kind == "equal_widths":
            rules.append(Rule(name, "DESIGNINTENT", f"{words or 'all flights have the same width'}: "
                              f"{width * 1000:.0f} mm within {tol * 1000:.1f} mm",
                              _range(f, "Scan2Ifc_StairFlight", "Width", "m", width - tol, width + tol), tuple(flights)))
        elif kind in ("perpendicular", "parallel", "antiparallel"):
            a, b = (int(i) for i in c["flights"])
            want = {"perpendicular": 90.0, "parallel": 0.0, "antiparallel": 180.0}[kind]
            lo, hi = max(want - ANGLE_TOLERANCE, 0.0), min(want + ANGLE_TOLERANCE, 180.0)
            rules.append(Rule(f"{name}_{a}_{b}", "DESIGNINTENT",
                              f"flights {a} and {b} are {kind} ({want:.0f} deg between their directions, within "
                              f"{ANGLE_TOLERANCE:g} deg)",
                              _range(f, "Scan2Ifc_Stair", f"FlightAngle{a}To{b}", "deg", lo, hi), (stair,)))
        elif kind == "landing_width_equals_flight_width" and landings:
            # a quarter-space landing is also at least as deep as the flight is wide; a straight or
            # half-space landing's depth is its own parameter (landing_length)
            turns = [p.turn for p in tpl.layout if p.kind == "landing"] if tpl is not None else []
            quarter = len(turns) == len(landings) and all(abs(t) == 90 for t in turns)
            bounds = _range(f, "Scan2Ifc_Landing", "Width", "m", width - tol)
            if quarter:
                bounds += _range(f, "Scan2Ifc_Landing", "Depth", "m", width - tol)
            rules.append(Rule(name, "DESIGNINTENT", f"{words or 'landings are as wide as their flights'}: "
                              f"Scan2Ifc_Landing.Width (across the flight below)"
                              f"{' and Depth (along it)' if quarter else ''} at least {width * 1000:.0f} mm",
                              bounds, tuple(landings)))
        else:  # a rule this element set cannot carry (equal goings without a straight step, ...)
            log.debug("%s: design rule %s has nothing to bind", m.template, kind)
    # the design's parameter ranges: what values the family admits
    for pname, prm in (tpl.parameters.items() if tpl is not None else ()):
        if prm.min is None and prm.max is None:
            continue
        target = _parameter_target(pname, m, flights, landings)
        if target is None or not target[0]:
            log.debug("%s: parameter %s has nothing to bind", m.template, pname)
            continue
        products, pset, prop, unit = target
        lo, hi = prm.min, prm.max
        if unit == "1":
            lo = None if lo is None else math.ceil(lo)
            hi = None if hi is None else math.floor(hi)
        words = prm.description or pname.replace("_", " ")
        rules.append(Rule(f"{m.template}.{pname}", "DESIGNINTENT",
                          f"{words} The design admits {pname} in [{prm.min}, {prm.max}] {prm.unit}.",
                          _range(f, pset, prop, unit, lo, hi), tuple(products)))
    return rules


def _parameter_target(name: str, m: StairModel, flights, landings):
    """(elements, property set, property, unit) a template parameter shows as, or None."""
    straight = [e for fl, e in zip(m.flights, flights) if not fl.winder and fl.treads > 0]
    plain = {
        "riser_height": (flights, "Pset_StairFlightCommon", "RiserHeight", "m"),
        "going": (straight, "Pset_StairFlightCommon", "TreadLength", "m"),
        "width": (flights, "Scan2Ifc_StairFlight", "Width", "m"),
        "nosing": (straight, "Pset_StairFlightCommon", "NosingLength", "m"),
        "waist": (flights, "Pset_StairFlightCommon", "WaistThickness", "m"),
        "landing_thickness": (landings, "Scan2Ifc_Landing", "Thickness", "m"),
    }
    if name in plain:
        return plain[name]
    part = re.fullmatch(r"(risers|winder_steps|landing_length|well)_(\d+)", name)
    if part is None:
        return None
    kind, i = part.group(1), int(part.group(2)) - 1
    if kind in ("risers", "winder_steps"):
        if not 0 <= i < len(flights):
            return None
        return [flights[i]], "Pset_StairFlightCommon", "NumberOfRiser" if kind == "risers" else "NumberOfTreads", "1"
    if not 0 <= i < len(landings):
        return None
    return [landings[i]], "Scan2Ifc_Landing", "Depth" if kind == "landing_length" else "Well", "m"


def requested_codes(checks: Sequence[Mapping[str, Any]] | None, codes: Sequence[str] | None) -> list[str]:
    """``codes`` if given, else the codes the check rows name (first seen first); never the model's own."""
    if codes is not None:
        out = list(codes)
    else:
        out = []
        for c in checks or ():
            code = str(c.get("code") or str(c.get("rule", "")).split(".", 1)[0])
            if code and code not in out:
                out.append(code)
    return [c for c in out if c != _MODEL_CODE]


def code_rules(f, m: StairModel, codes: Sequence[str], checks, stair, flights, railings) -> list[Rule]:
    """Every rule of each code as a CODECOMPLIANCE objective (see the module docstring)."""
    from ..rules.codes import load_code

    rules = []
    treaded = tuple(e for fl, e in zip(m.flights, flights) if fl.treads > 0)
    for code_name in codes:
        try:
            code = load_code(code_name)
        except Scan2IfcError as exc:
            log.warning("code %r: not written as constraints (%s)", code_name, exc)
            continue
        for rule in code.rules:
            rid = f"{code.id}.{rule.id}"
            desc = f"{rule.text or rule.id.replace('_', ' ')}: {rule.clause}"
            spec = _CODE_PROPERTY.get(rule.check)
            lim = rule.limit
            if spec is not None:
                targets, pset, prop, formula = spec
                products = {"flights": tuple(flights), "treaded": treaded, "railings": tuple(railings)}[targets]
                if targets == "railings" and not railings:
                    products, pset, prop = (stair,), "Scan2Ifc_Stair", "HandrailHeight"
                if rule.check == "open_risers":
                    bounds = _range(f, pset, prop, "bool", False, False)
                else:
                    bounds = _range(f, pset, prop, rule.unit, lim.min, lim.max)
                if formula:
                    desc += f"; formula: {formula}"
            else:  # measured step by step: bound the check's stored actual value
                rows = [c for c in checks or () if c.get("rule") == rid]
                idx = sorted({int(c["flight"]) - 1 for c in rows if c.get("flight")})
                products = tuple(flights[i] for i in idx if 0 <= i < len(flights)) or (stair,)
                bounds = _range(f, "Scan2Ifc_CodeChecks", f"{prop_name(rid)}.Actual", rule.unit, lim.min, lim.max)
                desc += "; bounds the value the check measured (Scan2Ifc_CodeChecks)"
            if not bounds or not products:
                log.debug("%s: nothing to bind", rid)
                continue
            rules.append(Rule(rid, "CODECOMPLIANCE", desc, bounds, products, rule.clause))
    return rules


def write_rules(b, rules: Sequence[Rule], path: str) -> None:
    """Objectives, metrics, references and their IfcRelAssociatesConstraint."""
    f = b.file
    for k, r in enumerate(rules):
        obj = ifcopenshell.api.constraint.add_objective(f)
        ifcopenshell.api.constraint.edit_objective(f, objective=obj, attributes={
            "Name": r.name, "Description": r.description, "ConstraintGrade": "HARD",
            "ObjectiveQualifier": r.qualifier, "LogicalAggregator": "LOGICALAND"})
        for bd in r.bounds:
            metric = ifcopenshell.api.constraint.add_metric(f, objective=obj)
            ifcopenshell.api.constraint.edit_metric(f, metric=metric, attributes={
                "Name": bd.text, "ConstraintGrade": "HARD", "Benchmark": bd.benchmark, "DataValue": bd.value,
                "ValueSource": (r.source or f"design {r.name.rsplit('.', 1)[0]}")[:255]})
            ifcopenshell.api.constraint.add_metric_reference(f, metric=metric, reference_path=f"{bd.pset}.{bd.prop}")
        rel = ifcopenshell.api.constraint.assign_constraint(f, products=list(r.products), constraint=obj)
        b.paths[rel.id()] = f"{path}/constraint/{k}"
