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
