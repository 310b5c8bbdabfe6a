"""Slow, obviously correct twins of the visibility and single-target kernels (for tests).

Nothing here is fast or compiled: each function follows the cost model of docs/DESIGN.md
as literally as possible, in exact rational arithmetic, so the numba kernels can be checked
against it.
"""

from __future__ import annotations

import heapq
import math
from fractions import Fraction

import numpy as np

from uav_dispatch.world import Field


def segment_meets_square(
    p: tuple[Fraction, Fraction], q: tuple[Fraction, Fraction], row: int, col: int
) -> bool:
    """Whether the closed segment ``pq`` meets the closed unit square of cell ``(row, col)``.

    Liang-Barsky clipping in exact fractions: the segment ``p + t (q - p)``, ``t`` in [0, 1],
    meets the box when the ``t`` intervals allowed by each axis overlap.
    """
    t_enter, t_exit = Fraction(0), Fraction(1)
    for start, end, lo, hi in ((p[0], q[0], col, col + 1), (p[1], q[1], row, row + 1)):
        delta = end - start
        if delta == 0:
            if not lo <= start <= hi:
                return False
            continue
        t_a, t_b = (lo - start) / delta, (hi - start) / delta
        t_enter = max(t_enter, min(t_a, t_b))
        t_exit = min(t_exit, max(t_a, t_b))
    return t_enter <= t_exit


def cells_see_reference(field: Field, a: int, b: int) -> bool:
    """The closed-square visibility rule, checked against every obstacle square."""
    ra, ca = divmod(a, field.width)
    rb, cb = divmod(b, field.width)
    if field.obstacles[ra, ca] or field.obstacles[rb, cb]:
        return False
    half = Fraction(1, 2)
    p = (ca + half, ra + half)
    q = (cb + half, rb + half)
    for row, col in zip(*np.nonzero(field.obstacles), strict=True):
        if segment_meets_square(p, q, int(row), int(col)):
            return False
    return True


def visibility_graph_reference(field: Field) -> np.ndarray:
    """``W`` over all cells, pair by pair with :func:`cells_see_reference`."""
    n = field.n_cells
    weights = np.full((n, n), np.inf)
    np.fill_diagonal(weights, 0.0)
    free = [int(c) for c in field.free_cells]
    for index, a in enumerate(free):
        for b in free[index + 1 :]:
            if cells_see_reference(field, a, b):
                ra, ca = divmod(a, field.width)
                rb, cb = divmod(b, field.width)
                weights[a, b] = weights[b, a] = math.hypot(ra - rb, ca - cb)
    return weights


def dijkstra_reference(weights: np.ndarray, target: int) -> np.ndarray:
    """Distances from every vertex to ``target`` with a textbook heap Dijkstra (float64).

    Edges are read as ``weights[v, u]`` (from ``v`` towards ``u``), so the answer is the
    distance *to* the target even for a directed matrix.
    """
    n = weights.shape[0]
    dist = np.full(n, np.inf)
    dist[target] = 0.0
    heap = [(0.0, target)]
    done = np.zeros(n, dtype=bool)
    while heap:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        for v in range(n):
            w = weights[v, u]
            if v != u and np.isfinite(w) and d + w < dist[v]:
                dist[v] = d + w
                heapq.heappush(heap, (dist[v], v))
    return dist
