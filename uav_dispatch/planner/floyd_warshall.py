"""All-pairs shortest paths: the paper's Floyd-Warshall planner (Figure 4) as a numba kernel.

The kernel is the blocked three-phase form of Venkataraman et al. For each block of
``TILE`` consecutive pivot vertices ``k0 <= k < k1``:

1. the diagonal tile ``D[k0:k1, k0:k1]`` runs the textbook algorithm on itself;
2. the row panel ``D[k0:k1, :]`` is relaxed through the finished diagonal tile, in parallel over
   column chunks;
3. every other row ``i`` first finishes its own part of the column panel ``D[i, k0:k1]`` (the
   textbook recurrence restricted to the block's columns) and then sweeps its whole row through
   the ``TILE`` finished row-panel rows, two rows ``i`` at a time so that each loaded row-panel
   value serves two relaxations, in column chunks that keep the row panel in L2.

Each row is handled by one thread in a fixed order, so the parallel kernel gives bit-identical
results to a serial run.

For an undirected graph (``symmetric=True``; the visibility graph is one) a second kernel
keeps only the lower triangle current, which halves the work of phase 3 and of the row panel:
``D[k, j]`` right of the block is the transpose of the column panel ``D[j, k]`` below it, so
phase 3 finishes the column panel first (each row's column part), copies it into the private
row panel, and then sweeps each row ``i`` over the columns ``j < i`` only. The rows above
the block read their pivot values ``D[i, k] = D[k, i]`` off the row panel. The upper
triangle is copied from the lower one at the end, so the table is exactly symmetric. The
successors are not symmetric, but the block through which a pair last improved is: the
kernel records that block for each entry of the lower triangle, and at the end finds a pivot
of the block from the final distances and resolves the pivots into successors (see "symmetric
kernel" below; weights that rounding could lose make it carry the successors instead). Its
distances are the same whether or not successors are kept, as for the general kernel.

``docs/DESIGN.md`` ("Kernels") holds the measurements behind these choices: 1-D row views
with loops from 0, private copies of the row panel, and no slice assignment in parallel code.

``floyd_warshall`` validates its input, drops isolated vertices (no finite off-diagonal entry in
row or column, e.g. obstacle cells), runs the kernel on the compact matrix in the front of the
output buffer and scatters the result back in place, so the only n x n arrays are ``W`` and the
outputs.
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, DTypeLike

from uav_dispatch.planner.threads import parallel_and_serial, run_serially

__all__ = [
    "CHUNK",
    "TILE",
    "floyd_warshall",
    "floyd_warshall_inplace",
    "initial_successors",
    "successor_dtype",
]

#: Pivot vertices per block. Measured on the 2-core machine (visibility graph, n = 3,600, both
#: modes; random graph, n = 6,000): 64 was 10-20 % faster than 96 or 128 and much faster than
#: 256. Bigger tiles mean fewer passes over D, but even at n = 10,000 a pass is far from memory
#: bound (64 relaxations per value read), while a bigger row panel and the per-row column part
#: (TILE^2 work per row and block) cost more. Re-measured with the micro-kernels (n = 3,500,
#: parallel, best of 2 interleaved, load average 5-6): distances 5.00 / 5.54 / 5.20 / 5.28 s and
#: successors 5.33 / 5.94 / 5.88 / 5.81 s for tiles 64 / 96 / 128 / 192, so 64 stays.
TILE = 64
#: float32 columns per sweep in phase 3 (half as many for float64): the TILE x CHUNK slice of the
#: row panel (512 KiB) stays in L2 while two rows of D stream through L1. 4096 was no better.
CHUNK = 2048
#: Rows per micro-kernel call in phase 3, distances only and with successors (the kernels
#: ``_sweep8_distances`` and ``_sweep4_successors`` are written for these).
GROUP_DIST = 8
GROUP_SUCC = 4
#: Columns per parallel work item in phase 2: small enough to balance two threads on any n.
PANEL_CHUNK = 256

_FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))
_INT_DTYPES = (np.dtype(np.int16), np.dtype(np.int32))
# Rows of W scanned at a time by the validator: bounds its temporaries to ~256 x n booleans.
_SCAN_ROWS = 256


def successor_dtype(n: int) -> np.dtype:
    """Return the narrowest successor dtype for ``n`` vertices (int16 up to 32,767, else int32)."""
    return np.dtype(np.int16) if n <= 32767 else np.dtype(np.int32)


# --------------------------------------------------------------------------- kernel pieces
@njit(cache=True)
def _diag_tile(D, N, P, PN, k0, b, code):
    """Phase 1: the textbook algorithm on the diagonal tile, through the scratch tile ``P``.

    A ``code`` below -1 (the block's code, of ``N``'s dtype) makes ``N`` record it on every
    improvement instead of the successor (the symmetric kernel's block table; see
    :func:`_resolve_row`)."""
    inf = np.inf
    succ = N.shape[0] > 0
    blocks = code < -1
    for r in range(b):
        Dr = D[k0 + r]
        for c in range(b):
            P[r, c] = Dr[k0 + c]
            if succ:
                PN[r, c] = N[k0 + r, k0 + c]
    # Row kk is copied first so the compiler sees no aliasing between it and the row updated.
    row = np.empty(b, D.dtype)
    for kk in range(b):
        Pk = P[kk]
        for c in range(b):
            row[c] = Pk[c]
        for r in range(b):
            Pr = P[r]
            a = Pr[kk]
            if r == kk or a == inf:
                continue
            PNr = PN[r]
            s = code if blocks else PNr[kk]
            for c in range(b):
                t = a + row[c]
                if t < Pr[c]:
                    Pr[c] = t
                    if succ:
                        PNr[c] = s
    for r in range(b):
        Dr = D[k0 + r]
        for c in range(b):
            Dr[k0 + c] = P[r, c]
            if succ:
                N[k0 + r, k0 + c] = PN[r, c]


@njit(cache=True)
def _row_panel(D, N, P, PN, k0, b, lo, hi, code):
    """Phase 2: relax columns ``lo:hi`` of the block's rows through the finished diagonal tile
    (``code``: as in :func:`_diag_tile`)."""
    inf = np.inf
    if hi <= lo:
        return
    succ = N.shape[0] > 0
    blocks = code < -1
    for kk in range(b):
        Rk = D[k0 + kk][lo:hi]
        for r in range(b):
            a = P[r, kk]
            if r == kk or a == inf:
                continue
            Rr = D[k0 + r][lo:hi]
            if succ:
                s = code if blocks else PN[r, kk]
                Nr = N[k0 + r][lo:hi]
                # Selects, not a branch: they vectorise (1e9 relaxations/s with the branch).
                for j in range(hi - lo):
                    Rr[j], Nr[j] = _lo_s(Rr[j], Nr[j], a + Rk[j], s)
            else:
                for j in range(hi - lo):
                    t = a + Rk[j]
                    if t < Rr[j]:
                        Rr[j] = t


@njit(cache=True)
def _column_part(Di, Ni, R, k0, b, av, sv, code):
    """Phase 3, first part: finish ``D[i, k0:k0+b]`` and record ``D[i, k]`` (and ``nxt[i, k]``)
    as step k of the textbook recurrence reads them, for the full-row sweep that follows
    (``code``: as in :func:`_diag_tile`, and then ``sv`` is not written)."""
    inf = np.inf
    succ = Ni.shape[0] > 0
    blocks = code < -1
    Dk = Di[k0 : k0 + b]
    for kk in range(b):
        a = Dk[kk]
        av[kk] = a
        if a == inf:
            continue
        Rk = R[kk][k0 : k0 + b]
        if succ:
            Nk = Ni[k0 : k0 + b]
            if blocks:
                s = code
            else:
                s = Nk[kk]
                sv[kk] = s
            for j in range(b):  # selects: see _row_panel
                Dk[j], Nk[j] = _lo_s(Dk[j], Nk[j], a + Rk[j], s)
        else:
            for j in range(b):
                t = a + Rk[j]
                if t < Dk[j]:
                    Dk[j] = t


@njit(cache=True)
def _sweep_distances(D0, D1, R, av0, av1, b, c0, c1):
    """Phase 3, second part, distances only: relax columns ``c0:c1`` of rows D0 and D1.

    The block's own columns are included: they are already closed, so the relaxation leaves
    them unchanged and the loops can run from 0 over plain 1-D views.
    """
    inf = np.inf
    X0 = D0[c0:c1]
    X1 = D1[c0:c1]
    m = c1 - c0
    for kk in range(b):
        a0 = av0[kk]
        a1 = av1[kk]
        Rk = R[kk][c0:c1]
        if a1 == inf:
            if a0 == inf:
                continue
            for j in range(m):
                t = a0 + Rk[j]
                if t < X0[j]:
                    X0[j] = t
        elif a0 == inf:
            for j in range(m):
                t = a1 + Rk[j]
                if t < X1[j]:
                    X1[j] = t
        else:
            for j in range(m):
                r = Rk[j]
                t = a0 + r
                if t < X0[j]:
                    X0[j] = t
                t = a1 + r
                if t < X1[j]:
                    X1[j] = t


@njit(cache=True)
def _sweep_successors(D0, D1, N0, N1, R, av0, av1, sv0, sv1, b, c0, c1):
    """Phase 3, second part, with successors: as ``_sweep_distances``, also setting
    ``nxt[i, j] = nxt[i, k]`` on every strict improvement."""
    inf = np.inf
    X0 = D0[c0:c1]
    X1 = D1[c0:c1]
    M0 = N0[c0:c1]
    M1 = N1[c0:c1]
    m = c1 - c0
    for kk in range(b):
        a0 = av0[kk]
        a1 = av1[kk]
        Rk = R[kk][c0:c1]
        if a1 == inf:
            if a0 == inf:
                continue
            s0 = sv0[kk]
            for j in range(m):
                t = a0 + Rk[j]
                if t < X0[j]:
                    X0[j] = t
                    M0[j] = s0
        elif a0 == inf:
            s1 = sv1[kk]
            for j in range(m):
                t = a1 + Rk[j]
                if t < X1[j]:
                    X1[j] = t
                    M1[j] = s1
        else:
            s0 = sv0[kk]
            s1 = sv1[kk]
            for j in range(m):
                r = Rk[j]
                t = a0 + r
                if t < X0[j]:
                    X0[j] = t
                    M0[j] = s0
                t = a1 + r
                if t < X1[j]:
                    X1[j] = t
                    M1[j] = s1


@njit(cache=True, inline="always")
def _lo(x, t):
    """``t`` if it is strictly smaller, else ``x``: the textbook relaxation's test, so that ties
    (even +0.0 against -0.0) keep the old value; it compiles to one vector minimum."""
    return t if t < x else x


@njit(cache=True)
def _sweep8_distances(X0, X1, X2, X3, X4, X5, X6, X7, R, a0, a1, a2, a3, a4, a5, a6, a7, b, c0, c1):
    """Phase 3 micro-kernel, distances only: relax columns ``c0:c1`` of eight rows through the
    ``b`` row-panel rows, four pivots per pass over the columns.

    Each pass loads an entry once, folds in four candidates ``a[kk] + R[kk, j]`` and stores it
    once, and each loaded ``R[kk, j]`` serves eight rows: 32 relaxations share 12 loads and 8
    stores (the two-row sweep needs 5 memory operations for every 2), so the loop is bound by
    the vector adds and minima. The minimum of the same candidates is exact in any order, so
    the distances equal the two-row sweep's bit for bit.
    """
    Y0 = X0[c0:c1]
    Y1 = X1[c0:c1]
    Y2 = X2[c0:c1]
    Y3 = X3[c0:c1]
    Y4 = X4[c0:c1]
    Y5 = X5[c0:c1]
    Y6 = X6[c0:c1]
    Y7 = X7[c0:c1]
    m = c1 - c0
    k4 = b - b % 4
    for kk in range(0, k4, 4):
        R0 = R[kk + 0][c0:c1]
        R1 = R[kk + 1][c0:c1]
        R2 = R[kk + 2][c0:c1]
        R3 = R[kk + 3][c0:c1]
        p00, p01, p02, p03 = a0[kk], a0[kk + 1], a0[kk + 2], a0[kk + 3]
        p10, p11, p12, p13 = a1[kk], a1[kk + 1], a1[kk + 2], a1[kk + 3]
        p20, p21, p22, p23 = a2[kk], a2[kk + 1], a2[kk + 2], a2[kk + 3]
        p30, p31, p32, p33 = a3[kk], a3[kk + 1], a3[kk + 2], a3[kk + 3]
        p40, p41, p42, p43 = a4[kk], a4[kk + 1], a4[kk + 2], a4[kk + 3]
        p50, p51, p52, p53 = a5[kk], a5[kk + 1], a5[kk + 2], a5[kk + 3]
        p60, p61, p62, p63 = a6[kk], a6[kk + 1], a6[kk + 2], a6[kk + 3]
        p70, p71, p72, p73 = a7[kk], a7[kk + 1], a7[kk + 2], a7[kk + 3]
        for j in range(m):
            r0 = R0[j]
            r1 = R1[j]
            r2 = R2[j]
            r3 = R3[j]
            Y0[j] = _lo(_lo(_lo(_lo(Y0[j], p00 + r0), p01 + r1), p02 + r2), p03 + r3)
            Y1[j] = _lo(_lo(_lo(_lo(Y1[j], p10 + r0), p11 + r1), p12 + r2), p13 + r3)
            Y2[j] = _lo(_lo(_lo(_lo(Y2[j], p20 + r0), p21 + r1), p22 + r2), p23 + r3)
            Y3[j] = _lo(_lo(_lo(_lo(Y3[j], p30 + r0), p31 + r1), p32 + r2), p33 + r3)
            Y4[j] = _lo(_lo(_lo(_lo(Y4[j], p40 + r0), p41 + r1), p42 + r2), p43 + r3)
            Y5[j] = _lo(_lo(_lo(_lo(Y5[j], p50 + r0), p51 + r1), p52 + r2), p53 + r3)
            Y6[j] = _lo(_lo(_lo(_lo(Y6[j], p60 + r0), p61 + r1), p62 + r2), p63 + r3)
            Y7[j] = _lo(_lo(_lo(_lo(Y7[j], p70 + r0), p71 + r1), p72 + r2), p73 + r3)
    for kk in range(k4, b):
        Rk = R[kk][c0:c1]
        p0 = a0[kk]
        p1 = a1[kk]
        p2 = a2[kk]
        p3 = a3[kk]
        p4 = a4[kk]
        p5 = a5[kk]
        p6 = a6[kk]
        p7 = a7[kk]
        for j in range(m):
            r = Rk[j]
            Y0[j] = _lo(Y0[j], p0 + r)
            Y1[j] = _lo(Y1[j], p1 + r)
            Y2[j] = _lo(Y2[j], p2 + r)
            Y3[j] = _lo(Y3[j], p3 + r)
            Y4[j] = _lo(Y4[j], p4 + r)
            Y5[j] = _lo(Y5[j], p5 + r)
            Y6[j] = _lo(Y6[j], p6 + r)
            Y7[j] = _lo(Y7[j], p7 + r)


@njit(cache=True, inline="always")
def _lo_s(x, s, t, q):
    """:func:`_lo` carrying the successor along: ``(t, q)`` on a strict improvement."""
    if t < x:
        return t, q
    return x, s


@njit(cache=True)
def _sweep4_successors(
    X0, X1, X2, X3, M0, M1, M2, M3, R, a0, a1, a2, a3, s0, s1, s2, s3, b, c0, c1, m0
):
    """The four-row form of :func:`_sweep_successors`: relax columns ``c0:c1`` of four rows
    through the ``b`` row-panel rows, four pivots per pass, setting ``nxt[i, j] = nxt[i, k]``
    on every strict improvement. The pivots of a pass are tested in order, each with a strict
    comparison, so the result is the textbook order's: the minimum, with the successor of the
    first pivot that reaches it. (A tree that reduced the four candidates in pairs first did
    not vectorise on AVX2: 4.2e9 against 11.1e9 relaxations/s on one core.)

    The successors of columns ``c0:c1`` are ``M[m0 : m0 + c1 - c0]`` (``m0 = c0`` for a
    successor row). The symmetric kernel records winners with it: ``M`` its chunk-relative
    scratch rows in ``D``'s dtype (``m0 = 0``) and every ``s`` the pivot numbers."""
    Y0 = X0[c0:c1]
    Y1 = X1[c0:c1]
    Y2 = X2[c0:c1]
    Y3 = X3[c0:c1]
    m = c1 - c0
    Z0 = M0[m0 : m0 + m]
    Z1 = M1[m0 : m0 + m]
    Z2 = M2[m0 : m0 + m]
    Z3 = M3[m0 : m0 + m]
    k4 = b - b % 4
    for kk in range(0, k4, 4):
        R0 = R[kk][c0:c1]
        R1 = R[kk + 1][c0:c1]
        R2 = R[kk + 2][c0:c1]
        R3 = R[kk + 3][c0:c1]
        p00, p01, p02, p03 = a0[kk], a0[kk + 1], a0[kk + 2], a0[kk + 3]
        p10, p11, p12, p13 = a1[kk], a1[kk + 1], a1[kk + 2], a1[kk + 3]
        p20, p21, p22, p23 = a2[kk], a2[kk + 1], a2[kk + 2], a2[kk + 3]
        p30, p31, p32, p33 = a3[kk], a3[kk + 1], a3[kk + 2], a3[kk + 3]
        q00, q01, q02, q03 = s0[kk], s0[kk + 1], s0[kk + 2], s0[kk + 3]
        q10, q11, q12, q13 = s1[kk], s1[kk + 1], s1[kk + 2], s1[kk + 3]
        q20, q21, q22, q23 = s2[kk], s2[kk + 1], s2[kk + 2], s2[kk + 3]
        q30, q31, q32, q33 = s3[kk], s3[kk + 1], s3[kk + 2], s3[kk + 3]
        for j in range(m):
            r0 = R0[j]
            r1 = R1[j]
            r2 = R2[j]
            r3 = R3[j]
            y, z = _lo_s(Y0[j], Z0[j], p00 + r0, q00)
            y, z = _lo_s(y, z, p01 + r1, q01)
            y, z = _lo_s(y, z, p02 + r2, q02)
            Y0[j], Z0[j] = _lo_s(y, z, p03 + r3, q03)
            y, z = _lo_s(Y1[j], Z1[j], p10 + r0, q10)
            y, z = _lo_s(y, z, p11 + r1, q11)
            y, z = _lo_s(y, z, p12 + r2, q12)
            Y1[j], Z1[j] = _lo_s(y, z, p13 + r3, q13)
            y, z = _lo_s(Y2[j], Z2[j], p20 + r0, q20)
            y, z = _lo_s(y, z, p21 + r1, q21)
            y, z = _lo_s(y, z, p22 + r2, q22)
            Y2[j], Z2[j] = _lo_s(y, z, p23 + r3, q23)
            y, z = _lo_s(Y3[j], Z3[j], p30 + r0, q30)
            y, z = _lo_s(y, z, p31 + r1, q31)
            y, z = _lo_s(y, z, p32 + r2, q32)
            Y3[j], Z3[j] = _lo_s(y, z, p33 + r3, q33)
    for kk in range(k4, b):
        Rk = R[kk][c0:c1]
        p0, p1, p2, p3 = a0[kk], a1[kk], a2[kk], a3[kk]
        q0, q1, q2, q3 = s0[kk], s1[kk], s2[kk], s3[kk]
        for j in range(m):
            r = Rk[j]
            Y0[j], Z0[j] = _lo_s(Y0[j], Z0[j], p0 + r, q0)
            Y1[j], Z1[j] = _lo_s(Y1[j], Z1[j], p1 + r, q1)
            Y2[j], Z2[j] = _lo_s(Y2[j], Z2[j], p2 + r, q2)
            Y3[j], Z3[j] = _lo_s(Y3[j], Z3[j], p3 + r, q3)


