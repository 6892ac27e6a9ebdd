"""What a least-squares fit of a design leaves: residuals against the measurement, and failed-fit notes.

The residuals (metres unless the name says otherwise) go to
:attr:`~scan2ifc.types.StairModel.residuals`; the notes are the rows of a fit that
cannot stand (a fitted parameter on its bound, or one no observation determined).
"""

from __future__ import annotations

import math

import numpy as np

from ..types import Flight
from .agreement import Disagreement, _unit
from .templates import StairTemplate, left_of


def _riser_points(f: Flight) -> np.ndarray:
    """(risers, 2) measured plan positions of every riser on the centre line."""
    d = _unit(f.direction)
    if len(f.goings) == max(f.risers - 1, 0) and f.goings:
        c = np.concatenate([[0.0], np.cumsum(f.goings)])
    else:
        c = np.arange(f.risers) * float(f.going.value)
    return np.asarray(f.start[:2], float) + c[:, None] * d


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
        "nosing_max": max((abs(fm.nosing - float(f.nosing.value)) for f, fm in zip(mf, model.flights)
                           if f.nosing is not None and not fm.winder), default=0.0),
    }
