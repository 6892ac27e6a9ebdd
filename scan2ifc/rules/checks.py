"""The rule functions: one per kind of check, each returning RuleResults.

Every function has the signature ``check(view, rule, *, code, coverage) ->
list[RuleResult]``: ``view`` is a :class:`StairView` (the stair reduced to what
the rules read), ``rule`` a :class:`~scan2ifc.rules.codes.CodeRule` (limit,
unit, clause, options), ``code`` the code's id. Per-flight rules return one
result per flight.

Uncertainty: dimension rules check the flight's mean value with its standard
uncertainty (``Measured.uncertainty``). Per-step rules (tolerances,
uniformity, neighbouring steps) read every measured step
(``Flight.riser_heights`` / ``Flight.goings``) and take each step to carry the
flight's ``riser_height`` / ``going`` uncertainty; a difference of two steps
carries sqrt(2) times that. A design (:class:`~scan2ifc.types.StairModel`) is
exact, unless it carries its measurement (``StairModel.measured`` with as many
flights): then the design values are checked with the measured uncertainties
and the per-step rules read the measured steps against the design's nominal.

Which stair a code judges (:func:`check_rules`): the stair codes judge what was
measured, so for a design that carries its measurement they read the
measurement, with its uncertainty; the model checks (code ``"model"``) judge the
design itself: one that fails says the fit is wrong, not the stair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..errors import check_param
from ..types import Flight, FlightModel, Measured, StairModel, StairParameters
from .codes import CodeSet, load_code
from .registry import CHECKS
from .result import Limit, RuleResult, verdict


# --------------------------------------------------------------------------- the view
@dataclass(frozen=True)
class FlightView:
    """A flight as the rules see it (lengths in metres)."""

    risers: int
    treads: int
    riser_heights: tuple[float, ...]
    goings: tuple[float, ...]
    riser_height: Measured
    going: Measured
    width: Measured
    start: tuple[float, float, float] | None = None
    end: tuple[float, float, float] | None = None
    direction: tuple[float, float] | None = None
    open_risers: bool | None = None
    winder: bool = False


@dataclass(frozen=True)
class LandingView:
    elevation: Measured
    outline: tuple[tuple[float, float], ...]
    flight_below: int | None = None
    flight_above: int | None = None


@dataclass(frozen=True)
class Agreement:
    """A value the file states next to the value its geometry shows.

    quantity : "risers", "treads", "riser_height", "going" or "width";
    source : where the file states it ("IfcStairFlight.RiserHeight", "Pset_StairFlightCommon.RiserHeight", ...);
    stated / measured : in metres (lengths) or counts; feet : stated value if read in feet (Revit's bug), else None.
    """

    flight: int
    quantity: str
    source: str
    stated: float
    measured: float
    feet: float | None = None


@dataclass(frozen=True)
class StairView:
    flights: tuple[FlightView, ...]
    landings: tuple[LandingView, ...] = ()
    bottom: Measured | None = None
    top: Measured | None = None
    handrail_height: Measured | None = None
    headroom: Measured | None = None
    agreements: tuple[Agreement, ...] = ()
    name: str = ""


def _flight_from_params(f: Flight) -> FlightView:
    return FlightView(
        risers=int(f.risers),
        treads=int(f.treads),
        riser_heights=tuple(float(x) for x in f.riser_heights),
        goings=tuple(float(x) for x in f.goings),
        riser_height=f.riser_height,
        going=f.going,
        width=f.width,
        start=tuple(map(float, f.start)) if f.start is not None else None,
        end=tuple(map(float, f.end)) if f.end is not None else None,
        direction=tuple(map(float, f.direction)) if f.direction is not None else None,
        open_risers=bool(f.open_risers),
        winder=bool(f.winder),
    )


def _flight_from_model(f: FlightModel) -> FlightView:
    return FlightView(
        risers=int(f.risers),
        treads=int(f.treads),
        riser_heights=(float(f.riser_height),) * int(f.risers),
        goings=(float(f.going),) * int(f.treads),
        riser_height=Measured(float(f.riser_height)),
        going=Measured(float(f.going)),
        width=Measured(float(f.width)),
        start=tuple(map(float, f.start)),
        end=tuple(map(float, f.end)),
        direction=tuple(map(float, f.direction)),
        open_risers=None,
        winder=bool(f.winder),
    )


def _with_measured_steps(design: FlightView, measured: Flight) -> FlightView:
    """A design flight whose per-step values are the measured steps (their uncertainty too).

    The nominal values stay the design's (DIN 18065's tolerances are deviations
    from the nominal riser and going); only steps whose count matches are used.
    """

    kw = {}
    if len(measured.riser_heights) == design.risers and design.risers:
        kw["riser_heights"] = tuple(float(x) for x in measured.riser_heights)
        kw["riser_height"] = Measured(design.riser_height.value, measured.riser_height.uncertainty)
    if len(measured.goings) == design.treads and design.treads:
        kw["goings"] = tuple(float(x) for x in measured.goings)
        kw["going"] = Measured(design.going.value, measured.going.uncertainty)
    kw["open_risers"] = bool(measured.open_risers)
    return replace(design, **kw)


def stair_view(stair) -> StairView:
    """Reduce a StairParameters, StairModel or ifc.read StairRecord to a :class:`StairView`."""
    agreements: tuple[Agreement, ...] = ()
    headroom = None
    if hasattr(stair, "parameters") and hasattr(stair, "agreements"):  # scan2ifc.ifc.read.StairRecord
        agreements = tuple(stair.agreements)
        headroom = getattr(stair, "headroom", None)
        stair = stair.parameters
    if isinstance(stair, StairParameters):
        known = stair.top_elevation.value - stair.bottom_elevation.value > 0
        return StairView(
            flights=tuple(_flight_from_params(f) for f in stair.flights),
            landings=tuple(
                LandingView(l.elevation, tuple(l.outline), l.flight_below, l.flight_above) for l in stair.landings
            ),
            bottom=stair.bottom_elevation if known else None,
            top=stair.top_elevation if known else None,
            handrail_height=stair.handrail_height,
            headroom=headroom,
            agreements=agreements,
            name=stair.name,
        )
    if isinstance(stair, StairModel):
        elev = tuple(stair.storey_elevations)
        known = len(elev) >= 2 and elev[-1] - elev[0] > 0
        flights = [_flight_from_model(f) for f in stair.flights]
        measured = stair.measured
        if measured is not None and len(measured.flights) == len(flights):
            # the design is exact, but per-step rules read the steps as they were measured
            flights = [_with_measured_steps(v, m) for v, m in zip(flights, measured.flights)]
        return StairView(
            flights=tuple(flights),
            landings=tuple(
                LandingView(Measured(float(l.elevation)), tuple(l.outline), l.flight_below, l.flight_above)
                for l in stair.landings
            ),
            bottom=Measured(float(elev[0])) if known else None,
            top=Measured(float(elev[-1])) if known else None,
            handrail_height=Measured(float(stair.handrail_height)) if stair.handrail_height is not None else None,
            name=stair.name,
        )
    raise TypeError(f"check_rules needs a StairParameters, StairModel or StairRecord, got {type(stair).__name__}")


# --------------------------------------------------------------------------- helpers
_LABELS = {
    "riser_height": "riser",
    "going": "going",
    "width": "width",
    "step_rule": "2R + G",
    "pitch": "pitch",
    "risers_per_flight": "risers",
    "headroom": "headroom",
    "handrail_height": "handrail height",
    "riser_tolerance": "largest riser deviation from the nominal",
    "going_tolerance": "largest going deviation from the nominal",
    "neighbour_risers": "largest difference of neighbouring risers",
    "neighbour_goings": "largest difference of neighbouring goings",
    "riser_uniformity": "riser spread (largest - smallest)",
    "going_uniformity": "going spread (largest - smallest)",
    "open_risers": "open risers",
    "storey_height": "storey height minus the sum of risers",
    "treads_per_flight": "treads",
    "landing_width": "smallest landing extent",
    "flights_meet_landings": "largest gap between a flight end and its landing",
    "attributes_agree": "difference to the geometry",
}


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return "unknown"
    if unit == "m":
        return f"{value * 1000:.1f} mm"
    if unit == "deg":
        return f"{value:.1f} deg"
    if unit == "1":
        return f"{value:g}"
    return f"{value:.4g} {unit}"


def _shows(half: float, unit: str) -> bool:
    return bool(half) and half >= (5e-5 if unit == "m" else 0.05)


def _limit_text(limit: Limit, unit: str) -> str:
    if unit == "m":
        return limit.format("mm", 1000.0)
    return limit.format("deg" if unit == "deg" else "")


def make_result(rule, code: str, value, sigma: float, *, coverage: float, flight: int | None = None,
                limit: Limit | None = None, label: str | None = None, note: str = "",
                status: str | None = None) -> RuleResult:
    """Build a RuleResult with its verdict and one human sentence."""
    limit = rule.limit if limit is None else limit
    value = None if value is None else float(value)
    sigma = float(sigma or 0.0)
    status = status or verdict(value, sigma, limit, coverage)
    label = label or rule.text or _LABELS.get(rule.check, rule.check)
    where = f"flight {flight + 1}: " if flight is not None else ""
    if value is None:
        sentence = f"{where}{label} is not known, so '{_limit_text(limit, rule.unit)}' cannot be checked"
    else:
        pm = f" +- {_fmt(coverage * sigma, rule.unit)}" if _shows(coverage * sigma, rule.unit) else ""
        verb = {"pass": "meets", "fail": "violates", "indeterminate": "cannot be decided against"}[status]
        sentence = f"{where}{label} {_fmt(value, rule.unit)}{pm} {verb} {_limit_text(limit, rule.unit)}"
        if status == "indeterminate" and sigma > 0 and value is not None:
            sentence += " (the uncertainty interval straddles the limit)"
    if note:
        sentence += f"; {note}"
    return RuleResult(
        rule_id=f"{code}.{rule.id}",
        status=status,
        actual=value,
        uncertainty=sigma,
        limit=limit,
        unit=rule.unit,
        message=sentence,
        clause=rule.clause,
        flight=flight,
        coverage=coverage,
    )


def _known(value: float) -> float | None:
    """A length of 0 (or less, or NaN) means "not known" (a stair read without numbers)."""
    return float(value) if value is not None and math.isfinite(value) and value > 0 else None


def _sigma(m: Measured | None) -> float:
    return float(m.uncertainty) if m is not None and m.uncertainty and math.isfinite(m.uncertainty) else 0.0


# --------------------------------------------------------------------------- dimension rules
def check_riser_height(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """The flight's riser height against the code's range."""
    return [make_result(rule, code, _known(f.riser_height.value), _sigma(f.riser_height), coverage=coverage, flight=i)
            for i, f in enumerate(view.flights)]


def check_going(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """The flight's going (tread depth nosing to nosing) against the code's range."""
    out = []
    for i, f in enumerate(view.flights):
        value = _known(f.going.value) if f.treads > 0 else None
        out.append(make_result(rule, code, value, _sigma(f.going), coverage=coverage, flight=i))
    return out


def check_width(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """The flight's (clear) width against the code's minimum."""
    out = []
    for i, f in enumerate(view.flights):
        value = _known(f.width.value)
        out.append(make_result(rule, code, value, _sigma(f.width), coverage=coverage, flight=i))
    return out


def check_step_rule(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Blondel / Neufert step rule ``2R + G``; u = sqrt(4 u_R^2 + u_G^2)."""
    out = []
    for i, f in enumerate(view.flights):
        if f.treads <= 0 or _known(f.riser_height.value) is None or _known(f.going.value) is None:
            out.append(make_result(rule, code, None, 0.0, coverage=coverage, flight=i))
            continue
        value = 2.0 * f.riser_height.value + f.going.value
        sigma = math.hypot(2.0 * _sigma(f.riser_height), _sigma(f.going))
        note = ""
        if rule.limit.ideal is not None:
            note = f"{(value - rule.limit.ideal) * 1000:+.1f} mm from the ideal {rule.limit.ideal * 1000:.0f} mm"
        out.append(make_result(rule, code, value, sigma, coverage=coverage, flight=i, note=note))
    return out


