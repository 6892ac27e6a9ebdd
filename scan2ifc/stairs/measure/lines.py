"""Small numeric helpers of the measurement: unit vectors, the axis of least
spread of point groups, a robust line, a linear fill."""

from __future__ import annotations

import numpy as np
from scipy.special import erfc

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


#: the edge is read off the point with this many beyond it: at least one, as the second from the end...
EDGE_RANK = 1.0
#: ...and where the surface's noise carries it this many noise widths inside the edge
EDGE_DEPTH = 1.0
#: a second search starts past this share of the points (a sparse fringe: the rim, or strays)
START_SHARE = 0.005
#: a gap this wide (metres, and this many noise widths) among the outermost points: the points beyond are strays
VOID, VOID_NOISE = 0.02, 5.0
#: a witness of the edge has this many points; it agrees within this many noise widths (at least WITNESS_MIN, metres)
WITNESS_POINTS, WITNESS_AGREE, WITNESS_MIN = 100, 2.0, 0.005
#: the density of a rim is counted over this span (metres), inside its noisy tail...
RIM_SPAN = 0.02
#: ...which reaches this many noise widths into the surface
RIM_TAIL = 2.0
#: the density and the edge are found again from the edge found, this many times
EDGE_PASSES = 3
#: relative uncertainty of the noise width a rim is corrected by
NOISE_REL = 0.25


def _tail(y):
    """E[(Z - y)+] of a standard normal Z: the points beyond ``e + y noise`` of a
    surface of unit density ending at ``e``, per noise width."""
    y = np.asarray(y, float)
    return np.exp(-0.5 * y * y) / np.sqrt(2 * np.pi) - 0.5 * y * erfc(y / np.sqrt(2.0))


def _tail_inverse(target: float) -> float:
    """The ``y`` at which :func:`_tail` is ``target`` (it falls monotonically)."""
    lo, hi = -10.0 * target - 10.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _tail(mid) > target else (lo, mid)
    return 0.5 * (lo + hi)


def noisy_edge(u: np.ndarray, noise: float, witness: np.ndarray | None = None,
               noise_sigma: float = 0.0) -> tuple[float, float]:
    """The outer edge (towards larger ``u``) of a surface's points ``u`` across
    it, seen with a normal ``noise`` (metres), and the edge's standard uncertainty.

    With a density ``rho`` at the rim, ``R`` points lie beyond ``e + y noise``
    where ``rho noise E[(Z - y)+] = R``: so the point with ``R`` beyond it, less
    ``y noise``, is the edge. ``R`` is taken where that point lies about one
    noise width inside the edge: the outermost points are the noise's tails
    (thousands of pooled points with centimetres of noise, a mobile scanner's
    or the registration between stations, put them centimetres beyond the
    edge). On a sparse rim without noise it is the second point from the end.

    The rim's density is counted just inside the edge found, starting from the
    second point from the end. A sparse fringe beyond the bulk of the points
    is either the rim itself, thinly seen (walls, balusters and the tread
    above shade it), or strays and mixed pixels over a gap to a wall. The
    edge found from a start past ``START_SHARE`` of the points tells the bulk's;
    where ``witness`` (the points across of a surface that ends at the same
    edge, seen well: the riser faces) ends there too, the fringe is strays.
    Else the outer edge stands and the uncertainty spans both. ``noise_sigma``:
    the uncertainty of ``noise`` (at least ``NOISE_REL`` of it)."""
    asc = np.sort(np.asarray(u, float))
    n_pts = len(asc)
    if n_pts < 3:
        return (float(asc[-1]) if n_pts else float("nan")), float("nan")
    noise = max(float(noise), 1e-5)
    noise_sigma = max(NOISE_REL * noise, float(noise_sigma))
    # a few points beyond a void are strays, not the surface's rim
    k = int(max(3, START_SHARE * n_pts))
    void = np.flatnonzero(np.diff(asc[-k:]) > max(VOID, VOID_NOISE * noise))
    if len(void):
        asc = asc[: n_pts - k + void[0] + 1]
        n_pts = len(asc)
    e, sigma = _settle(asc, noise, EDGE_RANK, noise_sigma)
    e_in, sigma_in = _settle(asc, noise, max(EDGE_RANK, START_SHARE * n_pts), noise_sigma)
    if witness is not None and len(witness) >= WITNESS_POINTS and e_in < e - WITNESS_AGREE * noise:
        e_w, _ = _settle(np.sort(np.asarray(witness, float)), noise, EDGE_RANK, noise_sigma)
        if abs(e_w - e_in) <= max(WITNESS_AGREE * noise, WITNESS_MIN):
            return e_in, float(np.hypot(sigma_in, e_w - e_in))
    return e, float(np.hypot(sigma, e - e_in))


def _beyond(asc: np.ndarray, rank: float) -> float:
    """The value with ``rank`` of the (ascending) values beyond it, interpolated."""
    return float(np.interp(len(asc) - 1 - rank, np.arange(len(asc)), asc))


def _settle(asc: np.ndarray, noise: float, start_rank: float, noise_sigma: float) -> tuple[float, float]:
    """:func:`noisy_edge` from the point with ``start_rank`` points beyond it: the edge and its uncertainty."""
    n_pts = len(asc)
    e, sigma = _beyond(asc, start_rank), float("nan")
    for _ in range(EDGE_PASSES):
        k = e - RIM_TAIL * noise
        rho = (np.searchsorted(asc, k) - np.searchsorted(asc, k - RIM_SPAN)) / RIM_SPAN
        if rho <= 0:
            break
        m = rho * noise
        rank = min(max(EDGE_RANK, m * float(_tail(-EDGE_DEPTH))), n_pts - 1.0)
        y = _tail_inverse(rank / m)
        # (never past the second point from the end: a rim so sparse that its
        # spacing would carry the edge further is too thinly seen to say)
        e = min(_beyond(asc, rank) - y * noise, _beyond(asc, EDGE_RANK))
        density_there = rho * 0.5 * float(erfc(y / np.sqrt(2.0)))
        sigma = float(np.hypot(np.sqrt(rank) / max(density_there, 1e-9), abs(y) * noise_sigma))
    return e, sigma
