"""``uav-dispatch demo``: the paper's experiment in one command.

Builds a uniform random field (the paper's 60x60 with 100 obstacles by default), puts UAVs
on random free cells and an incident on another, asks the oracle which UAV to send, prints
the decision and writes a PNG of every UAV's shortest path to the target in the look of the
paper's Figure 5.

The field is ``Field.random(size, size, obstacles, seed=seed)``, so the same seed gives the
same field in Python; the UAV and target cells come from a second stream of the same seed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from uav_dispatch import Field, Oracle
from uav_dispatch.render import plot_dispatch
from uav_dispatch.tools.io import save_figure

DESCRIPTION = "plan on a field, print the dispatch decision, save a PNG"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the demo's options to its subcommand parser."""
    parser.add_argument("--size", type=int, default=60, help="field side in cells (default 60)")
    parser.add_argument(
        "--obstacles", type=int, default=100, help="number of obstacle cells (default 100)"
    )
    parser.add_argument("--uavs", type=int, default=10, help="number of UAVs (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--out", default="dispatch.png", help="PNG to write (default ./dispatch.png)"
    )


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
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise ValueError(f"--out must be a .png file, got {args.out!r}")
    if not out.parent.is_dir():
        raise FileNotFoundError(f"--out folder {str(out.parent)!r} does not exist")
    return out


def _scene(args: argparse.Namespace):
    field = Field.random(args.size, args.size, args.obstacles, seed=args.seed)
    # A second stream of the same seed: the field stays Field.random(..., seed=seed).
    rng = np.random.default_rng([args.seed, 1])
    cells = rng.choice(field.free_cells, size=args.uavs + 1, replace=False)
    return field, cells[:-1].astype(np.int64), int(cells[-1])


def run(args: argparse.Namespace) -> int:
    """Plan, print the decision and write the PNG; returns the exit code."""
    out = _check(args)

    field, uav_cells, target = _scene(args)
    rc = field.cell_rc
    print(f"field: {field.height}x{field.width}, {field.n_obstacles} obstacles (seed {args.seed})")
    print(f"{len(uav_cells)} UAVs, target cell {target} at (row, col) {rc(target)}")
    print("planning (numba compiles the planner once, ~30 s on the first run) ...", flush=True)
    oracle = Oracle(field)
    start = time.perf_counter()
    oracle.prepare()
    planned = time.perf_counter() - start
    start = time.perf_counter()
    decision = oracle.dispatch(uav_cells, target)
    query = time.perf_counter() - start
    print(
        f"planner: {oracle.engine} over {field.n_free} free cells in {planned:.2f} s; "
        f"dispatch query {query * 1e3:.3f} ms"
    )
    _print_decision(field, uav_cells, decision)
    ax = plot_dispatch(field, uav_cells, target, decision, oracle=oracle)
    ax.figure.suptitle(f"{field.height}x{field.width} field, {field.n_obstacles} obstacles")
    save_figure(ax.figure, out, dpi=120)
    print(f"wrote {out}")
    return 0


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
