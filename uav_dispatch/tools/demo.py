"""``uav-dispatch demo``: the paper's experiment in one command.

Builds a uniform random field (the paper's 60x60 with 100 obstacles by default), puts UAVs
on random free cells and an incident on another, asks the oracle which UAV to send, prints
the decision and writes a PNG of every UAV's shortest path to the target in the look of the
paper's Figure 5.

The field is ``Field.random(size, size, obstacles, seed=seed)``, so the same seed gives the
same field in Python; the UAV and target cells come from a second stream of the same seed.

Timing: the planner runs twice. The first planning and query include numba compiling the
kernels (the first run on a machine) or loading them from numba's disk cache (every later
run); the second, on a fresh :class:`~uav_dispatch.Oracle` of the same field, is the planner's
own time, and its dispatch query is timed after one untimed query. The last line is the whole
command's time after its imports.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from uav_dispatch import Field, Oracle
from uav_dispatch.render import plot_dispatch
from uav_dispatch.tools.io import save_figure
from uav_dispatch.tools.options import out_file
from uav_dispatch.tools.threads import add_threads_argument, set_threads

T = TypeVar("T")
DESCRIPTION = "plan on a field, print the dispatch decision, save a PNG"
#: What the first run costs, measured with ``time`` on the 2-core CI-type machine
#: (docs/benchmarks.md).
COMPILE_NOTE = (
    "numba compiles the kernels on a machine's first run: the whole demo took 26 s there idle, "
    "89 s busy; later runs load them from numba's disk cache: 2.5 s idle, 10 s busy"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the demo's options to its subcommand parser."""
    parser.add_argument("--size", type=int, default=60, help="field side in cells (default 60)")
    parser.add_argument(
        "--obstacles", type=int, default=100, help="number of obstacle cells (default 100)"
    )
    parser.add_argument("--uavs", type=int, default=10, help="number of UAVs (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--out",
        default="dispatch.png",
        help="PNG to write, its folder created if missing (default ./dispatch.png); an "
        "existing file is refused unless --overwrite",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the --out file if it exists (checked before planning)",
    )
    add_threads_argument(parser)


def _check(args: argparse.Namespace) -> Path:
    """Validate the options before any work; returns the output path."""
    if args.size < 2:
        raise ValueError(f"--size must be at least 2, got {args.size}")
    if args.uavs < 1:
        raise ValueError(f"--uavs must be at least 1, got {args.uavs}")
    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    if args.uavs >= args.size * args.size:
        raise ValueError(
            f"--uavs {args.uavs} and the target need {args.uavs + 1} free cells, more than the "
            f"{args.size * args.size} cells of a {args.size}x{args.size} field"
        )
    room = args.size * args.size - args.uavs - 1
    if not 0 <= args.obstacles <= room:
        raise ValueError(
            f"--obstacles must be within 0..{room} to leave a free cell for each of the "
            f"{args.uavs} UAVs and the target on a {args.size}x{args.size} field, "
            f"got {args.obstacles}"
        )
    return out_file(args.out, (".png",), overwrite=args.overwrite)


def _scene(args: argparse.Namespace):
    field = Field.random(args.size, args.size, args.obstacles, seed=args.seed)
    # A second stream of the same seed: the field stays Field.random(..., seed=seed).
    rng = np.random.default_rng([args.seed, 1])
    cells = rng.choice(field.free_cells, size=args.uavs + 1, replace=False)
    return field, cells[:-1].astype(np.int64), int(cells[-1])


def run(args: argparse.Namespace) -> int:
    """Plan, print the decision and write the PNG; returns the exit code."""
    began = time.perf_counter()
    out = _check(args)
    set_threads(args.threads)

    field, uav_cells, target = _scene(args)
    rc = field.cell_rc
    print(f"field: {field.height}x{field.width}, {field.n_obstacles} obstacles (seed {args.seed})")
    print(f"{len(uav_cells)} UAVs, target cell {target} at (row, col) {rc(target)}")
    print(f"planning ({COMPILE_NOTE}) ...", flush=True)
    oracle, decision = _plan(field, uav_cells, target)
    _print_decision(field, uav_cells, decision)
    ax = plot_dispatch(field, uav_cells, target, decision, oracle=oracle)
    ax.figure.suptitle(f"{field.height}x{field.width} field, {field.n_obstacles} obstacles")
    out_file(out, (".png",), overwrite=args.overwrite)  # nothing saved there meanwhile
    save_figure(ax.figure, out, dpi=120)
    print(f"wrote {out}")
    print(f"total {time.perf_counter() - began:.1f} s (the command's work, after imports)")
    return 0


def _timed(work: Callable[[], T]) -> tuple[T, float]:
    """``work()`` and the seconds it took."""
    start = time.perf_counter()
    result = work()
    return result, time.perf_counter() - start


def _plan(field: Field, uav_cells: np.ndarray, target: int):
    """The oracle and its decision; prints the cold and warm planner times and the query's."""
    cold_oracle = Oracle(field)
    _, cold = _timed(lambda: cold_oracle.prepare().dispatch(uav_cells, target))
    print(
        f"first planning and query: {cold:.2f} s ({cold_oracle.engine} over {field.n_free} "
        "free cells; includes compiling the numba kernels, or loading them from its disk cache)"
    )
    oracle = Oracle(field)
    _, warm = _timed(oracle.prepare)
    oracle.dispatch(uav_cells, target)  # the fresh oracle's first query fills its caches
    decision, query = _timed(lambda: oracle.dispatch(uav_cells, target))
    print(
        f"planner: {oracle.engine} over {field.n_free} free cells in {warm:.2f} s (kernels "
        f"ready, a fresh Oracle of the same field); dispatch query {query * 1e3:.3f} ms"
    )
    return oracle, decision


def _print_decision(field, uav_cells: np.ndarray, decision) -> None:
    rc = field.cell_rc
    if decision.uav is None:
        print("decision: no UAV can reach the target (obstacles wall it off: Figure 5a)")
    else:
        legs = len(decision.path) - 1
        print(
            f"decision: UAV {decision.uav} at {rc(int(uav_cells[decision.uav]))}, "
            f"ETA {decision.eta:.3f} (speed 1 cell per unit time), "
            f"{legs} straight leg{'s' if legs != 1 else ''}"
        )
        print("path (row, col): " + " -> ".join(str(rc(cell)) for cell in decision.path))
    print("UAV  cell (row, col)  ETA")
    for k, (cell, eta) in enumerate(zip(uav_cells, decision.etas, strict=True)):
        mark = " <- chosen" if k == decision.uav else ""
        text = f"{eta:.3f}" if np.isfinite(eta) else "unreachable"
        print(f"{k:>3}  {rc(int(cell))!s:<15}  {text}{mark}")
    unreachable = np.flatnonzero(~np.isfinite(decision.etas)).tolist()
    print(f"unreachable UAVs: {unreachable if unreachable else 'none'}")