@njit(cache=True)
def _sweep8_rows(D, R, AV, rows, b, c0, c1):
    """:func:`_sweep8_distances` on the eight rows ``rows`` of ``D``."""
    i0, i1, i2, i3, i4, i5, i6, i7 = (
        rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6], rows[7]
    )  # fmt: skip
    _sweep8_distances(
        D[i0], D[i1], D[i2], D[i3], D[i4], D[i5], D[i6], D[i7],
        R, AV[i0], AV[i1], AV[i2], AV[i3], AV[i4], AV[i5], AV[i6], AV[i7], b, c0, c1,
    )  # fmt: skip


@njit(cache=True)
def _outer_group(D, N, R, AV, SV, k0, b, t0, chunk, no_code):
    """Phase 3 for the ``GROUP_DIST`` (distances) or ``GROUP_SUCC`` (successors) rows outside
    the block that come ``t0``-th and on, through the micro-kernels (``no_code``: -1 of
    ``N``'s dtype, see :func:`_diag_tile`)."""
    n = D.shape[0]
    succ = N.shape[0] > 0
    g = GROUP_SUCC if succ else GROUP_DIST
    rows = np.empty(g, np.int64)
    for r in range(g):
        t = t0 + r
        rows[r] = t if t < k0 else t + b
    no_row = N.reshape(-1)[:0]
    for r in range(g):
        i = rows[r]
        _column_part(D[i], N[i] if succ else no_row, R, k0, b, AV[i], SV[i], no_code)
    for c0 in range(0, n, chunk):
        c1 = min(c0 + chunk, n)
        if succ:
            i0, i1, i2, i3 = rows[0], rows[1], rows[2], rows[3]
            _sweep4_successors(
                D[i0], D[i1], D[i2], D[i3], N[i0], N[i1], N[i2], N[i3],
                R, AV[i0], AV[i1], AV[i2], AV[i3], SV[i0], SV[i1], SV[i2], SV[i3], b, c0, c1, c0,
            )  # fmt: skip
        else:
            _sweep8_rows(D, R, AV, rows, b, c0, c1)


