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

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError, check_param
from ..types import StairModel, StairParameters
from .agreement import COVERAGE, Disagreement, FitAgreement, _unit, _with_agreement, compare_with_measurement
from .measured import AS_MEASURED, model_from_measurement
from .residuals import _bound_and_guess_notes, _residuals, _riser_points
from .templates import StairTemplate, left_of, load_template, load_templates

log = logging.getLogger(__name__)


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
        also used for the non-fitted ones (nosing, waist, landing_thickness). The nosing is
        otherwise the measured one (:func:`measured_nosing`, within the template's bounds),
        else the template's default.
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
    _check_fit_arguments(params, max_nfev, coverage)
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
            return _no_design_has_the_flights(params, fallback, who)
        exact = _matches_the_layout(params, cands, who)
    if not verify:
        fits = [_fit(params, t, fixed, max_nfev)[0] for t in (cands[:1] if exact else cands)]
        return min(fits, key=lambda m: m.residuals["cost"])
    return _first_agreeing_fit(params, cands, fixed, max_nfev, exact, coverage=coverage, fallback=fallback, who=who)


def _check_fit_arguments(params, max_nfev: int, coverage: float) -> None:
    func = "fit_template"
    check_param(isinstance(params, StairParameters), "params", func, "a StairParameters", type(params).__name__)
    check_param(len(params.flights) > 0, "params", func, "a stair with at least one flight", params.name)
    check_param(max_nfev >= 1, "max_nfev", func, "an int in [1, inf)", max_nfev)
    check_param(isinstance(coverage, (int, float)) and coverage >= 0, "coverage", func, "a float in [0, inf)", coverage)


def _no_design_has_the_flights(params: StairParameters, fallback: bool, who: str) -> StairModel:
    """The stair as measured (or the error) when no design has the measured flights and winders."""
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


def _matches_the_layout(params: StairParameters, cands: list[StairTemplate], who: str) -> bool:
    """Whether the best candidate has the measured turns (logged either way)."""
    turns = measured_turns(params)
    exact = cands[0].flight_turns == turns
    if exact:
        log.info("%s: template %s matches the measured layout", who, cands[0].name)
    else:
        log.warning("%s: no template has the measured turns %s; fitting %d candidates", who, turns, len(cands))
    return exact


def _first_agreeing_fit(params: StairParameters, cands: list[StairTemplate], fixed: Mapping[str, float],
                        max_nfev: int, exact: bool, *, coverage: float, fallback: bool, who: str) -> StairModel:
    """The first fitted design that agrees with the measurement, else the stair as measured (or the error)."""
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


def _check_compatible(tpl: StairTemplate, params: StairParameters) -> None:
    winders = tuple(bool(f.winder) for f in params.flights)
    if tpl.n_flights != len(params.flights) or tpl.winders != winders:
        raise ParameterError(
            f"The 'template' parameter of fit_template must have the measured stair's flights "
            f"({len(params.flights)}, winders {list(winders)}). Got {tpl.name} with {tpl.n_flights} "
            f"flights, winders {list(tpl.winders)} instead."
        )


@dataclass(frozen=True)
class _StoreyLevels:
    """The floor the stair starts from, the one it reaches, and the equal riser height between."""

    bottom: float
    top: float
    riser_height: float


@dataclass(frozen=True)
class _Observations:
    """What the fit answers to: riser positions ``(flight, riser, plan point)``, widths, landing outlines."""

    risers: tuple[tuple[int, int, np.ndarray], ...]
    widths: np.ndarray
    landings: tuple[tuple[int, np.ndarray], ...]


@dataclass(frozen=True)
class _Problem:
    """The design with its free parameters as the solver's vector: plan offset, heading, then ``free``.

    Plan positions are relative to ``ref`` (the first measured start): survey coordinates are large.
    """

    tpl: StairTemplate
    values: Mapping[str, float]
    free: tuple[str, ...]
    levels: _StoreyLevels
    ref: np.ndarray

    def model_of(self, x) -> StairModel:
        v = dict(self.values)
        v.update(dict(zip(self.free, x[3:])))
        v["riser_height"] = self.levels.riser_height
        return self.tpl.build(v, origin=(self.ref[0] + x[0], self.ref[1] + x[1], self.levels.bottom),
                              direction=(math.cos(x[2]), math.sin(x[2])), top_elevation=self.levels.top, check=False)

    def residual(self, x, obs: _Observations) -> np.ndarray:
        m = self.model_of(x)
        out = []
        for i, r, pnt in obs.risers:
            fm = m.flights[i]
            d = np.asarray(fm.direction)
            q = np.asarray(fm.start[:2]) + d * r * fm.going
            out += list(q - pnt)
        out += list(m.flights[0].width - obs.widths)
        for j, outline in obs.landings:
            lm = m.landings[j]
            fb = m.flights[lm.flight_below]
            d = np.asarray(fb.direction)
            for axis in (d, left_of(d)):
                a = np.asarray(lm.outline) @ axis
                b = outline @ axis
                out.append((a.max() - a.min()) - (b.max() - b.min()))
        return np.asarray(out)


def _design_values(params: StairParameters, tpl: StairTemplate, fixed: Mapping[str, float]) -> dict[str, float]:
    """The template's defaults, ``fixed`` over them, and the riser counts from the measurement."""
    mf = params.flights
    values = tpl.defaults()
    unknown = sorted(set(fixed) - set(values))
    if unknown:
        raise ParameterError(
            f"The 'fixed' parameter of fit_template must name parameters of {tpl.name} "
            f"({sorted(values)}). Got {unknown} instead."
        )
    nosing = measured_nosing(params)
    if nosing is not None and "nosing" in tpl.parameters:
        values["nosing"] = _within(nosing, tpl.parameters["nosing"])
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
    return values


def measured_nosing(params: StairParameters) -> float | None:
    """The stair's nosing as measured (metres): the straight flights' nosings, each weighted by
    the risers it rests on; None when no flight's was measured."""
    seen = [f.nosing for f in params.flights if not f.winder and f.nosing is not None and f.nosing.support > 0]
    if not seen:
        return None
    return float(np.average([m.value for m in seen], weights=[m.support for m in seen]))


def _nosing_warning(params: StairParameters, nosing: float) -> tuple[str, ...]:
    """A warning where the design's nosing is not the measured one (on the design's bound, or fixed).

    The nosing is taken from the measurement, not fitted: a design is never rejected for it,
    since every design has the same nosing parameter and bound."""
    measured = measured_nosing(params)
    if measured is None or abs(measured - nosing) <= 1e-9:
        return ()
    return (f"nosing measured {1000 * measured:.1f} mm, the design's {1000 * nosing:.1f} mm written",)


def _within(value: float, tp) -> float:
    lo = -np.inf if tp.min is None else tp.min
    hi = np.inf if tp.max is None else tp.max
    return float(np.clip(value, lo, hi))


def _storey_levels(params: StairParameters) -> _StoreyLevels:
    """The measured floors where there are any, else the flights themselves."""
    mf = params.flights
    total = sum(f.risers for f in mf)
    z0 = float(params.bottom_elevation.value)
    top = float(params.top_elevation.value)
    measured_rise = sum(f.rise for f in mf)
    if not top > z0:  # storey levels not measured
        z0 = float(mf[0].start[2])
        top = z0 + measured_rise
    return _StoreyLevels(bottom=z0, top=top, riser_height=(top - z0) / total)


def _observations(params: StairParameters, tpl: StairTemplate) -> _Observations:
    obs_pts = []  # (model flight index, riser index, measured (2,))
    for i, f in enumerate(params.flights):
        if f.winder:
            obs_pts.append((i, 0, np.asarray(f.start[:2], float)))
        else:
            for r, pnt in enumerate(_riser_points(f)):
                obs_pts.append((i, r, pnt))
    widths = np.array([float(f.width.value) for f in params.flights])
    landing_obs = []
    if len(params.landings) == tpl.n_landings:
        for j, l in enumerate(params.landings):
            if len(l.outline) >= 3:
                landing_obs.append((j, np.asarray(l.outline, float)))
    return _Observations(risers=tuple(obs_pts), widths=widths, landings=tuple(landing_obs))


def _initial_values(params: StairParameters, tpl: StairTemplate, widths: np.ndarray) -> dict[str, float]:
    """Starting values measured directly: the median going and width, landing lengths and wells from the gaps."""
    mf = params.flights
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
    return init


def _solver_start(params: StairParameters, tpl: StairTemplate, free: list[str],
                  values: Mapping[str, float]) -> tuple[list[float], list[float], list[float]]:
    """The solver's start vector (absolute plan position, heading, free values) and its bounds."""
    mf = params.flights
    d0 = _unit(mf[0].direction)
    x_init = [float(mf[0].start[0]), float(mf[0].start[1]), math.atan2(d0[1], d0[0])] + [values[n] for n in free]
    lo = [-np.inf, -np.inf, -np.inf] + [(-np.inf if tpl.parameters[n].min is None else tpl.parameters[n].min) for n in free]
    hi = [np.inf, np.inf, np.inf] + [(np.inf if tpl.parameters[n].max is None else tpl.parameters[n].max) for n in free]
    # keep the start strictly inside the bounds (least_squares requires it)
    x_init = [min(max(x, l + 1e-9 if np.isfinite(l) else x), u - 1e-9 if np.isfinite(u) else x)
              for x, l, u in zip(x_init, lo, hi)]
    return x_init, lo, hi


def _fit(params: StairParameters, tpl: StairTemplate, fixed: Mapping[str, float], max_nfev: int) -> StairModel:
    values = _design_values(params, tpl, fixed)
    levels = _storey_levels(params)
    obs = _observations(params, tpl)
    init = _initial_values(params, tpl, obs.widths)
    free = [n for n, tp in tpl.parameters.items()
            if tp.fitted and n != "riser_height" and n not in fixed]
    for n in free:
        if n in init:
            tp = tpl.parameters[n]
            lo = -np.inf if tp.min is None else tp.min
            hi = np.inf if tp.max is None else tp.max
            values[n] = float(np.clip(init[n], lo, hi))
    x_init, lo, hi = _solver_start(params, tpl, free, values)
    problem = _Problem(tpl=tpl, values=values, free=tuple(free), levels=levels, ref=np.array(x_init[:2]))
    x0 = np.array(x_init, float)
    x0[:2] = 0.0
    lo_a, hi_a = np.array(lo, float), np.array(hi, float)
    sol = least_squares(problem.residual, x0, bounds=(lo_a, hi_a), method="trf", max_nfev=max_nfev, x_scale="jac",
                        args=(obs,))
    model = problem.model_of(sol.x)
    z0, top, h = levels.bottom, levels.top, levels.riser_height
    res = _residuals(params, model, list(obs.risers), obs.widths, h, top - z0, top, z0)
    res["cost"] = float(sol.cost)
    res["nfev"] = float(sol.nfev)
    notes = _bound_and_guess_notes(tpl, free, sol, init, values, model, params)
    return StairModel(
        warnings=_nosing_warning(params, values["nosing"]),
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


__all__ = ["fit_template", "candidate_templates", "measured_turns", "compare_with_measurement", "model_from_measurement",
           "FitAgreement", "Disagreement", "AS_MEASURED"]
