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
"""

from __future__ import annotations

import logging
import math
from typing import Mapping

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError, check_param
from ..types import Flight, StairModel, StairParameters
from .templates import StairTemplate, left_of, load_template, load_templates

log = logging.getLogger(__name__)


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
) -> StairModel:
    """The parametric stair design that best explains ``params``.

    Parameters
    ----------
    params : the measured stair (flight convention of :mod:`scan2ifc.types`).
    template : force a design: a shipped name (``"HALF_TURN_STAIR_LEFT"``), a
        ``.json`` design file, or a :class:`StairTemplate`. ``None`` picks the
        design whose layout matches the measurement (if none matches exactly,
        every design with the same flights is fitted and the best one kept).
    templates : folder of designs to choose from ("" = the shipped ones).
    fixed : parameter values to hold instead of fitting (e.g. ``{"going": 0.3}``),
        also used for the non-fitted ones (nosing, waist, landing_thickness).
    max_nfev : most residual evaluations of the least-squares solver.
    fallback : when no design has the measured flights (and none is forced),
        return the measurement itself as a model (:func:`model_from_measurement`,
        template ``"MEASURED"``) instead of raising: a surveyor still gets the
        stair in the IFC, built flight by flight as measured.

    Returns
    -------
    StairModel with ``residuals`` (metres unless named): ``riser_position_rms``,
    ``riser_position_max`` (plan distance of the measured risers from the
    fitted ones), ``riser_height_rms``, ``going_rms``, ``width_rms``,
    ``flight_start_max`` (3D), ``direction_max_deg``, ``landing_elevation_max``,
    ``landing_extent_max``, ``rise_misfit`` (measured storey height minus the
    risers' sum, zero by the equal-risers constraint), ``cost``, ``nfev``.
    """
    func = "fit_template"
    check_param(isinstance(params, StairParameters), "params", func, "a StairParameters", type(params).__name__)
    check_param(len(params.flights) > 0, "params", func, "a stair with at least one flight", params.name)
    check_param(max_nfev >= 1, "max_nfev", func, "an int in [1, inf)", max_nfev)
    fixed = dict(fixed or {})
    if template is not None:
        tpl = load_template(template)
        _check_compatible(tpl, params)
        return _fit(params, tpl, fixed, max_nfev)
    pool = load_templates(templates or None)
    cands = candidate_templates(params, pool)
    if not cands and fallback:
        log.warning("%s: no template has %d flights with winders %s; writing the stair as measured",
                    params.name or "stair", len(params.flights), [f.winder for f in params.flights])
        return model_from_measurement(params)
    if not cands:
        raise ParameterError(
            f"The 'params' parameter of fit_template must describe a stair some template has: no design has "
            f"{len(params.flights)} flights with winders {[f.winder for f in params.flights]}. "
            f"Got {params.name or 'a stair'} instead; pass template= with your own design file."
        )
    turns = measured_turns(params)
    if cands[0].flight_turns == turns:
        log.info("%s: template %s matches the measured layout", params.name or "stair", cands[0].name)
        return _fit(params, cands[0], fixed, max_nfev)
    log.warning("%s: no template has the measured turns %s; fitting %d candidates",
                params.name or "stair", turns, len(cands))
    fits = [_fit(params, t, fixed, max_nfev) for t in cands]
    return min(fits, key=lambda m: m.residuals["cost"])


def model_from_measurement(params: StairParameters) -> StairModel:
    """A :class:`StairModel` made of the measured flights and landings as they are.

    No design constrains it: each flight keeps its own measured riser height,
    going, width, start and direction, each landing its measured outline and
    elevation. Used for layouts no template describes (say six short flights
    round an open well); ``template`` is ``"MEASURED"``.
    """
    from ..types import FlightModel, LandingModel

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
        for l in params.landings if len(l.outline) >= 3
    )
    levels = sorted({round(float(params.bottom_elevation.value), 6), round(float(params.top_elevation.value), 6)})
    return StairModel(
        template="MEASURED",
        stair_type=params.stair_type,
        turn=params.turn,
        flights=flights,
        landings=landings,
        storey_elevations=tuple(levels),
        handrail_height=None if params.handrail_height is None else float(params.handrail_height.value),
        residuals={},
        measured=params,
        name=params.name,
    )


def _check_compatible(tpl: StairTemplate, params: StairParameters) -> None:
    winders = tuple(bool(f.winder) for f in params.flights)
    if tpl.n_flights != len(params.flights) or tpl.winders != winders:
        raise ParameterError(
            f"The 'template' parameter of fit_template must have the measured stair's flights "
            f"({len(params.flights)}, winders {list(winders)}). Got {tpl.name} with {tpl.n_flights} "
            f"flights, winders {list(tpl.winders)} instead."
        )


def _fit(params: StairParameters, tpl: StairTemplate, fixed: Mapping[str, float], max_nfev: int) -> StairModel:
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
            # a winder flight has k wedges and k - 1 risers (scan2ifc.stairs.templates)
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
    )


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


__all__ = ["fit_template", "candidate_templates", "measured_turns"]
