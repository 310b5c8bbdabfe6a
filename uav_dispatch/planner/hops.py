"""Next hops and paths recovered from all-pairs distances, with no successor table.

The Oracle's Floyd-Warshall engine runs the distances-only kernel (no successor stores, and the
8-row distance micro-kernel instead of the 4-row successor one) and keeps, besides the
distances ``D``, the visibility graph's neighbour lists (:func:`neighbour_lists`: int16 indices
for up to 32,767 free cells, fewer bytes than the int16 successor table it replaces, since
every pair with a successor entry is counted there but only visible pairs here). Edge weights
are not stored: they are the centre distances, recomputed from the cells' coordinates in
float64 exactly as ``planner/visibility.py`` computes them.

The next hop of ``i`` toward ``t`` is found among the neighbours ``j`` with
``D[j, t] < D[i, t]``: of those whose sum ``w(i, j) + D[j, t]`` is within a few units of
rounding (4 machine epsilons of ``D[i, t]``) of the least sum, the one closest to ``t`` (the
longest hop: on a straight corridor the path jumps to the far end, as the successor table's
did, instead of stopping at every cell), the lowest index among equals. Exact equality
``w(i, j) + D[j, t] == D[i, t]`` cannot be asked for: ``D[i, t]`` is a sum FW formed in its
own order, and on the paper's 60x60 field in float32 it fails for about 4.5 % of the pairs
even for the successor kernel's own choice (the error is at most about 2.4e-7 relative). The
least sum is taken from the data instead, as :func:`~uav_dispatch.planner.paths.path_from_distances`
does. Every weight is at least 1 (distinct cell centres), far above the rounding, so the
neighbour on a true shortest path passes the descent test and the least sum exceeds
``D[i, t]`` by rounding only; the kernel checks that excess against a relative tolerance and
reports an entry beyond it (a table that does not match its graph). Walks descend strictly in
``D[., t]``, so they cannot loop, and a path's length telescopes to ``D[i, t]`` plus the summed
excesses.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from uav_dispatch.planner.floyd_warshall import HELPERS_SERIAL_BELOW, successor_dtype
from uav_dispatch.planner.threads import parallel_and_serial, run_serially

__all__ = [
    "BAD_HOP",
    "hops_toward",
    "neighbour_lists",
    "walk_toward",
]

#: Entry of :func:`hops_toward` where the table does not match the graph (a bug or corruption).
BAD_HOP = -2
#: Below this many vertices the per-target hop kernel runs serially: it is one O(edges) pass,
#: the size of one O(n^2) helper pass, so it shares their measured crossover.
HOPS_SERIAL_BELOW = HELPERS_SERIAL_BELOW


# --------------------------------------------------------------------------- neighbour lists
def _count_impl(W, counts):
    inf = np.inf
    for i in prange(W.shape[0]):
        Wi = W[i]
        c = 0
        for j in range(W.shape[0]):
            if Wi[j] < inf and j != i:
                c += 1
        counts[i] = c


def _fill_impl(W, offsets, nbrs):
    inf = np.inf
    for i in prange(W.shape[0]):
        Wi = W[i]
        e = offsets[i]
        for j in range(W.shape[0]):
            if Wi[j] < inf and j != i:
                nbrs[e] = j
                e += 1


_count_kernel, _count_serial = parallel_and_serial(_count_impl)
_fill_kernel, _fill_serial = parallel_and_serial(_fill_impl)


def neighbour_lists(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The finite off-diagonal entries of a square weight matrix as neighbour lists (CSR).

    Args:
        W: C-contiguous square float32/float64 matrix (``inf``: no edge). Not modified.

    Returns:
        ``(offsets, nbrs)``: int64 ``(n + 1,)`` and :func:`successor_dtype` ``(edges,)``; the
        neighbours of ``i`` are ``nbrs[offsets[i]:offsets[i + 1]]``, in increasing order.
    """
    assert W.ndim == 2 and W.shape[0] == W.shape[1] and W.flags.c_contiguous
    n = W.shape[0]
    serial = run_serially(n, HELPERS_SERIAL_BELOW)
    counts = np.empty(n, np.int64)
    (_count_serial if serial else _count_kernel)(W, counts)
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    nbrs = np.empty(int(offsets[-1]), successor_dtype(n))
    (_fill_serial if serial else _fill_kernel)(W, offsets, nbrs)
    return offsets, nbrs


# --------------------------------------------------------------------------- hop recovery
@njit(cache=True, inline="always")
def _hop_cost(rows, cols, drow, i, j):
    dr = rows[j] - rows[i]
    dc = cols[j] - cols[i]
    return np.sqrt(np.float64(dr * dr + dc * dc)) + np.float64(drow[j])


