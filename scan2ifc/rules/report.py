"""Reporters: one results model (a list of RuleResult) rendered as a console
table, JSON, spreadsheet rows, or IFC properties."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence

from .result import RuleResult

_MARK = {"pass": "PASS", "fail": "FAIL", "indeterminate": "????"}


def _num(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def result_to_dict(r: RuleResult) -> dict:
    """One result as JSON-ready data (lengths in metres)."""
    return {
        "rule": r.rule_id,
        "status": r.status,
        "actual": _num(r.actual),
        "uncertainty": _num(r.uncertainty),
        "limit": r.limit.to_dict(),
        "unit": r.unit,
        "message": r.message,
        "clause": r.clause,
        "flight": r.flight,
        "coverage": r.coverage,
    }


def results_to_json(results: Iterable[RuleResult]) -> list[dict]:
    """The ``results`` array of the check report (see schemas/check_report.schema.json)."""
    return [result_to_dict(r) for r in results]


def summary(results: Sequence[RuleResult]) -> dict:
    """Counts by status: ``{"pass": n, "fail": n, "indeterminate": n}``."""
    c = Counter(r.status for r in results)
    return {s: int(c.get(s, 0)) for s in ("pass", "fail", "indeterminate")}


def overall_status(results: Sequence[RuleResult]) -> str:
    """``fail`` if any rule fails, else ``indeterminate`` if any is, else ``pass``."""
    statuses = {r.status for r in results}
    return "fail" if "fail" in statuses else "indeterminate" if "indeterminate" in statuses else "pass"


def _shows(half: float, unit: str) -> bool:
    """Is an uncertainty large enough to print (0.05 mm, 0.05 deg)?"""
    return bool(half) and half >= (5e-5 if unit == "m" else 0.05)


def _cell(r: RuleResult) -> tuple[str, str, str]:
    from .checks import _fmt, _limit_text

    actual = _fmt(r.actual, r.unit)
    if r.actual is not None and _shows(r.coverage * r.uncertainty, r.unit):
        actual += f" +- {_fmt(r.coverage * r.uncertainty, r.unit)}"
    return actual, _limit_text(r.limit, r.unit), (f"{r.flight + 1}" if r.flight is not None else "-")


def render_table(results: Sequence[RuleResult], *, title: str = "", width: int = 0,
                 totals: Sequence[RuleResult] | None = None) -> str:
    """A plain-text table: status, rule, flight, actual (+- k sigma), limit, and a summary line.

    ``width`` > 0 also appends the message of each result that did not pass,
    wrapped to that many columns. ``totals`` (default ``results``) are the
    results the summary line counts, when the table shows only some.
    """
    rows = [("status", "rule", "flight", "actual", "limit")]
    for r in results:
        actual, limit, flight = _cell(r)
        rows.append((_MARK[r.status], r.rule_id, flight, actual, limit))
    widths = [max(len(row[i]) for row in rows) for i in range(5)]
    lines = [title] if title else []
    for k, row in enumerate(rows):
        lines.append("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    s = summary(results if totals is None else totals)
    lines.append(f"{s['pass']} passed, {s['fail']} failed, {s['indeterminate']} indeterminate")
    if width:
        import textwrap

        for r in results:
            if r.status != "pass":
                lines.extend(textwrap.wrap(f"{_MARK[r.status]} {r.rule_id}: {r.message}", width,
                                           subsequent_indent="     "))
    return "\n".join(lines)


def results_to_rows(results: Iterable[RuleResult]) -> list[dict]:
    """Flat rows for a spreadsheet sheet, one per result, the same keys in every row.

    Keys: code, rule, flight (1-based or None), status, actual, uncertainty,
    limit_min, limit_max, ideal, unit, limit (text), clause, message. Lengths in metres.
    """
    rows = []
    for r in results:
        _, limit_text, _ = _cell(r)
        rows.append({
            "code": r.code,
            "rule": r.rule_id,
            "flight": (r.flight + 1) if r.flight is not None else None,
            "status": r.status,
            "actual": _num(r.actual),
            "uncertainty": _num(r.uncertainty),
            "limit_min": _num(r.limit.min),
            "limit_max": _num(r.limit.max),
            "ideal": _num(r.limit.ideal),
            "unit": r.unit,
            "limit": limit_text,
            "clause": r.clause,
            "message": r.message,
        })
    return rows


def results_to_properties(results: Sequence[RuleResult]) -> dict[str, str]:
    """Single-value properties for a property set on the IfcStair (``Scan2Ifc_CodeCheck``).

    One property per rule id (flights suffixed ``@flight2``), valued
    ``"pass"`` / ``"fail"`` / ``"indeterminate"``, plus ``Overall`` and ``Summary``.
    """
    props: dict[str, str] = {}
    for r in results:
        key = r.rule_id if r.flight is None else f"{r.rule_id}@flight{r.flight + 1}"
        while key in props:
            key += "'"
        props[key] = r.status
    s = summary(results)
    props["Overall"] = overall_status(results)
    props["Summary"] = f"{s['pass']} passed, {s['fail']} failed, {s['indeterminate']} indeterminate"
    return props