def check_pitch(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Pitch ``atan(R / G)`` in degrees, with first-order uncertainty propagation."""
    out = []
    for i, f in enumerate(view.flights):
        r, g = f.riser_height.value, f.going.value
        if f.treads <= 0 or g <= 0 or r <= 0:
            out.append(make_result(rule, code, None, 0.0, coverage=coverage, flight=i))
            continue
        value = math.degrees(math.atan2(r, g))
        d = r * r + g * g
        sigma = math.degrees(math.hypot(g / d * _sigma(f.riser_height), r / d * _sigma(f.going)))
        out.append(make_result(rule, code, value, sigma, coverage=coverage, flight=i))
    return out


def check_risers_per_flight(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Number of risers of each flight (an exact count) against a min and/or max."""
    return [make_result(rule, code, f.risers if f.risers > 0 else None, 0.0, coverage=coverage, flight=i)
            for i, f in enumerate(view.flights)]


def check_headroom(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Clear headroom above the pitch line (indeterminate when it was not measured)."""
    m = view.headroom
    return [make_result(rule, code, None if m is None else m.value, _sigma(m), coverage=coverage)]


def check_handrail_height(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Handrail / guard height above the pitch line (indeterminate when not measured)."""
    m = view.handrail_height
    return [make_result(rule, code, None if m is None else m.value, _sigma(m), coverage=coverage)]


def check_open_risers(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Open risers are not permitted: fail when a flight has them, indeterminate when unknown."""
    out = []
    for i, f in enumerate(view.flights):
        label = "open risers"
        if f.open_risers is None:
            out.append(make_result(rule, code, None, 0.0, coverage=coverage, flight=i, label=label))
            continue
        status = "fail" if f.open_risers else "pass"
        res = make_result(rule, code, float(f.open_risers), 0.0, coverage=coverage, flight=i,
                          limit=Limit(0, 0), label=label, status=status)
        msg = f"flight {i + 1}: " + ("the risers are open, which is not permitted" if f.open_risers else "the risers are closed")
        out.append(_with_message(res, msg))
    return out


def _with_message(res: RuleResult, message: str) -> RuleResult:

    return replace(res, message=message)


# --------------------------------------------------------------------------- per-step rules
def _steps(f: FlightView, which: str) -> tuple[np.ndarray, float, float]:
    if which == "riser":
        return np.asarray(f.riser_heights, float), f.riser_height.value, _sigma(f.riser_height)
    return np.asarray(f.goings, float), f.going.value, _sigma(f.going)


def _per_step(view, rule, code, coverage, which: str, measure: str) -> list[RuleResult]:
    out = []
    noun = "risers" if which == "riser" else "goings"
    for i, f in enumerate(view.flights):
        steps, nominal, sigma = _steps(f, which)
        if len(steps) < 2:
            out.append(make_result(rule, code, None, 0.0, coverage=coverage, flight=i,
                                   note=f"fewer than 2 measured {noun}"))
            continue
        if measure == "tolerance":  # the worst step against the flight's nominal (mean) value
            dev = steps - nominal
            k = int(np.argmax(np.abs(dev)))
            value, s = float(abs(dev[k])), sigma
            note = f"{noun[:-1]} {k + 1} of {len(steps)} is {dev[k] * 1000:+.1f} mm off {nominal * 1000:.1f} mm"
        elif measure == "neighbour":
            diff = np.abs(np.diff(steps))
            k = int(np.argmax(diff))
            value, s = float(diff[k]), math.sqrt(2.0) * sigma
            note = f"between {noun[:-1]}s {k + 1} and {k + 2} of {len(steps)}"
        else:  # uniformity: largest minus smallest
            value, s = float(steps.max() - steps.min()), math.sqrt(2.0) * sigma
            note = f"{noun} from {steps.min() * 1000:.1f} to {steps.max() * 1000:.1f} mm over {len(steps)} steps"
        out.append(make_result(rule, code, value, s, coverage=coverage, flight=i, note=note))
    return out


def check_riser_tolerance(view, rule, *, code, coverage):
    """Every riser within +- limit of the flight's nominal riser (measured steps)."""
    return _per_step(view, rule, code, coverage, "riser", "tolerance")


def check_going_tolerance(view, rule, *, code, coverage):
    """Every going within +- limit of the flight's nominal going (measured steps)."""
    return _per_step(view, rule, code, coverage, "going", "tolerance")


def check_neighbour_risers(view, rule, *, code, coverage):
    """Neighbouring risers differ by at most the limit (measured steps)."""
    return _per_step(view, rule, code, coverage, "riser", "neighbour")


def check_neighbour_goings(view, rule, *, code, coverage):
    """Neighbouring goings differ by at most the limit (measured steps)."""
    return _per_step(view, rule, code, coverage, "going", "neighbour")


def check_riser_uniformity(view, rule, *, code, coverage):
    """Largest minus smallest riser of a flight at most the limit (measured steps)."""
    return _per_step(view, rule, code, coverage, "riser", "uniformity")


def check_going_uniformity(view, rule, *, code, coverage):
    """Largest minus smallest going of a flight at most the limit (measured steps)."""
    return _per_step(view, rule, code, coverage, "going", "uniformity")


# --------------------------------------------------------------------------- model constraints
def check_storey_height(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """|storey height - sum over flights of risers x riser height| <= tolerance."""
    if view.bottom is None or view.top is None or not view.flights:
        return [make_result(rule, code, None, 0.0, coverage=coverage, label="storey height")]
    storey = view.top.value - view.bottom.value
    total = sum(f.risers * f.riser_height.value for f in view.flights)
    sigma = math.sqrt(_sigma(view.top) ** 2 + _sigma(view.bottom) ** 2
                      + sum((f.risers * _sigma(f.riser_height)) ** 2 for f in view.flights))
    note = (f"storey {storey * 1000:.1f} mm, risers "
            + " + ".join(f"{f.risers} x {f.riser_height.value * 1000:.2f}" for f in view.flights)
            + f" = {total * 1000:.1f} mm")
    return [make_result(rule, code, abs(storey - total), sigma, coverage=coverage, note=note)]


def check_treads_per_flight(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """NumberOfTreads = NumberOfRisers + offset (offset -1 unless the template declares another)."""
    offset = int(rule.options.get("offset", -1))
    out = []
    for i, f in enumerate(view.flights):
        want = f.risers + offset
        out.append(make_result(rule, code, f.treads, 0.0, coverage=coverage, flight=i, limit=Limit(want, want),
                               note=f"{f.risers} risers"))
    return out


def _extent(outline, direction) -> tuple[float, float]:
    """Extent of a plan polygon along ``direction`` and across it."""
    pts = np.asarray(outline, float).reshape(-1, 2)
    d = np.asarray(direction, float)
    d = d / (np.linalg.norm(d) or 1.0)
    n = np.array([-d[1], d[0]])
    a, c = pts @ d, pts @ n
    return float(a.max() - a.min()), float(c.max() - c.min())


def _joined(view: StairView, landing: LandingView, tol: float = 0.05) -> list[int]:
    """Indices of the flights a landing joins (declared, else by elevation)."""
    idx = [j for j in (landing.flight_below, landing.flight_above) if j is not None and 0 <= j < len(view.flights)]
    if idx:
        return idx
    z = landing.elevation.value
    for j, f in enumerate(view.flights):
        if f.end is not None and abs(f.end[2] - z) <= tol:
            idx.append(j)
        elif f.start is not None and abs(f.start[2] - z) <= tol:
            idx.append(j)
    return idx


def check_landing_width(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Each landing is at least as deep and as wide as the widest flight it joins."""
    out = []
    for k, landing in enumerate(view.landings):
        label = f"landing {k + 1}: smallest extent"
        joined = _joined(view, landing)
        if len(landing.outline) < 3 or not joined:
            out.append(make_result(rule, code, None, 0.0, coverage=coverage, label=label,
                                   note="no outline" if len(landing.outline) < 3 else "no flight joins it"))
            continue
        widest = max(joined, key=lambda j: view.flights[j].width.value)
        f = view.flights[widest]
        direction = f.direction or (1.0, 0.0)
        along, across = _extent(landing.outline, direction)
        value = min(along, across)
        out.append(make_result(rule, code, value, _sigma(f.width), coverage=coverage, label=label,
                               limit=Limit(min=f.width.value),
                               note=f"{along * 1000:.0f} mm along and {across * 1000:.0f} mm across flight {widest + 1}"))
    return out


def _plan_distance(point, outline) -> float:
    """Distance in plan from a point to a polygon (0 inside)."""
    p = np.asarray(point[:2], float)
    poly = np.asarray(outline, float).reshape(-1, 2)
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    crosses = ((y > p[1]) != (yn > p[1])) & (p[0] < (xn - x) * (p[1] - y) / np.where(yn == y, 1e-300, yn - y) + x)
    if np.count_nonzero(crosses) % 2 == 1:
        return 0.0
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def check_flights_meet_landings(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """Each flight starts on the floor or landing below it and ends on the one above (height and plan)."""
    gaps: list[tuple[float, str]] = []
    flights = view.flights
    for k, landing in enumerate(view.landings):
        z = landing.elevation.value
        below = landing.flight_below
        above = landing.flight_above
        if below is None and above is None:
            joined = _joined(view, landing, tol=rule.limit.max or 0.02)
            below = next((j for j in joined if flights[j].end is not None and abs(flights[j].end[2] - z) <= 0.05), None)
            above = next((j for j in joined if flights[j].start is not None and abs(flights[j].start[2] - z) <= 0.05), None)
        for j, end in ((below, "end"), (above, "start")):
            if j is None or not 0 <= j < len(flights):
                continue
            p = getattr(flights[j], end)
            if p is None:
                continue
            gaps.append((abs(p[2] - z), f"flight {j + 1} {end} is {(p[2] - z) * 1000:+.0f} mm from landing {k + 1}"))
            if len(landing.outline) >= 3:
                d = _plan_distance(p, landing.outline)
                gaps.append((d, f"flight {j + 1} {end} is {d * 1000:.0f} mm outside landing {k + 1} in plan"))
    if flights and view.bottom is not None and flights[0].start is not None:
        dz = flights[0].start[2] - view.bottom.value
        gaps.append((abs(dz), f"flight 1 starts {dz * 1000:+.0f} mm from the floor below"))
    if flights and view.top is not None and flights[-1].end is not None:
        dz = flights[-1].end[2] - view.top.value
        gaps.append((abs(dz), f"flight {len(flights)} ends {dz * 1000:+.0f} mm from the floor above"))
    if not gaps:
        return [make_result(rule, code, None, 0.0, coverage=coverage, note="no landing or floor to meet")]
    value, note = max(gaps, key=lambda g: g[0])
    sigma = max((_sigma(l.elevation) for l in view.landings), default=0.0)
    return [make_result(rule, code, value, sigma, coverage=coverage, note=note)]


def check_attributes_agree(view: StairView, rule, *, code: str, coverage: float) -> list[RuleResult]:
    """What the file states (attributes, property sets) agrees with what its geometry shows."""
    abs_tol = float(rule.limit.max if rule.limit.max is not None else 0.005)
    rel_tol = float(rule.options.get("relative", 0.02))
    width_tol = float(rule.options.get("width_max", 0.10))
    out = []
    for a in view.agreements:
        if a.quantity in ("risers", "treads"):
            tol, unit = 0.0, "1"
        elif a.quantity == "width":
            tol, unit = width_tol, "m"
        elif a.quantity == "handrail_height":
            tol, unit = float(rule.options.get("railing_max", 0.05)), "m"
        else:
            tol, unit = max(abs_tol, rel_tol * abs(a.measured)), "m"
        diff = abs(a.stated - a.measured)
        local = type(rule)(rule.id, rule.check, Limit(max=tol), unit, rule.clause, rule.text, rule.options)
        note = f"{a.source} states {_fmt(a.stated, unit)}, the geometry shows {_fmt(a.measured, unit)}"
        if a.feet is not None and abs(a.feet - a.measured) <= tol:
            note += f" (the stated number is {_fmt(a.feet, unit)} read as feet: the exporter wrote feet)"
        out.append(make_result(local, code, diff, 0.0, coverage=coverage, flight=a.flight,
                               label=f"{a.quantity.replace('_', ' ')}: difference", note=note))
    return out


#: check name (the ``check`` key of a code file) -> rule function, in the registry the code files read
CHECKS.update({
    "riser_height": check_riser_height,
    "going": check_going,
    "width": check_width,
    "step_rule": check_step_rule,
    "pitch": check_pitch,
    "risers_per_flight": check_risers_per_flight,
    "headroom": check_headroom,
    "handrail_height": check_handrail_height,
    "open_risers": check_open_risers,
    "riser_tolerance": check_riser_tolerance,
    "going_tolerance": check_going_tolerance,
    "neighbour_risers": check_neighbour_risers,
    "neighbour_goings": check_neighbour_goings,
    "riser_uniformity": check_riser_uniformity,
    "going_uniformity": check_going_uniformity,
    "storey_height": check_storey_height,
    "treads_per_flight": check_treads_per_flight,
    "landing_width": check_landing_width,
    "flights_meet_landings": check_flights_meet_landings,
    "attributes_agree": check_attributes_agree,
})

DEFAULT_CODES = ("neufert", "din18065-general")


def check_rules(stair, codes: Sequence = DEFAULT_CODES, *, coverage: float = 2.0,
                constraints: bool = True) -> list[RuleResult]:
    """Check a stair against stair codes.

    Parameters
    ----------
    stair : StairParameters, StairModel or scan2ifc.ifc.read.StairRecord
        What to check. Measured values carry their uncertainty; a model is exact.
        A model that carries its measurement (``measured``, as many flights) has its
        measurement judged by the stair codes and itself by the model checks.
    codes : sequence of str or CodeSet
        Code names (see :func:`~scan2ifc.rules.available_codes`) or loaded code sets.
    coverage : float
        Coverage factor k: a rule is indeterminate when value +- k * uncertainty
        straddles its limit.
    constraints : bool
        Also check the model's own constraints (the ``"model"`` code) first.

    Returns
    -------
    list of RuleResult, in code order and rule order within each code.

    Examples
    --------
    >>> from scan2ifc.types import Flight, Measured, StairParameters
    >>> f = Flight(16, 15, (0.175,) * 16, (0.28,) * 15, Measured(0.175), Measured(0.28),
    ...            Measured(1.1), (1.0, 0.0), (0.0, 0.0, 0.0), (4.2, 0.0, 2.8))
    >>> [r.status for r in check_rules(StairParameters((f,)), ["neufert"], constraints=False)]
    ['pass']
    """

    check_param(isinstance(coverage, (int, float)) and coverage >= 0, "coverage", "check_rules",
                "a float in [0, inf)", coverage)
    if isinstance(codes, (str, CodeSet)):
        codes = [codes]
    sets = [c if isinstance(c, CodeSet) else load_code(c) for c in codes]
    if constraints and not any(s.id == "model" for s in sets):
        sets.insert(0, load_code("model"))
    view = stair_view(stair)
    measured = getattr(stair, "measured", None) if isinstance(stair, StairModel) else None
    code_view = (stair_view(measured) if measured is not None and len(measured.flights) == len(stair.flights)
                 else view)
    results: list[RuleResult] = []
    for code in sets:
        v = view if code.id == "model" else code_view
        for rule in code.rules:
            results.extend(CHECKS[rule.check](v, rule, code=code.id, coverage=float(coverage)))
    return results
