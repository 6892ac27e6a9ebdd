"""Read the constraints stored in any IFC: every IfcMetric beside the value it bounds.

IFC's constraint resource attaches an ``IfcObjective`` (or a bare
``IfcMetric``) to elements with ``IfcRelAssociatesConstraint``; each metric
compares the value its ``ReferencePath`` names on the element with its
``DataValue`` through its ``Benchmark``. :func:`read_metrics` lists every
(metric, element) pair with both values, so :mod:`scan2ifc.rules.stored` can
judge them. A reference path is read in the forms tools write:

* ``Pset.Property`` as ``ifcopenshell.api.constraint.add_metric_reference``
  and Bonsai spell it (one ``IfcReference.AttributeIdentifier`` per step; a
  property name may hold dots: the first step that names a property set of
  the element is the set, the rest the property);
* an attribute of the element (``RiserHeight``, one step);
* the schema's long form (``IsDefinedBy`` / ``RelatingPropertyDefinition`` /
  ``HasProperties`` with the set's and the property's names in
  ``InstanceName``);
* IFC2X3, whose IfcMetric has no ReferencePath: the properties an
  ``IfcPropertyConstraintRelationship`` relates to the constraint (looked up
  by name in the element's property sets).

A value derived from others (2R + G) is recomputed when the objective's
Description states its formula as ``formula: <Pset.Prop> = <expression>``
(numbers, ``+ - * /``, ``atan``, ``sqrt``, and ``Pset.Prop`` names of the same
element), so an edit of the values it derives from shows. Lengths come back in
metres, plane angles in degrees, whatever the file's units.
"""

from __future__ import annotations

import ast
import logging
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import ifcopenshell
import ifcopenshell.util.element
import ifcopenshell.util.unit

from ..errors import ReadError

log = logging.getLogger(__name__)

_LENGTH = ("IfcLengthMeasure", "IfcPositiveLengthMeasure", "IfcNonNegativeLengthMeasure")
_ANGLE = ("IfcPlaneAngleMeasure", "IfcPositivePlaneAngleMeasure")
_COUNT = ("IfcCountMeasure", "IfcInteger", "IfcPositiveInteger")
_FORMULA = re.compile(r"formula:\s*([A-Za-z_][\w\-]*\.[\w.\-]+)\s*=\s*([^;\n]+)")
_NAME = re.compile(r"\b([A-Za-z_]\w*)\.([A-Za-z_]\w*)\b")
_FUNCS = {"atan": math.atan, "sqrt": math.sqrt, "abs": abs}


@dataclass(frozen=True)
class StoredMetric:
    """One metric of a stored constraint on one element.

    objective : name of the objective (or of the metric, when it stands alone);
    qualifier, grade : the objective's ObjectiveQualifier and ConstraintGrade;
    benchmark : IfcBenchmarkEnum name; reference : the path as ``Pset.Prop`` (or the attribute);
    limit, actual : the DataValue and the element's value (metres, degrees, counts,
    booleans as 0 / 1); actual None when the element has no such value;
    unit : ``"m"``, ``"deg"``, ``"1"`` or ``""``;
    element, element_class, element_name : the governed element;
    stair : GlobalId of the IfcStair the element is (part of), ``""`` if none;
    flight : 0-based flight index for an IfcStairFlight of a stair, else None;
    derived : the actual value was recomputed from the objective's formula.
    """

    objective: str
    qualifier: str
    grade: str
    description: str
    metric: str
    benchmark: str
    reference: str
    limit: Any
    actual: Any
    unit: str
    element: str
    element_class: str
    element_name: str
    stair: str = ""
    flight: int | None = None
    derived: bool = False
    source: str = ""


def _open(path_or_file) -> ifcopenshell.file:
    if isinstance(path_or_file, ifcopenshell.file):
        return path_or_file
    try:
        return ifcopenshell.open(os.fspath(path_or_file))
    except Exception as exc:
        raise ReadError(f"{path_or_file}: not a readable IFC file ({type(exc).__name__}: {exc})") from None


def _steps(ref) -> list:
    out = []
    while ref is not None:
        out.append(ref)
        ref = ref.InnerReference
    return out


def _scale(f, value_type: str) -> tuple[float, str]:
    if value_type in _LENGTH:
        return ifcopenshell.util.unit.calculate_unit_scale(f), "m"
    if value_type in _ANGLE:
        unit = ifcopenshell.util.unit.get_project_unit(f, "PLANEANGLEUNIT")
        if unit is not None and unit.is_a("IfcConversionBasedUnit") and "DEG" in str(unit.Name).upper():
            return 1.0, "deg"
        return 180.0 / math.pi, "deg"
    if value_type in _COUNT or value_type == "IfcBoolean":
        return 1.0, "1"
    return 1.0, ""


