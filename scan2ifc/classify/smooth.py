"""Label smoothing: average class probabilities over a radius neighbourhood."""

from __future__ import annotations

import numba as nb
import numpy as np

from ..features import _kernels as K


@nb.njit(cache=True, parallel=True)
def _mean_kernel(P, V, ukeys, starts, nx, nxy, radius, out):
    r2 = radius * radius
    m = P.shape[0]
    c = V.shape[1]
    for g in nb.prange(len(ukeys)):
        key = ukeys[g]
        lo_idx = np.empty(9, np.int64)
        hi_idx = np.empty(9, np.int64)
        t = 0
        for dz in (-1, 0, 1):
            for dy in (-1, 0, 1):
                k0 = key + dy * nx + dz * nxy - 1
                lo_idx[t] = starts[np.searchsorted(ukeys, k0)]
                hi_idx[t] = starts[np.searchsorted(ukeys, k0 + 2, side="right")]
                t += 1
        acc = np.empty(c)
        for i in range(starts[g], starts[g + 1]):
            acc[:] = 0.0
            cnt = 0
            for t in range(9):
                for j in range(lo_idx[t], hi_idx[t]):
                    dx = P[j, 0] - P[i, 0]
                    dy_ = P[j, 1] - P[i, 1]
                    dz_ = P[j, 2] - P[i, 2]
                    if dx * dx + dy_ * dy_ + dz_ * dz_ <= r2:
                        cnt += 1
                        for k in range(c):
                            acc[k] += V[j, k]
            for k in range(c):
                out[i, k] = acc[k] / cnt


def smooth_probabilities(points: np.ndarray, proba: np.ndarray, radius: float) -> np.ndarray:
    """Mean of ``proba`` (m, c) over the points within ``radius`` of each point (m, 3).

    A point always counts itself, so isolated points keep their own values.
    """
    points = np.ascontiguousarray(points, np.float32)
    if len(points) == 0:
        return proba.copy()
    inv = 1.0 / radius
    lo = points.min(axis=0).astype(np.float64) - radius
    ext = (points.max(axis=0) - lo) * inv
    nx, ny = int(ext[0]) + 3, int(ext[1]) + 3
    keys = K.grid_keys(points, lo, inv, nx, nx * ny)
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    bounds = K.run_bounds(sk)
    out = np.empty_like(proba, dtype=np.float32)
    sorted_out = np.empty((len(points), proba.shape[1]), np.float32)
    _mean_kernel(points[order], np.ascontiguousarray(proba[order], np.float32), sk[bounds[:-1]], bounds,
                 nx, nx * ny, np.float32(radius), sorted_out)
    out[order] = sorted_out
    return out
