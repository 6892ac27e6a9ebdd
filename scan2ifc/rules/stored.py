"""Judge the constraints a model stores: every IfcMetric against the value it bounds.

The rules of the design and of the codes travel inside the IFC (see
:mod:`scan2ifc.ifc.parametric`); any other tool's ``IfcObjective`` /
``IfcMetric`` is read the same way (:func:`scan2ifc.ifc.constraints.read_metrics`).
This turns them into :class:`~scan2ifc.rules.result.RuleResult`: one per
objective, element and bounded property, rule id ``stored.<objective name>``
(``stored.din18065-general.riser_height``), so that after an edit in a BIM
tool ``scan2ifc check edited.ifc`` names the constraint it broke.

A file states exact values: no uncertainty, so a metric passes or fails; it
is indeterminate when the element lacks the value, or the benchmark is one
this reader does not judge (INCLUDES and the other set relations). The
metrics of one objective are joined with AND (IFC's default aggregation).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

from .result import Limit, RuleResult

PREFIX = "stored."
_EPS = 1e-9
_OPS = {
    "GREATERTHANOREQUALTO": (lambda a, b: a >= b - _EPS, ">="),
    "LESSTHANOREQUALTO": (lambda a, b: a <= b + _EPS, "<="),
    "GREATERTHAN": (lambda a, b: a > b, ">"),
    "LESSTHAN": (lambda a, b: a < b, "<"),
    "EQUALTO": (lambda a, b: abs(a - b) <= _EPS * max(1.0, abs(b)), "="),
    "NOTEQUALTO": (lambda a, b: abs(a - b) > _EPS * max(1.0, abs(b)), "!="),
}


def _fmt(v, unit: str) -> str:
    if v is None:
        return "unknown"
    if unit == "m":
        return f"{v * 1000:.1f} mm"
    if unit == "deg":
        return f"{v:.2f} deg"
    return f"{v:g}"


def _limit(metrics) -> Limit:
    lo = hi = None
    for m in metrics:
        if m.limit is None:
            continue
        if m.benchmark in ("GREATERTHANOREQUALTO", "GREATERTHAN", "EQUALTO"):
            lo = m.limit if lo is None else max(lo, m.limit)
        if m.benchmark in ("LESSTHANOREQUALTO", "LESSTHAN", "EQUALTO"):
            hi = m.limit if hi is None else min(hi, m.limit)
    return Limit(lo, hi)


def results_of(metrics: Sequence) -> list[tuple[str, RuleResult]]:
    """``(stair GlobalId, RuleResult)`` per objective, element and bounded property, in file order.

    ``metrics`` are :class:`scan2ifc.ifc.constraints.StoredMetric` (or anything with their fields).
    """
    groups: dict[tuple, list] = defaultdict(list)
    refs_of: dict[tuple, set] = defaultdict(set)
    for m in metrics:
        groups[(m.objective, m.description, m.element, m.reference)].append(m)
        refs_of[(m.objective, m.description)].add(m.reference)
    out = []
    for (name, desc, _, ref), ms in groups.items():
        m0 = ms[0]
        rule_id = PREFIX + name + (f".{ref.rsplit('.', 1)[-1]}" if len(refs_of[(name, desc)]) > 1 else "")
        actual = m0.actual
        verdicts, words = [], []
        for m in ms:
            op = _OPS.get(m.benchmark)
            words.append(f"{op[1] if op else m.benchmark} {_fmt(m.limit, m.unit)}")
            if actual is None or m.limit is None or op is None or not math.isfinite(actual):
                verdicts.append(None)
            else:
                verdicts.append(bool(op[0](actual, m.limit)))
        status = "fail" if False in verdicts else "indeterminate" if None in verdicts else "pass"
        where = m0.element_name or m0.element_class
        kind = " ".join(w for w in (m0.qualifier.lower(), m0.grade.lower()) if w)
        derived = " (computed from its formula)" if m0.derived else ""
        if actual is None:
            message = f"{where}: {ref} is not in the file, so the {kind} constraint {name} cannot be judged"
        else:
            verb = {"pass": "meets", "fail": "breaks", "indeterminate": "cannot be judged against"}[status]
            message = (f"{where}: {ref} = {_fmt(actual, m0.unit)}{derived} {verb} the {kind} constraint "
                       f"{name} ({' and '.join(words)})")
        out.append((m0.stair, RuleResult(
            rule_id=rule_id, status=status, actual=actual, uncertainty=0.0, limit=_limit(ms), unit=m0.unit or "1",
            message=message, clause=m0.source or desc, flight=m0.flight, coverage=0.0,
        )))
    return out


def check_stored(path_or_file) -> list[tuple[str, RuleResult]]:
    """The stored constraints of an IFC file judged: ``(stair GlobalId or "", RuleResult)`` pairs."""
    from ..ifc.constraints import read_metrics

    return results_of(read_metrics(path_or_file))
