"""The tables every report shares: per flight, per step, per landing, checks, uncertainty.

Plain rows of numbers (metres) computed once from a :class:`~scan2ifc.types.StairModel`
so the Excel workbook, the Dynamo graph's cell indices and the HTML report all show
the same values.

Definitions (a flight's values come from the fitted design, the thesis's Tables 9-11):

* **Steps**: risers of the flight (what Revit calls "Number of Risers").
* **Width**: clear width of the flight.
* **Length**: plan length of the flight, ``treads * going`` (face of the first riser
  to the nosing of the top riser).
* **Height**: rise of the flight, ``risers * riser_height``.
* **Tread Height**: riser height; **Tread Width**: going (tread depth, nosing to nosing).
* the **Total/Average** row: sum of steps, sum of heights, total height / total steps,
  and the mean going over all treads (the thesis averaged the parts' goings; the two
  agree when the flights share their going, as a fitted design's flights usually do).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..types import Measured, StairModel, StairParameters


#: labels of the flights, the thesis's "part a, b, c"
def flight_label(index: int) -> str:
    """``0 -> "a"``, ``25 -> "z"``, ``26 -> "aa"`` ..."""
    label = ""
    index += 1
    while index > 0:
        index, rem = divmod(index - 1, 26)
        label = chr(ord("a") + rem) + label
    return label


@dataclass(frozen=True)
class FlightRow:
    """One row of the parameter table (metres)."""

    label: str
    steps: int
    width: float
    length: float
    height: float
    tread_height: float
    tread_width: float


@dataclass(frozen=True)
class TotalRow:
    """The Total/Average row of the parameter table (metres)."""

    steps: int
    height: float
    tread_height: float
    tread_width: float
    base_offset: float
    top_offset: float


def flight_rows(model: StairModel) -> list[FlightRow]:
    """One :class:`FlightRow` per flight of ``model``, bottom to top."""
    rows = []
    for i, f in enumerate(model.flights):
        rows.append(
            FlightRow(
                label=flight_label(i),
                steps=int(f.risers),
                width=float(f.width),
                length=float(f.treads * f.going),
                height=float(f.risers * f.riser_height),
                tread_height=float(f.riser_height),
                tread_width=float(f.going),
            )
        )
    return rows


def measured_flight_rows(stair: StairParameters) -> list[FlightRow]:
    """The parameter-table rows of a measurement (its mean riser and going per flight)."""
    return [
        FlightRow(
            label=flight_label(i),
            steps=int(f.risers),
            width=float(f.width.value),
            length=float(f.run),
            height=float(f.rise),
            tread_height=float(f.riser_height.value),
            tread_width=float(f.going.value),
        )
        for i, f in enumerate(stair.flights)
    ]


def stair_bottom_top(model: StairModel) -> tuple[float, float]:
    """Elevations (m) of the first riser's foot and the top riser's nosing."""
    if not model.flights:
        return (math.nan, math.nan)
    first, last = model.flights[0], model.flights[-1]
    return float(first.start[2]), float(last.end[2])


def level_offsets(model: StairModel) -> tuple[float, float]:
    """Revit's Base Offset / Top Offset (m): the stair's bottom and top relative to the
    lowest and highest storey elevation it joins (0.0 each when none are known)."""
    bottom, top = stair_bottom_top(model)
    if not model.storey_elevations:
        return 0.0, 0.0
    return bottom - float(min(model.storey_elevations)), top - float(max(model.storey_elevations))


def total_row(model: StairModel) -> TotalRow:
    """The Total/Average row (see the module docstring)."""
    steps = sum(int(f.risers) for f in model.flights)
    height = sum(f.risers * f.riser_height for f in model.flights)
    treads = sum(int(f.treads) for f in model.flights)
    run = sum(f.treads * f.going for f in model.flights)
    base, top = level_offsets(model)
    return TotalRow(
        steps=steps,
        height=float(height),
        tread_height=float(height / steps) if steps else math.nan,
        tread_width=float(run / treads) if treads else math.nan,
        base_offset=float(base),
        top_offset=float(top),
    )


@dataclass(frozen=True)
class StepRow:
    """One step of one flight: measured riser and going (m) next to the design's."""

    flight: str
    step: int  # 1-based, bottom to top
    riser_height: float
    going: float  # nan for the top step (its tread is the landing or floor)
    tread_elevation: float  # top of this step's riser
    model_riser_height: float
    model_going: float
    source: str  # "measured" or "model"


