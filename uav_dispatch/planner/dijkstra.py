"""Single-target engine: one dense Dijkstra over the visibility graph, no all-pairs table.

The visibility graph of a sparse field is dense (a third to a half of all pairs see each
other), so a heap buys nothing: an O(m^2) scan over a dense weight row per settled vertex is
the fastest exact method and costs about 1/130 of a Floyd-Warshall run at 60x60.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _dense_dijkstra(
    weights: np.ndarray, target: int, dist: np.ndarray, parent: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Distances to ``target`` over a symmetric dense weight matrix (``inf`` = no edge).

    ``dist`` (float64) and ``parent`` (int) are filled in place: ``parent[v]`` is the next
    vertex after ``v`` on a shortest path from ``v`` to the target (``-1`` if unreachable).

    Only the unsettled vertices are visited (``rest[:r]``, in any order: a settled one is
    swapped out), and one pass both relaxes them through the vertex just settled and finds the
    next one, so the scans add up to m^2 / 2 visits instead of two full passes per vertex. A
    settled vertex needs no relaxation: its distance is at most the current one, and weights
    are non-negative. Ties go to the lowest vertex index, as a first-minimum scan over all
    vertices would choose, so the parents do not depend on the order of ``rest`` (the tests
    compare with that full scan bit for bit; 13 ms against 23 ms at 60x60).
    """
    m = weights.shape[0]
    inf = np.inf
    for v in range(m):
        dist[v] = inf
        parent[v] = -1
    dist[target] = 0.0
    parent[target] = target
    rest = np.empty(m, np.int64)
    r = 0
    for v in range(m):
        if v != target:
            rest[r] = v
            r += 1
    u = target
    best = 0.0
    while r > 0:
        row = weights[u]
        low = inf
        low_vertex = -1
        low_at = -1
        for i in range(r):
            v = rest[i]
            candidate = best + row[v]
            dv = dist[v]
            if candidate < dv:
                dist[v] = candidate
                parent[v] = u
                dv = candidate
            if dv < low or (dv == low and v < low_vertex):
                low = dv
                low_vertex = v
                low_at = i
        if low == inf:
            break  # the rest cannot reach the target
        best = low
        u = low_vertex
        r -= 1
        rest[low_at] = rest[r]


def dense_dijkstra(weights: np.ndarray, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Shortest distances from every vertex to ``target`` and the next hop towards it.

    Args:
        weights: Symmetric square matrix of non-negative weights, ``inf`` where there is no
            edge (the visibility graph is symmetric, so distances to and from the target are
            the same). float32 or float64; sums are accumulated in float64.
        target: Vertex index.

    Returns:
        ``(dist, parent)``: float64 distances (``inf`` = unreachable) and, for every vertex,
        the next vertex on a shortest path to the target (``target`` itself at the target,
        ``-1`` when unreachable).
    """
    weights = np.asarray(weights)
    if weights.ndim != 2 or weights.shape[0] != weights.shape[1]:
        raise ValueError(f"weights must be a square matrix, got shape {weights.shape}")
    if weights.dtype not in (np.float32, np.float64):
        raise TypeError(f"weights must be float32 or float64, got {weights.dtype}")
    m = weights.shape[0]
    if isinstance(target, bool) or not isinstance(target, (int, np.integer)):
        raise TypeError(f"target must be an integer, got {type(target).__name__}")
    if not 0 <= target < m:
        raise ValueError(f"target={target} is outside 0..{m - 1}")
    dist = np.empty(m, dtype=np.float64)
    parent = np.empty(m, dtype=np.int32 if m > 32767 else np.int16)
    _dense_dijkstra(np.ascontiguousarray(weights), int(target), dist, parent)
    return dist, parent


def follow_parents(parent: np.ndarray, source: int) -> list[int] | None:
    """The path ``source -> ... -> target`` encoded by a :func:`dense_dijkstra` parent array."""
    if parent[source] < 0:
        return None
    path = [int(source)]
    node = int(source)
    for _ in range(parent.shape[0]):
        nxt = int(parent[node])
        if nxt == node:
            return path
        path.append(nxt)
        node = nxt
    raise ValueError("parent array has a cycle: it is not a shortest-path tree")
