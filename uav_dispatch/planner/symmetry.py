"""Make an all-pairs table of an undirected graph exactly symmetric.

The visibility graph is symmetric, but a blocked Floyd-Warshall run sums the hops of ``i -> j``
and ``j -> i`` in different orders, so float32 entries can differ in the last bit. The oracle
keeps the smaller of the two, so that ``distance(a, b) == distance(b, a)`` exactly and a row
of the table serves as the distances *to* a target.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from uav_dispatch.planner.threads import parallel_and_serial, run_serially

#: Rows per parallel task: the transposed reads then stay within a band of columns.
_BAND = 64


def _symmetrize_min_impl(D: np.ndarray) -> None:  # pragma: no cover - compiled
    n = D.shape[0]
    bands = (n + _BAND - 1) // _BAND
    for band in nb.prange(bands):
        for i in range(band * _BAND, min(n, (band + 1) * _BAND)):
            # Each unordered pair {i, j} with i > j is owned by the band of row i only.
            for j in range(i):
                a = D[i, j]
                b = D[j, i]
                v = a if a < b else b
                D[i, j] = v
                D[j, i] = v


#: The parallel kernel and the same source compiled serially, for small tables.
_symmetrize_min, _symmetrize_min_serial = parallel_and_serial(_symmetrize_min_impl)
#: Below this many rows the serial compile runs. Measured with
#: ``uav_dispatch/tools/benchmarks/crossover.py`` (load average 0.8-1.4): serial / parallel
#: 0.4-0.9 up to 429 rows, 1.09-1.31 at 924-2,400 as found, and 0.61 at 2,400 with the other
#: core busy. A memory-bound pass gains little from a second thread, so the parallel compile
#: starts at 2,048.
SYMMETRIZE_SERIAL_BELOW = 2048


def symmetrize_min(D: np.ndarray) -> np.ndarray:
    """Replace ``D[i, j]`` and ``D[j, i]`` by their minimum, in place; returns ``D``.

    Args:
        D: Square C-contiguous float32 or float64 matrix.
    """
    if D.ndim != 2 or D.shape[0] != D.shape[1]:
        raise ValueError(f"D must be a square matrix, got shape {D.shape}")
    if not D.flags.c_contiguous or not D.flags.writeable:
        raise ValueError("D must be a writeable C-contiguous array")
    serial = run_serially(D.shape[0], SYMMETRIZE_SERIAL_BELOW)
    (_symmetrize_min_serial if serial else _symmetrize_min)(D)
    return D


def symmetrize_min_reference(D: np.ndarray) -> np.ndarray:
    """The slow twin: a new array ``minimum(D, D.T)``."""
    return np.minimum(D, D.T)
