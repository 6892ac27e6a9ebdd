"""Fit a parametric stair design to measured stair parameters.

:func:`fit_template` picks the design whose layout matches the measurement (the
number of flights, which of them are winders, and the plan turn between
consecutive flights) unless one is forced, then fits the design's free
parameters by least squares to the measured steps while keeping its
constraints by construction:

* equal risers: ``riser_height = storey height / number of risers`` (the
  equational constraint of the thesis, section 3.3.2) -- not fitted at all, it
  follows from the measured storey levels and the (measured) riser counts;
* equal goings and one width for every flight; a landing as wide as the flights
  it joins; flights parallel / perpendicular / opposite as the layout says
  (the layout generates them so).

Fitted: the placement (plan origin of the first flight's first riser and the
first flight's direction) and every template parameter declared ``fitted``
(going, width, straight and half-space landing lengths, wells). The
observations are the plan positions of every measured riser (on the flight's
centre line), the measured widths and, where measured, the landings' extents
along and across the flight below. Residuals of the fit, in metres unless the
name says otherwise, go to :attr:`StairModel.residuals`. A parameter the
observations do not determine (a half-space landing's depth when no landing
outline was measured) keeps its initial value: the measured gap where there is
one, else the template's default.

A fit answers to the measurement (:func:`compare_with_measurement`): every
value the design would write (risers and riser height, going, width, direction
and start of each flight, level and extents of each landing, the storey levels)
is compared with the measured one. Where the difference exceeds the measured
uncertainty (``coverage`` sigma) plus the template's tolerance
(:data:`~scan2ifc.design.templates.DEFAULT_TOLERANCES`, a file's
``"tolerances"``), where a fitted parameter ends on one of its bounds, or where
no observation determined it and the template's guess would be written, the
design is rejected and the next candidate tried; when none agrees the stair is
written as measured (:func:`model_from_measurement`, template
``"AS_MEASURED"``) with a warning naming the value that could not be fitted.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError, check_param
from ..types import Flight, FlightModel, LandingModel, StairModel, StairParameters
from .templates import DEFAULT_TOLERANCES, StairTemplate, left_of, load_template, load_templates

log = logging.getLogger(__name__)

#: the template name of a stair written flight by flight as it was measured
AS_MEASURED = "AS_MEASURED"

#: plan area (m2) below which a measured landing is written as no slab at all
MIN_LANDING_AREA = 0.01

#: coverage factor of the measured uncertainty when a fitted value is compared with it
#: (the code checks' default k = 2, about 95 %)
COVERAGE = 2.0


# --------------------------------------------------------------------------- agreement
@dataclass(frozen=True)
class Disagreement:
    """One fitted value next to the measured one.

    quantity : ``risers``, ``riser_height``, ``going``, ``width``, ``direction`` (degrees),
        ``flight_start``, ``landing_elevation``, ``landing_depth``, ``landing_width``,
        ``bottom_elevation``, ``top_elevation``, ``flights``, or ``bound`` / ``unmeasured``
        (a fitted parameter on its bound, or one no observation determined).
    where : ``"flight 2"``, ``"landing 1"``, ``"stair"`` or the parameter's name.
    fitted, measured : the values (``measured`` None when nothing was measured).
    allowed : the largest difference that agrees: ``coverage`` x the measured
        uncertainty plus the template's tolerance (0 for ``bound`` and ``unmeasured``).
    unit : ``"m"``, ``"deg"`` or ``"1"``.
    """

    quantity: str
    where: str
    fitted: float
    measured: float | None
    allowed: float
    unit: str = "m"

    @property
    def difference(self) -> float:
        if self.measured is None:
            return math.inf
        return abs(float(self.fitted) - float(self.measured))

    @property
    def ratio(self) -> float:
        """Difference over what is allowed: at most 1 agrees."""
        if self.quantity in ("bound", "unmeasured"):
            return math.inf
        d = self.difference
        if d <= 1e-12:
            return 0.0
        return d / self.allowed if self.allowed > 0 else math.inf

    @property
    def agrees(self) -> bool:
        return self.ratio <= 1.0

    def text(self) -> str:
        def f(x):
            if x is None:
                return "not measured"
            return {"m": f"{1000 * x:.1f} mm", "deg": f"{x:.1f} deg"}.get(self.unit, f"{x:g}")

        if self.quantity == "bound":
            seen = "" if self.measured is None else f" (measured {f(self.measured)})"
            return f"{self.where} ends on its bound {f(self.fitted)}{seen}"
        if self.quantity == "unmeasured":
            return f"{self.where} was not measured: the template's {f(self.fitted)} would be written"
        if self.quantity == "flight_start":
            return f"{self.where} starts {f(self.difference)} from the measured start (+- {f(self.allowed)} allowed)"
        if self.quantity == "direction":
            return f"{self.where} runs {f(self.difference)} off the measured direction (+- {f(self.allowed)} allowed)"
        return (f"{self.where} {self.quantity.replace('_', ' ')}: fitted {f(self.fitted)}, measured {f(self.measured)} "
                f"(+- {f(self.allowed)} allowed)")


@dataclass(frozen=True)
class FitAgreement:
    """Every fitted value of one stair against the measurement (see :class:`Disagreement`)."""

    rows: tuple[Disagreement, ...] = ()

    @property
    def agrees(self) -> bool:
        return all(r.agrees for r in self.rows)

    @property
    def failures(self) -> tuple[Disagreement, ...]:
        return tuple(sorted((r for r in self.rows if not r.agrees), key=lambda r: -r.ratio))

    @property
    def worst(self) -> Disagreement | None:
        """The row with the largest difference relative to what is allowed (None without rows)."""
        return max(self.rows, key=lambda r: r.ratio, default=None)


def _angle_deg(a, b) -> float:
    a, b = _unit(a), _unit(b)
    return abs(math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], float(a @ b))))


def _tolerances_of(model: StairModel, tolerances: Mapping[str, float] | None) -> dict[str, float]:
    if tolerances is not None:
        return {**DEFAULT_TOLERANCES, **dict(tolerances)}
    try:
        return dict(load_templates()[model.template].tolerances)
    except Exception:  # a user's design, AS_MEASURED: the named defaults
        return dict(DEFAULT_TOLERANCES)


def compare_with_measurement(model: StairModel, params: StairParameters | None = None, *,
                             tolerances: Mapping[str, float] | None = None,
                             coverage: float = COVERAGE) -> FitAgreement:
    """Every value ``model`` would write next to what ``params`` (default ``model.measured``) measured.

    Each row allows ``coverage`` x the measured standard uncertainty plus the
    tolerance of its quantity (``tolerances``, else the model's shipped
    template's, else :data:`~scan2ifc.design.templates.DEFAULT_TOLERANCES`).
    A model without a measurement gives no rows.
    """
    params = model.measured if params is None else params
    if params is None:
        return FitAgreement(())
    tol = _tolerances_of(model, tolerances)
    k = float(coverage)
    rows: list[Disagreement] = []

    def sig(m) -> float:
        u = float(getattr(m, "uncertainty", 0.0) or 0.0)
        return u if math.isfinite(u) else 0.0

    if len(model.flights) != len(params.flights):
        rows.append(Disagreement("flights", "stair", len(model.flights), len(params.flights), 0.0, "1"))
        return FitAgreement(tuple(rows))
    for i, (fm, f) in enumerate(zip(model.flights, params.flights)):
        w = f"flight {i + 1}"
        rows.append(Disagreement("risers", w, fm.risers, f.risers, tol["risers"], "1"))
        rows.append(Disagreement("riser_height", w, fm.riser_height, float(f.riser_height.value),
                                 k * sig(f.riser_height) + tol["riser_height"]))
        if fm.treads > 0 and f.treads > 0:
            rows.append(Disagreement("going", w, fm.going, float(f.going.value), k * sig(f.going) + tol["going"]))
        rows.append(Disagreement("width", w, fm.width, float(f.width.value), k * sig(f.width) + tol["width"]))
        rows.append(Disagreement("direction", w, _angle_deg(fm.direction, f.direction), 0.0,
                                 tol["direction_deg"], "deg"))
        # the start's own uncertainty: across the flight its centre line (half the width's, the two
        # side edges erring apart), along it the first riser's place (the going's)
        s_start = math.hypot(sig(f.width) / 2, sig(f.going))
        rows.append(Disagreement("flight_start", w, float(np.linalg.norm(np.subtract(fm.start, f.start))), 0.0,
                                 k * s_start + tol["flight_start"]))
    # a model landing and the measured one below the same flight's top
    by_below = {l.flight_below: l for l in params.landings if l.flight_below is not None}
    for j, lm in enumerate(model.landings):
        w = f"landing {j + 1}"
        ml = by_below.get(lm.flight_below)
        if ml is None and len(params.landings) == len(model.landings):
            ml = params.landings[j]
        if ml is not None:
            rows.append(Disagreement("landing_elevation", w, lm.elevation, float(ml.elevation.value),
                                     k * sig(ml.elevation) + tol["landing_elevation"]))
            if len(ml.outline) >= 3 and lm.flight_below is not None and 0 <= lm.flight_below < len(model.flights):
                d = _unit(model.flights[lm.flight_below].direction)
                for q, axis in (("landing_depth", d), ("landing_width", left_of(d))):
                    a = np.asarray(lm.outline, float) @ axis
                    b = np.asarray(ml.outline, float) @ axis
                    rows.append(Disagreement(q, w, float(a.max() - a.min()), float(b.max() - b.min()),
                                             tol["landing_depth"]))
        elif lm.flight_below is not None and 0 <= lm.flight_below < len(params.flights):
            # no landing measured: it stands where the measured flight below ends
            f = params.flights[lm.flight_below]
            top = float(f.start[2]) + f.rise
            rows.append(Disagreement("landing_elevation", w, lm.elevation, top,
                                     k * sig(f.riser_height) * math.sqrt(max(f.risers, 1)) + tol["landing_elevation"]))
    if params.top_elevation.value > params.bottom_elevation.value and len(model.storey_elevations) >= 2:
        rows.append(Disagreement("bottom_elevation", "stair", model.storey_elevations[0],
                                 float(params.bottom_elevation.value),
                                 k * sig(params.bottom_elevation) + tol["storey_elevation"]))
        rows.append(Disagreement("top_elevation", "stair", model.storey_elevations[-1],
                                 float(params.top_elevation.value),
                                 k * sig(params.top_elevation) + tol["storey_elevation"]))
    return FitAgreement(tuple(rows))


def _with_agreement(model: StairModel, agreement: FitAgreement, warnings: tuple[str, ...] = ()) -> StairModel:
    """The model with its worst disagreement among the residuals (and warnings, if any)."""
    res = dict(model.residuals)
    worst = agreement.worst
    finite = [r for r in agreement.rows if math.isfinite(r.ratio)]
    res["agreement_worst_ratio"] = max((r.ratio for r in finite), default=0.0)
    res["agreement_worst_difference"] = max((r.difference for r in finite if r.unit == "m"), default=0.0)
    if worst is not None and not math.isfinite(worst.ratio):
        res["agreement_worst_ratio"] = math.inf
    return dataclasses.replace(model, residuals=res, warnings=tuple(model.warnings) + tuple(warnings))


def _unit(d) -> np.ndarray:
    d = np.asarray(d, float)[:2]
    n = float(np.linalg.norm(d))
    if not n > 0:
        raise ParameterError(f"The 'direction' of a measured flight must be a non-zero plan vector. Got {tuple(d)!r} instead.")
    return d / n


def measured_turns(params: StairParameters) -> tuple[int, ...]:
    """Plan turn (degrees, multiple of 90, + left) between consecutive measured flights."""
    out = []
    fl = params.flights
    for a, b in zip(fl, fl[1:]):
        da, db = _unit(a.direction), _unit(b.direction)
        ang = math.degrees(math.atan2(da[0] * db[1] - da[1] * db[0], float(da @ db)))
        q = int(round(ang / 90.0)) * 90
        if abs(q) == 180:
            # opposite flights: the side the next one lies on tells left from right
            side = float((np.asarray(b.start[:2]) - np.asarray(a.start[:2])) @ left_of(da))
            q = 180 if side >= 0 else -180
        out.append(q)
    return tuple(out)


def _riser_points(f: Flight) -> np.ndarray:
    """(risers, 2) measured plan positions of every riser on the centre line."""
    d = _unit(f.direction)
    if len(f.goings) == max(f.risers - 1, 0) and f.goings:
        c = np.concatenate([[0.0], np.cumsum(f.goings)])
    else:
        c = np.arange(f.risers) * float(f.going.value)
    return np.asarray(f.start[:2], float) + c[:, None] * d


def candidate_templates(params: StairParameters, templates: Mapping[str, StairTemplate]) -> list[StairTemplate]:
    """Designs with the measured flight count and winder flags, exact turn matches first."""
    winders = tuple(bool(f.winder) for f in params.flights)
    turns = measured_turns(params)
    same = [t for t in templates.values() if t.n_flights == len(params.flights) and t.winders == winders]
    exact = [t for t in same if t.flight_turns == turns]
    # among exact matches prefer the measured stair type and turn
    exact.sort(key=lambda t: (t.stair_type != params.stair_type, t.turn != params.turn, t.name))
    rest = sorted((t for t in same if t not in exact), key=lambda t: t.name)
    return exact + rest


def fit_template(
    params: StairParameters,
    template: str | StairTemplate | None = None,
    *,
    templates: str = "",
    fixed: Mapping[str, float] | None = None,
    max_nfev: int = 200,
    fallback: bool = True,
    verify: bool = True,
    coverage: float = COVERAGE,
) -> StairModel:
    """The parametric stair design that best explains ``params``, if one agrees with it.

    Parameters
    ----------
    params : the measured stair (flight convention of :mod:`scan2ifc.types`).
    template : force a design: a shipped name (``"HALF_TURN_STAIR_LEFT"``), a
        ``.json`` design file, or a :class:`StairTemplate`. ``None`` picks the
        design whose layout matches the measurement (if none matches exactly,
        every design with the same flights is fitted, best first).
    templates : folder of designs to choose from ("" = the shipped ones).
    fixed : parameter values to hold instead of fitting (e.g. ``{"going": 0.3}``),
        also used for the non-fitted ones (nosing, waist, landing_thickness).
    max_nfev : most residual evaluations of the least-squares solver.
    fallback : when no design has the measured flights, or none agrees with the
        measurement, return the measurement itself as a model
        (:func:`model_from_measurement`, template ``"AS_MEASURED"``, with a warning)
        instead of raising: a surveyor still gets the stair in the IFC, built
        flight by flight as measured.
    verify : compare every fitted value with the measurement
        (:func:`compare_with_measurement`) and reject a design that contradicts it,
        ends a parameter on its bound or writes a guess for a parameter no
        observation determined. ``False`` returns the least-squares design as it is.
    coverage : coverage factor of the measured uncertainty in that comparison.

    Returns
    -------
    StairModel with ``residuals`` (metres unless named): ``riser_position_rms``,
    ``riser_position_max`` (plan distance of the measured risers from the
    fitted ones), ``riser_height_rms``, ``going_rms``, ``width_rms``,
    ``flight_start_max`` (3D), ``direction_max_deg``, ``landing_elevation_max``,
    ``landing_extent_max``, ``rise_misfit`` (measured storey height minus the
    risers' sum, zero by the equal-risers constraint), ``cost``, ``nfev``, and
    ``agreement_worst_ratio`` (the largest fitted-minus-measured difference over
    what is allowed: at most 1) and ``agreement_worst_difference`` (metres);
    ``warnings`` says what could not be fitted.
    """
    func = "fit_template"
    check_param(isinstance(params, StairParameters), "params", func, "a StairParameters", type(params).__name__)
    check_param(len(params.flights) > 0, "params", func, "a stair with at least one flight", params.name)
    check_param(max_nfev >= 1, "max_nfev", func, "an int in [1, inf)", max_nfev)
    check_param(isinstance(coverage, (int, float)) and coverage >= 0, "coverage", func, "a float in [0, inf)", coverage)
    fixed = dict(fixed or {})
    who = params.name or "stair"
    if template is not None:
        tpl = load_template(template)
        _check_compatible(tpl, params)
        cands, exact = [tpl], True
    else:
        pool = load_templates(templates or None)
        cands = candidate_templates(params, pool)
        if not cands:
            reason = (f"no template has {len(params.flights)} flights with winders "
                      f"{[bool(f.winder) for f in params.flights]}")
            if not fallback:
                raise ParameterError(
                    f"The 'params' parameter of fit_template must describe a stair some template has: no design has "
                    f"{len(params.flights)} flights with winders {[f.winder for f in params.flights]}. "
                    f"Got {params.name or 'a stair'} instead; pass template= with your own design file."
                )
            log.warning("%s: %s; writing the stair as measured", who, reason)
            return model_from_measurement(params, warning=f"{reason}: written as measured")
        turns = measured_turns(params)
        exact = cands[0].flight_turns == turns
        if exact:
            log.info("%s: template %s matches the measured layout", who, cands[0].name)
        else:
            log.warning("%s: no template has the measured turns %s; fitting %d candidates", who, turns, len(cands))
    if not verify:
        fits = [_fit(params, t, fixed, max_nfev)[0] for t in (cands[:1] if exact else cands)]
        return min(fits, key=lambda m: m.residuals["cost"])
    rejected: list[str] = []
    tried = _ordered_fits(params, cands, fixed, max_nfev, exact)
    for tpl, model, notes in tried:
        agreement = FitAgreement(compare_with_measurement(model, params, tolerances=tpl.tolerances,
                                                          coverage=coverage).rows + notes)
        if agreement.agrees:
            if rejected:
                log.warning("%s: template %s agrees with the measurement after %s were rejected",
                            who, tpl.name, ", ".join(r.split(":")[0] for r in rejected))
            notes = tuple(f"rejected {r}" for r in rejected[:3])
            if len(rejected) > 3:
                notes += (f"and {len(rejected) - 3} more designs rejected",)
            return _with_agreement(model, agreement, notes)
        bad = agreement.failures[0]
        rejected.append(f"{tpl.name}: {bad.text()}")
        log.info("%s: template %s rejected: %s", who, tpl.name, bad.text())
    reason = "no template agrees with the measurement (" + "; ".join(rejected) + ")"
    if not fallback:
        raise ParameterError(
            f"The 'params' parameter of fit_template must describe a stair a template agrees with: {reason}. "
            f"Got {who} instead; pass fallback=True to write it as measured."
        )
    log.warning("%s: %s; writing the stair as measured", who, reason)
    return model_from_measurement(params, warning=f"{reason}: written as measured")


def _ordered_fits(params, cands, fixed, max_nfev, exact):
    """(template, model, notes) of the candidates in the order they are tried.

    Exact layout matches come first, in :func:`candidate_templates`' order, each
    fitted only when the one before it was rejected; the others follow by cost.
    """
    exact_c = [t for t in cands if t.flight_turns == cands[0].flight_turns] if exact else []
    for t in exact_c:
        model, notes = _fit(params, t, fixed, max_nfev)
        yield t, model, notes
    rest = [t for t in cands if t not in exact_c]
    fits = [(t, *_fit(params, t, fixed, max_nfev)) for t in rest]
    yield from sorted(fits, key=lambda x: x[1].residuals["cost"])


def model_from_measurement(params: StairParameters, *, warning: str = "") -> StairModel:
    """A :class:`StairModel` made of the measured flights and landings as they are.

    No design constrains it: each flight keeps its own measured riser height,
    going, width, start and direction, each landing its measured outline and
    elevation. Used for layouts no template describes (say six short flights
    round an open well) and for stairs no template agrees with; ``template`` is
    ``"AS_MEASURED"`` and ``warning`` (why) goes to :attr:`StairModel.warnings`.
    """
    flights = tuple(
        FlightModel(risers=f.risers, treads=f.treads, riser_height=float(f.riser_height.value),
                    going=float(f.going.value), width=float(f.width.value), start=tuple(map(float, f.start)),
                    direction=tuple(map(float, _unit(f.direction))), winder=bool(f.winder))
        for f in params.flights
    )
    landings = tuple(
        LandingModel(elevation=float(l.elevation.value), outline=tuple((float(x), float(y)) for x, y in l.outline),
                     thickness=float(l.thickness) if l.thickness else 0.2, flight_below=l.flight_below,
                     flight_above=l.flight_above)
        # a landing the scan shows no deeper than its riser lines is no slab (a U without its landing)
        for l in params.landings if len(l.outline) >= 3 and _area(l.outline) >= MIN_LANDING_AREA
    )
    bottom, top = float(params.bottom_elevation.value), float(params.top_elevation.value)
    if not top > bottom:  # storey levels not measured: where the flights start and end
        bottom = float(params.flights[0].start[2])
        top = bottom + sum(f.rise for f in params.flights)
    model = StairModel(
        template=AS_MEASURED,
        stair_type=params.stair_type,
        turn=params.turn,
        flights=flights,
        landings=landings,
        storey_elevations=(bottom, top) if top > bottom else (bottom, bottom + 1e-3),
        handrail_height=None if params.handrail_height is None else float(params.handrail_height.value),
        residuals={},
        measured=params,
        name=params.name,
    )
    return _with_agreement(model, compare_with_measurement(model, params), (warning,) if warning else ())


def _area(outline) -> float:
    o = np.asarray(outline, float).reshape(-1, 2)
    return 0.5 * abs(float(o[:, 0] @ np.roll(o[:, 1], -1) - o[:, 1] @ np.roll(o[:, 0], -1)))


def _check_compatible(tpl: StairTemplate, params: StairParameters) -> None:
    winders = tuple(bool(f.winder) for f in params.flights)
    if tpl.n_flights != len(params.flights) or tpl.winders != winders:
        raise ParameterError(
            f"The 'template' parameter of fit_template must have the measured stair's flights "
            f"({len(params.flights)}, winders {list(winders)}). Got {tpl.name} with {tpl.n_flights} "
            f"flights, winders {list(tpl.winders)} instead."
        )


def _fit(params: StairParameters, tpl: StairTemplate, fixed: Mapping[str, float], max_nfev: int) -> StairModel:  # noqa: C901  (a long function from before the limit; see tests/test_code_shape.py)
    mf = params.flights
    values = tpl.defaults()
    unknown = sorted(set(fixed) - set(values))
    if unknown:
        raise ParameterError(
            f"The 'fixed' parameter of fit_template must name parameters of {tpl.name} "
            f"({sorted(values)}). Got {unknown} instead."
        )
    values.update({k: float(v) for k, v in fixed.items()})
    # counts come from the measurement
    k = 0
    for p in tpl.layout:
        if p.kind == "flight":
            values[f"risers_{k + 1}"] = float(mf[k].risers)
            k += 1
        elif p.kind == "winder":
            # a winder flight has k wedges and k - 1 risers (scan2ifc.design.templates)
            values[f"winder_steps_{k + 1}"] = float(mf[k].risers + 1)
            k += 1
    total = sum(f.risers for f in mf)
    # storey levels: the measured floors where there are any, else the flights themselves
    z0 = float(params.bottom_elevation.value)
    top = float(params.top_elevation.value)
    measured_rise = sum(f.rise for f in mf)
    if not top > z0:  # storey levels not measured
        z0 = float(mf[0].start[2])
        top = z0 + measured_rise
    h = (top - z0) / total

    # straight observations
    obs_pts = []  # (model flight index, riser index, measured (2,))
    for i, f in enumerate(mf):
        if f.winder:
            obs_pts.append((i, 0, np.asarray(f.start[:2], float)))
        else:
            for r, pnt in enumerate(_riser_points(f)):
                obs_pts.append((i, r, pnt))
    widths = np.array([float(f.width.value) for f in mf])
    landing_obs = []
    if len(params.landings) == tpl.n_landings:
        for j, l in enumerate(params.landings):
            if len(l.outline) >= 3:
                landing_obs.append((j, np.asarray(l.outline, float)))

    # initial values
    straight = [f for f in mf if not f.winder] or list(mf)
    goings = np.concatenate([np.asarray(f.goings, float) if f.goings else [float(f.going.value)] for f in straight])
    init = {"going": float(np.median(goings)), "width": float(np.median(widths))}
    j = 0
    k = 0
    for p in tpl.layout:
        if p.kind in ("flight", "winder"):
            k += 1
            continue
        j += 1
        a, b = mf[k - 1], mf[k]
        da = _unit(a.direction)
        gap = np.asarray(b.start[:2], float) - np.asarray(a.end[:2], float)
        ext = None
        if len(params.landings) == tpl.n_landings and len(params.landings[j - 1].outline) >= 3:
            o = np.asarray(params.landings[j - 1].outline, float) @ da
            ext = float(o.max() - o.min())
        if p.turn == 0:
            init[f"landing_length_{j}"] = float(gap @ da) if ext is None else ext
        elif abs(p.turn) == 90:
            init[f"landing_length_{j}"] = float(gap @ da) + init["width"] / 2 if ext is None else ext
        elif abs(p.turn) == 180:
            if ext is not None:
                init[f"landing_length_{j}"] = ext
            init[f"well_{j}"] = max(abs(float(gap @ left_of(da))) - init["width"], 0.0)

    free = [n for n, tp in tpl.parameters.items()
            if tp.fitted and n != "riser_height" and n not in fixed]
    for n in free:
        if n in init:
            tp = tpl.parameters[n]
            lo = -np.inf if tp.min is None else tp.min
            hi = np.inf if tp.max is None else tp.max
            values[n] = float(np.clip(init[n], lo, hi))
    d0 = _unit(mf[0].direction)
    x_init = [float(mf[0].start[0]), float(mf[0].start[1]), math.atan2(d0[1], d0[0])] + [values[n] for n in free]
    lo = [-np.inf, -np.inf, -np.inf] + [(-np.inf if tpl.parameters[n].min is None else tpl.parameters[n].min) for n in free]
    hi = [np.inf, np.inf, np.inf] + [(np.inf if tpl.parameters[n].max is None else tpl.parameters[n].max) for n in free]
    # keep the start strictly inside the bounds (least_squares requires it)
    x_init = [min(max(x, l + 1e-9 if np.isfinite(l) else x), u - 1e-9 if np.isfinite(u) else x)
              for x, l, u in zip(x_init, lo, hi)]
    # work relative to the first measured start: survey coordinates are large
    ref = np.array(x_init[:2])

    def model_of(x) -> StairModel:
        v = dict(values)
        v.update(dict(zip(free, x[3:])))
        v["riser_height"] = h
        return tpl.build(v, origin=(ref[0] + x[0], ref[1] + x[1], z0),
                         direction=(math.cos(x[2]), math.sin(x[2])), top_elevation=top, check=False)

    def residual(x) -> np.ndarray:
        m = model_of(x)
        out = []
        for i, r, pnt in obs_pts:
            fm = m.flights[i]
            d = np.asarray(fm.direction)
            q = np.asarray(fm.start[:2]) + d * r * fm.going
            out += list(q - pnt)
        out += list(m.flights[0].width - widths)
        for j, outline in landing_obs:
            lm = m.landings[j]
            fb = m.flights[lm.flight_below]
            d = np.asarray(fb.direction)
            for axis in (d, left_of(d)):
                a = np.asarray(lm.outline) @ axis
                b = outline @ axis
                out.append((a.max() - a.min()) - (b.max() - b.min()))
        return np.asarray(out)

    x0 = np.array(x_init, float)
    x0[:2] = 0.0
    lo_a, hi_a = np.array(lo, float), np.array(hi, float)
    sol = least_squares(residual, x0, bounds=(lo_a, hi_a), method="trf", max_nfev=max_nfev, x_scale="jac")
    model = model_of(sol.x)
    res = _residuals(params, model, obs_pts, widths, h, top - z0, top, z0)
    res["cost"] = float(sol.cost)
    res["nfev"] = float(sol.nfev)
    notes = _bound_and_guess_notes(tpl, free, sol, init, values, model, params)
    return StairModel(
        template=model.template,
        stair_type=model.stair_type,
        turn=model.turn,
        flights=model.flights,
        landings=model.landings,
        storey_elevations=model.storey_elevations,
        handrail_height=None if params.handrail_height is None else float(params.handrail_height.value),
        residuals=res,
        measured=params,
        name=params.name,
    ), notes


def _ineffective(tpl: StairTemplate, name: str, value: float, width: float) -> bool:
    """A quarter landing's length below the width changes nothing (the landing is ``max(length, width)`` deep)."""
    if not name.startswith("landing_length_"):
        return False
    j = int(name.rsplit("_", 1)[1])
    turns = [p.turn for p in tpl.layout if p.kind == "landing"]
    return 0 < j <= len(turns) and abs(turns[j - 1]) == 90 and value <= width + 1e-9


def _bound_and_guess_notes(tpl, free, sol, init, values, model, params) -> tuple[Disagreement, ...]:
    """Failed-fit rows: a fitted parameter on its bound, or one no observation determined.

    A bound of 0 is a physical limit (a stair without a well has well 0), not a
    design's: a value there is an answer. The template's default kept for a
    parameter whose column of the Jacobian is zero was never measured.
    """
    notes = []
    width = model.flights[0].width
    jac = np.asarray(sol.jac, float) if getattr(sol, "jac", None) is not None else None
    scale = float(np.abs(jac).max()) if jac is not None and jac.size else 0.0
    for i, n in enumerate(free):
        v = float(sol.x[3 + i])
        if _ineffective(tpl, n, v, width):
            continue
        tp = tpl.parameters[n]
        lo, hi = tp.min, tp.max
        span = (hi - lo) if lo is not None and hi is not None else 1.0
        eps = max(1e-6, 1e-3 * span)
        meas = init.get(n)
        if (lo is not None and lo != 0.0 and v - lo <= eps) or (hi is not None and hi - v <= eps):
            notes.append(Disagreement("bound", n, v, meas, 0.0))
            continue
        if jac is not None and scale > 0 and float(np.abs(jac[:, 3 + i]).max()) <= 1e-9 * scale and n not in init:
            notes.append(Disagreement("unmeasured", n, v, None, 0.0))
    return tuple(notes)


def _rms(a) -> float:
    a = np.asarray(a, float)
    return float(np.sqrt(np.mean(a ** 2))) if a.size else 0.0


def _residuals(params, model, obs_pts, widths, h, storey_height, top, z0) -> dict[str, float]:
    mf = params.flights
    dist = []
    for i, r, pnt in obs_pts:
        fm = model.flights[i]
        q = np.asarray(fm.start[:2]) + np.asarray(fm.direction) * r * fm.going
        dist.append(float(np.linalg.norm(q - pnt)))
    rh = np.concatenate([np.asarray(f.riser_heights, float) - h for f in mf if f.riser_heights] or [np.zeros(0)])
    go = np.concatenate([np.asarray(f.goings, float) - fm.going
                         for f, fm in zip(mf, model.flights) if f.goings and not f.winder] or [np.zeros(0)])
    starts = [float(np.linalg.norm(np.asarray(f.start) - np.asarray(fm.start))) for f, fm in zip(mf, model.flights)]
    dirs = []
    for f, fm in zip(mf, model.flights):
        a, b = _unit(f.direction), np.asarray(fm.direction)
        dirs.append(abs(math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], float(a @ b)))))
    lev = []
    ext = []
    if len(params.landings) == len(model.landings):
        for l, lm in zip(params.landings, model.landings):
            lev.append(abs(float(l.elevation.value) - lm.elevation))
            if len(l.outline) >= 3:
                d = np.asarray(model.flights[lm.flight_below].direction)
                for axis in (d, left_of(d)):
                    a = np.asarray(lm.outline) @ axis
                    b = np.asarray(l.outline, float) @ axis
                    ext.append(abs((a.max() - a.min()) - (b.max() - b.min())))
    return {
        "riser_position_rms": _rms(dist),
        "riser_position_max": float(max(dist)) if dist else 0.0,
        "riser_height_rms": _rms(rh),
        "going_rms": _rms(go),
        "width_rms": _rms(widths - model.flights[0].width),
        "flight_start_max": float(max(starts)),
        "direction_max_deg": float(max(dirs)),
        "landing_elevation_max": float(max(lev)) if lev else 0.0,
        "landing_extent_max": float(max(ext)) if ext else 0.0,
        "rise_misfit": float(storey_height - sum(f.risers for f in model.flights) * h),
    }


__all__ = ["fit_template", "candidate_templates", "measured_turns", "compare_with_measurement", "model_from_measurement",
           "FitAgreement", "Disagreement", "AS_MEASURED"]