def _plain(value):
    """A number from an IFC value (booleans as 0 / 1), or None."""
    if isinstance(value, ifcopenshell.entity_instance):
        if value.is_a("IfcMeasureWithUnit"):
            return _plain(value.ValueComponent)
        if value.is_a() in ("IfcReference", "IfcTable", "IfcTimeSeries", "IfcAppliedValue") or not hasattr(value, "wrappedValue"):
            return None
        value = value.wrappedValue
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str) and value.upper() in (".T.", ".F.", "TRUE", "FALSE"):
        return 1.0 if value.upper() in (".T.", "TRUE") else 0.0
    return None


def _value_type(value) -> str:
    if isinstance(value, ifcopenshell.entity_instance):
        if value.is_a("IfcMeasureWithUnit"):
            return _value_type(value.ValueComponent)
        return value.is_a()
    return ""


def _lookup(element, psets: Mapping[str, Mapping], steps: list) -> tuple[Any, str, str]:
    """(value, value type, "Pset.Prop" text) the reference names on ``element``; value None if absent."""
    ids = [str(s.AttributeIdentifier) for s in steps if s.AttributeIdentifier]
    names = [str(s.InstanceName) for s in steps if getattr(s, "InstanceName", None)]
    if len(names) >= 2:  # the schema's long form: the set's and the property's names
        pset, prop = names[0], ".".join(names[1:])
    elif len(ids) >= 2:
        pset, prop = ids[0], ".".join(ids[1:])
    elif len(ids) == 1:
        attr = ids[0]
        value = getattr(element, attr, None) if hasattr(element, attr) else None
        return value, "", attr
    else:
        return None, "", "?"
    props = psets.get(pset)
    value = None if props is None else props.get(prop)
    return value, "", f"{pset}.{prop}"


def _raw_property(element, pset: str, prop: str):
    """The IFC value entity of a property (its measure type), following the type as the psets do."""
    for owner in (element, ifcopenshell.util.element.get_type(element)):
        if owner is None:
            continue
        definitions = []
        for rel in getattr(owner, "IsDefinedBy", None) or ():
            if rel.is_a("IfcRelDefinesByProperties"):
                definitions.append(rel.RelatingPropertyDefinition)
        definitions += list(getattr(owner, "HasPropertySets", None) or ())
        for d in definitions:
            if d.Name != pset:
                continue
            for p in getattr(d, "HasProperties", None) or getattr(d, "Quantities", None) or ():
                if p.Name == prop:
                    if p.is_a("IfcPropertySingleValue"):
                        return p.NominalValue
                    return p
    return None


def _related_properties(f) -> dict[int, list[str]]:
    """IFC2X3: constraint id -> names of the properties IfcPropertyConstraintRelationship relates to it."""
    out: dict[int, list[str]] = {}
    try:
        rels = f.by_type("IfcPropertyConstraintRelationship")
    except RuntimeError:  # not in this schema
        return out
    for rel in rels:
        if rel.RelatingConstraint is not None:
            out.setdefault(rel.RelatingConstraint.id(), []).extend(str(p.Name) for p in rel.RelatedProperties or ())
    return out


def _by_name(psets: Mapping[str, Mapping], prop: str) -> tuple[Any, str]:
    for pset, props in psets.items():
        if prop in props:
            return props[prop], f"{pset}.{prop}"
    return None, f"?.{prop}"


def _evaluate(expr: str, values: Mapping[str, float]) -> float | None:
    """A formula over ``Pset.Prop`` names: numbers, + - * /, atan, sqrt, abs; None if any name is missing."""
    names: dict[str, str] = {}

    def sub(mt):
        key = f"_v{len(names)}"
        names[key] = f"{mt.group(1)}.{mt.group(2)}"
        return key

    text = _NAME.sub(sub, expr)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        return None

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in names:
            v = values.get(names[node.id])
            if v is None:
                raise KeyError(names[node.id])
            return float(v)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -ev(node.operand)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
            a, b = ev(node.left), ev(node.right)
            return {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b}.get(type(node.op)) if not isinstance(
                node.op, ast.Div) else a / b
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCS and len(node.args) == 1:
            return float(_FUNCS[node.func.id](ev(node.args[0])))
        raise ValueError(ast.dump(node))

    try:
        return ev(tree)
    except (KeyError, ValueError, ZeroDivisionError):
        return None