def step_rows(model: StairModel) -> list[StepRow]:
    """Every step of every flight, with the measured values when ``model.measured`` has them."""
    rows = []
    measured = model.measured.flights if model.measured is not None else ()
    for i, fm in enumerate(model.flights):
        mf = measured[i] if i < len(measured) else None
        rh = list(mf.riser_heights) if mf is not None and len(mf.riser_heights) else []
        gs = list(mf.goings) if mf is not None and len(mf.goings) else []
        source = "measured" if rh else "model"
        if not rh:
            rh = [fm.riser_height] * fm.risers
        if not gs:
            gs = [fm.going] * fm.treads
        z = float(mf.start[2]) if (mf is not None and source == "measured") else float(fm.start[2])
        for k in range(len(rh)):
            z += rh[k]
            rows.append(
                StepRow(
                    flight=flight_label(i),
                    step=k + 1,
                    riser_height=float(rh[k]),
                    going=float(gs[k]) if k < len(gs) else math.nan,
                    tread_elevation=z,
                    model_riser_height=float(fm.riser_height),
                    model_going=float(fm.going) if k < fm.treads else math.nan,
                    source=source,
                )
            )
    return rows


@dataclass(frozen=True)
class LandingRow:
    index: int  # 1-based
    elevation: float
    thickness: float
    area: float
    length: float  # plan extent along its longer side of the bounding box
    width: float
    flight_below: str
    flight_above: str
    outline: str


def _polygon_area(outline) -> float:
    if len(outline) < 3:
        return 0.0
    s = 0.0
    for (x0, y0), (x1, y1) in zip(outline, list(outline[1:]) + [outline[0]]):
        s += x0 * y1 - x1 * y0
    return abs(s) / 2.0


def landing_rows(model: StairModel) -> list[LandingRow]:
    rows = []
    for i, lm in enumerate(model.landings):
        xs = [p[0] for p in lm.outline] or [math.nan]
        ys = [p[1] for p in lm.outline] or [math.nan]
        ex, ey = max(xs) - min(xs), max(ys) - min(ys)
        rows.append(
            LandingRow(
                index=i + 1,
                elevation=float(lm.elevation),
                thickness=float(lm.thickness),
                area=_polygon_area(lm.outline),
                length=float(max(ex, ey)),
                width=float(min(ex, ey)),
                flight_below="" if lm.flight_below is None else flight_label(lm.flight_below),
                flight_above="" if lm.flight_above is None else flight_label(lm.flight_above),
                outline="; ".join(f"{x:.3f} {y:.3f}" for x, y in lm.outline),
            )
        )
    return rows


@dataclass(frozen=True)
class UncertaintyRow:
    """A measured quantity with its standard uncertainty (1 sigma)."""

    item: str  # "flight a", "landing 1", "stair"
    quantity: str
    value: float
    uncertainty: float
    support: int
    residual: float
    unit: str = "m"


def _residual_unit(name: str) -> str:
    """Unit of a fit residual by its name: ``*_deg`` degrees, counts and costs none, else metres."""
    if name.endswith("_deg"):
        return "deg"
    if name in ("cost", "nfev") or name.startswith(("cost", "nfev", "n_")):
        return ""
    return "m"


def uncertainty_rows(stair: StairParameters | None, model: StairModel | None = None) -> list[UncertaintyRow]:
    """The measurement uncertainties of ``stair`` and the fit residuals of ``model``."""
    rows: list[UncertaintyRow] = []

    def add(item: str, quantity: str, m: Measured | None, unit: str = "m"):
        if m is None:
            return
        rows.append(
            UncertaintyRow(item, quantity, float(m.value), float(m.uncertainty), int(m.support), float(m.residual), unit)
        )

    if stair is not None:
        for i, f in enumerate(stair.flights):
            item = f"flight {flight_label(i)}"
            add(item, "riser height", f.riser_height)
            add(item, "going", f.going)
            add(item, "width", f.width)
        for i, lnd in enumerate(stair.landings):
            add(f"landing {i + 1}", "elevation", lnd.elevation)
        add("stair", "bottom elevation", stair.bottom_elevation)
        add("stair", "top elevation", stair.top_elevation)
        add("stair", "handrail height", stair.handrail_height)
    if model is not None:
        for name, value in dict(model.residuals).items():
            rows.append(UncertaintyRow("fit", f"residual {name}", float(value), math.nan, 0, math.nan, _residual_unit(name)))
    return rows


