"""Slow, obviously correct twins of the planner kernels, for tests and benchmarks only.

Each twin is written for clarity, not speed; the fast kernels are tested against them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["floyd_warshall_python", "floyd_warshall_reference", "path_from_intermediates"]


# --------------------------------------------------------------------------- Floyd-Warshall
def floyd_warshall_reference(W: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Textbook Floyd-Warshall in float64, one numpy step per pivot ``k``.

    Args:
        W: Square weight matrix (``inf``: no edge, zero diagonal). Not validated.

    Returns:
        ``(dist, nxt)``: float64 distances and an int64 successor matrix with the conventions
        of :func:`~uav_dispatch.planner.floyd_warshall.floyd_warshall` (``nxt[i, i] = i``,
        ``-1``: unreachable). Successors change only on a strict improvement.
    """
    dist = np.array(W, dtype=np.float64)
    n = dist.shape[0]
    nxt = np.where(np.isfinite(dist), np.arange(n)[None, :], -1).astype(np.int64)
    nxt[np.arange(n), np.arange(n)] = np.arange(n)
    for k in range(n):
        through_k = dist[:, k, None] + dist[None, k, :]
        better = through_k < dist
        dist = np.where(better, through_k, dist)
        nxt = np.where(better, nxt[:, k, None], nxt)
    return dist, nxt


def floyd_warshall_python(W: ArrayLike) -> tuple[list[list[float]], list[list[int]]]:
    """The paper's Figure 4, line for line, in plain Python lists (small n only: O(n^3)).

    Args:
        W: Square weight matrix (``inf``: no edge, zero diagonal). Not validated.

    Returns:
        ``(D, P)``: the distance matrix and the paper's matrix of intermediate vertices,
        ``P[i][j] = k`` for the last pivot that shortened ``i -> j``. The paper starts from
        ``P = 0`` with 1-based vertices; with 0-based vertices ``-1`` means "no intermediate
        vertex" (a direct edge, ``i == j``, or no path).
    """
    D = [[float(w) for w in row] for row in np.asarray(W, dtype=np.float64).tolist()]
    n = len(D)
    P = [[-1] * n for _ in range(n)]
    for k in range(n):
        for i in range(n):
            for j in range(n):
                if D[i][k] + D[k][j] < D[i][j]:
                    P[i][j] = k
                    D[i][j] = D[i][k] + D[k][j]
    return D, P


def path_from_intermediates(
    P: list[list[int]], D: list[list[float]], i: int, j: int
) -> list[int] | None:
    """Expand the paper's ``P`` matrix into the vertex list ``i .. j`` (``None``: no path)."""
    if not math.isfinite(D[i][j]):
        return None
    k = P[i][j]
    if k < 0:
        return [i] if i == j else [i, j]
    head = path_from_intermediates(P, D, i, k)
    tail = path_from_intermediates(P, D, k, j)
    # P[i][j] = k was set only when D[i][k] + D[k][j] was finite, and distances only shrink.
    assert head is not None and tail is not None, "P names a pivot with no path through it"
    return head[:-1] + tail
