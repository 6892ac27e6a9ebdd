"""What one rule check returns, and the three-way verdict under uncertainty.

A measured value ``v`` with standard uncertainty ``u`` (1 sigma) is compared to
a limit through its coverage interval ``[v - k u, v + k u]`` (``k`` is the
coverage factor, 2 by default, about 95 %):

* **pass** when the whole interval satisfies the limit,
* **fail** when the whole interval violates it,
* **indeterminate** when the interval straddles the limit (the measurement
  cannot decide), or when the value is not known at all.

Limits are inclusive: a riser of exactly 0.19 m meets "at most 0.19 m".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: the three verdicts, in order of severity for sorting
STATUSES = ("pass", "indeterminate", "fail")

#: limits are inclusive up to this (in the rule's unit); floating-point noise of
#: design values such as 0.1937500000000122 must not flip a verdict
_EPS = 1e-9


@dataclass(frozen=True)
class Limit:
    """An inclusive interval ``[min, max]``; ``None`` is an open end.

    ``ideal`` is a target inside the interval (Neufert's 63 cm), reported only.
    """

    min: float | None = None
    max: float | None = None
    ideal: float | None = None

    def __str__(self) -> str:
        return self.format()

    def format(self, unit: str = "", scale: float = 1.0, digits: int = 4) -> str:
        def f(x):
            return f"{x * scale:.{digits}g}"

        u = f" {unit}" if unit else ""
        if self.min is not None and self.max is not None:
            text = f"{f(self.min)}" if self.min == self.max else f"{f(self.min)}..{f(self.max)}"
        elif self.min is not None:
            text = f">= {f(self.min)}"
        elif self.max is not None:
            text = f"<= {f(self.max)}"
        else:
            text = "any"
        if self.ideal is not None:
            text += f" (ideal {f(self.ideal)})"
        return text + u

    def to_dict(self) -> dict:
        return {"min": self.min, "max": self.max, "ideal": self.ideal}


@dataclass(frozen=True)
class RuleResult:
    """The outcome of one rule on one stair (or one flight of it).

    Attributes
    ----------
    rule_id : str
        ``"<code>.<rule>"``, e.g. ``"din18065-general.riser_height"``.
    status : {"pass", "fail", "indeterminate"}
    actual : float or None
        The value checked, in ``unit`` (None when it is not known).
    uncertainty : float
        Its standard uncertainty (1 sigma), in ``unit``.
    limit : Limit
        The limit it was checked against, in ``unit``.
    unit : str
        ``"m"``, ``"deg"`` or ``"1"`` (counts).
    message : str
        One human sentence saying what was found.
    clause : str
        The source clause of the limit (code, edition, section).
    flight : int or None
        0-based flight index, or None for a whole-stair rule.
    coverage : float
        The coverage factor ``k`` the verdict used.
    """

    rule_id: str
    status: str
    actual: float | None
    uncertainty: float
    limit: Limit
    unit: str
    message: str
    clause: str = ""
    flight: int | None = None
    coverage: float = 2.0

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")

    @property
    def passed(self) -> bool:
        """True when the rule passed (like ifctester's truthy ``Result``)."""
        return self.status == "pass"

    def __bool__(self) -> bool:
        return self.passed

    @property
    def code(self) -> str:
        return self.rule_id.split(".", 1)[0]


def verdict(value: float | None, uncertainty: float, limit: Limit, coverage: float = 2.0) -> str:
    """Pass / fail / indeterminate of ``value +- coverage * uncertainty`` against ``limit``.

    >>> verdict(0.185, 0.001, Limit(0.14, 0.19))
    'pass'
    >>> verdict(0.189, 0.001, Limit(0.14, 0.19))
    'indeterminate'
    >>> verdict(0.195, 0.001, Limit(0.14, 0.19))
    'fail'
    """
    if value is None or not math.isfinite(value):
        return "indeterminate"
    half = coverage * (uncertainty if uncertainty and math.isfinite(uncertainty) else 0.0)
    lo, hi = value - half, value + half
    below = limit.min is not None
    above = limit.max is not None
    # the whole interval on the wrong side of one end: a sure violation
    if (below and hi < limit.min - _EPS) or (above and lo > limit.max + _EPS):
        return "fail"
    ok_low = not below or lo >= limit.min - _EPS
    ok_high = not above or hi <= limit.max + _EPS
    return "pass" if ok_low and ok_high else "indeterminate"
