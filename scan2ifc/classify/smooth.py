"""Label smoothing: average class probabilities over a radius neighbourhood."""

from __future__ import annotations

import numba as nb
import numpy as np

from .._jit import parallel_range
from ..features import _kernels as K


@nb.njit(cache=True)
def _row_ranges(key, ukeys, nx, nxy):
    """The 9 runs of cells (3 cells along x each) around cell ``key``: their
    first and last+1 cell indices into ``ukeys``."""
    lo_cell = np.empty(9, np.int64)
    hi_cell = np.empty(9, np.int64)
    t = 0
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            k0 = key + dy * nx + dz * nxy - 1
            lo_cell[t] = K.lower_bound(ukeys, 0, len(ukeys), k0)
            hi_cell[t] = K.upper_bound(ukeys, lo_cell[t], len(ukeys), k0 + 2)
            t += 1
    return lo_cell, hi_cell


def _mean_kernel(P, V, ukeys, starts, nx, nxy, radius, out):
    parallel_range(_mean_range, len(ukeys), P=P, V=V, ukeys=ukeys, starts=starts, nx=nx, nxy=nxy, radius=radius, out=out)


@nb.njit(cache=True, nogil=True)
def _mean_range(g_lo, g_hi, P, V, ukeys, starts, nx, nxy, radius, out):
    """The smoothed probabilities of the points of cells ``g_lo:g_hi``."""
    r2 = radius * radius
    c = V.shape[1]
    for g in range(g_lo, g_hi):
        lo_cell, hi_cell = _row_ranges(ukeys[g], ukeys, nx, nxy)
        acc = np.empty(c)
        for i in range(starts[g], starts[g + 1]):
            _mean_at(P, V, starts, lo_cell, hi_cell, i, r2, acc)
            for k in range(c):
                out[i, k] = acc[k]


@nb.njit(cache=True, inline="always")
def _mean_at(P, V, starts, lo_cell, hi_cell, i, r2, acc):
    c = V.shape[1]
    acc[:] = 0.0
    cnt = 0
    for t in range(9):
        for j in range(starts[lo_cell[t]], starts[hi_cell[t]]):
            dx = P[j, 0] - P[i, 0]
            dy_ = P[j, 1] - P[i, 1]
            dz_ = P[j, 2] - P[i, 2]
            if dx * dx + dy_ * dy_ + dz_ * dz_ <= r2:
                cnt += 1
                for k in range(c):
                    acc[k] += V[j, k]
    for k in range(c):
        acc[k] /= cnt


def _winner_kernel(P, V, cell_win, ukeys, starts, nx, nxy, radius, out):
    parallel_range(_winner_range, len(ukeys), P=P, V=V, cell_win=cell_win, ukeys=ukeys, starts=starts, nx=nx, nxy=nxy,
                   radius=radius, out=out)


@nb.njit(cache=True, nogil=True)
def _winner_range(g_lo, g_hi, P, V, cell_win, ukeys, starts, nx, nxy, radius, out):
    """The smoothed winners of the points of cells ``g_lo:g_hi``."""
    r2 = radius * radius
    c = V.shape[1]
    for g in range(g_lo, g_hi):
        lo_cell, hi_cell = _row_ranges(ukeys[g], ukeys, nx, nxy)
        # every point within reach has the same most likely class, so its mean
        # has it too (each term ranks it first): nothing to average
        w = cell_win[g]
        settled = w >= 0
        for t in range(9):
            for h in range(lo_cell[t], hi_cell[t]):
                if cell_win[h] != w:
                    settled = False
        if settled:
            for i in range(starts[g], starts[g + 1]):
                out[i] = w
            continue
        acc = np.empty(c)
        for i in range(starts[g], starts[g + 1]):
            _mean_at(P, V, starts, lo_cell, hi_cell, i, r2, acc)
            # ranked in float32, as the probabilities are returned
            best = 0
            top = np.float32(acc[0])
            for k in range(1, c):
                if np.float32(acc[k]) > top:
                    best = k
                    top = np.float32(acc[k])
            out[i] = best


@nb.njit(cache=True)
def _cell_winners(win, starts):
    """The class every point of a cell ranks first, or -1 where they differ."""
    out = np.empty(len(starts) - 1, np.int64)
    for g in range(len(starts) - 1):
        w = win[starts[g]]
        for i in range(starts[g] + 1, starts[g + 1]):
            if win[i] != w:
                w = -1
                break
        out[g] = w
    return out


def _grid(points, radius):
    """Points (float32) sorted into cells of side ``radius``: order, cell keys, run starts, strides."""
    points = np.ascontiguousarray(points, np.float32)
    inv = 1.0 / radius
    lo = points.min(axis=0).astype(np.float64) - radius
    ext = (points.max(axis=0) - lo) * inv
    nx, ny = int(ext[0]) + 3, int(ext[1]) + 3
    keys = K.grid_keys(points, lo, inv, nx, nx * ny)
    order = K.stable_argsort(keys)
    sk = keys[order]
    bounds = K.run_bounds(sk)
    return points[order], order, sk[bounds[:-1]], bounds, nx, nx * ny


def smooth_probabilities(points: np.ndarray, proba: np.ndarray, radius: float) -> np.ndarray:
    """Mean of ``proba`` (m, c) over the points within ``radius`` of each point (m, 3).

    A point always counts itself, so isolated points keep their own values.
    """
    if len(points) == 0:
        return np.asarray(proba, np.float32).copy()
    P, order, ukeys, bounds, nx, nxy = _grid(points, radius)
    sorted_out = np.empty((len(P), proba.shape[1]), np.float32)
    _mean_kernel(P, np.ascontiguousarray(proba[order], np.float32), ukeys, bounds, nx, nxy,
                 np.float32(radius), sorted_out)
    out = np.empty_like(sorted_out)
    out[order] = sorted_out
    return out


def smooth_winners(points: np.ndarray, proba: np.ndarray, radius: float) -> np.ndarray:
    """Column index of the largest of :func:`smooth_probabilities`, per point (m,) int64.

    The same winners, found faster: where every point within reach already
    ranks the same class first, no mean is formed.
    """
    if len(points) == 0:
        return np.zeros(0, np.int64)
    P, order, ukeys, bounds, nx, nxy = _grid(points, radius)
    V = np.ascontiguousarray(proba[order], np.float32)
    sorted_out = np.empty(len(P), np.int64)
    _winner_kernel(P, V, _cell_winners(np.argmax(V, axis=1), bounds), ukeys, bounds, nx, nxy, np.float32(radius), sorted_out)
    out = np.empty_like(sorted_out)
    out[order] = sorted_out
    return out
