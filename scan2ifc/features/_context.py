"""Compiled kernels of the surface-context features (numba, cached on disk).

Kept apart from :mod:`scan2ifc.features._kernels` (the neighbourhood
kernels): these work on xy columns and on box counts over a coarse grid.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._kernels import heap_argsort


@nb.njit(cache=True)
def column_runs(z, order, bounds, gap):
    """Height of the vertical run each point lies in, per xy column.

    ``order[bounds[i]:bounds[i+1]]`` are the points of column ``i``. Within a
    column the points are taken by increasing z; a run continues while
    consecutive points are at most ``gap`` apart, and every point of a run gets
    the run's height (top z minus bottom z).
    """
    n = len(z)
    out = np.zeros(n, np.float32)
    longest = 0
    for i in range(len(bounds) - 1):
        longest = max(longest, bounds[i + 1] - bounds[i])
    idx = np.empty(longest, np.int64)
    zz = np.empty(longest, np.float32)
    for i in range(len(bounds) - 1):
        k = 0
        for t in range(bounds[i], bounds[i + 1]):
            p = order[t]
            idx[k] = p
            zz[k] = z[p]
            k += 1
        if k == 0:
            continue
        srt = heap_argsort(zz[:k])  # ties in any order: a run's height is the same
        s = 0
        for t in range(1, k + 1):
            if t == k or zz[srt[t]] - zz[srt[t - 1]] > gap:
                h = zz[srt[t - 1]] - zz[srt[s]]
                for u in range(s, t):
                    out[idx[srt[u]]] = h
                s = t
    return out


@nb.njit(cache=True, inline="always")
def _box(S, i0, i1, j0, j1, k0, k1):
    # cells i0 <= i < i1 (and so on) of the prefix-sum table S (one-padded)
    return (S[i1, j1, k1] - S[i0, j1, k1] - S[i1, j0, k1] - S[i1, j1, k0]
            + S[i0, j0, k1] + S[i0, j1, k0] + S[i1, j0, k0] - S[i0, j0, k0])


@nb.njit(cache=True)
def surface_boxes(pts, kind, reach, lift, depth, cell_xy, cell_z, slab, block=128):  # noqa: C901  (a long function from before the limit; see tests/test_code_shape.py)
    """Share of the points around each point that lie on upward / downward
    facing horizontal surfaces just above and just below it.

    ``kind``: 1 upward-facing surface point, 2 downward-facing, 0 other.
    For every point p the box ``|dx|, |dy| <= reach`` (in plan) is split in
    height into the layer above (``lift < dz <= depth``) and below
    (``-depth <= dz < -lift``); the counts of kind-1 and kind-2 points in each
    layer are divided by the count of all points within ``|dz| <= depth``.
    Columns: up above, up below, down above, down below. Boxes are snapped to
    a grid of ``cell_xy`` by ``cell_z`` (a prefix-sum table answers each box
    in eight lookups). The table is built for one block of ``block`` x
    ``block`` plan cells (plus the reach around it) and one horizontal slab of
    height ``slab`` (> ``depth``) at a time, and only where there are points:
    memory is bounded and time follows the occupied plan, not the bounding
    box of a sprawling or scattered scan. The counts, and so the values, do
    not depend on the blocking.
    """
    n = pts.shape[0]
    out = np.zeros((n, 4), np.float32)
    if n == 0:
        return out
    x0, x1 = pts[0, 0], pts[0, 0]
    y0, y1 = pts[0, 1], pts[0, 1]
    z0, z1 = pts[0, 2], pts[0, 2]
    for p in range(n):
        x0 = min(x0, pts[p, 0])
        x1 = max(x1, pts[p, 0])
        y0 = min(y0, pts[p, 1])
        y1 = max(y1, pts[p, 1])
        z0 = min(z0, pts[p, 2])
        z1 = max(z1, pts[p, 2])
    nx = int((x1 - x0) / cell_xy) + 1
    ny = int((y1 - y0) / cell_xy) + 1
    rx = int(math.ceil(reach / cell_xy))
    kd = int(math.ceil(depth / cell_z))
    kl = int(math.floor(lift / cell_z))
    nzs = int(math.ceil(slab / cell_z))
    nz = nzs + 2 * kd + 3
    ns = int((z1 - z0) / (nzs * cell_z)) + 1
    bx_n = (nx + block - 1) // block
    by_n = (ny + block - 1) // block
    # the neighbours' blocks must hold the whole reach
    assert rx <= block
    # bucket the points by (slab, block x, block y): a counting sort (the
    # buckets are let go before the cells, kept in 32 bits, are laid out: this
    # runs on every point of a full-resolution cloud)
    nb_ = ns * bx_n * by_n
    bid = np.empty(n, np.int64)
    cnt = np.zeros(nb_ + 1, np.int64)
    for p in range(n):
        i = int((pts[p, 0] - x0) / cell_xy)
        j = int((pts[p, 1] - y0) / cell_xy)
        sl = min(int((pts[p, 2] - z0) / (nzs * cell_z)), ns - 1)
        bid[p] = (sl * bx_n + i // block) * by_n + j // block
        cnt[bid[p] + 1] += 1
    for b in range(nb_):
        cnt[b + 1] += cnt[b]
    fill = cnt[:-1].copy()
    order = np.empty(n, np.int64)
    for p in range(n):
        order[fill[bid[p]]] = p
        fill[bid[p]] += 1
    bid = np.empty(0, np.int64)  # (rebinding lets the buckets go)
    fill = np.empty(0, np.int64)
    # the cells, heights and kinds in bucket order: every bucket is read by the
    # 27 around it, so it is read in one sweep, not through the permutation
    oc = np.empty((n, 2), np.int32)
    oz = np.empty(n, np.float32)
    ok = np.empty(n, np.int8)
    for t in range(n):
        p = order[t]
        oc[t, 0] = int((pts[p, 0] - x0) / cell_xy)
        oc[t, 1] = int((pts[p, 1] - y0) / cell_xy)
        oz[t], ok[t] = pts[p, 2], kind[p]
    wx = min(block, nx) + 2 * rx
    wy = min(block, ny) + 2 * rx
    S = np.zeros((3, wx + 1, wy + 1, nz + 1), np.int32)
    for sl in range(ns):
        gz0 = z0 + sl * nzs * cell_z - (kd + 1) * cell_z  # the table's bottom
        for bx in range(bx_n):
            for by in range(by_n):
                b = (sl * bx_n + bx) * by_n + by
                if cnt[b + 1] == cnt[b]:
                    continue
                oi = bx * block - rx  # the table's first cell
                oj = by * block - rx
                S[:] = 0
                for s2 in range(max(sl - 1, 0), min(sl + 2, ns)):
                    for bx2 in range(max(bx - 1, 0), min(bx + 2, bx_n)):
                        for by2 in range(max(by - 1, 0), min(by + 2, by_n)):
                            b2 = (s2 * bx_n + bx2) * by_n + by2
                            for t in range(cnt[b2], cnt[b2 + 1]):
                                i = oc[t, 0] - oi
                                j = oc[t, 1] - oj
                                if i < 0 or i >= wx or j < 0 or j >= wy:
                                    continue
                                k = int(math.floor((oz[t] - gz0) / cell_z))
                                if k < 0 or k >= nz:
                                    continue
                                S[0, i + 1, j + 1, k + 1] += 1
                                if ok[t] > 0:
                                    S[ok[t], i + 1, j + 1, k + 1] += 1
                for c in range(3):
                    for i in range(1, wx + 1):
                        for j in range(wy + 1):
                            for k in range(nz + 1):
                                S[c, i, j, k] += S[c, i - 1, j, k]
                    for i in range(wx + 1):
                        for j in range(1, wy + 1):
                            for k in range(nz + 1):
                                S[c, i, j, k] += S[c, i, j - 1, k]
                    for i in range(wx + 1):
                        for j in range(wy + 1):
                            for k in range(1, nz + 1):
                                S[c, i, j, k] += S[c, i, j, k - 1]
                for t in range(cnt[b], cnt[b + 1]):
                    p = order[t]
                    i = oc[t, 0] - oi
                    j = oc[t, 1] - oj
                    k = int(math.floor((oz[t] - gz0) / cell_z))
                    # (the scan's own edge bounds the box as before: cells
                    # beyond it are empty, so the counts are the same)
                    i0, i1 = max(i - rx, 0), min(i + rx + 1, wx)
                    j0, j1 = max(j - rx, 0), min(j + rx + 1, wy)
                    tot = _box(S[0], i0, i1, j0, j1, max(k - kd, 0), min(k + kd + 1, nz))
                    if tot > 0:
                        w = 1.0 / tot
                        a0, a1 = min(k + kl + 1, nz), min(k + kd + 1, nz)
                        b0, b1 = max(k - kd, 0), max(k - kl, 0)
                        out[p, 0] = _box(S[1], i0, i1, j0, j1, a0, a1) * w
                        out[p, 1] = _box(S[1], i0, i1, j0, j1, b0, b1) * w
                        out[p, 2] = _box(S[2], i0, i1, j0, j1, a0, a1) * w
                        out[p, 3] = _box(S[2], i0, i1, j0, j1, b0, b1) * w
    return out
