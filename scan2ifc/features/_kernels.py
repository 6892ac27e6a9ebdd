"""Compiled kernels of the feature stage (numba, cached on disk).

One fused pass per neighbourhood scale: for every query point the neighbours
within the radius are found in a voxel grid over spatially sorted points, their
first and second moments accumulated, the 3x3 covariance decomposed in closed
form and every descriptor written straight into the caller's output table. No
neighbour list is ever materialised, which is what keeps this fast and the
memory bounded (the output table is the only thing that grows with ``n``).

Column indices of the raw descriptor vector (see :data:`RAW_NAMES`) are the
contract between this module and :mod:`scan2ifc.features.compute`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .._jit import parallel_range

#: order of the raw per-scale descriptors the kernels produce
RAW_NAMES = (
    "linearity",
    "planarity",
    "sphericity",
    "omnivariance",
    "anisotropy",
    "eigenentropy",
    "surface_variation",
    "verticality",
    "normal_x",
    "normal_y",
    "normal_z",
    "direction_z",
    "floor_flag",
    "ceiling_flag",
    "density",
    "plane_offset",
    "centroid_offset",
    "centroid_dz",
    "above_fraction",
    "below_fraction",
)
N_RAW = len(RAW_NAMES)

_TWO_PI_3 = 2.0 * math.pi / 3.0


@nb.njit(cache=True, inline="always")
def _eigvec(a00, a01, a02, a11, a12, a22, lam, tiny):
    """Unit eigenvector of the symmetric 3x3 matrix for eigenvalue ``lam``.

    The eigenvector is orthogonal to every row of ``A - lam I``; the cross
    product of the two rows spanning the largest area is the best-conditioned
    estimate. Returns a zero vector when the eigenvalue is degenerate (rank < 2).
    """
    r0x, r0y, r0z = a00 - lam, a01, a02
    r1x, r1y, r1z = a01, a11 - lam, a12
    r2x, r2y, r2z = a02, a12, a22 - lam
    # r0 x r1
    c0x = r0y * r1z - r0z * r1y
    c0y = r0z * r1x - r0x * r1z
    c0z = r0x * r1y - r0y * r1x
    # r0 x r2
    c1x = r0y * r2z - r0z * r2y
    c1y = r0z * r2x - r0x * r2z
    c1z = r0x * r2y - r0y * r2x
    # r1 x r2
    c2x = r1y * r2z - r1z * r2y
    c2y = r1z * r2x - r1x * r2z
    c2z = r1x * r2y - r1y * r2x
    n0 = c0x * c0x + c0y * c0y + c0z * c0z
    n1 = c1x * c1x + c1y * c1y + c1z * c1z
    n2 = c2x * c2x + c2y * c2y + c2z * c2z
    if n0 >= n1 and n0 >= n2:
        vx, vy, vz, nn = c0x, c0y, c0z, n0
    elif n1 >= n2:
        vx, vy, vz, nn = c1x, c1y, c1z, n1
    else:
        vx, vy, vz, nn = c2x, c2y, c2z, n2
    if nn <= tiny:
        return 0.0, 0.0, 0.0
    inv = 1.0 / math.sqrt(nn)
    return vx * inv, vy * inv, vz * inv


@nb.njit(cache=True, fastmath=True)
def describe(count, s1x, s1y, s1z, sxx, sxy, sxz, syy, syz, szz, below, above, mass, volume, radius, ref_dz, out, row, cols, vals, aux, aux_cols):
    """Write the descriptors of one neighbourhood into ``out[row, cols[j]]``.

    Moments are of the offsets ``d = p_neighbour - p_query`` (float64), which
    keeps the covariance well conditioned far from the origin. ``ref_dz`` is
    ``z_query - z_reference`` of the normal-orientation reference (the
    barycenter), ``volume`` the neighbourhood volume for the density and
    ``radius`` that of the sphere of that volume (passed rather than taken
    as a cube root of the volume: a ``pow`` per point is a measurable share),
    ``below`` / ``above`` the numbers of neighbours more than the flag
    tolerance below / above the query.
    ``cols[j] < 0`` skips descriptor ``j``; ``vals`` is (N_RAW,) float64 scratch;
    ``aux[row, aux_cols[j]]`` optionally receives a second copy (for internal use).
    ``mass`` is the number of original points the neighbours stand for (the density).
    """
    vals[:] = 0.0
    vals[14] = mass / volume
    if count >= 1:
        vals[12] = 1.0 if below < 0.5 else 0.0
        vals[13] = 1.0 if above < 0.5 else 0.0
        # the flags' graded versions: a floor has the walls, steps and furniture
        # standing on it above it, a ceiling the walls hanging below it, and a
        # share does not flip on one noisy neighbour as the flags do
        vals[18] = above / count
        vals[19] = below / count
    if count >= 3:
        s1x, s1y, s1z = np.float64(s1x), np.float64(s1y), np.float64(s1z)
        inv_n = 1.0 / count
        mx, my, mz = s1x * inv_n, s1y * inv_n, s1z * inv_n
        a00 = sxx * inv_n - mx * mx
        a01 = sxy * inv_n - mx * my
        a02 = sxz * inv_n - mx * mz
        a11 = syy * inv_n - my * my
        a12 = syz * inv_n - my * mz
        a22 = szz * inv_n - mz * mz
        # closed-form eigenvalues of a symmetric 3x3 matrix (trigonometric method)
        q = (a00 + a11 + a22) / 3.0
        p1 = a01 * a01 + a02 * a02 + a12 * a12
        b00, b11, b22 = a00 - q, a11 - q, a22 - q
        p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
        if p2 > 1e-30 * max(q * q, 1e-300):
            p = math.sqrt(p2 / 6.0)
            ip = 1.0 / p
            c00, c11, c22 = b00 * ip, b11 * ip, b22 * ip
            c01, c02, c12 = a01 * ip, a02 * ip, a12 * ip
            det = c00 * (c11 * c22 - c12 * c12) - c01 * (c01 * c22 - c12 * c02) + c02 * (c01 * c12 - c11 * c02)
            r = 0.5 * det
            if r <= -1.0:
                phi = math.pi / 3.0
            elif r >= 1.0:
                phi = 0.0
            else:
                phi = math.acos(r) / 3.0
            l1 = q + 2.0 * p * math.cos(phi)
            l3 = q + 2.0 * p * math.cos(phi + _TWO_PI_3)
            l2 = 3.0 * q - l1 - l3
        else:
            l1 = l2 = l3 = q
        l1 = max(l1, 0.0)
        l2 = min(max(l2, 0.0), l1)
        l3 = min(max(l3, 0.0), l2)
        tot = l1 + l2 + l3
        if l1 > 0.0 and tot > 0.0:
            inv1 = 1.0 / l1
            e1, e2, e3 = l1 / tot, l2 / tot, l3 / tot
            vals[0] = (l1 - l2) * inv1
            vals[1] = (l2 - l3) * inv1
            vals[2] = l3 * inv1
            vals[4] = (l1 - l3) * inv1
            # the entropy's logs also give the omnivariance's cube root
            # (exp of the mean log), which saves a pow per point
            ent = 0.0
            lsum = 0.0
            if e1 > 0.0:
                lg = math.log(e1)
                ent -= e1 * lg
                lsum += lg
            if e2 > 0.0:
                lg = math.log(e2)
                ent -= e2 * lg
                lsum += lg
            if e3 > 0.0:
                lg = math.log(e3)
                ent -= e3 * lg
                lsum += lg
                vals[3] = math.exp(lsum / 3.0)  # e1 >= e2 >= e3 > 0
            vals[5] = ent
            vals[6] = e3
            # principal direction (largest eigenvalue)
            # a cross product of two rows of A - lam I is ~ (gap between the other
            # two eigenvalues) * l1; below 1e-6 of l1^2 the direction is noise
            tiny = (1e-6 * l1 * l1) ** 2
            ux, uy, uz = _eigvec(a00, a01, a02, a11, a12, a22, l1, tiny)
            # normal (smallest eigenvalue)
            nx, ny, nz = _eigvec(a00, a01, a02, a11, a12, a22, l3, tiny)
            if nx == 0.0 and ny == 0.0 and nz == 0.0:
                # degenerate (a line or a blob): any normal is as good; take the one
                # orthogonal to the principal direction in its vertical plane, which
                # is deterministic and unchanged by a rotation about z
                if ux == 0.0 and uy == 0.0 and uz == 0.0:
                    ux, uy, uz = 1.0, 0.0, 0.0
                hx, hy = -uy, ux  # z x u
                nx = uy * 0.0 - uz * hy
                ny = uz * hx - ux * 0.0
                nz = ux * hy - uy * hx
                nn = math.sqrt(nx * nx + ny * ny + nz * nz)
                if nn > 0.0:
                    nx, ny, nz = nx / nn, ny / nn, nz / nn
                else:  # vertical line: the normal is horizontal, any azimuth
                    nx, ny, nz = 1.0, 0.0, 0.0
            # orient away from the barycenter (thesis sec. 3.2.1, "positive
            # barycenter"): ceilings get +z, floors -z. Only the z part of
            # (p - barycenter) is used, so the sign is unchanged by a rotation
            # about z or a shift of the scene.
            if nz * ref_dz < 0.0:
                nx, ny, nz = -nx, -ny, -nz
            vals[7] = 1.0 - abs(nz)
            vals[8] = nx
            vals[9] = ny
            vals[10] = nz
            vals[11] = abs(uz)
            # how far the point lies off its neighbourhood's plane, and off its
            # centroid, in units of the radius: a handrail in front of a
            # wall, a nosing, a slab edge
            r = radius
            vals[15] = abs(nx * mx + ny * my + nz * mz) / r
            vals[16] = math.sqrt(mx * mx + my * my + mz * mz) / r
            # signed height of the centroid above the point, in radii: which
            # side of a horizontal surface the rest of the scene lies on,
            # independent of any orientation reference
            vals[17] = mz / r
    for j in range(N_RAW):
        c = cols[j]
        if c >= 0:
            out[row, c] = vals[j]
        c = aux_cols[j]
        if c >= 0:
            aux[row, c] = vals[j]


def radius_kernel(P, W, ukeys, starts, rowstart, Q, qrows, qgroups, qkeys, nx, nxy, sub, radius, volume, ref_z, flag_tol,
                  out, cols, aux, aux_cols, unit_w=False):
    """Descriptors of every query over its neighbours within ``radius`` (:func:`_radius_range`
    on every query cell, on numba's number of threads)."""
    parallel_range(_radius_range, len(qgroups) - 1, P=P, W=W, ukeys=ukeys, starts=starts, rowstart=rowstart, Q=Q,
                   qrows=qrows, qgroups=qgroups, qkeys=qkeys, nx=nx, nxy=nxy, sub=sub, radius=radius, volume=volume,
                   ref_z=ref_z, flag_tol=flag_tol, out=out, cols=cols, aux=aux, aux_cols=aux_cols, unit_w=bool(unit_w))


@nb.njit(cache=True, nogil=True, fastmath=True)
def _radius_range(g_lo, g_hi, P, W, ukeys, starts, rowstart, Q, qrows, qgroups, qkeys, nx, nxy, sub, radius, volume, ref_z,
                  flag_tol, out, cols, aux, aux_cols, unit_w):
    """Descriptors of the queries of cells ``g_lo:g_hi`` over their neighbours within ``radius``.

    Parameters
    ----------
    P : (m, 3) float32, neighbour points sorted by grid-cell key
    W : (m,) float32, how many original points each neighbour stands for
    ukeys : (c,) int64 sorted unique cell keys of P; starts : (c + 1,) int64
        P[starts[i]:starts[i+1]] lie in cell ukeys[i]
    rowstart : (ny * nz + 1,) int64, the first index into ``ukeys`` of every
        x-row of cells (``iy + ny * iz``), or empty: search all of ``ukeys``
        (a search within a row stays in cache; one over all cells does not)
    Q : (q, 3) float32 query points sorted by grid-cell key; qrows : (q,) int64
        the output row of each query
    qgroups : (g + 1,) int64 boundaries of equal-cell runs of Q; qkeys : (g,) their keys
    nx, nxy : grid strides (cells are ``radius / sub`` wide, the grid is padded by ``sub`` cells)
    ref_z : (q,) float32 z of the orientation reference of each query (by output row)
    out : (q, k) float32 output; cols : (N_RAW,) int64 target column or -1
    unit_w : every ``W`` is 1 (full resolution): the mass is the count, and
        the loop without it (one accumulator and one stream fewer) is faster;
        the other sums, and so every descriptor, are the same bits

    The queries of one cell share their candidates (the ``(2 sub + 1)^3``
    cells around it; smaller cells, ``sub`` = 2, hug the sphere closer but
    are shared by fewer queries, and measured slower at 45 and at 225
    neighbours per point),
    which are gathered once into contiguous buffers relative to the cell's
    first query; the distance test and the sums are then branch-free so the
    compiler vectorises them. float32 is enough there: offsets are below a
    metre and the covariance is formed relative to the query point.
    """
    r2 = np.float32(radius * radius)
    tol = np.float32(flag_tol)
    one = np.float32(1.0)
    zero = np.float32(0.0)
    for g in range(g_lo, g_hi):
        key = qkeys[g]
        nrows = (2 * sub + 1) * (2 * sub + 1)
        lo_idx = np.empty(nrows, np.int64)
        hi_idx = np.empty(nrows, np.int64)
        t = 0
        total = 0
        for dz in range(-sub, sub + 1):
            for dy in range(-sub, sub + 1):
                k0 = key + dy * nx + dz * nxy - sub
                if len(rowstart) > 0:
                    rr = k0 // nx  # the row: k0 is not at a row's end (padding)
                    r0 = rowstart[rr]
                    r1 = rowstart[rr + 1]
                else:
                    r0 = 0
                    r1 = len(ukeys)
                a = lower_bound(ukeys, r0, r1, k0)
                b = upper_bound(ukeys, a, r1, k0 + 2 * sub)
                lo_idx[t] = starts[a]
                hi_idx[t] = starts[b]
                total += starts[b] - starts[a]
                t += 1
        g0 = qgroups[g]
        ox = Q[g0, 0]
        oy = Q[g0, 1]
        oz = Q[g0, 2]
        bx = np.empty(total, np.float32)
        by = np.empty(total, np.float32)
        bz = np.empty(total, np.float32)
        bw = np.empty(0 if unit_w else total, np.float32)
        u = 0
        for t in range(nrows):
            for j in range(lo_idx[t], hi_idx[t]):
                bx[u] = P[j, 0] - ox
                by[u] = P[j, 1] - oy
                bz[u] = P[j, 2] - oz
                if not unit_w:
                    bw[u] = W[j]
                u += 1
        vals = np.empty(N_RAW)
        for qi in range(g0, qgroups[g + 1]):
            qx = Q[qi, 0] - ox
            qy = Q[qi, 1] - oy
            qz = Q[qi, 2] - oz
            cnt = zero
            s1x = s1y = s1z = zero
            sxx = sxy = sxz = syy = syz = szz = zero
            below = zero
            above = zero
            mass = zero
            if unit_w:
                # the same loop without the mass (= the count when every W is 1):
                # the same lanes and order for every other sum, so the same bits
                for j in range(total):
                    dx = bx[j] - qx
                    dy_ = by[j] - qy
                    dz_ = bz[j] - qz
                    w = one if dx * dx + dy_ * dy_ + dz_ * dz_ <= r2 else zero
                    cnt += w
                    wx = w * dx
                    wy = w * dy_
                    wz = w * dz_
                    s1x += wx
                    s1y += wy
                    s1z += wz
                    sxx += wx * dx
                    sxy += wx * dy_
                    sxz += wx * dz_
                    syy += wy * dy_
                    syz += wy * dz_
                    szz += wz * dz_
                    below += w if dz_ < -tol else zero
                    above += w if dz_ > tol else zero
                mass = cnt
                row = qrows[qi]
                describe(count=int(cnt + 0.5), s1x=s1x, s1y=s1y, s1z=s1z, sxx=sxx, sxy=sxy, sxz=sxz, syy=syy,
                    syz=syz, szz=szz, below=below, above=above, mass=mass, volume=volume,
                    radius=radius, ref_dz=np.float64(Q[qi, 2]) - np.float64(ref_z[row]),
                    out=out, row=row, cols=cols, vals=vals, aux=aux, aux_cols=aux_cols)
                continue
            for j in range(total):
                dx = bx[j] - qx
                dy_ = by[j] - qy
                dz_ = bz[j] - qz
                w = one if dx * dx + dy_ * dy_ + dz_ * dz_ <= r2 else zero
                cnt += w
                mass += w * bw[j]
                wx = w * dx
                wy = w * dy_
                wz = w * dz_
                s1x += wx
                s1y += wy
                s1z += wz
                sxx += wx * dx
                sxy += wx * dy_
                sxz += wx * dz_
                syy += wy * dy_
                syz += wy * dz_
                szz += wz * dz_
                below += w if dz_ < -tol else zero
                above += w if dz_ > tol else zero
            row = qrows[qi]
            describe(count=int(cnt + 0.5), s1x=s1x, s1y=s1y, s1z=s1z, sxx=sxx, sxy=sxy, sxz=sxz, syy=syy,
                syz=syz, szz=szz, below=below, above=above, mass=mass, volume=volume,
                radius=radius, ref_dz=np.float64(Q[qi, 2]) - np.float64(ref_z[row]), out=out,
                row=row, cols=cols, vals=vals, aux=aux, aux_cols=aux_cols)


@nb.njit(cache=True)
def bounds3(X):
    """Per-axis minimum and maximum of ``X`` (n, 3) as float64, and whether
    every coordinate is finite (one pass over the array)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    finite = True
    for i in range(X.shape[0]):
        for c in range(3):
            v = np.float64(X[i, c])
            if v < lo[c]:
                lo[c] = v
            if v > hi[c]:
                hi[c] = v
            if not (v - v == 0.0):  # NaN or +-inf
                finite = False
    return lo, hi, finite


@nb.njit(cache=True)
def gather_local(xyz, order, origin):
    """``(xyz[order] - origin).astype(float32)``, the subtraction in float64, without temporaries."""
    n = len(order)
    out = np.empty((n, 3), np.float32)
    for i in range(n):
        j = order[i]
        for c in range(3):
            out[i, c] = np.float64(xyz[j, c]) - origin[c]
    return out


@nb.njit(cache=True, parallel=True)
def knn_kernel(P, W, Q, nbr, dist, ref_z, flag_tol, out, cols, row0, aux, aux_cols):
    """Descriptors of queries ``Q`` over given neighbour indices ``nbr`` (q, k) into P.

    The density uses the sphere through the farthest neighbour (``dist[:, -1]``).
    Rows are written at ``row0 + i`` so the caller can work in chunks.
    """
    for i in nb.prange(nbr.shape[0]):
        vals = np.empty(N_RAW)
        qx = np.float64(Q[i, 0])
        qy = np.float64(Q[i, 1])
        qz = np.float64(Q[i, 2])
        cnt = 0
        s1x = s1y = s1z = 0.0
        sxx = sxy = sxz = syy = syz = szz = 0.0
        below = 0.0
        above = 0.0
        mass = 0.0
        for t in range(nbr.shape[1]):
            j = nbr[i, t]
            if j < 0 or j >= P.shape[0]:
                continue
            dx = np.float64(P[j, 0]) - qx
            dy_ = np.float64(P[j, 1]) - qy
            dz_ = np.float64(P[j, 2]) - qz
            cnt += 1
            mass += W[j]
            s1x += dx
            s1y += dy_
            s1z += dz_
            sxx += dx * dx
            sxy += dx * dy_
            sxz += dx * dz_
            syy += dy_ * dy_
            syz += dy_ * dz_
            szz += dz_ * dz_
            if dz_ < -flag_tol:
                below += 1.0
            if dz_ > flag_tol:
                above += 1.0
        rk = max(dist[i, dist.shape[1] - 1], 1e-6)
        vol = 4.0 / 3.0 * math.pi * rk**3
        describe(count=cnt, s1x=s1x, s1y=s1y, s1z=s1z, sxx=sxx, sxy=sxy, sxz=sxz, syy=syy, syz=syz, szz=szz,
            below=below, above=above, mass=mass, volume=vol, radius=rk,
            ref_dz=qz - np.float64(ref_z[i]), out=out, row=row0 + i, cols=cols, vals=vals, aux=aux,
            aux_cols=aux_cols)


@nb.njit(cache=True)
def group_centroids(xyz, order, bounds, origin):
    """Centroids (float64 accumulation) of runs ``order[bounds[i]:bounds[i+1]]`` of ``xyz``.

    ``origin`` is subtracted first so that float64 sums of large survey
    coordinates stay exact; the result is relative to ``origin``, as float32.
    """
    m = len(bounds) - 1
    out = np.empty((m, 3), np.float32)
    for i in range(m):
        sx = sy = sz = 0.0
        a, b = bounds[i], bounds[i + 1]
        for t in range(a, b):
            j = order[t]
            sx += np.float64(xyz[j, 0]) - origin[0]
            sy += np.float64(xyz[j, 1]) - origin[1]
            sz += np.float64(xyz[j, 2]) - origin[2]
        inv = 1.0 / (b - a)
        out[i, 0] = sx * inv
        out[i, 1] = sy * inv
        out[i, 2] = sz * inv
    return out


@nb.njit(cache=True)
def scatter_inverse(order, bounds, n):
    """Inverse index: ``inv[order[t]] = i`` for ``bounds[i] <= t < bounds[i+1]``."""
    inv = np.empty(n, np.int64)
    for i in range(len(bounds) - 1):
        for t in range(bounds[i], bounds[i + 1]):
            inv[order[t]] = i
    return inv


@nb.njit(cache=True)
def grid_keys(xyz, origin, inv_size, nx, nxy):
    """Linear cell key ``ix + nx * iy + nxy * iz`` of every point (float64 maths)."""
    n = xyz.shape[0]
    keys = np.empty(n, np.int64)
    for i in range(n):
        ix = np.int64(math.floor((np.float64(xyz[i, 0]) - origin[0]) * inv_size))
        iy = np.int64(math.floor((np.float64(xyz[i, 1]) - origin[1]) * inv_size))
        iz = np.int64(math.floor((np.float64(xyz[i, 2]) - origin[2]) * inv_size))
        keys[i] = ix + nx * iy + nxy * iz
    return keys


@nb.njit(cache=True)
def run_bounds(sorted_keys):
    """Start indices of runs of equal values in ``sorted_keys``, plus ``len``."""
    n = len(sorted_keys)
    if n == 0:
        return np.zeros(1, np.int64)
    count = 1
    for i in range(1, n):
        if sorted_keys[i] != sorted_keys[i - 1]:
            count += 1
    out = np.empty(count + 1, np.int64)
    out[0] = 0
    t = 1
    for i in range(1, n):
        if sorted_keys[i] != sorted_keys[i - 1]:
            out[t] = i
            t += 1
    out[count] = n
    return out


@nb.njit(cache=True)
def lower_bound(a, lo, hi, x):
    """The first index in ``lo:hi`` of sorted ``a`` whose value is not below ``x`` (``hi`` if none):
    ``lo + np.searchsorted(a[lo:hi], x)``. One kernel for every caller, where numba compiles
    its ``searchsorted`` anew for every array type and side (half a second each)."""
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@nb.njit(cache=True)
def upper_bound(a, lo, hi, x):
    """The first index in ``lo:hi`` of sorted ``a`` whose value is above ``x``:
    ``lo + np.searchsorted(a[lo:hi], x, side="right")``."""
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo


# Small sorting and selection kernels of our own: numba's np.partition, np.sort and
# np.argsort are compiled anew for every dtype and cost ~10 s of the first run's
# compilation (np.partition alone ~6 s, through np.unique); these compile in a
# fraction of that and give the same values (a k-th order statistic and a sorted
# run are unique; the one stable use keeps a stable sort).
@nb.njit(cache=True)
def _select(vals, k):
    """The ``k``-th smallest value of ``vals`` (0-based); reorders ``vals`` in place (quickselect)."""
    lo = 0
    hi = len(vals) - 1
    while lo < hi:
        pivot = vals[(lo + hi) // 2]
        i = lo
        j = hi
        while i <= j:
            while vals[i] < pivot:
                i += 1
            while vals[j] > pivot:
                j -= 1
            if i <= j:
                vals[i], vals[j] = vals[j], vals[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return vals[k]


@nb.njit(cache=True)
def _sift_down(v, order, start, end):
    root = start
    while True:
        child = 2 * root + 1
        if child > end:
            return
        if child + 1 <= end and v[order[child]] < v[order[child + 1]]:
            child += 1
        if v[order[root]] < v[order[child]]:
            order[root], order[child] = order[child], order[root]
            root = child
        else:
            return


@nb.njit(cache=True)
def heap_argsort(v):
    """Indices that sort ``v`` ascending (heapsort: not stable; ties in any order)."""
    n = len(v)
    order = np.arange(n)
    for start in range((n - 2) // 2, -1, -1):
        _sift_down(v, order, start, n - 1)
    for end in range(n - 1, 0, -1):
        order[0], order[end] = order[end], order[0]
        _sift_down(v, order, 0, end - 1)
    return order


@nb.njit(cache=True)
def _stable_small_argsort(keys):
    """``np.argsort(keys, kind="stable")`` for a short run (insertion sort)."""
    n = len(keys)
    order = np.arange(n)
    for t in range(1, n):
        o = order[t]
        key = keys[o]
        u = t - 1
        while u >= 0 and keys[order[u]] > key:
            order[u + 1] = order[u]
            u -= 1
        order[u + 1] = o
    return order


@nb.njit(cache=True)
def column_quantiles(z, order, bounds, q):
    """Robust low and high z of each column: the ``q`` and ``1 - q`` order statistics.

    ``order[bounds[i]:bounds[i+1]]`` indexes the points of column ``i``.
    Only two order statistics are needed, so a selection (a min / max, or a
    partition) replaces the full sort.
    """
    m = len(bounds) - 1
    lo = np.empty(m, np.float32)
    hi = np.empty(m, np.float32)
    for i in range(m):
        a, b = bounds[i], bounds[i + 1]
        k = int(q * (b - a))
        if k == 0:
            vmin = z[order[a]]
            vmax = vmin
            for t in range(a + 1, b):
                v = z[order[t]]
                if v < vmin:
                    vmin = v
                if v > vmax:
                    vmax = v
            lo[i] = vmin
            hi[i] = vmax
            continue
        vals = np.empty(b - a, np.float32)
        for t in range(a, b):
            vals[t - a] = z[order[t]]
        lo[i] = _select(vals, k)
        hi[i] = _select(vals, b - a - 1 - k)
    return lo, hi


@nb.njit(cache=True)
def column_keys(pts, inv):
    """Key ``cx + nx * cy`` of every point's xy column of side ``1 / inv``
    (float64 maths; the grid is padded by one column), and ``nx``, ``ny``."""
    n = pts.shape[0]
    cx = np.empty(n, np.int64)
    cy = np.empty(n, np.int64)
    mx = 0
    my = 0
    for i in range(n):
        cx[i] = np.int64(math.floor(np.float64(pts[i, 0]) * inv)) + 1
        cy[i] = np.int64(math.floor(np.float64(pts[i, 1]) * inv)) + 1
        if i == 0 or cx[i] > mx:
            mx = cx[i]
        if i == 0 or cy[i] > my:
            my = cy[i]
    nx = mx + 2
    ny = my + 2
    for i in range(n):
        cx[i] += nx * cy[i]
    return cx, nx, ny


@nb.njit(cache=True, inline="always")
def _spread3(v):
    """Spread the low 21 bits of ``v`` to every third bit (Morton encoding)."""
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@nb.njit(cache=True)
def morton_keys(xyz, origin, inv_size):
    """Morton (z-order) key of every point's cell; cells must number < 2**21 per axis.

    Sorting by it puts points that are close in space close in memory at
    every scale, which is what makes the neighbourhood passes cache-friendly.
    """
    n = xyz.shape[0]
    keys = np.empty(n, np.int64)
    for i in range(n):
        ix = np.int64(math.floor((np.float64(xyz[i, 0]) - origin[0]) * inv_size))
        iy = np.int64(math.floor((np.float64(xyz[i, 1]) - origin[1]) * inv_size))
        iz = np.int64(math.floor((np.float64(xyz[i, 2]) - origin[2]) * inv_size))
        keys[i] = _spread3(ix) | (_spread3(iy) << 1) | (_spread3(iz) << 2)
    return keys


@nb.njit(cache=True)
def column_gaps(z, order, bounds, ukeys, nx, surface, tol, cap, zsorted=False):
    """Distance from each point to the nearest surface point above / below it,
    in its xy column or the eight around it.

    ``order[bounds[i]:bounds[i+1]]`` are the points of column ``ukeys[i]``
    (key ``cx + nx * cy``, the grid padded by one column), in any order
    (``zsorted``: by increasing z already, see :func:`column_z_order`, which
    saves sorting every column here; the gaps are the same either way, as
    points of equal z get the same gaps in any order); only
    points with ``surface`` True count, and only beyond ``tol`` of the point's
    own z. Where none is found the gap is ``cap``.

    A column's points are visited by increasing z, so the nearest surface
    point above and below in each neighbouring column is tracked by pointers
    that only move up (a merge rather than a search per point and column).
    """
    n = len(z)
    nc = len(bounds) - 1
    above = np.full(n, np.float32(cap))
    below = np.full(n, np.float32(cap))
    # the surface points' z of every column, concatenated, each run sorted
    hstart = np.zeros(nc + 1, np.int64)
    hz = np.empty(n, np.float32)
    k = 0
    for i in range(nc):
        hstart[i] = k
        for t in range(bounds[i], bounds[i + 1]):
            if surface[order[t]]:
                hz[k] = z[order[t]]
                k += 1
        if k - hstart[i] > 1 and not zsorted:
            run = hz[hstart[i]:k].copy()
            run_order = heap_argsort(run)
            for t in range(k - hstart[i]):  # a loop, not a slice assignment (whose shape check compiles for seconds)
                hz[hstart[i] + t] = run[run_order[t]]
    hstart[nc] = k
    nbr = np.empty(9, np.int64)
    pa = np.empty(9, np.int64)
    pb = np.empty(9, np.int64)
    for i in range(nc):
        key = ukeys[i]
        c = 0
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                kk = key + dx + dy * nx
                j = lower_bound(ukeys, 0, nc, kk)
                if j < nc and ukeys[j] == kk and hstart[j + 1] > hstart[j]:
                    nbr[c] = j
                    pa[c] = hstart[j]
                    pb[c] = hstart[j]
                    c += 1
        a, b = bounds[i], bounds[i + 1]
        if c == 0:
            continue
        pts = order[a:b]
        zs = np.empty(b - a, np.float32)
        for t in range(b - a):
            zs[t] = z[pts[t]]
        for t in (np.arange(b - a) if zsorted else heap_argsort(zs)):
            p = pts[t]
            zi = zs[t]
            hi_z = zi + tol
            lo_z = zi - tol
            best_a = cap
            best_b = cap
            for u in range(c):
                j = nbr[u]
                e = hstart[j + 1]
                q = pa[u]
                while q < e and hz[q] <= hi_z:  # first surface z > zi + tol
                    q += 1
                pa[u] = q
                if q < e and hz[q] - zi < best_a:
                    best_a = hz[q] - zi
                q = pb[u]
                while q < e and hz[q] < lo_z:  # then q - 1: last surface z < zi - tol
                    q += 1
                pb[u] = q
                if q > hstart[j] and zi - hz[q - 1] < best_b:
                    best_b = zi - hz[q - 1]
            above[p] = best_a
            below[p] = best_b
    return above, below


@nb.njit(cache=True)
def _radix_argsort(keys, idx):
    """Stable LSD radix sort of ``idx`` by ``keys[idx]`` (keys int64; 11-bit digits).

    The same permutation as ``idx[np.argsort(keys[idx], kind="stable")]``.
    """
    n = len(idx)
    if n < 2:
        return idx.copy()
    kmin = keys[idx[0]]
    kmax = kmin
    for t in range(1, n):
        v = keys[idx[t]]
        if v < kmin:
            kmin = v
        if v > kmax:
            kmax = v
    span = np.uint64(kmax - kmin)
    bits = 0
    while bits < 64 and (span >> np.uint64(bits)) != np.uint64(0):
        bits += 1
    if bits == 0:
        return idx.copy()
    if n < 256:  # a tiny run: a merge sort is cheaper than the digit tables
        sub = np.empty(n, np.int64)
        for t in range(n):
            sub[t] = keys[idx[t]]
        o = _stable_small_argsort(sub)
        return idx[o]
    digit = 11
    nbuck = 1 << digit
    mask = np.uint64(nbuck - 1)
    npass = (bits + digit - 1) // digit
    ka = np.empty(n, np.uint64)
    ia = idx.copy()
    for t in range(n):
        ka[t] = np.uint64(keys[idx[t]] - kmin)
    kb = np.empty(n, np.uint64)
    ib = np.empty(n, np.int64)
    cnt = np.empty(nbuck, np.int64)
    for p in range(npass):
        shift = np.uint64(p * digit)
        cnt[:] = 0
        for t in range(n):
            cnt[(ka[t] >> shift) & mask] += 1
        s = 0
        for d in range(nbuck):
            c = cnt[d]
            cnt[d] = s
            s += c
        for t in range(n):
            d = (ka[t] >> shift) & mask
            u = cnt[d]
            kb[u] = ka[t]
            ib[u] = ia[t]
            cnt[d] = u + 1
        ka, kb = kb, ka
        ia, ib = ib, ia
    return ia


@nb.njit(cache=True)
def stable_argsort(keys):
    """``np.argsort(keys, kind="stable")`` for int64 keys, faster.

    Points come mostly in spatial order already (a Morton sort at a finer cell,
    a voxel grid's runs), so ``keys`` falls into runs of equal values: the runs
    are sorted by their key (stably: equal keys keep their runs' order) and
    expanded, which is the same permutation as a stable sort of every key.
    Otherwise a radix sort of the keys.
    """
    n = len(keys)
    nr = 1 if n > 0 else 0
    for t in range(1, n):
        if keys[t] != keys[t - 1]:
            nr += 1
    if nr * 4 > n:
        return _radix_argsort(keys, np.arange(n))
    rstart = np.empty(nr + 1, np.int64)
    rkey = np.empty(nr, np.int64)
    r = 0
    for t in range(n):
        if t == 0 or keys[t] != keys[t - 1]:
            rstart[r] = t
            rkey[r] = keys[t]
            r += 1
    rstart[nr] = n
    ro = _radix_argsort(rkey, np.arange(nr))
    out = np.empty(n, np.int64)
    u = 0
    for i in range(nr):
        rr = ro[i]
        for t in range(rstart[rr], rstart[rr + 1]):
            out[u] = t
            u += 1
    return out


@nb.njit(cache=True)
def free_space_flip(out, ncols, z, ref_z, floor_z, ceil_z, above, below, use_cap, cap):
    """Flip ``out[:, ncols]`` (the normal components) where the middle of the
    free vertical space lies on the other side of the point than ``ref_z``
    (see ``compute._reorient_to_free_space``; float64 maths, as numpy did it)."""
    n = len(z)
    for i in range(n):
        z64 = np.float64(z[i])
        top = z64 + np.float64(above[i])
        c = np.float64(ceil_z[i])
        if not (top <= c):
            top = c
        bottom = z64 - np.float64(below[i])
        f = np.float64(floor_z[i])
        if not (bottom >= f):
            bottom = f
        if use_cap:
            if below[i] >= cap:
                bottom = z64
            if above[i] >= cap:
                top = z64
        d_new = z64 - 0.5 * (top + bottom)
        if (z64 - np.float64(ref_z[i])) * d_new < 0.0:
            for c_ in ncols:
                out[i, c_] = -out[i, c_]


@nb.njit(cache=True)
def count_runs(keys):
    """Number of runs of equal consecutive values in ``keys``."""
    n = len(keys)
    nr = 1 if n > 0 else 0
    for t in range(1, n):
        if keys[t] != keys[t - 1]:
            nr += 1
    return nr


@nb.njit(cache=True)
def column_z_order(key, zbits):
    """Order of the points by (column ``key``, then z), by one radix sort of
    the two packed into an int64; ``zbits`` is the float32 z viewed as uint32
    (made order-preserving here). Empty when the keys do not fit in 31 bits
    (the caller sorts otherwise)."""
    n = len(key)
    comp = np.empty(n, np.int64)
    for i in range(n):
        k = key[i]
        if k < 0 or k >= 2**31:
            return np.empty(0, np.int64)
        b = np.int64(zbits[i])
        b = (b ^ 0xFFFFFFFF) if b >= 0x80000000 else (b | 0x80000000)
        comp[i] = (k << 32) | b
    return _radix_argsort(comp, np.arange(n))


@nb.njit(cache=True)
def permute_rows_inplace(values, src):
    """``values[:] = values[src]`` for a permutation ``src``, without a second
    copy of ``values``: each cycle of the permutation is followed once, one
    row held aside (a byte per row marks the rows done)."""
    n = values.shape[0]
    done = np.zeros(n, np.uint8)
    tmp = np.empty(values.shape[1], values.dtype)
    for i in range(n):
        if done[i] or src[i] == i:
            continue
        tmp[:] = values[i]
        j = i
        while True:
            done[j] = 1
            s = src[j]
            if s == i:
                values[j] = tmp
                break
            values[j] = values[s]
            j = s


@nb.njit(cache=True, inline="always")
def _knn_insert(bd, bi, m, k, d2, j):
    # offer one point at squared distance d2 to the m <= k best so far (bd ascending)
    if m == k and d2 >= bd[k - 1]:
        return m
    t = m if m < k else k - 1
    while t > 0 and bd[t - 1] > d2:
        bd[t] = bd[t - 1]
        bi[t] = bi[t - 1]
        t -= 1
    bd[t] = d2
    bi[t] = j
    return m + 1 if m < k else m


@nb.njit(cache=True, inline="always")
def _knn_take(P, lo, hi, qx, qy, qz, bd, bi, m, k):
    # offer P[lo:hi] to the k best so far
    for j in range(lo, hi):
        dx = np.float64(P[j, 0]) - qx
        dy = np.float64(P[j, 1]) - qy
        dz = np.float64(P[j, 2]) - qz
        m = _knn_insert(bd, bi, m, k, dx * dx + dy * dy + dz * dz, j)
    return m


@nb.njit(cache=True, inline="always")
def _cell_range(ukeys, starts, rowstart, row, k0, k1):
    # the points of cells k0..k1 of x-row ``row`` (searched within the row
    # when ``rowstart`` is given: a search that stays in cache)
    if len(rowstart) > 0:
        r0 = rowstart[row]
        seg = ukeys[r0:rowstart[row + 1]]
        return starts[r0 + np.searchsorted(seg, k0)], starts[r0 + np.searchsorted(seg, k1, side="right")]
    a = np.searchsorted(ukeys, k0)
    b = np.searchsorted(ukeys, k1, side="right")
    return starts[a], starts[b]


@nb.njit(cache=True)
def _knn_rings(P, ukeys, starts, rowstart, qx, qy, qz, ix, iy, iz, nx, ny, nz, cell, k, reach, bd, bi, m, r, slack):
    # one query's k nearest, ring by ring from ring r on (the best m so far in
    # bd, bi); -1 when not settled within reach rings. ``slack``: how much
    # farther than r cells the query is from the searched block's faces
    nx * ny
    while True:
        # the shell at Chebyshev distance r: whole rows on the faces
        # |dz| = r or |dy| = r, the two end cells elsewhere
        for dz in range(-r, r + 1):
            cz = iz + dz
            if cz < 0 or cz >= nz:
                continue
            for dy in range(-r, r + 1):
                cy = iy + dy
                if cy < 0 or cy >= ny:
                    continue
                row = cy + ny * cz
                base = nx * row
                if abs(dz) == r or abs(dy) == r:
                    lo, hi = _cell_range(ukeys, starts, rowstart, row, base + max(ix - r, 0), base + min(ix + r, nx - 1))
                    m = _knn_take(P, lo, hi, qx, qy, qz, bd, bi, m, k)
                else:
                    if ix - r >= 0:
                        lo, hi = _cell_range(ukeys, starts, rowstart, row, base + ix - r, base + ix - r)
                        m = _knn_take(P, lo, hi, qx, qy, qz, bd, bi, m, k)
                    if ix + r < nx:
                        lo, hi = _cell_range(ukeys, starts, rowstart, row, base + ix + r, base + ix + r)
                        m = _knn_take(P, lo, hi, qx, qy, qz, bd, bi, m, k)
        # every point within r cells (plus the slack) of the query is in: done
        # when the k-th nearest is no farther than that
        if m == k and bd[k - 1] <= (r * cell + slack) ** 2:
            return m
        if r >= reach:
            return -1
        r += 1


@nb.njit(cache=True, parallel=True)
def knn_grid(P, ukeys, starts, rowstart, Q, qcell, qrows, qgroups, origin, nx, ny, nz, cell, k, max_ring, dist, nbr):
    """The ``k`` nearest of the points ``P`` (sorted by grid-cell key) to every
    query, exactly: the cells within ``r`` of a query's cell hold every point
    within ``r * cell`` of it, so a query is settled once its k-th nearest lies
    within the rings searched.

    Q (q, 3) sorted by cell, ``qgroups`` the boundaries of its equal-cell runs;
    qcell : (q, 3) int64 the cell of each query (cells of side ``cell`` from
    ``origin``); qrows : (q,) output row; rowstart as in :func:`radius_kernel`. The
    queries of one cell share the 27 cells around it (gathered once); one not
    settled by them searches wider rings on its own. Writes ``dist`` (q, k)
    float64 ascending distances and ``nbr`` (q, k) int64 indices into ``P``. A
    query not settled within ``max_ring`` rings (far from the points, in empty
    space) gets ``nbr[row, 0] = -2``: a tree answers those faster.
    """
    nx * ny
    reach = min(max_ring, max(nx, max(ny, nz)))
    for g in nb.prange(len(qgroups) - 1):
        g0, g1 = qgroups[g], qgroups[g + 1]
        ix, iy, iz = qcell[g0, 0], qcell[g0, 1], qcell[g0, 2]
        lo_idx = np.zeros(9, np.int64)
        hi_idx = np.zeros(9, np.int64)
        total = 0
        t = 0
        for dz in range(-1, 2):
            for dy in range(-1, 2):
                cz, cy = iz + dz, iy + dy
                if cz >= 0 and cz < nz and cy >= 0 and cy < ny:
                    row = cy + ny * cz
                    lo, hi = _cell_range(ukeys, starts, rowstart, row, nx * row + max(ix - 1, 0), nx * row + min(ix + 1, nx - 1))
                    lo_idx[t], hi_idx[t] = lo, hi
                    total += hi - lo
                t += 1
        bx = np.empty(total)
        by = np.empty(total)
        bz = np.empty(total)
        bj = np.empty(total, np.int64)
        u = 0
        for t in range(9):
            for j in range(lo_idx[t], hi_idx[t]):
                bx[u] = P[j, 0]
                by[u] = P[j, 1]
                bz[u] = P[j, 2]
                bj[u] = j
                u += 1
        bd = np.empty(k)
        bi = np.empty(k, np.int64)
        d2s = np.empty(total)
        # the previous query's k-th distance, moved by how far this query lies
        # from it, bounds this one's (triangle inequality): candidates beyond
        # it need no insertion (only when the previous one was settled here)
        prev_ok = False
        px = py = pz = pk = 0.0
        for i in range(g0, g1):
            qx = np.float64(Q[i, 0])
            qy = np.float64(Q[i, 1])
            qz = np.float64(Q[i, 2])
            for u in range(total):
                dx = bx[u] - qx
                dy_ = by[u] - qy
                dz_ = bz[u] - qz
                d2s[u] = dx * dx + dy_ * dy_ + dz_ * dz_
            tau2 = np.inf
            if prev_ok:
                tau = pk + math.sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
                tau2 = tau * tau * (1.0 + 1e-12) + 1e-300
            m = 0
            for u in range(total):
                if d2s[u] <= tau2:
                    m = _knn_insert(bd, bi, m, k, d2s[u], bj[u])
            # the block reaches one cell beyond the query's cell on every side:
            # the query is farther than that from its faces by its distance
            # to its own cell's nearest face
            fx = qx - origin[0] - ix * cell
            fy = qy - origin[1] - iy * cell
            fz = qz - origin[2] - iz * cell
            slack = max(0.0, min(min(min(fx, cell - fx), min(fy, cell - fy)), min(fz, cell - fz)))
            prev_ok = m == k and bd[k - 1] <= (cell + slack) ** 2
            if not prev_ok:
                # (what the bound cut off lies beyond the block's k nearest, which
                # it keeps: at least k of its points lie within the bound)
                m = _knn_rings(P=P, ukeys=ukeys, starts=starts, rowstart=rowstart, qx=qx, qy=qy, qz=qz, ix=ix,
                    iy=iy, iz=iz, nx=nx, ny=ny, nz=nz, cell=cell, k=k, reach=reach, bd=bd,
                    bi=bi, m=m, r=2, slack=slack)
            else:
                px, py, pz, pk = qx, qy, qz, math.sqrt(bd[k - 1])
            row = qrows[i]
            for t in range(k):
                dist[row, t] = math.sqrt(bd[t]) if t < m else np.inf
                nbr[row, t] = bi[t] if t < m else -1
            if m < 0:
                nbr[row, 0] = -2