@njit(cache=True, inline="always")
def _best_hop(offsets, nbrs, rows, cols, drow, i, rtol, tie):
    """The next hop of ``i`` toward the target whose distances are ``drow`` (see the module
    docstring), ``-1`` when ``drow[i]`` is infinite, ``BAD_HOP`` when no neighbour is within
    ``rtol`` of ``drow[i]``. The caller handles ``i == target``."""
    di = np.float64(drow[i])
    if di == np.inf:
        return -1
    least = np.inf
    for e in range(offsets[i], offsets[i + 1]):
        j = nbrs[e]
        if np.float64(drow[j]) < di:
            least = min(least, _hop_cost(rows, cols, drow, i, j))
    if abs(least - di) > rtol * di:
        return BAD_HOP
    # Among the sums within rounding of the least, the neighbour closest to the target: the
    # longest hop, so collinear cells are skipped as the successor table skipped them.
    bound = least + tie * di
    best = -1
    best_d = np.inf
    for e in range(offsets[i], offsets[i + 1]):
        j = nbrs[e]
        dj = np.float64(drow[j])
        if dj < di and dj < best_d and _hop_cost(rows, cols, drow, i, j) <= bound:
            best = j
            best_d = dj
    return best


def _tie(drow: np.ndarray) -> float:
    """Relative width of a tie: a few units of rounding of the table's dtype."""
    return 4.0 * float(np.finfo(drow.dtype).eps)


def _hops_impl(offsets, nbrs, rows, cols, drow, t, rtol, tie, out):
    for i in prange(out.shape[0]):
        out[i] = t if i == t else _best_hop(offsets, nbrs, rows, cols, drow, i, rtol, tie)


_hops_kernel, _hops_serial = parallel_and_serial(_hops_impl)


def hops_toward(
    offsets: np.ndarray,
    nbrs: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    drow: np.ndarray,
    t: int,
    rtol: float,
) -> np.ndarray:
    """Next hop of every vertex toward ``t``: one pass over the neighbour lists.

    Args:
        offsets, nbrs: The graph from :func:`neighbour_lists`.
        rows, cols: int64 grid coordinates of every vertex (the edge weights are their
            centre distances).
        drow: Distances from every vertex to ``t`` (a row of the symmetric all-pairs table).
        t: The target vertex.
        rtol: Largest relative excess of the least ``w + D`` sum over ``drow[i]`` accepted.

    Returns:
        int32 ``(n,)``: the next vertex, ``t`` at ``t``, ``-1`` where ``t`` is unreachable.

    Raises:
        RuntimeError: Where no neighbour is within ``rtol`` (the table does not match the
            graph; a bug or a corrupt file).
    """
    out = np.empty(drow.shape[0], np.int32)
    serial = run_serially(drow.shape[0], HOPS_SERIAL_BELOW)
    kernel = _hops_serial if serial else _hops_kernel
    kernel(offsets, nbrs, rows, cols, drow, t, rtol, _tie(drow), out)
    bad = np.flatnonzero(out == BAD_HOP)
    if bad.size:
        raise RuntimeError(
            f"distances to vertex {t} do not match the graph at vertex {int(bad[0])} "
            f"({bad.size} vertices): no neighbour within rtol={rtol}; this is a bug"
        )
    return out


@njit(cache=True)
def _walk(offsets, nbrs, rows, cols, drow, a, t, rtol, tie, path):
    """Fill ``path`` from ``a`` to ``t`` with :func:`_best_hop` steps; return the number of
    vertices, ``0`` when ``t`` is unreachable, ``-1`` on a ``BAD_HOP``."""
    path[0] = a
    count = 1
    u = a
    while u != t:
        v = _best_hop(offsets, nbrs, rows, cols, drow, u, rtol, tie)
        if v == -1:
            return 0
        if v < 0:
            return -1
        path[count] = v
        count += 1
        u = v
    return count


def walk_toward(
    offsets: np.ndarray,
    nbrs: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    drow: np.ndarray,
    a: int,
    t: int,
    rtol: float,
) -> list[int] | None:
    """The vertices from ``a`` to ``t`` following the hops of :func:`hops_toward` (the same
    rule, without the pass over every vertex); ``None`` when ``t`` is unreachable.

    Raises:
        RuntimeError: As :func:`hops_toward`.
    """
    # Each step descends strictly in drow, so at most n vertices are written.
    path = np.empty(drow.shape[0], np.int64)
    count = _walk(offsets, nbrs, rows, cols, drow, a, t, rtol, _tie(drow), path)
    if count < 0:
        raise RuntimeError(
            f"distances to vertex {t} do not match the graph on the walk from {a}; this is a bug"
        )
    return None if count == 0 else path[:count].tolist()
