"""The machine a benchmark ran on, and peak resident memory of one step of it.

Every benchmark records :func:`machine_info` beside its numbers (CPU model, cores, thread
settings, library versions, load average at the start), because timings only compare within
one machine and one run.

Peak memory is read from Linux's ``/proc/self/status``: ``VmHWM`` is the process's peak
resident set, and writing ``5`` to ``/proc/self/clear_refs`` resets it to the current resident
set, so :class:`PeakMemory` measures the peak *during a block* without earlier allocations
polluting it. Where that is not available (not Linux) it falls back to ``ru_maxrss``, the
process's lifetime peak, and says so in :attr:`PeakMemory.method`. :func:`run_isolated` runs one
function in a fresh interpreter, for a peak that nothing else in the parent can touch.

Usage::

    python -m uav_dispatch.tools.machine          # print this machine's record as Markdown
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

__all__ = [
    "PeakMemory",
    "machine_info",
    "machine_markdown",
    "peak_rss_bytes",
    "reset_peak_rss",
    "rss_bytes",
    "run_isolated",
]

#: Environment variables that change how many threads the kernels and BLAS use.
THREAD_ENV_VARS = (
    "NUMBA_NUM_THREADS",
    "NUMBA_THREADING_LAYER",
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "OPENBLAS_CORETYPE",
    "MKL_NUM_THREADS",
)
_STATUS = Path("/proc/self/status")
_CLEAR_REFS = Path("/proc/self/clear_refs")


# --------------------------------------------------------------------------- the record
def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _memory_total() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _version(module: str) -> str:
    try:
        return str(importlib.import_module(module).__version__)
    except ImportError:
        return "not installed"


def _numpy_blas() -> str:
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        return f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except (ImportError, KeyError, TypeError, AttributeError):
        return "unknown"


def _numba_threads() -> dict[str, object]:
    # numba.config sets its options at import time, unseen by the type checker.
    try:
        layer: str = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet in this process
        layer = "not yet chosen (" + str(numba.config.THREADING_LAYER) + ")"  # type: ignore[attr-defined]
    return {
        "numba_num_threads": int(numba.config.NUMBA_NUM_THREADS),  # type: ignore[attr-defined]
        "numba_threads_in_use": int(numba.get_num_threads()),
        "numba_threading_layer": layer,
    }


def _git_commit() -> str:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip() or "unknown"


def machine_info() -> dict[str, object]:
    """The hardware, thread settings and library versions of this process.

    Returns:
        A flat JSON-able dict: ``cpu``, ``logical_cores``, ``usable_cores`` (the affinity
        mask), ``memory_bytes``, ``load_average_1m`` (how busy the machine was when the record
        was taken: timings on a loaded machine are lower bounds of what it can do), the numba
        thread settings, the thread environment variables, ``os``, ``python`` and the versions
        of numpy, scipy, numba, matplotlib and uav_dispatch, and the git commit.
    """
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        usable = os.cpu_count() or 0
    try:
        load = round(os.getloadavg()[0], 2)
    except OSError:
        load = None
    info: dict[str, object] = {
        "cpu": _cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": usable,
        "memory_bytes": _memory_total(),
        "load_average_1m": load,
        **_numba_threads(),
        "thread_env": {name: os.environ.get(name, "unset") for name in THREAD_ENV_VARS},
        "os": platform.platform(),
        "python": platform.python_version(),
    }
    for module in ("numpy", "scipy", "numba", "matplotlib", "uav_dispatch"):
        info[module] = _version(module)
    info["numpy_blas"] = _numpy_blas()
    info["git_commit"] = _git_commit()
    info["recorded_at"] = time.strftime("%Y-%m-%d %H:%M:%S %z")
    return info


def machine_markdown(info: dict[str, object]) -> str:
    """``info`` (from :func:`machine_info`) as a Markdown bullet list."""
    lines = []
    for key, value in info.items():
        if key == "thread_env" and isinstance(value, dict):
            value = ", ".join(f"{name}={setting}" for name, setting in value.items())
        elif key == "memory_bytes" and isinstance(value, int):
            value = f"{value / 2**30:.1f} GiB"
        lines.append(f"- {key}: {value}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- memory
def _status_bytes(field: str) -> int | None:
    try:
        for line in _STATUS.read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _ru_maxrss_bytes() -> int:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports kilobytes, macOS bytes.
    return int(peak) if sys.platform == "darwin" else int(peak) * 1024


def rss_bytes() -> int:
    """The current resident set of this process (``VmRSS``; ``ru_maxrss`` if unavailable)."""
    current = _status_bytes("VmRSS")
    return current if current is not None else _ru_maxrss_bytes()


def peak_rss_bytes() -> int:
    """The peak resident set of this process since it started or since :func:`reset_peak_rss`."""
    peak = _status_bytes("VmHWM")
    return peak if peak is not None else _ru_maxrss_bytes()


def reset_peak_rss() -> bool:
    """Reset ``VmHWM`` to the current resident set; returns whether that was possible."""
    try:
        _CLEAR_REFS.write_text("5")
    except OSError:
        return False
    return _status_bytes("VmHWM") is not None


class PeakMemory:
    """Peak resident memory of this process during a ``with`` block.

    Attributes:
        before: Resident bytes when the block started.
        peak: Peak resident bytes during the block (the whole process: interpreter, libraries
            and everything alive, not only what the block allocated).
        increase: ``peak - before``: what the block itself needed at its peak.
        method: How ``peak`` was measured (``VmHWM`` reset at the start of the block, or
            ``ru_maxrss`` = the process's lifetime peak, an upper bound).

    Example:
        >>> import numpy as np
        >>> with PeakMemory() as memory:
        ...     block = np.ones(50_000_000 // 8)
        >>> memory.increase > 40_000_000
        True
    """

    def __init__(self) -> None:
        self.before = 0
        self.peak = 0
        self.method = ""

    @property
    def increase(self) -> int:
        """Peak minus the resident set at the start of the block (never negative)."""
        return max(0, self.peak - self.before)

    def __enter__(self) -> PeakMemory:
        exact = reset_peak_rss()
        self.method = (
            "VmHWM after a /proc/self/clear_refs reset at the start of the step"
            if exact
            else "ru_maxrss (lifetime peak of the process: an upper bound)"
        )
        self.before = rss_bytes()
        return self

    def __exit__(self, *exc: object) -> None:
        self.peak = max(peak_rss_bytes(), self.before)


# --------------------------------------------------------------------------- isolation
def run_isolated(target: str, kwargs: dict[str, Any], timeout: float | None = None) -> dict:
    """Run ``module:function(**kwargs)`` in a fresh Python process and return its result.

    The function must return a JSON-able dict. The result gains ``process_peak_rss_bytes``:
    the child's own lifetime peak resident set, from ``os.wait4`` (``ru_maxrss`` of that
    child alone, not of every child this process ever had).

    Args:
        target: ``"package.module:function"``.
        kwargs: JSON-able keyword arguments.
        timeout: Seconds before the child is killed (``None``: no limit).

    Raises:
        RuntimeError: The child failed or printed no result.
    """
    command = [
        sys.executable,
        "-m",
        "uav_dispatch.tools.machine",
        "--isolated",
        target,
        json.dumps(kwargs),
    ]
    child = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    # communicate() would reap the child and lose its rusage: read, then wait4 ourselves.
    timer = threading.Timer(timeout, child.kill) if timeout else None
    if timer is not None:
        timer.start()
    try:
        output = child.stdout.read() if child.stdout is not None else ""
        _, status, usage = os.wait4(child.pid, 0)
    finally:
        if timer is not None:
            timer.cancel()
    child.returncode = os.waitstatus_to_exitcode(status)
    lines = output.strip().splitlines()
    if child.returncode != 0 or not lines:
        why = f"was killed after {timeout} s" if child.returncode == -9 and timeout else "failed"
        raise RuntimeError(f"{target} {why} in its subprocess (exit code {child.returncode})")
    result = json.loads(lines[-1])
    scale = 1 if sys.platform == "darwin" else 1024
    result["process_peak_rss_bytes"] = int(usage.ru_maxrss) * scale
    return result


def _isolated_main(target: str, kwargs_json: str) -> int:
    module_name, _, function_name = target.partition(":")
    function = getattr(importlib.import_module(module_name), function_name)
    result = dict(function(**json.loads(kwargs_json)))
    result.setdefault("process_peak_rss_bytes", peak_rss_bytes())
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover - exercised through run_isolated
    if len(sys.argv) == 4 and sys.argv[1] == "--isolated":
        sys.exit(_isolated_main(sys.argv[2], sys.argv[3]))
    print(machine_markdown(machine_info()))
