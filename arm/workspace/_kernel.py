"""Fused numba kernels over the chain constants (``X_BF = C0 Rz(q1) C1 ... Rz(q6) C6``).

One pass per sample computes the TCP position, its approach (z) axis and, when asked, the
Yoshikawa manipulability ``|det J|`` of the 6x6 geometric Jacobian (for a square Jacobian
``sqrt(det(J J^T)) = |det J|``, independent of the reference point and of the frame the
Jacobian is expressed in), and bins the result straight into the workspace accumulators, so
no (N, 4, 4) array is ever built.

The chain pass and the Jacobian are :mod:`arm.chain_kernel`'s (the joint axes and origins come
out of the same loop for free), shared with numeric IK.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from arm import chain_kernel
from arm.chain_kernel import chain_pass, chain_pass_trig, fill_jacobian
from arm.numba_cache import refresh

refresh(__file__, [chain_kernel])  # the kernels below compile the chain pass in


@nb.njit(cache=True, inline="always")
def _abs_det(A):
    """|det A| of a small square matrix by Gaussian elimination (A is overwritten)."""
    n = A.shape[0]
    det = 1.0
    for k in range(n):
        pivot = k
        best = abs(A[k, k])
        for r in range(k + 1, n):
            if abs(A[r, k]) > best:
                best = abs(A[r, k])
                pivot = r
        if best == 0.0:
            return 0.0
        if pivot != k:
            for c in range(n):
                tmp = A[k, c]
                A[k, c] = A[pivot, c]
                A[pivot, c] = tmp
        det *= A[k, k]
        inv = 1.0 / A[k, k]
        for r in range(k + 1, n):
            f = A[r, k] * inv
            if f != 0.0:
                for c in range(k + 1, n):
                    A[r, c] -= f * A[k, c]
    return abs(det)


@nb.njit(cache=True, inline="always")
def _cell(x, lo, inv_h, n):
    """Index of the cell holding x on a 1-D grid, or -1 outside."""
    f = (x - lo) * inv_h
    if f < 0.0:
        return -1
    i = int(f)
    return i if i < n else -1


@nb.njit(cache=True, inline="always")
def direction_bin(ax, ay, az, table):
    """Index of the nearest sphere direction through a cube-map lookup table (6, n, n)."""
    n = table.shape[1]
    bx, by, bz = abs(ax), abs(ay), abs(az)
    if bx >= by and bx >= bz:
        face = 0 if ax > 0 else 1
        m, u, v = bx, ay, az
    elif by >= bz:
        face = 2 if ay > 0 else 3
        m, u, v = by, ax, az
    else:
        face = 4 if az > 0 else 5
        m, u, v = bz, ax, ay
    iu = min(int((u / m + 1.0) * 0.5 * n), n - 1)
    iv = min(int((v / m + 1.0) * 0.5 * n), n - 1)
    return table[face, iu, iv]


@nb.njit(cache=True)
def accumulate(
    codes,
    tables,
    C,
    X_FT,
    rot_cos,
    rot_sin,
    occ_lo,
    occ_inv_h,
    occ_shape,
    occ_count,
    occ_far,
    ri_lo,
    ri_inv_h,
    ri_shape,
    ri_bits,
    ri_best,
    ri_count,
    table,
    want_manipulability,
    proj_lo,
    proj_inv_h,
    proj_n,
    proj_xy,
    proj_xz,
    proj_yz,
    stats,
):
    """Bin one chunk of joint samples into the workspace accumulators (all updated in place).

    Args:
        codes: joint sample codes, shape (N, dof) int32 (see :mod:`arm.workspace.sampling`).
        tables: cos/sin tables of the split codes, shape (4, dof, 2^11).
        C, X_FT: chain constants, shapes (dof + 1, 4, 4) and (4, 4).
        rot_cos, rot_sin: rotations about the base z axis applied to every FK result, shape
            (K,) (K = 1, angle 0, unless the workspace is symmetric about that axis: each FK
            sample then also stands for the same joint vector with q1 advanced by 2 pi r / K).
        occ_lo, ri_lo, proj_lo: lower corners of the three grids [m], shape (3,).
        occ_inv_h, occ_shape, occ_count, occ_far: occupancy grid (1 / voxel [1/m], cells per
            axis, sample count per voxel (V,), farthest point from the base origin per voxel
            (V, 4): x, y, z, r^2).
        ri_inv_h, ri_shape, ri_bits, ri_best, ri_count: reachability grid (direction bit sets
            (V', W) uint64, best manipulability (V',), sample count (V',)).
        table: cube-map direction lookup (6, n, n) int32.
        want_manipulability: compute |det J| (else ri_best stays 0); it does not change under
            a rotation about the joint 1 axis.
        proj_inv_h, proj_n, proj_xy, proj_xz, proj_yz: projection histograms (n, n).
        stats: running [min x, max x, min y, max y, min z, max z, min r^2, max r^2].
    """
    n, dof = codes.shape
    T = np.empty((3, 4))
    Z = np.empty((dof, 3))
    P_joint = np.empty((dof, 3))
    J = np.empty((6, dof))
    cs = np.empty(dof)
    sn = np.empty(dof)
    half = tables.shape[2]
    mask = half - 1
    shift = int(np.log2(half) + 0.5)
    onx, ony, onz = occ_shape[0], occ_shape[1], occ_shape[2]
    rnx, rny, rnz = ri_shape[0], ri_shape[1], ri_shape[2]
    for k in range(n):
        for i in range(dof):
            hi = codes[k, i] >> shift
            lo = codes[k, i] & mask
            ch, sh = tables[0, i, hi], tables[1, i, hi]
            cl, sl = tables[2, i, lo], tables[3, i, lo]
            cs[i] = ch * cl - sh * sl
            sn[i] = sh * cl + ch * sl
        chain_pass_trig(cs, sn, C, X_FT, T, Z, P_joint)
        m = 0.0
        if want_manipulability:
            fill_jacobian(T, Z, P_joint, J)
            m = _abs_det(J)
        x0, y0, z = T[0, 3], T[1, 3], T[2, 3]
        a0, b0, az = T[0, 2], T[1, 2], T[2, 2]
        r2 = x0 * x0 + y0 * y0 + z * z
        stats[4] = min(stats[4], z)
        stats[5] = max(stats[5], z)
        stats[6] = min(stats[6], r2)
        stats[7] = max(stats[7], r2)
        for rot in range(rot_cos.shape[0]):
            c, s = rot_cos[rot], rot_sin[rot]
            x = c * x0 - s * y0
            y = s * x0 + c * y0
            stats[0] = min(stats[0], x)
            stats[1] = max(stats[1], x)
            stats[2] = min(stats[2], y)
            stats[3] = max(stats[3], y)
            ix = _cell(x, occ_lo[0], occ_inv_h, onx)
            iy = _cell(y, occ_lo[1], occ_inv_h, ony)
            iz = _cell(z, occ_lo[2], occ_inv_h, onz)
            if ix >= 0 and iy >= 0 and iz >= 0:
                v = (ix * ony + iy) * onz + iz
                occ_count[v] += 1
                if r2 > occ_far[v, 3]:
                    occ_far[v, 0] = x
                    occ_far[v, 1] = y
                    occ_far[v, 2] = z
                    occ_far[v, 3] = r2
            px = _cell(x, proj_lo[0], proj_inv_h, proj_n)
            py = _cell(y, proj_lo[1], proj_inv_h, proj_n)
            pz = _cell(z, proj_lo[2], proj_inv_h, proj_n)
            if px >= 0 and py >= 0:
                proj_xy[px, py] += 1
            if px >= 0 and pz >= 0:
                proj_xz[px, pz] += 1
            if py >= 0 and pz >= 0:
                proj_yz[py, pz] += 1
            jx = _cell(x, ri_lo[0], ri_inv_h, rnx)
            jy = _cell(y, ri_lo[1], ri_inv_h, rny)
            jz = _cell(z, ri_lo[2], ri_inv_h, rnz)
            if jx >= 0 and jy >= 0 and jz >= 0:
                w = (jx * rny + jy) * rnz + jz
                d = direction_bin(c * a0 - s * b0, s * a0 + c * b0, az, table)
                ri_bits[w, d >> 6] |= np.uint64(1) << np.uint64(d & 63)
                ri_count[w] += 1
                if m > ri_best[w]:
                    ri_best[w] = m


@nb.njit(cache=True)
def pose_axis_jacobian(Q, C, X_FT):
    """TCP positions (N, 3), approach axes (N, 3) and Jacobians (N, 6, dof) for joint batch Q."""
    n, dof = Q.shape
    P = np.empty((n, 3))
    A = np.empty((n, 3))
    Js = np.empty((n, 6, dof))
    T = np.empty((3, 4))
    Z = np.empty((dof, 3))
    P_joint = np.empty((dof, 3))
    J = np.empty((6, dof))
    for k in range(n):
        chain_pass(Q[k], C, X_FT, T, Z, P_joint)
        fill_jacobian(T, Z, P_joint, J)
        for r in range(3):
            P[k, r] = T[r, 3]
            A[k, r] = T[r, 2]
        Js[k] = J
    return P, A, Js


@nb.njit(cache=True)
def manipulability_batch(Q, C, X_FT):
    """Yoshikawa manipulability |det J| [m^3] for each row of Q, shape (N,)."""
    n, dof = Q.shape
    out = np.empty(n)
    T = np.empty((3, 4))
    Z = np.empty((dof, 3))
    P_joint = np.empty((dof, 3))
    J = np.empty((6, dof))
    for k in range(n):
        chain_pass(Q[k], C, X_FT, T, Z, P_joint)
        fill_jacobian(T, Z, P_joint, J)
        out[k] = _abs_det(J)
    return out


@nb.njit(cache=True)
def coverage_scan(
    P_W,
    mask_bits,
    xs,
    ys,
    z,
    cos_yaw,
    sin_yaw,
    skip,
    reach,
    occ_lo,
    occ_inv_h,
    occ_shape,
    occ_count,
    ri_lo,
    ri_inv_h,
    ri_shape,
    ri_bits,
    out_reach,
    out_cone,
):
    """Coverage of zone points for every base candidate (x, y, yaw) on a grid.

    The base frame B of a candidate sits at (x, y, z) in the world W, rotated by yaw about W's z.

    Args:
        P_W: zone points [m], shape (M, 3), sorted by x.
        mask_bits: per yaw and point, the bit set of directions inside the picking cone,
            expressed in the candidate's base frame, shape (Y, M, W) uint64.
        xs, ys: candidate base positions [m], shapes (NX,), (NY,); z: base height [m].
        cos_yaw, sin_yaw: candidate yaws, shape (Y,).
        skip: candidates not to evaluate, shape (NX, NY) bool (left at 0).
        reach: no sample lies farther than this from the base origin [m]; points beyond it
            are skipped without a lookup.
        out_reach, out_cone: fractions written per candidate, shape (NX, NY, Y).
    """
    m = P_W.shape[0]
    words = ri_bits.shape[1]
    reach2 = reach * reach
    for a in range(xs.shape[0]):
        first = np.searchsorted(P_W[:, 0], xs[a] - reach)
        last = np.searchsorted(P_W[:, 0], xs[a] + reach, side="right")
        for b in range(ys.shape[0]):
            if skip[a, b]:
                continue
            for c in range(cos_yaw.shape[0]):
                cy = cos_yaw[c]
                sy = sin_yaw[c]
                reached = 0
                cone = 0
                for k in range(first, last):
                    dx = P_W[k, 0] - xs[a]
                    dy = P_W[k, 1] - ys[b]
                    pz = P_W[k, 2] - z
                    if dx * dx + dy * dy + pz * pz > reach2:
                        continue
                    px = cy * dx + sy * dy
                    py = -sy * dx + cy * dy
                    ix = _cell(px, occ_lo[0], occ_inv_h, occ_shape[0])
                    iy = _cell(py, occ_lo[1], occ_inv_h, occ_shape[1])
                    iz = _cell(pz, occ_lo[2], occ_inv_h, occ_shape[2])
                    if ix < 0 or iy < 0 or iz < 0:
                        continue
                    if occ_count[(ix * occ_shape[1] + iy) * occ_shape[2] + iz] == 0:
                        continue
                    reached += 1
                    jx = _cell(px, ri_lo[0], ri_inv_h, ri_shape[0])
                    jy = _cell(py, ri_lo[1], ri_inv_h, ri_shape[1])
                    jz = _cell(pz, ri_lo[2], ri_inv_h, ri_shape[2])
                    if jx < 0 or jy < 0 or jz < 0:
                        continue
                    w = (jx * ri_shape[1] + jy) * ri_shape[2] + jz
                    for t in range(words):
                        if ri_bits[w, t] & mask_bits[c, k, t]:
                            cone += 1
                            break
                out_reach[a, b, c] = reached / m
                out_cone[a, b, c] = cone / m