def _stair_of(element) -> tuple[Any, int | None]:
    """The IfcStair holding ``element`` (itself, or up its aggregation) and a flight's index in it."""
    node, seen = element, 0
    while node is not None and seen < 16:
        if node.is_a("IfcStair"):
            break
        node = ifcopenshell.util.element.get_aggregate(node)
        seen += 1
    else:
        node = None
    if node is None or not element.is_a("IfcStairFlight"):
        return node, None
    index = ifcopenshell.util.element.get_psets(element).get("Scan2Ifc_StairFlight", {}).get("Index")
    if isinstance(index, int) and index >= 1:
        return node, index - 1
    flights = [p for p in ifcopenshell.util.element.get_decomposition(node) if p.is_a("IfcStairFlight")]
    flights.sort(key=lambda e: e.id())
    return node, flights.index(element) if element in flights else None


def _metrics(constraint) -> list:
    """The metrics of a constraint: itself if a metric, else those of its benchmarks (nested objectives too)."""
    if constraint.is_a("IfcMetric"):
        return [constraint]
    out = []
    if constraint.is_a("IfcObjective"):
        values = constraint.BenchmarkValues
        # IFC2X3 holds one metric, IFC4 a list
        for c in [values] if isinstance(values, ifcopenshell.entity_instance) else values or ():
            out += _metrics(c)
    return out


def read_metrics(path_or_file) -> list[StoredMetric]:
    """Every (IfcMetric, governed element) pair of a file, with the limit and the element's value.

    ``path_or_file`` is a path or an open ``ifcopenshell.file``. A file without
    ``IfcRelAssociatesConstraint`` gives ``[]`` at once.
    """
    f = _open(path_or_file)
    rels = f.by_type("IfcRelAssociatesConstraint")
    out: list[StoredMetric] = []
    psets_of: dict[int, dict] = {}
    related = _related_properties(f) if rels else {}
    for rel in sorted(rels, key=lambda r: r.id()):
        con = rel.RelatingConstraint
        if con is None:
            continue
        is_obj = con.is_a("IfcObjective")
        desc = str(con.Description or "")
        formulas = {m.group(1): m.group(2) for m in _FORMULA.finditer(desc)}
        for element in sorted(rel.RelatedObjects or (), key=lambda e: e.id()):
            if element.id() not in psets_of:
                psets_of[element.id()] = ifcopenshell.util.element.get_psets(element)
            psets = psets_of[element.id()]
            stair, flight = _stair_of(element)
            for metric in _metrics(con):
                limit_raw = metric.DataValue
                path = getattr(metric, "ReferencePath", None)  # IFC4 on
                names = related.get(metric.id()) or related.get(con.id()) or []
                if path is None and names:
                    value, ref = _by_name(psets, names[0])
                else:
                    value, _, ref = _lookup(element, psets, _steps(path))
                vtype = _value_type(limit_raw)
                if "." in ref and not vtype:
                    vtype = _value_type(_raw_property(element, *ref.split(".", 1)))
                scale, unit = _scale(f, vtype)
                derived = False
                if ref in formulas:
                    values = {}
                    for a, b in _NAME.findall(formulas[ref]):
                        v = psets.get(a, {}).get(b)
                        values[f"{a}.{b}"] = _plain(v) if not isinstance(v, (int, float)) else float(v)
                    computed = _evaluate(formulas[ref], values)
                    if computed is not None:
                        value, derived = computed, True
                actual = value if isinstance(value, (int, float)) and not isinstance(value, bool) else _plain(value)
                if isinstance(value, bool):
                    actual = 1.0 if value else 0.0
                limit = _plain(limit_raw)
                out.append(StoredMetric(
                    objective=str((con.Name if is_obj else metric.Name) or "constraint"),
                    qualifier=str(getattr(con, "ObjectiveQualifier", "") or "") if is_obj else "",
                    grade=str(metric.ConstraintGrade or con.ConstraintGrade or ""),
                    description=desc, metric=str(metric.Name or ""), benchmark=str(metric.Benchmark or ""),
                    reference=ref, limit=None if limit is None else limit * scale,
                    actual=None if actual is None else float(actual) * scale, unit=unit,
                    element=str(element.GlobalId), element_class=element.is_a(), element_name=str(element.Name or ""),
                    stair="" if stair is None else str(stair.GlobalId), flight=flight, derived=derived,
                    source=str(metric.ValueSource or ""),
                ))
    return out
