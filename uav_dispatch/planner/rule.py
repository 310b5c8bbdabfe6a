"""The paper's dispatch rule on arrival times: the soonest UAV, ties to the lowest index.

Every dispatcher in the package (``Oracle.dispatch``, the oracle dispatch policy, the fleet
env's default dispatcher) chooses through :func:`soonest`, so they can never disagree.
"""

from __future__ import annotations

import math

import numpy as np


def soonest(etas: np.ndarray, tie_rtol: float = 0.0) -> int | None:
    """Index of the smallest arrival time; ``None`` when every UAV is unreachable (``inf``).

    Arrival times within ``tie_rtol`` (relative, at least absolute for times below 1) of the
    minimum count as ties, and the lowest index wins: float32 distance tables carry rounding
    errors of about 1e-7 per hop, which must not decide between equal routes.
    """
    values = np.asarray(etas, dtype=np.float64)
    best = float(values.min())
    if not math.isfinite(best):
        return None
    limit = best + tie_rtol * max(1.0, abs(best))
    return int(np.flatnonzero(values <= limit)[0])


def soonest_rows(etas: np.ndarray, tie_rtol: float = 0.0, default: int = 0) -> np.ndarray:
    """:func:`soonest` of every row of a ``(N, K)`` batch (int64 ``(N,)``); ``default`` for a
    row where every UAV is unreachable. Elementwise the same arithmetic, so each entry equals
    ``soonest(etas[i], tie_rtol)`` (or ``default``)."""
    values = np.asarray(etas, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] == 0:
        raise ValueError(f"etas must be a (N, K) array with K >= 1, got shape {values.shape}")
    best = values.min(axis=1)
    finite = np.isfinite(best)
    # Rows without a finite ETA get ``default``; a zero scale keeps 0 * inf out of them.
    scale = np.where(finite, np.maximum(1.0, np.abs(best)), 0.0)
    limit = best + tie_rtol * scale
    chosen = np.argmax(values <= limit[:, None], axis=1).astype(np.int64)
    chosen[~finite] = default
    return chosen
