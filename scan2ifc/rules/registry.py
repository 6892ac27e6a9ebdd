"""The checks' registry: the rule function for each name a code file gives in its ``check`` key.

Apart from the checks themselves so that the code files (:mod:`scan2ifc.rules.codes`)
can be validated against the known names without importing the checks, which in
turn load code files: the layering runs registry <- codes <- checks.
"""

from __future__ import annotations

from collections.abc import Callable

#: check name -> rule function ``f(view, rule, *, code, coverage) -> list[RuleResult]``,
#: filled by :mod:`scan2ifc.rules.checks` when the rules package is imported
CHECKS: dict[str, Callable[..., list]] = {}