@njit(cache=True)
def _outer_rows(D, N, R, AV, SV, INF, k0, b, i0, i1, chunk, no_code):
    """Phase 3 for rows ``i0`` and ``i1`` of the block starting at ``k0`` (``i1 < 0``: i0 only;
    ``no_code``: as in :func:`_outer_group`)."""
    n = D.shape[0]
    succ = N.shape[0] > 0
    no_row = N.reshape(-1)[:0]
    N0 = N[i0] if succ else no_row
    _column_part(D[i0], N0, R, k0, b, AV[i0], SV[i0], no_code)
    if i1 >= 0:
        D1 = D[i1]
        N1 = N[i1] if succ else no_row
        av1 = AV[i1]
        sv1 = SV[i1]
        _column_part(D1, N1, R, k0, b, av1, sv1, no_code)
    else:
        # A lone row: the partner's pivot values are all inf, so only row i0 is touched.
        D1 = D[i0]
        N1 = N0
        av1 = INF
        sv1 = SV[i0]
    for c0 in range(0, n, chunk):
        c1 = min(c0 + chunk, n)
        if succ:
            _sweep_successors(D[i0], D1, N0, N1, R, AV[i0], av1, SV[i0], sv1, b, c0, c1)
        else:
            _sweep_distances(D[i0], D1, R, AV[i0], av1, b, c0, c1)