# --------------------------------------------------------------------------- fitted vs measured
@dataclass(frozen=True)
class AgreementRow:
    """A value the model writes next to the measured one (see :func:`scan2ifc.design.fit.compare_with_measurement`)."""

    item: str  # "flight a", "landing 1", "stair", or a template parameter
    quantity: str
    fitted: float
    measured: float  # nan when nothing was measured
    difference: float
    allowed: float  # measured uncertainty x coverage + the template's tolerance
    agrees: bool
    unit: str = "m"


def agreement_rows(model: StairModel, *, differing_only: bool = True) -> list[AgreementRow]:
    """The model's values beside the measured ones; by default only where the two differ
    (by more than 0.05 mm, 0.05 degrees or any count)."""
    from ..design.fit import compare_with_measurement

    rows = []
    for r in compare_with_measurement(model).rows:
        shown = {"m": 5e-5, "deg": 0.05}.get(r.unit, 0.5)
        # (direction and flight start are rows of the offset itself: fitted = the offset, measured = 0)
        fitted, measured = float(r.fitted), (math.nan if r.measured is None else float(r.measured))
        if differing_only and r.agrees and math.isfinite(r.difference) and r.difference < shown:
            continue
        item = r.where
        if item.startswith("flight "):
            try:
                item = f"flight {flight_label(int(item.split()[1]) - 1)}"
            except ValueError:
                pass
        rows.append(AgreementRow(item, r.quantity.replace("_", " "), fitted, measured, float(r.difference),
                                 float(r.allowed), bool(r.agrees), r.unit))
    return rows


# --------------------------------------------------------------------------- checks
CHECK_FIELDS = ("rule_id", "status", "actual", "uncertainty", "limit", "unit", "message", "flight", "clause")


def check_record(result: Any) -> dict:
    """A rule result (a :class:`scan2ifc.rules.RuleResult` or a mapping with the same
    keys) as a plain dict of :data:`CHECK_FIELDS` plus ``limit_min``, ``limit_max``
    (floats or None) and ``limit_text``; ``status`` is "pass", "fail" or "indeterminate"."""
    if isinstance(result, Mapping):
        get = result.get
    else:
        def get(name, default=None):
            return getattr(result, name, default)
    status = get("status", None)
    if status is None:
        passed = get("passed", None)
        status = "indeterminate" if passed is None else ("pass" if passed else "fail")
    status = str(getattr(status, "value", status)).lower()
    limit = get("limit", None)
    lo, hi = limit_bounds(limit)
    flight = get("flight", None)
    return {
        "rule_id": str(get("rule_id", "") or ""),
        "status": status,
        "actual": get("actual", None),
        "uncertainty": get("uncertainty", None),
        "limit": limit,
        "limit_min": lo,
        "limit_max": hi,
        "limit_text": limit_text(limit),
        "unit": str(get("unit", "") or ""),
        "message": str(get("message", "") or ""),
        "flight": flight_label(int(flight)) if isinstance(flight, (int, float)) and not isinstance(flight, bool) else "",
        "clause": str(get("clause", "") or ""),
    }


def limit_bounds(limit) -> tuple[float | None, float | None]:
    """(min, max) of a limit given as a ``Limit`` object, a mapping with min/max,
    or a (min, max) pair; (None, None) for a single number (its sense is unknown)."""
    if limit is None or as_number(limit) is not None:
        return None, None
    if isinstance(limit, Mapping):
        return as_number(limit.get("min")), as_number(limit.get("max"))
    if isinstance(limit, (list, tuple)) and len(limit) == 2:
        return as_number(limit[0]), as_number(limit[1])
    if hasattr(limit, "min") or hasattr(limit, "max"):
        return as_number(getattr(limit, "min", None)), as_number(getattr(limit, "max", None))
    return None, None


def as_number(value) -> float | None:
    """``value`` as a float when it is a finite real number, else None."""
    if isinstance(value, bool) or value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def limit_text(limit) -> str:
    """A limit as short text: "0.14..0.19", ">= 0.26", "<= 0.19" or the number."""
    if limit is None:
        return ""
    v = as_number(limit)
    if v is not None:
        return f"{v:g}"
    if isinstance(limit, (list, tuple, Mapping)) or not hasattr(limit, "format"):
        lo, hi = limit_bounds(limit)
        if lo is None and hi is None:
            return str(limit)
        if lo is not None and hi is not None:
            return f"{lo:g}..{hi:g}"
        return f">= {lo:g}" if lo is not None else f"<= {hi:g}"
    return str(limit)


def checks_for(checks: Sequence[Sequence[Any]] | None, index: int) -> list[dict]:
    """The check records of model ``index`` (empty when none were given)."""
    if not checks or index >= len(checks) or checks[index] is None:
        return []
    return [check_record(r) for r in checks[index]]
