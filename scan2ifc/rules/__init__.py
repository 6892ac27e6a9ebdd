"""Stair-code checks: one function per rule, limit sets as data, reporters.

>>> from scan2ifc.rules import check_rules, render_table
>>> results = check_rules(stair, codes=("neufert", "din18065-general"))  # doctest: +SKIP
>>> print(render_table(results))                                          # doctest: +SKIP

Each rule returns a :class:`RuleResult` (pass / fail / indeterminate, the value
with its uncertainty, the limit, its source clause, a sentence). A rule is
indeterminate when ``value +- coverage * uncertainty`` straddles the limit.
Codes shipped: see :func:`available_codes` (``templates/codes/*.json``).
:func:`check_file` checks every stair of an IFC file (read by
:func:`scan2ifc.ifc.read.read_ifc_stairs`) or params JSON and builds the JSON
report of ``scan2ifc/schemas/check_report.schema.json``; on an IFC it also
judges the constraints the file stores (:func:`check_stored`, rule ids
``stored.<objective>``).
"""

from .checks import CHECKS, DEFAULT_CODES, Agreement, StairView, check_rules, stair_view
from .codes import CodeRule, CodeSet, available_codes, load_code
from .files import StairCheck, check_file, read_stairs
from .report import (
    overall_status,
    render_table,
    result_to_dict,
    results_to_json,
    results_to_properties,
    results_to_rows,
    summary,
)
from .result import Limit, RuleResult, verdict
from .stored import check_stored

__all__ = [
    "Agreement", "CHECKS", "CodeRule", "CodeSet", "DEFAULT_CODES", "Limit", "RuleResult", "StairCheck", "StairView",
    "available_codes", "check_file", "check_stored", "check_rules", "read_stairs", "load_code", "overall_status", "render_table", "result_to_dict",
    "results_to_json", "results_to_properties", "results_to_rows", "stair_view", "summary", "verdict",
]
