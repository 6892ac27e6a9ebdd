"""A fitted stair design against the measurement it was fitted to.

:func:`compare_with_measurement` sets every value a design would write (risers and
riser height, going, width, direction and start of each flight, level and extents
of each landing, the storey levels) next to the measured one; a row agrees when
the difference is within ``coverage`` x the measured uncertainty plus the
template's tolerance (:data:`~scan2ifc.design.templates.DEFAULT_TOLERANCES`).
:func:`scan2ifc.design.fit.fit_template` rejects a design with a row that does not.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..types import StairModel, StairParameters
from .templates import DEFAULT_TOLERANCES, left_of, load_templates

#: coverage factor of the measured uncertainty when a fitted value is compared with it
#: (the code checks' default k = 2, about 95 %)
COVERAGE = 2.0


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


__all__ = ["COVERAGE", "Disagreement", "FitAgreement", "compare_with_measurement"]
