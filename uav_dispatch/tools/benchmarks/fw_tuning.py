"""Tile and chunk sizes of the blocked Floyd-Warshall kernel, measured on this machine.

Times the parallel kernel (``_fw_blocked``) for every ``--tiles`` x ``--chunks`` pair on the
paper's field of ``--side`` (free-cell float32 matrix), distances only and with successors,
each the best of ``--repeats`` runs, and prints them with ``uptime``. ``TILE`` and ``CHUNK`` in
``uav_dispatch/planner/floyd_warshall.py`` were chosen from this table.

Usage::

    python -m uav_dispatch.tools.benchmarks.fw_tuning --side 40
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import time

import numpy as np

from uav_dispatch import Field
from uav_dispatch.planner import free_visibility_graph
from uav_dispatch.tools.benchmarks.study.scenarios import paper_obstacles

__all__ = ["main", "time_kernel"]

_fw = importlib.import_module("uav_dispatch.planner.floyd_warshall")


def time_kernel(W: np.ndarray, successors: bool, tile: int, chunk: int, repeats: int) -> float:
    """Best seconds of ``repeats`` runs of the parallel kernel on a copy of ``W``."""
    best = np.inf
    for _ in range(repeats):
        D = W.copy()
        N = _fw.initial_successors(D) if successors else np.empty((0, 0), np.int16)
        start = time.perf_counter()
        _fw._fw_blocked(D, N, tile, chunk)
        best = min(best, time.perf_counter() - start)
    return float(best)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=40)
    parser.add_argument("--tiles", type=int, nargs="+", default=[32, 64, 96, 128])
    parser.add_argument("--chunks", type=int, nargs="+", default=[512, 1024, 2048, 4096])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    field = Field.random(args.side, args.side, paper_obstacles(args.side), seed=0)
    W = free_visibility_graph(field)
    n = W.shape[0]
    time_kernel(W[:100, :100].copy(), True, 16, 64, 1)  # compile or load once
    print(f"n = {n}; uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout}")
    print("| successors | tile | chunk (float32 columns) | seconds | relaxations/s |")
    print("|---|---:|---:|---:|---:|")
    for successors in (False, True):
        for tile in args.tiles:
            for chunk in args.chunks:
                s = time_kernel(W, successors, tile, chunk, args.repeats)
                print(f"| {successors} | {tile} | {chunk} | {s:.3f} | {n**3 / s:.3g} |", flush=True)
    print(f"uptime after: {subprocess.run(['uptime'], capture_output=True, text=True).stdout}")


if __name__ == "__main__":
    main()