def _fw_blocked_impl(D, N, tile, chunk):
    # Parallel code: explicit loops only. A slice assignment here was fused with the following
    # prange loop by numba and gave wrong distances (measured; see ``docs/DESIGN.md``).
    n = D.shape[0]
    B = min(tile, n)
    P = np.empty((B, B), D.dtype)
    PN = np.empty((B, B), N.dtype)
    R = np.empty((B, n), D.dtype)
    AV = np.empty((n, B), D.dtype)
    SV = np.empty((n, B), N.dtype)
    INF = np.empty(B, D.dtype)
    for kk in range(B):
        INF[kk] = np.inf
    # No block code (-1, of N's dtype like a successor, so the selects keep one type).
    NO_CODE = np.empty(1, N.dtype)
    NO_CODE[0] = -1
    no_code = NO_CODE[0]
    n_panel = (n + PANEL_CHUNK - 1) // PANEL_CHUNK
    for k0 in range(0, n, B):
        k1 = min(k0 + B, n)
        b = k1 - k0
        _diag_tile(D, N, P, PN, k0, b, no_code)
        for c in prange(n_panel):
            lo = c * PANEL_CHUNK
            hi = min(lo + PANEL_CHUNK, n)
            _row_panel(D, N, P, PN, k0, b, lo, min(hi, k0), no_code)
            _row_panel(D, N, P, PN, k0, b, max(lo, k1), hi, no_code)
        # The row panel does not change in phase 3; a private copy lets the sweeps vectorise.
        for r in range(b):
            Dr = D[k0 + r]
            Rr = R[r]
            for j in range(n):
                Rr[j] = Dr[j]
        # The rows outside the block, in groups for the micro-kernels; the last group may be
        # short and goes through the two-row sweep.
        m = n - b
        g = GROUP_SUCC if N.shape[0] > 0 else GROUP_DIST
        for p in prange((m + g - 1) // g):
            t0 = g * p
            if t0 + g <= m:
                _outer_group(D, N, R, AV, SV, k0, b, t0, chunk, no_code)
            else:
                for t in range(t0, m, 2):
                    i0 = t if t < k0 else t + b
                    i1 = -1
                    if t + 1 < m:
                        i1 = t + 1 if t + 1 < k0 else t + 1 + b
                    _outer_rows(D, N, R, AV, SV, INF, k0, b, i0, i1, chunk, no_code)


# --------------------------------------------------------------------------- symmetric kernel
# Only the lower triangle (j < i) of D and N is kept current. Successors come one of two ways.
#
# The block table (``blocks``; whenever _block_table_resolves accepts the weights): N records
# for each entry the block of its last improvement, as the code -2 - q for block q (a direct
# edge keeps j, no path -1). Phase 3 is then the distances' 8-row sweep plus one compare per
# entry and block (_record_block). After the last block, each code becomes a pivot of that
# block found from the final distances (_pivots_from_blocks), and each row's pivots resolve
# into successors (_resolve_row): nxt[i, j] = nxt[i, k].
#
# Carried successors (otherwise): Q[i, j] holds nxt[j, i] for j < i, the successor the other
# way round: when the pair (i, j) improves through k, nxt[i, j] becomes nxt[i, k] (a value per
# row and pivot, as in the general kernel) and nxt[j, i] becomes nxt[j, k], a value per column
# and pivot: the successor panel RS[kk, j] = nxt[j, k0 + kk], which is read like the row panel
# R.
@njit(cache=True)
def _mirror_diagonal_tile(D, N, Q, k0, b, blocks):
    """Fill the diagonal tile's upper triangle from the lower one (``N`` from ``Q``, or with
    ``blocks`` from ``N``'s own lower triangle, see :func:`_mirrored_pivot`)."""
    succ = N.shape[0] > 0
    for r in range(b):
        Dr = D[k0 + r]
        for c in range(r + 1, b):
            Dr[k0 + c] = D[k0 + c, k0 + r]
            if succ:
                if blocks:
                    N[k0 + r, k0 + c] = _mirrored_pivot(N[k0 + c, k0 + r], k0 + r, k0 + c)
                else:
                    N[k0 + r, k0 + c] = Q[k0 + c, k0 + r]


@njit(cache=True)
def _keep_upper_successors(N, Q, k0, b):
    """After phase 1: the diagonal tile's upper successors ``nxt[k0 + r, k0 + c]`` into ``Q``."""
    for r in range(b):
        Nr = N[k0 + r]
        for c in range(r + 1, b):
            Q[k0 + c, k0 + r] = Nr[k0 + c]


@njit(cache=True)
def _row_panel_lower(D, N, Q, P, PN, k0, b, lo, hi):
    """Phase 2 with successors on the lower triangle: :func:`_row_panel` on columns
    ``lo:hi`` (left of the block), also setting ``nxt[j, k] = nxt[j, k']`` in ``Q``."""
    inf = np.inf
    if hi <= lo:
        return
    for kk in range(b):
        Rk = D[k0 + kk][lo:hi]
        Qk = Q[k0 + kk][lo:hi]
        for r in range(b):
            a = P[r, kk]
            if r == kk or a == inf:
                continue
            Rr = D[k0 + r][lo:hi]
            s = PN[r, kk]
            Nr = N[k0 + r][lo:hi]
            Qr = Q[k0 + r][lo:hi]
            for j in range(hi - lo):
                t = a + Rk[j]
                if t < Rr[j]:
                    Rr[j] = t
                    Nr[j] = s
                    Qr[j] = Qk[j]


@njit(cache=True)
def _column_part_lower(Di, Ni, Qi, R, RS, k0, b, av, sv):
    """:func:`_column_part` with successors for a row below the block, also setting
    ``nxt[k, i]`` in ``Q`` from the successor panel."""
    inf = np.inf
    Dk = Di[k0 : k0 + b]
    Nk = Ni[k0 : k0 + b]
    Qk = Qi[k0 : k0 + b]
    for kk in range(b):
        a = Dk[kk]
        av[kk] = a
        s = Nk[kk]
        sv[kk] = s
        if a == inf:
            continue
        Rk = R[kk][k0 : k0 + b]
        Sk = RS[kk][k0 : k0 + b]
        for j in range(b):
            t = a + Rk[j]
            if t < Dk[j]:
                Dk[j] = t
                Nk[j] = s
                Qk[j] = Sk[j]


@njit(cache=True)
def _sweep_successors_lower(D0, D1, N0, N1, Q0, Q1, R, RS, av0, av1, sv0, sv1, b, c0, c1):
    """Phase 3 with successors on the lower triangle: :func:`_sweep_successors`, also
    setting ``nxt[j, i] = nxt[j, k]`` in ``Q`` from the successor panel."""
    inf = np.inf
    X0 = D0[c0:c1]
    X1 = D1[c0:c1]
    M0 = N0[c0:c1]
    M1 = N1[c0:c1]
    P0 = Q0[c0:c1]
    P1 = Q1[c0:c1]
    m = c1 - c0
    for kk in range(b):
        a0 = av0[kk]
        a1 = av1[kk]
        s0 = sv0[kk]
        s1 = sv1[kk]
        Rk = R[kk][c0:c1]
        Sk = RS[kk][c0:c1]
        if a0 == inf and a1 == inf:
            continue
        for j in range(m):
            r = Rk[j]
            t = a0 + r
            if t < X0[j]:
                X0[j] = t
                M0[j] = s0
                P0[j] = Sk[j]
            t = a1 + r
            if t < X1[j]:
                X1[j] = t
                M1[j] = s1
                P1[j] = Sk[j]


@njit(cache=True)
def _apply_winners(Ni, Qi, W, sv, RS, c0, c1, idx):
    """Write the successors of the entries ``c0:c1`` of row ``i`` that a pivot improved:
    ``nxt[i, j] = nxt[i, k]`` (``sv[kk]``) and ``nxt[j, i] = nxt[j, k]`` (``RS[kk, j]``), and
    reset the winners to -1.

    The improved entries are listed first, without a branch, in the scratch ``idx``: which
    entries improved is close to random, and a branch per entry mispredicted (1.3-1.9x slower
    in isolation at 2-60 % improved entries)."""
    count = 0
    for j in range(c1 - c0):
        idx[count] = j
        count += W[j] >= 0
    for t in range(count):
        j = idx[t]
        kk = int(W[j])
        Ni[c0 + j] = sv[kk]
        Qi[c0 + j] = RS[kk, c0 + j]
        W[j] = -1


@njit(cache=True)
def _symmetric_group(D, N, Q, R, RS, AV, SV, INF, IDS, code, k0, b, t0, m, chunk):
    """Phase 3 of the symmetric kernel for the rows outside the block that come ``t0``-th to
    ``t0 + GROUP_DIST - 1``-th (of ``m``), over the columns left of the group's last row.

    With successors, a ``code`` below -1 makes ``N`` the block table: every entry this pass
    improves gets ``code`` (see :func:`_resolve_row`); otherwise the successors are carried
    (``Q``). The few columns past a row's own diagonal that the group's shared extent also
    relaxes lie in the upper triangle, which is never read and is overwritten at the end."""
    g = GROUP_DIST
    succ = N.shape[0] > 0
    blocks = succ and code < -1
    carried = succ and not blocks
    rows = np.empty(g, np.int64)
    count = min(g, m - t0)
    for r in range(count):
        t = t0 + r
        rows[r] = t if t < k0 else t + b
    # Columns j < i of the last row i (D[i, i] stays 0).
    c_end = rows[count - 1]
    width = min(chunk, c_end)
    if carried and count == g:
        # The winners' scratch rows: -1 (no pivot), as _apply_winners leaves them.
        WIN = np.empty((g, width), D.dtype)
        for r in range(g):
            for j in range(width):
                WIN[r, j] = -1
        IDX = np.empty(width, np.int64)
    if blocks:
        OLD = np.empty((count, width), D.dtype)
    for c0 in range(0, c_end, chunk):
        c1 = min(c0 + chunk, c_end)
        if carried and count == g:
            for r in range(0, g, 4):
                i0, i1, i2, i3 = rows[r], rows[r + 1], rows[r + 2], rows[r + 3]
                # The winners: the successor micro-kernel with the pivot numbers as the
                # "successors" and the scratch rows (chunk-relative) as the table.
                _sweep4_successors(
                    D[i0], D[i1], D[i2], D[i3], WIN[r], WIN[r + 1], WIN[r + 2], WIN[r + 3],
                    R, AV[i0], AV[i1], AV[i2], AV[i3], IDS, IDS, IDS, IDS, b, c0, c1, 0,
                )  # fmt: skip
            for r in range(g):
                i = rows[r]
                _apply_winners(N[i], Q[i], WIN[r], SV[i], RS, c0, c1, IDX)
            continue
        if carried:
            for r in range(0, count, 2):
                i0 = rows[r]
                i1 = rows[r + 1] if r + 1 < count else i0
                av1 = AV[i1] if r + 1 < count else INF
                _sweep_successors_lower(
                    D[i0], D[i1], N[i0], N[i1], Q[i0], Q[i1], R, RS,
                    AV[i0], av1, SV[i0], SV[i1], b, c0, c1,
                )  # fmt: skip
            continue
        if blocks:
            for r in range(count):
                OLD[r, : c1 - c0] = D[rows[r], c0:c1]
        if count == g:
            _sweep8_rows(D, R, AV, rows, b, c0, c1)
        else:
            for r in range(0, count, 2):
                i0 = rows[r]
                i1 = rows[r + 1] if r + 1 < count else i0
                av1 = AV[i1] if r + 1 < count else INF
                _sweep_distances(D[i0], D[i1], R, AV[i0], av1, b, c0, c1)
        if blocks:
            for r in range(count):
                i = rows[r]
                _record_block(D[i], N[i], OLD[r], code, c0, c1)


@njit(cache=True)
def _record_block(Di, Ni, old, code, c0, c1):
    """``N[i, j] = code`` where the sweep lowered ``D[i, j]`` below ``old`` (columns c0:c1)."""
    X = Di[c0:c1]
    M = Ni[c0:c1]
    for j in range(c1 - c0):
        # Read into a local first: the select on the loaded value vectorises (0.15 ns per
        # entry against 0.6 ns for ``code if ... else M[j]``, one core).
        m = M[j]
        M[j] = code if X[j] < old[j] else m


@njit(cache=True)
def _symmetric_panels(D, Q, PN, R, RS, k0, b, k1, carried):
    """Phase 3, set-up: the private row panel ``R`` and (``carried`` successors) the
    successor panel ``RS`` left of and inside the block (the column panel below is not
    finished yet)."""
    for r in range(b):
        Dr = D[k0 + r]
        Rr = R[r]
        for j in range(k1):
            Rr[j] = Dr[j]
        if carried:
            Qr = Q[k0 + r]
            Sr = RS[r]
            for j in range(k0):
                Sr[j] = Qr[j]
            for c in range(b):
                Sr[k0 + c] = PN[c, r]


@njit(cache=True)
def _symmetric_transposed_panels(D, N, R, RS, AV, SV, k0, b, k1, carried):
    """Phase 3, set-up: the panels right of the block are the finished column panel
    transposed, and the rows above the block read their pivot values off them
    (``D[i, k] = D[k, i]``, ``nxt[i, k]`` from the successor panel)."""
    n = D.shape[0]
    for j in range(k1, n):
        Dj = D[j]
        for r in range(b):
            R[r, j] = Dj[k0 + r]
        if carried:
            Nj = N[j]
            for r in range(b):
                RS[r, j] = Nj[k0 + r]
    for i in range(k0):
        Ai = AV[i]
        for r in range(b):
            Ai[r] = R[r, i]
        if carried:
            Si = SV[i]
            for r in range(b):
                Si[r] = RS[r, i]


@njit(cache=True, inline="always")
def _mirrored_pivot(v, j, i):
    """Entry ``(j, i)`` of the block table from entry ``(i, j)``: the same block code (the
    pair improved together), ``-1`` for no path, and ``i`` (the column) for a direct edge,
    marked ``j`` at ``(i, j)``."""
    return i if v == j else v


@njit(cache=True)
def _transpose_band(src, dst, p, B, lower, blocks):
    """``dst[i, j] = src[j, i]`` for the rows ``i`` of band ``p`` (``B`` rows) and the
    columns ``j < i`` (``lower``) or ``j > i``, tile by tile so that the transposed reads stay
    in cache (column reads across whole rows cost a cache line per entry); ``blocks``: through
    :func:`_mirrored_pivot`."""
    n = src.shape[0]
    i0 = p * B
    i1 = min(i0 + B, n)
    j_start, j_stop = (0, i1) if lower else (i0, n)
    for j0 in range(j_start, j_stop, B):
        j1 = min(j0 + B, j_stop)
        for i in range(i0, i1):
            di = dst[i]
            lo, hi = (j0, min(j1, i)) if lower else (max(j0, i + 1), j1)
            if blocks:
                for j in range(lo, hi):
                    di[j] = _mirrored_pivot(src[j, i], i, j)
            else:
                for j in range(lo, hi):
                    di[j] = src[j, i]


@njit(cache=True)
def _block_pivot(Di, Dj, i, j, k0, b):
    """A pivot of block ``k0:k0+b`` for ``(i, j)``, from the final distances: the first
    ``k`` (not ``i`` or ``j``) with ``D[i, k] + D[k, j] <= D[i, j]``; -1 if there is none."""
    d = Di[j]
    for k in range(k0, k0 + b):
        if Di[k] + Dj[k] <= d and k != i and k != j:
            return k
    return -1


@njit(cache=True)
def _pivots_from_blocks(D, N, p, B):
    """Replace the block codes in the lower triangle of band ``p`` (``B`` rows) of the block
    table with pivots (:func:`_block_pivot`; a code stays where there is none), tile by tile
    so that the rows ``D[j]`` read stay in cache (row by row, each entry read a row of D from
    memory: 50 ns per entry). ``D`` is the full, final table."""
    n = D.shape[0]
    i0 = p * B
    i1 = min(i0 + B, n)
    for j0 in range(0, i1, B):
        j1 = min(j0 + B, i1)
        for i in range(i0, i1):
            Di = D[i]
            Ni = N[i]
            for j in range(j0, min(j1, i)):
                code = Ni[j]
                if code < -1:
                    k0 = (-2 - code) * B
                    k = _block_pivot(Di, D[j], i, j, k0, min(B, n - k0))
                    if k >= 0:
                        Ni[j] = k


@njit(cache=True)
def _resolve_row(Ni, state, stack):
    """Turn row ``i`` of the pivot table into successors, in place; False if it does not
    resolve (it always does under :func:`_block_table_resolves`).

    ``Ni[j]`` is ``j`` for a direct edge (``i`` on the diagonal), ``-1`` for no path, else a
    pivot ``k`` of ``(i, j)`` (:func:`_pivots_from_blocks`), and ``nxt[i, j] = nxt[i, k]``:
    each entry follows its chain of pivots, each strictly closer to ``i``, to a direct edge,
    and every entry on the chain gets that edge's end. ``state``: 0 not seen, 1 on the
    chain, 2 resolved."""
    n = Ni.shape[0]
    for j in range(n):
        state[j] = 0
    for j in range(n):
        if state[j] == 2:
            continue
        top = 0
        x = j
        while True:
            v = Ni[x]
            if v < -1:
                return False  # a block code left: no pivot passed the test
            if v < 0 or v == x:  # no path, or a direct edge: x is its own successor entry
                state[x] = 2
                break
            state[x] = 1
            stack[top] = x
            top += 1
            if state[v] == 1:
                return False  # a cycle of pivots (ruled out by the descent)
            x = v
            if state[x] == 2:
                break
        value = Ni[x]
        if top > 0 and value < 0:
            return False  # a path through a vertex that has none
        for t in range(top):
            Ni[stack[t]] = value
            state[stack[t]] = 2
    return True


def _fw_symmetric_impl(D, N, tile, chunk, blocks):
    # Parallel code: explicit loops only (see _fw_blocked_impl). Returns the number of rows
    # whose block table did not resolve (0 without successors or ``blocks``).
    n = D.shape[0]
    succ = N.shape[0] > 0
    blocks = blocks and succ
    carried = succ and not blocks
    B = min(tile, n)
    m_carried = n if carried else 0
    Q = np.empty((m_carried, m_carried), N.dtype)
    P = np.empty((B, B), D.dtype)
    PN = np.empty((B, B), N.dtype)
    R = np.empty((B, n), D.dtype)
    RS = np.empty((B if carried else 0, n), N.dtype)
    AV = np.empty((n, B), D.dtype)
    SV = np.empty((m_carried, B), N.dtype)
    sv_dummy = np.empty(B, N.dtype)
    no_row = N.reshape(-1)[:0]
    INF = np.empty(B, D.dtype)
    IDS = np.empty(B, D.dtype)
    # The block's code in the block table (0 when there is none), of N's dtype.
    CODE = np.empty(1, N.dtype)
    for kk in range(B):
        INF[kk] = np.inf
        IDS[kk] = kk
    bands = (n + B - 1) // B
    if carried:
        for p in prange(bands):
            _transpose_band(N, Q, p, B, True, False)
    for k0 in range(0, n, B):
        k1 = min(k0 + B, n)
        b = k1 - k0
        CODE[0] = -2 - k0 // B if blocks else 0
        code = CODE[0]
        _mirror_diagonal_tile(D, N, Q, k0, b, blocks)
        _diag_tile(D, N, P, PN, k0, b, code)
        if carried:
            _keep_upper_successors(N, Q, k0, b)
        # Phase 2 on the lower triangle only: the block's rows left of the block. Right of it
        # the row panel is the transpose of the column panel, which phase 3 finishes first.
        n_panel = (k0 + PANEL_CHUNK - 1) // PANEL_CHUNK
        for c in prange(n_panel):
            lo = c * PANEL_CHUNK
            hi = min(lo + PANEL_CHUNK, k0)
            if carried:
                _row_panel_lower(D, N, Q, P, PN, k0, b, lo, hi)
            else:
                _row_panel(D, N, P, PN, k0, b, lo, hi, code)
        _symmetric_panels(D, Q, PN, R, RS, k0, b, k1, carried)
        # The column panel below the block, row by row, recording each row's pivot values.
        for i in prange(k1, n):
            if carried:
                _column_part_lower(D[i], N[i], Q[i], R, RS, k0, b, AV[i], SV[i])
            else:
                _column_part(D[i], N[i] if succ else no_row, R, k0, b, AV[i], sv_dummy, code)
        _symmetric_transposed_panels(D, N, R, RS, AV, SV, k0, b, k1, carried)
        # Row i's work grows with i: each task takes one group from each end.
        m = n - b
        groups = (m + GROUP_DIST - 1) // GROUP_DIST
        for p in prange((groups + 1) // 2):
            _symmetric_group(
                D, N, Q, R, RS, AV, SV, INF, IDS, code, k0, b, GROUP_DIST * p, m, chunk
            )
            q = groups - 1 - p
            if q != p:
                _symmetric_group(
                    D, N, Q, R, RS, AV, SV, INF, IDS, code, k0, b, GROUP_DIST * q, m, chunk
                )
    # The upper triangle from the lower one.
    for p in prange(bands):
        _transpose_band(D, D, p, B, False, False)
        if carried:
            _transpose_band(Q, N, p, B, False, False)
    bad = np.zeros(bands, np.int64)
    if blocks:
        # Pivots from the final distances on the lower triangle (the pivot of (i, j) is that
        # of (j, i)), band p's work growing with p: one band from each end per task.
        for p in prange((bands + 1) // 2):
            _pivots_from_blocks(D, N, p, B)
            if bands - 1 - p != p:
                _pivots_from_blocks(D, N, bands - 1 - p, B)
        for p in prange(bands):
            _transpose_band(N, N, p, B, False, True)
        for p in prange(bands):
            state = np.empty(n, np.uint8)
            stack = np.empty(n, np.int64)
            for i in range(p * B, min(p * B + B, n)):
                if not _resolve_row(N[i], state, stack):
                    bad[p] += 1
    return bad.sum()


#: The symmetric kernel (``N`` of shape (0, 0): distances only), parallel and serial.
_fw_symmetric, _fw_symmetric_serial = parallel_and_serial(_fw_symmetric_impl)


#: The parallel kernel (``N`` of shape (0, 0) means distances only) and the same source compiled
#: serially, for small matrices: a parallel region costs a thread wake-up, and on a busy machine
#: a sleeping worker made a 340-vertex run (a 20x20 field reset) take 60-190 ms instead of 8 ms.
#: Tests require bit-identical results from both and from an uncached serial twin.
_fw_blocked, _fw_blocked_serial = parallel_and_serial(_fw_blocked_impl)
#: Below this many vertices the serial kernel runs. Measured with
#: ``uav_dispatch/tools/benchmarks/crossover.py`` once each compile had its own cache entry
#: (load average 0.8-1.4): serial / parallel 1.21 at 156 vertices, 1.34 at 429, 1.80 at 924 and
#: 2.2-2.3 at 1,500-2,400 as found; with the other core kept busy 0.38-0.71 at every size (no
#: free core to gain, and a sleeping worker costs milliseconds). The switch sits where the idle
#: gain is large and a worker's wake-up is small beside the run.
SERIAL_BELOW = 1024
#: From this many vertices the symmetric kernel keeps successors in the block table (where
#: the weights allow it), below it it carries them: the block table's O(n^2) passes cost more
#: than they save on small tables. Measured on the paper's fields (serial below 1,024, AMD
#: EPYC, load 0.9-1.4, median of 7): 0.38 / 5.6 / 55.8 / 153 ms for the block table against
#: 0.26 / 4.6 / 53.6 / 172 ms carried at 80 / 300 / 800 / 1,500 vertices.
BLOCK_TABLE_FROM = 1024
#: Below this many rows the O(n^2) helpers (gather, successor set-up and remap) run their
#: serial compiles. Measured as above: serial / parallel 1.6-2.4 at 429-924 rows and 1.7-3.7 at
#: 1,500-2,400 as found, but 0.06-0.8 at 1,500-2,400 with the other core busy, where a
#: memory-bound pass of a few milliseconds met a sleeping worker (about 8 ms). The parallel
#: compiles start at 2,048, where the pass is long enough to pay for that risk.
HELPERS_SERIAL_BELOW = 2048


def _init_successors_impl(D, N):
    n = D.shape[0]
    inf = np.inf
    for i in prange(n):
        Di = D[i]
        Ni = N[i]
        for j in range(n):
            Ni[j] = j if Di[j] < inf else -1
        Ni[i] = i


_init_successors_kernel, _init_successors_serial = parallel_and_serial(_init_successors_impl)


def _init_successors(D: np.ndarray, N: np.ndarray) -> None:
    serial = run_serially(D.shape[0], HELPERS_SERIAL_BELOW)
    (_init_successors_serial if serial else _init_successors_kernel)(D, N)


@njit(cache=True)
def _fill_row(flat, base, n, fill, r, diag):
    for c in range(n):
        flat[base + c] = fill
    flat[base + r] = diag


def _remap_successors_impl(N, idx):
    """Turn compact vertex indices in ``N`` into full ones (``-1`` stays)."""
    m = N.shape[0]
    for a in prange(m):
        Na = N[a]
        for b in range(m):
            v = Na[b]
            if v >= 0:
                Na[b] = idx[v]


_remap_successors_kernel, _remap_successors_serial = parallel_and_serial(_remap_successors_impl)


def _remap_successors(N: np.ndarray, idx: np.ndarray) -> None:
    serial = run_serially(N.shape[0], HELPERS_SERIAL_BELOW)
    (_remap_successors_serial if serial else _remap_successors_kernel)(N, idx)


@njit(cache=True)
def _expand_inplace(flat, n, idx, fill, diag_is_index):
    """Scatter the compact m x m matrix at the front of ``flat`` to its n x n layout, in place.

    Entry (a, b) moves from ``a * m + b`` to ``idx[a] * n + idx[b]``, never to a lower position,
    so walking the compact matrix backwards never overwrites an entry not yet moved. Dropped
    rows and columns get ``fill``; a dropped vertex's diagonal gets its own index when
    ``diag_is_index`` (successors), else 0 (distances).
    """
    m = idx.size
    filled_from = n
    for a in range(m - 1, -1, -1):
        ra = idx[a]
        for r in range(ra + 1, filled_from):
            _fill_row(flat, r * n, n, fill, r, r if diag_is_index else 0)
        base = ra * n
        src = a * m
        c = n - 1
        for b in range(m - 1, -1, -1):
            cb = idx[b]
            while c > cb:
                flat[base + c] = fill
                c -= 1
            flat[base + cb] = flat[src + b]
            c = cb - 1
        while c >= 0:
            flat[base + c] = fill
            c -= 1
        filled_from = ra
    for r in range(filled_from):
        _fill_row(flat, r * n, n, fill, r, r if diag_is_index else 0)


# --------------------------------------------------------------------------- validation
def _check_float_dtype(dtype: object) -> np.dtype:
    try:
        dt = np.dtype(dtype)  # type: ignore[call-overload]
    except TypeError:
        raise TypeError(f"dtype must be float32 or float64, got {dtype!r}") from None
    if dt not in _FLOAT_DTYPES:
        raise ValueError(f"dtype must be float32 or float64, got {dt}")
    return dt


def _as_weight_matrix(W: object, name: str = "W") -> np.ndarray:
    """Return ``W`` as a square float array after checking its type and shape (not its values).

    float32 and float64 arrays are returned as they are (no copy); other real dtypes are
    converted to float64.

    Raises:
        TypeError: If ``W`` is not numeric (bool, complex, object, strings, ...).
        ValueError: If ``W`` is not 2-D, not square, empty, or ragged.
    """
    try:
        arr = np.asarray(W)
    except ValueError as exc:  # ragged nested sequences
        raise ValueError(f"{name} must be a square 2-D array of weights: {exc}") from None
    kind = arr.dtype.kind
    if kind not in "fiu":
        raise TypeError(f"{name} must have a real numeric dtype, got {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"{name} must be 2-D (n, n), got shape {arr.shape}")
    if arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name} must be square (n, n), got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty (shape {arr.shape}); it needs at least one vertex")
    if arr.dtype not in _FLOAT_DTYPES:
        arr = arr.astype(np.float64)
    return arr


def _first(mask: np.ndarray) -> tuple[int, int]:
    r, c = np.unravel_index(int(np.argmax(mask)), mask.shape)
    return int(r), int(c)


def _check_weights(W: np.ndarray, name: str = "W") -> np.ndarray:
    """Check the values of a square float weight matrix; return the vertices to keep.

    A vertex is kept when its row or its column has a finite off-diagonal entry; the others
    (isolated vertices such as obstacle cells) cannot be on any path between two other vertices.
    The scan goes over ``_SCAN_ROWS`` rows at a time so its temporaries stay small.

    Raises:
        ValueError: On NaN, negative or -inf entries, or a non-zero diagonal, naming the entry.
    """
    n = W.shape[0]
    diag = np.diagonal(W)
    row_has = np.zeros(n, dtype=bool)
    col_has = np.zeros(n, dtype=bool)
    for r0 in range(0, n, _SCAN_ROWS):
        block = W[r0 : r0 + _SCAN_ROWS]
        bad = np.isnan(block)
        if bad.any():
            r, c = _first(bad)
            raise ValueError(f"{name}[{r0 + r}, {c}] is NaN; weights must be >= 0 or inf")
        bad = block < 0
        if bad.any():
            r, c = _first(bad)
            value = float(block[r, c])
            what = "-inf" if value == -np.inf else f"negative ({value})"
            raise ValueError(f"{name}[{r0 + r}, {c}] is {what}; weights must be >= 0 or inf")
        finite = np.isfinite(block)
        rows = np.arange(block.shape[0])
        finite[rows, r0 + rows] = False
        row_has[r0 : r0 + block.shape[0]] = finite.any(axis=1)
        col_has |= finite.any(axis=0)
    nonzero = np.flatnonzero(diag != 0)
    if nonzero.size:
        i = int(nonzero[0])
        raise ValueError(
            f"{name} must have a zero diagonal, got {name}[{i}, {i}] = {float(diag[i])}"
        )
    return row_has | col_has


def _check_symmetric(W: np.ndarray, name: str = "W") -> None:
    """Raise ``ValueError`` naming the first entry with ``W[i, j] != W[j, i]``, if any.

    Compares square tiles of ``_SCAN_ROWS`` with their mirror images (a transposed read stays
    within a tile: 9 ms instead of 58 ms for row bands at n = 3,500), and only on a mismatch
    scans row bands for the first one; NaN was refused before.
    """
    n = W.shape[0]
    t = _SCAN_ROWS
    if all(
        np.array_equal(W[r0 : r0 + t, c0 : c0 + t], W[c0 : c0 + t, r0 : r0 + t].T)
        for r0 in range(0, n, t)
        for c0 in range(0, r0 + 1, t)
    ):
        return
    for r0 in range(0, n, _SCAN_ROWS):
        rows = W[r0 : r0 + _SCAN_ROWS]
        bad = rows != W[:, r0 : r0 + _SCAN_ROWS].T
        if bad.any():
            r, c = _first(bad)
            raise ValueError(
                f"symmetric=True needs W == W.T, but {name}[{r0 + r}, {c}] = "
                f"{float(rows[r, c])} and {name}[{c}, {r0 + r}] = {float(W[c, r0 + r])}"
            )


# --------------------------------------------------------------------------- public API
def floyd_warshall_inplace(
    D: np.ndarray, nxt: np.ndarray | None = None, *, symmetric: bool = False
) -> None:
    """Run the blocked Floyd-Warshall kernel in place on a compact matrix (low-level entry).

    This is the kernel behind :func:`floyd_warshall`, for callers such as the Oracle that
    already hold a valid, compact matrix and want no copies. It does no validation beyond cheap
    asserts: ``D`` must be a C-contiguous square float32 or float64 array of non-negative
    weights with ``inf`` for no edge and a zero diagonal. Isolated vertices are not dropped
    here (they cost little inside the kernel, but their rows and columns are still swept).

    Args:
        D: The weight matrix, overwritten with the shortest distances.
        nxt: Optional C-contiguous int16 or int32 successor matrix of the same shape,
            initialised as :func:`initial_successors` does; overwritten so that ``nxt[i, j]`` is
            the vertex after ``i`` on a shortest ``i -> j`` path (``-1``: unreachable).
            ``None`` computes distances only (about 1.5x faster at n = 3,600).
        symmetric: ``D`` is an undirected graph's (only its lower triangle is read): the
            symmetric kernel relaxes the lower triangle and mirrors it, about half the work,
            and returns an exactly symmetric table. With ``nxt`` and a zero weight (or
            weights so far apart that float rounding could lose the smallest in the longest
            distance), it allocates one more n x n successor matrix of ``nxt``'s dtype while
            it runs.

    Raises:
        RuntimeError: If the symmetric kernel's block table does not resolve into successors
            (ruled out by the check that chooses it; it would mean a bug, not bad input).
    """
    assert D.ndim == 2 and D.shape[0] == D.shape[1], "D must be square"
    assert D.dtype in _FLOAT_DTYPES and D.flags.c_contiguous, "D must be C-contiguous float"
    if nxt is None:
        N = np.empty((0, 0), np.int16)
    else:
        assert nxt.shape == D.shape, "nxt must have the shape of D"
        assert nxt.dtype in _INT_DTYPES and nxt.flags.c_contiguous, "nxt: C-contiguous int16/32"
        N = nxt
    if D.shape[0] == 0:
        return
    serial = run_serially(D.shape[0], SERIAL_BELOW)
    chunk = CHUNK * 4 // D.itemsize
    if not symmetric:
        (_fw_blocked_serial if serial else _fw_blocked)(D, N, TILE, chunk)
        return
    blocks = (
        nxt is not None
        and D.shape[0] >= BLOCK_TABLE_FROM
        and _block_table_resolves(*_weight_range(D), D.shape[0], D.dtype)
    )
    bad = (_fw_symmetric_serial if serial else _fw_symmetric)(D, N, TILE, chunk, blocks)
    if bad:
        # Unreachable under _block_table_resolves (docs/DESIGN.md, "The symmetric kernel").
        raise RuntimeError(f"{bad} rows of the block table did not resolve into successors")


@njit(cache=True)
def _bit_range(V, inf_bits):
    """Least and greatest entry below ``inf_bits`` of the lower triangle of ``V``, the bits
    of non-negative floats as integers (they order alike; integer reductions vectorise: 2.6 ms
    against 28 ms for the float loop at n = 3,500)."""
    lo = inf_bits
    hi = inf_bits - inf_bits
    for i in range(V.shape[0]):
        Vi = V[i]
        for j in range(i):
            x = Vi[j]
            lo = min(lo, x)
            hi = max(hi, x if x < inf_bits else hi - hi)
    return lo, hi


def _weight_range(D: np.ndarray) -> tuple[float, float]:
    """The least and the greatest finite entry below the diagonal of a float matrix of
    non-negative entries (``inf, 0`` if none)."""
    bits = np.dtype(f"i{D.itemsize}")
    inf_bits = np.array(np.inf, D.dtype).view(bits)[()]
    lo, hi = _bit_range(D.view(bits), inf_bits)
    return float(np.array(lo, bits).view(D.dtype)), float(np.array(hi, bits).view(D.dtype))


def _block_table_resolves(least: float, greatest: float, n: int, dtype: DTypeLike) -> bool:
    """Whether the symmetric kernel may record pivots instead of successors (see
    :func:`_resolve_row`) for ``n`` vertices whose off-diagonal weights lie in
    ``[least, greatest]`` (finite part): every weight is positive and at least two units of
    rounding of ``n * greatest``, a bound on any distance. Then a distance grows strictly with
    every hop added, in ``dtype``'s rounding too, so each chain of pivots descends in distance
    and ends at a direct edge. Zero weights, or a weight lost in the rounding of the longest
    paths, make the kernel carry the successors instead."""
    with np.errstate(over="ignore", invalid="ignore"):
        bound = 2 * float(np.spacing(np.asarray(n * greatest, dtype=dtype)))
    return bool(least > 0 and least >= bound)


def initial_successors(D: np.ndarray) -> np.ndarray:
    """Return the successor matrix before any relaxation: ``j`` where ``D[i, j]`` is finite.

    Args:
        D: Square float32 or float64 weight matrix (C-contiguous).

    Returns:
        An (n, n) array of dtype :func:`successor_dtype` with ``nxt[i, i] = i``, ``nxt[i, j] = j``
        for an edge and ``-1`` otherwise, ready for :func:`floyd_warshall_inplace`.
    """
    assert D.ndim == 2 and D.shape[0] == D.shape[1] and D.dtype in _FLOAT_DTYPES
    nxt = np.empty(D.shape, successor_dtype(D.shape[0]))
    if D.shape[0] > 0:
        _init_successors(np.ascontiguousarray(D), nxt)
    return nxt


def _gather_impl(W, idx, out):
    m = idx.size
    for a in prange(m):
        Wa = W[idx[a]]
        Oa = out[a]
        for b in range(m):
            Oa[b] = Wa[idx[b]]


_gather_kernel, _gather_serial = parallel_and_serial(_gather_impl)


def _gather(W: np.ndarray, idx: np.ndarray, out: np.ndarray) -> None:
    """Copy ``W[idx][:, idx]`` into ``out`` (casting to its dtype), with no n x n temporary."""
    if idx.size == W.shape[0]:
        np.copyto(out, W)
    elif idx.size:
        serial = run_serially(idx.size, HELPERS_SERIAL_BELOW)
        (_gather_serial if serial else _gather_kernel)(W, idx, out)


@overload
def floyd_warshall(
    W: ArrayLike, *, successors: Literal[True] = ..., dtype: DTypeLike = ..., symmetric: bool = ...
) -> tuple[np.ndarray, np.ndarray]: ...
@overload
def floyd_warshall(
    W: ArrayLike, *, successors: Literal[False], dtype: DTypeLike = ..., symmetric: bool = ...
) -> np.ndarray: ...
def floyd_warshall(
    W: ArrayLike,
    *,
    successors: bool = True,
    dtype: DTypeLike = np.float32,
    symmetric: bool = False,
) -> tuple[np.ndarray, np.ndarray] | np.ndarray:
    """All-pairs shortest distances (and successors) of a weighted directed graph.

    The paper's planner (Figure 4), exact up to the rounding of ``dtype``. Isolated vertices
    are dropped before the kernel runs and put back afterwards, in place.

    Args:
        W: Square (n, n) array-like of non-negative weights, ``inf`` where there is no edge,
            zero diagonal (as built by ``visibility_graph``). It is not modified.
        successors: Also return the successor matrix.
        dtype: ``float32`` (default; half the memory, about 1e-7 relative rounding) or
            ``float64``.
        symmetric: ``W`` is an undirected graph (checked: ``W == W.T``, as the visibility
            graph is). The symmetric kernel then relaxes one triangle and mirrors it: about
            half the work, and ``dist`` is exactly symmetric (the general kernel sums the
            hops of ``i -> j`` and ``j -> i`` in different orders, so float entries may
            differ in the last bit). Equal-length paths may get other successors than from
            the general kernel.

    Returns:
        ``dist`` of shape (n, n) in ``dtype`` (``inf``: unreachable), and when ``successors``
        also ``nxt`` of shape (n, n), int16 for n <= 32,767 else int32: ``nxt[i, j]`` is the
        vertex after ``i`` on a shortest ``i -> j`` path, ``nxt[i, i] = i``, ``-1`` when ``j``
        is unreachable from ``i``. See :func:`~uav_dispatch.planner.paths.reconstruct_path`.

    Raises:
        TypeError: If ``W`` is not numeric, ``dtype`` is not a dtype, or ``successors`` not a bool.
        ValueError: If ``W`` is not square and 2-D, is empty, has NaN, negative or ``-inf``
            entries or a non-zero diagonal, or ``dtype`` is not float32 or float64, or
            ``symmetric=True`` and ``W`` is not symmetric.

    Example:
        >>> import numpy as np
        >>> W = np.array([[0, 1, np.inf], [np.inf, 0, 2], [np.inf, np.inf, 0]])
        >>> dist, nxt = floyd_warshall(W)
        >>> float(dist[0, 2]), nxt[0].tolist()
        (3.0, [0, 1, 1])
    """
    if not isinstance(successors, (bool, np.bool_)):
        raise TypeError(f"successors must be a bool, got {type(successors).__name__}")
    if not isinstance(symmetric, (bool, np.bool_)):
        raise TypeError(f"symmetric must be a bool, got {type(symmetric).__name__}")
    dt = _check_float_dtype(dtype)
    W = _as_weight_matrix(W)
    idx = np.flatnonzero(_check_weights(W))
    if symmetric:
        _check_symmetric(W)
    n, m = W.shape[0], idx.size
    dist = np.empty((n, n), dt)
    # The compact m x m problem lives in the front of the output buffer and is expanded in place.
    Dc = dist.reshape(-1)[: m * m].reshape(m, m)
    _gather(W, idx, Dc)
    nxt = Nc = None
    if successors:
        nxt = np.empty((n, n), successor_dtype(n))
        Nc = nxt.reshape(-1)[: m * m].reshape(m, m)
        if m:
            _init_successors(Dc, Nc)
    if m:
        floyd_warshall_inplace(Dc, Nc, symmetric=bool(symmetric))
    if m < n:
        _expand_inplace(dist.reshape(-1), n, idx, np.inf, False)
        if nxt is not None:
            if Nc is not None and m:
                _remap_successors(Nc, idx)
            _expand_inplace(nxt.reshape(-1), n, idx, -1, True)
    # nxt is None exactly when successors were not asked for.
    if nxt is None:
        return dist
    return dist, nxt
