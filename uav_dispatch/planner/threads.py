"""The numba thread count, set in one place, and the serial-or-parallel choice of the kernels.

Every ``parallel=True`` kernel of the package also has a serial compile of the same source.
A parallel region has to wake its worker threads; on a busy 2-core machine a sleeping worker
made a 10x10 Floyd-Warshall run take 43.8 ms instead of 0.54 ms. Each kernel therefore runs
its serial compile below a measured size (the ``*_SERIAL_BELOW`` constants beside the kernels,
measured by ``uav_dispatch/tools/benchmarks/crossover.py``) and whenever one thread is set.
"""

from __future__ import annotations

from numbers import Integral

import numba

__all__ = ["get_threads", "max_threads", "run_serially", "set_threads"]


def max_threads() -> int:
    """The most threads numba can use in this process (``NUMBA_NUM_THREADS``)."""
    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def get_threads() -> int:
    """Threads the parallel kernels use now (in the calling thread)."""
    return int(numba.get_num_threads())


def set_threads(n: int) -> int:
    """Let the kernels use ``n`` threads from now on (in the calling thread); return the old count.

    Raises:
        TypeError: If ``n`` is not an integer (``bool`` is refused).
        ValueError: If ``n`` is not between 1 and :func:`max_threads`.
    """
    if isinstance(n, bool) or not isinstance(n, Integral):
        raise TypeError(f"threads must be an integer, got {type(n).__name__}")
    top = max_threads()
    if not 1 <= int(n) <= top:
        raise ValueError(f"threads must be between 1 and {top} (NUMBA_NUM_THREADS), got {n}")
    old = get_threads()
    numba.set_num_threads(int(n))
    return old


def run_serially(size: int, serial_below: int) -> bool:
    """Whether a kernel of ``size`` should run its serial compile: below its crossover size
    ``serial_below``, or when only one thread is allowed (a one-thread parallel run still pays
    for the parallel region)."""
    return size < serial_below or get_threads() == 1
