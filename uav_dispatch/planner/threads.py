"""The numba thread count, set in one place, and the serial-or-parallel choice of the kernels.

Every ``parallel=True`` kernel of the package also has a serial compile of the same source.
A parallel region has to wake its worker threads; on a busy 2-core machine a sleeping worker
made a 10x10 Floyd-Warshall run take 43.8 ms instead of 0.54 ms. Each kernel therefore runs
its serial compile below a measured size (the ``*_SERIAL_BELOW`` constants beside the kernels,
measured by ``uav_dispatch/tools/benchmarks/crossover.py``) and whenever one thread is set.
:func:`parallel_and_serial` makes the two compiles.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from numbers import Integral
from typing import Any

import numba

__all__ = ["get_threads", "max_threads", "parallel_and_serial", "run_serially", "set_threads"]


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


def _renamed_copy(function: Callable[..., Any], suffix: str) -> Callable[..., Any]:
    """The same code and globals under the name ``<name><suffix>``."""
    copy = types.FunctionType(
        function.__code__,
        function.__globals__,
        function.__name__ + suffix,
        function.__defaults__,
        function.__closure__,
    )
    copy.__qualname__ = function.__qualname__ + suffix
    copy.__doc__ = function.__doc__
    copy.__module__ = function.__module__
    return copy


def parallel_and_serial(impl: Callable[..., Any], **options: Any) -> tuple[Any, Any]:
    """Compile ``impl`` twice, ``parallel=True`` and serially, both cached on disk.

    Each compile gets its own renamed copy of the function (``<name>_parallel``,
    ``<name>_serial``). numba's disk cache files a compile under the function's module,
    qualified name and first line and keys it by the signature and the bytecode, not by the
    compile options: two dispatchers over one function object share one cache entry, so
    whichever compiled first was loaded by the other in every later process (measured: the
    "parallel" Floyd-Warshall kernel ran on one thread, 1.7 s of CPU in 1.7 s at n = 3,500,
    against 2.3 s of CPU in 1.2 s once compiled on its own). ``options`` go to both compiles.
    """
    parallel = numba.njit(parallel=True, cache=True, **options)(_renamed_copy(impl, "_parallel"))
    serial = numba.njit(cache=True, **options)(_renamed_copy(impl, "_serial"))
    return parallel, serial
