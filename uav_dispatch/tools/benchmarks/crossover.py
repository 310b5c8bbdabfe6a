"""Serial-or-parallel crossover of every parallel numba kernel, idle and with the CPU loaded.

For each kernel and size this times the serial compile and the parallel one (median of
``REPEATS`` calls, same inputs, same process) and prints the ratio, once as the machine is and
once with a busy loop (``yes > /dev/null``, started and stopped by this script) on another
core. The ``*_SERIAL_BELOW`` constants beside the kernels are read off these tables. The batched
fleet step (``step_batch`` against ``step_batch_parallel``) gets its own table by agent count
(envs x UAVs), from which ``flight_batch.PARALLEL_MIN_AGENTS`` was read.

Usage::

    python -m uav_dispatch.tools.benchmarks.crossover            # about a minute on 2 cores
    python -m uav_dispatch.tools.benchmarks.crossover --no-load  # idle column only
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from uav_dispatch import Field, fleet_v0
from uav_dispatch.planner import free_visibility_graph
from uav_dispatch.tools.benchmarks.study.scenarios import paper_obstacles

__all__ = ["busy_core", "crossover_rows", "fleet_rows", "main"]

REPEATS = 7
#: Field sides: free cells from about 50 to about 2,400.
SIDES = (8, 12, 16, 23, 32, 40, 50)

#: kernel name -> module, serial compile, parallel compile.
_fw = importlib.import_module("uav_dispatch.planner.floyd_warshall")
_vis = importlib.import_module("uav_dispatch.planner.visibility")
_sym = importlib.import_module("uav_dispatch.planner.symmetry")


def _median_s(call: Callable[[], object]) -> float:
    call()
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _cases(side: int) -> dict[str, tuple[Callable[[], object], Callable[[], object]]]:
    """kernel -> (serial call, parallel call) on the paper's field of this side."""
    field = Field.random(side, side, paper_obstacles(side), seed=0)
    W = free_visibility_graph(field)
    n = W.shape[0]
    idx = np.arange(n, dtype=np.int64)
    out = np.empty_like(W)
    N = np.empty(W.shape, np.int16)
    no_succ = np.empty((0, 0), np.int16)
    chunk = _fw.CHUNK * 4 // W.itemsize

    def fw(kernel):
        return lambda: kernel(W.copy(), no_succ, _fw.TILE, chunk)

    cells = np.asarray(field.free_cells, dtype=np.int64)
    rows, cols = np.divmod(cells, field.width)
    labels = np.ascontiguousarray(field.components[cells])
    tables = _vis._prefix_tables(field.obstacles)
    full = np.full((n, n), np.inf)
    at = np.arange(n, dtype=np.int64)

    def vis(kernel):
        return lambda: kernel(tables, labels, rows, cols, full, at)

    return {
        "floyd_warshall": (fw(_fw._fw_blocked_serial), fw(_fw._fw_blocked)),
        "gather": (
            lambda: _fw._gather_serial(W, idx, out),
            lambda: _fw._gather_kernel(W, idx, out),
        ),
        "init_successors": (
            lambda: _fw._init_successors_serial(W, N),
            lambda: _fw._init_successors_kernel(W, N),
        ),
        "remap_successors": (
            lambda: _fw._remap_successors_serial(N, idx),
            lambda: _fw._remap_successors_kernel(N, idx),
        ),
        "visibility": (vis(_vis._visibility_kernel_serial), vis(_vis._visibility_kernel)),
        "symmetrize_min": (
            lambda: _sym._symmetrize_min_serial(out),
            lambda: _sym._symmetrize_min(out),
        ),
    }


@contextmanager
def busy_core(on: bool) -> Iterator[None]:
    """Keep one core busy with ``yes > /dev/null`` while the block runs (when ``on``)."""
    if not on:
        yield
        return
    proc = subprocess.Popen(["yes"], stdout=subprocess.DEVNULL)
    try:
        time.sleep(0.2)
        yield
    finally:
        proc.terminate()
        proc.wait()


def crossover_rows(loaded: bool) -> list[tuple[str, int, float, float]]:
    """(kernel, n, serial s, parallel s) for every kernel and side."""
    rows = []
    with busy_core(loaded):
        for side in SIDES:
            cases = _cases(side)
            n = free_visibility_graph(Field.random(side, side, paper_obstacles(side))).shape[0]
            for name, (serial, parallel) in cases.items():
                rows.append((name, n, _median_s(serial), _median_s(parallel)))
    return rows


#: (envs, UAVs per env) of the batched fleet step rows.
FLEET_SIZES = ((1, 3), (4, 3), (8, 10), (16, 10), (32, 10), (64, 10), (256, 10))
#: Fleet steps per timed call: 2-50 ms of work, so one descheduling does not decide a row.
STEPS_PER_CALL = 50


def fleet_rows(loaded: bool) -> list[tuple[str, int, float, float]]:
    """("fleet_step", agents, serial s, parallel s): one step of ``fleet_v0.vector_env`` on
    the paper's 60x60 fleet scenario, pre-drawn random actions, per batch size."""
    rows = []
    with busy_core(loaded):
        for num_envs, n_uavs in FLEET_SIZES:
            times = []
            for parallel in (False, True):
                vec = fleet_v0.vector_env(num_envs=num_envs, n_uavs=n_uavs, parallel=parallel)
                vec.reset(seed=0)
                pool = np.random.default_rng(0).uniform(-1, 1, (16, *vec.action_shape))
                counter = iter(range(2**62))

                def step(vec=vec, pool=pool, counter=counter) -> None:
                    for _ in range(STEPS_PER_CALL):
                        vec.step(pool[next(counter) % len(pool)])

                times.append(_median_s(step) / STEPS_PER_CALL)
            rows.append(("fleet_step", num_envs * n_uavs, times[0], times[1]))
    return rows


def _table(rows: list[tuple[str, int, float, float]], title: str) -> str:
    lines = [f"### {title}", "", "| kernel | n | serial ms | parallel ms | serial / parallel |"]
    lines.append("|---|---:|---:|---:|---:|")
    for name, n, s, p in sorted(rows, key=lambda r: (r[0], r[1])):
        lines.append(f"| {name} | {n} | {s * 1e3:.3f} | {p * 1e3:.3f} | {s / p:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-load", action="store_true", help="skip the loaded measurement")
    args = parser.parse_args(argv)
    for loaded in (False,) if args.no_load else (False, True):
        uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
        rows = crossover_rows(loaded) + fleet_rows(loaded)
        what = "one core kept busy by `yes`" if loaded else "as found"
        print(_table(rows, f"{what}; uptime before: {uptime}; cpus {os.cpu_count()}"))
        print()


if __name__ == "__main__":
    main()
