"""Small numeric helpers of the measurement: unit vectors, the axis of least
spread of point groups, a robust line, a linear fill."""

from __future__ import annotations

import numpy as np

from ...errors import ExtractionError

#: treads are wider than deep: their pooled spread must be this much longer across than along
TREAD_AXIS_RATIO = 2.5


def unit(v) -> np.ndarray:
    """``v`` scaled to length 1 (raises when it is zero)."""
    v = np.asarray(v, float)
    nv = np.linalg.norm(v)
    if nv == 0:
        raise ExtractionError("cannot tell the run direction")
    return v / nv


def pooled_minor_axis(groups, min_ratio: float = TREAD_AXIS_RATIO) -> np.ndarray | None:
    """The plan direction of least spread of point groups, each about its own centre.

    For treads that is the run direction (treads are wider than deep); for riser
    faces it is their normal. ``None`` when the spread is too round to tell.
    """
    groups = [g for g in groups if len(g) >= 3]
    if not groups:
        return None
    cov = np.zeros((2, 2))
    for g in groups:
        c = g - g.mean(axis=0)
        cov += c.T @ c
    w, v = np.linalg.eigh(cov)
    if w[0] <= 0 or w[1] / max(w[0], 1e-18) < min_ratio:
        return None
    return v[:, 0]


def theil_sen(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Robust line ``(slope, intercept)``: the median of the pairwise slopes."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    i, j = np.triu_indices(len(x), 1)
    ok = x[j] != x[i]
    slope = float(np.median((y[j] - y[i])[ok] / (x[j] - x[i])[ok]))
    return np.array([slope, float(np.median(y - slope * x))])


def fill_linear(values: np.ndarray) -> np.ndarray:
    """Fill NaNs by linear inter/extrapolation over the index."""
    v = np.array(values, float)
    ok = np.isfinite(v)
    if ok.all() or not ok.any():
        return v
    idx = np.arange(len(v))
    if ok.sum() == 1:
        return np.where(ok, v, v[ok][0])
    coef = np.polyfit(idx[ok], v[ok], 1)
    filled = np.interp(idx, idx[ok], v[ok])
    out = idx < idx[ok].min()
    out |= idx > idx[ok].max()
    filled[out] = np.polyval(coef, idx[out])
    return np.where(ok, v, filled)


def frame(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The run ``d`` and the plan direction ``n`` to its left: (d, n) is right-handed."""
    return d, np.array([-d[1], d[0]])


#: the quantile of an edge is that of the second point from the end, within these bounds
EDGE_Q_MIN, EDGE_Q_MAX = 0.0002, 0.02


def edge_quantile(count) -> float:
    """The quantile of a rim edge among ``count`` points: the second point from
    either end (the rims are so thinly covered that any quantile which assumes
    even cover would cut them off), within [EDGE_Q_MIN, EDGE_Q_MAX]."""
    return float(np.clip(2.0 / count, EDGE_Q_MIN, EDGE_Q_MAX))
