"""``--threads N`` for every subcommand that computes: one argparse option, one setter.

numba's thread pool is sized once per process by ``NUMBA_NUM_THREADS`` (default: the CPU
count); ``numba.set_num_threads`` may only pick a number within it. The option is checked
while the arguments are parsed, so a bad value is one line on stderr before any work. The
count itself is set in one place, :mod:`uav_dispatch.planner.threads`, which the kernels
consult for their serial-or-parallel choice.
"""

from __future__ import annotations

import argparse

from uav_dispatch.planner import threads as kernel_threads
from uav_dispatch.planner.threads import max_threads


def check_threads(value: object, name: str = "--threads") -> int:
    """``value`` as a thread count within ``1..max_threads()``.

    Raises:
        TypeError: Not an integer.
        ValueError: Outside ``1..max_threads()``.
    """
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    limit = max_threads()
    if not 1 <= value <= limit:
        raise ValueError(
            f"{name} must be within 1..{limit} (NUMBA_NUM_THREADS={limit}), got {value}"
        )
    return value


def _parse_threads(text: str) -> int:
    """argparse ``type``: its message follows ``argument --threads:`` in one line."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    limit = max_threads()
    if not 1 <= value <= limit:
        raise argparse.ArgumentTypeError(
            f"must be within 1..{limit} (NUMBA_NUM_THREADS={limit}), got {value}"
        )
    return value


def add_threads_argument(
    parser: argparse.ArgumentParser, default: int | None = None, help: str | None = None
) -> None:
    """Add ``--threads N`` to a subcommand (``None`` default: numba's own choice)."""
    text = help or (
        f"numba threads, 1..{max_threads()} (default: "
        + (f"{default})" if default is not None else "all of NUMBA_NUM_THREADS)")
    )
    parser.add_argument("--threads", type=_parse_threads, default=default, metavar="N", help=text)


def set_threads(threads: int | None) -> None:
    """Make numba's parallel kernels in this process use ``threads`` threads (``None``: keep
    the current number); call it before the work starts."""
    if threads is not None:
        kernel_threads.set_threads(check_threads(threads))
