"""``uav-dispatch bench``: the planner benchmark and the paper's timing scenarios 2-4.

- ``uav-dispatch bench planner [--quick] [--repeats N] [--out table.md|table.json]`` prints
  the planner table (this project's kernels against scipy and the paper's Python loop, the
  targets with PASS/FAIL, the machine); see :mod:`uav_dispatch.tools.benchmarks.planner`.
- ``uav-dispatch bench scenario2|scenario3|scenario4|all [--quick] [--repeats N] [--seed S]
  [--budget-scale F] [--out results/]`` runs the timing study and writes CSV, fits, plots and
  ``summary.md`` into the folder; see :mod:`uav_dispatch.tools.benchmarks.study.timing`.
- ``uav-dispatch bench full --out results/`` is the README measurement in one command: the
  planner table (``planner.md`` and ``planner.json`` in the folder), then all three scenarios.
- ``uav-dispatch bench env [--config SCENARIO] [--duration S] [--num-envs N]``: dispatch env
  decisions per second and reset times, then the native vector env beside ``SyncVectorEnv``
  (N envs, default 512), then Floyd-Warshall on the 60x60 field against scipy
  (``--no-planner`` skips it); see :mod:`uav_dispatch.tools.benchmarks.env`.
- ``uav-dispatch bench fleet [--config SCENARIO] [--duration S] [--num-envs N]``: fleet env
  steps per second, single and batched (N fleets, default 256); see
  :mod:`uav_dispatch.tools.benchmarks.fleet`.
- ``uav-dispatch bench city [--quick] [--incidents N] [--out city.md|city.json]``: the exact
  oracle on the 256x256 city maps beside scipy and the dense engine, the targets with
  PASS/FAIL; see :mod:`uav_dispatch.tools.benchmarks.city`.
- ``uav-dispatch bench state [--config SCENARIO] [--duration S]``: the dispatch env's
  ``get_state`` + ``set_state`` round trip beside one step; see
  :mod:`uav_dispatch.tools.benchmarks.state`.
- ``uav-dispatch bench hindsight [--config A,B] [--episodes N] [--time-limit S]``: the
  hindsight solver's gap, share optimal and time per episode (default tiny, paper_10x10,
  hotspots; 10 episodes; 60 s); see :mod:`uav_dispatch.tools.benchmarks.hindsight`.
- ``uav-dispatch bench soak [--steps N] [--fleet-steps M]``: RSS along 1,000,000 dispatch and
  200,000 fleet steps with resets; exit code 1 when it grows by 1 % or more after warm-up;
  see :mod:`uav_dispatch.tools.benchmarks.soak`.

The study takes ``--workers N [--ray-address ADDR]``: its scenarios on N Ray workers (see
:mod:`uav_dispatch.tools.distributed`); the default, 1, is serial, as the published study is
(timings measured beside each other on one machine disturb each other).

Bad options are reported in one line before any work (exit code 2).
"""

from __future__ import annotations

import argparse
import math
import sys

from uav_dispatch.tools.benchmarks.city import city_markdown, run_city_bench, write_city_result
from uav_dispatch.tools.benchmarks.env import DEFAULT_NUM_ENVS, run_env_bench
from uav_dispatch.tools.benchmarks.fleet import DEFAULT_FLEETS, run_fleet_bench
from uav_dispatch.tools.benchmarks.hindsight import (
    DEFAULT_CONFIGS,
    DEFAULT_EPISODES,
    DEFAULT_TIME_LIMIT,
    run_hindsight_bench,
)
from uav_dispatch.tools.benchmarks.planner import DEFAULT_REPEATS as PLANNER_REPEATS
from uav_dispatch.tools.benchmarks.planner import (
    check_out,
    planner_markdown,
    run_planner_bench,
    write_result,
)
from uav_dispatch.tools.benchmarks.soak import DISPATCH_STEPS, FLEET_STEPS, run_soak
from uav_dispatch.tools.benchmarks.state import run_state_bench
from uav_dispatch.tools.benchmarks.study.timing import DEFAULT_REPEATS as STUDY_REPEATS
from uav_dispatch.tools.benchmarks.study.timing import (
    QUICK_REPEATS,
    check_folder,
    run_study,
)
from uav_dispatch.tools.distributed import RAY_ADDRESS_HELP, check_address, check_workers
from uav_dispatch.tools.options import show_progress
from uav_dispatch.tools.threads import add_threads_argument, set_threads

DESCRIPTION = "time the planner (planner table, paper scenarios 2-4) and the environments"
WHAT = (
    "planner", "scenario2", "scenario3", "scenario4", "all", "full", "env", "fleet", "city", "soak",
    "state", "hindsight",
)  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the bench options to its subcommand parser."""
    parser.add_argument(
        "what",
        choices=WHAT,
        help="planner: the kernel table; scenarioN / all: the paper's study; full: both; "
        "env / fleet: environment throughput; city: the exact oracle on city maps; "
        "soak: memory over many steps; state: env snapshots; hindsight: the hindsight solver",
    )
    parser.add_argument(
        "--steps", type=int, default=DISPATCH_STEPS, help="soak: dispatch steps (1,000,000)"
    )
    parser.add_argument(
        "--fleet-steps", type=int, default=FLEET_STEPS, help="soak: fleet steps (200,000)"
    )
    parser.add_argument(
        "--incidents",
        type=int,
        default=1000,
        help="city: dispatch calls per map and K (a new target each)",
    )
    parser.add_argument(
        "--config",
        default=None,
        help="env / fleet / state: a scenario name or YAML file (default: paper_60x60, "
        "fleet/paper_60x60)",
    )
    parser.add_argument(
        "--duration", type=float, default=3.0, help="env / fleet / state: seconds per measurement"
    )
    parser.add_argument(
        "--num-envs",
        type=int,
        default=None,
        help=f"env / fleet: envs of the vector env measurements (default {DEFAULT_NUM_ENVS} "
        f"for env, {DEFAULT_FLEETS} for fleet)",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=DEFAULT_EPISODES,
        help=f"hindsight: episodes per scenario (default {DEFAULT_EPISODES})",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT,
        help=f"hindsight: seconds per episode (default {DEFAULT_TIME_LIMIT:g})",
    )
    parser.add_argument(
        "--no-planner",
        action="store_true",
        help="env: skip Floyd-Warshall on the 60x60 field against scipy (about 90 s)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="small sizes only, for CI (planner < 30 s, study < 1 min)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=None,
        help="runs per work (default: planner 5; study 3, or 1 with --quick)",
    )
    parser.add_argument("--seed", type=int, default=0, help="field seed of repeat 0 (study)")
    parser.add_argument(
        "--budget-scale",
        type=float,
        default=1.0,
        help="multiply every engine's time budget (study; default 1)",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="planner: a .md or .json file (default: print only); study: a folder "
        "(default results/)",
    )
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (study; there is none anyway when stderr is not a terminal)",
    )
    add_threads_argument(parser)
    add_worker_arguments(parser)


def add_worker_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers`` / ``--ray-address`` of the study (see
    :mod:`uav_dispatch.tools.distributed`)."""
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="study: run scenarios on N Ray workers at once (default 1, serial: parallel "
        "timings on one machine disturb each other)",
    )
    parser.add_argument("--ray-address", default=None, help=RAY_ADDRESS_HELP)


def _check(args: argparse.Namespace) -> None:
    if args.repeats is not None and args.repeats < 1:
        raise ValueError(f"--repeats must be a positive integer, got {args.repeats}")
    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    if not (math.isfinite(args.budget_scale) and args.budget_scale > 0):
        raise ValueError(f"--budget-scale must be positive and finite, got {args.budget_scale}")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration must be positive and finite, got {args.duration}")
    if args.no_planner and args.what != "env":
        raise ValueError(f"--no-planner is only for bench env, not bench {args.what}")


def _planner(args: argparse.Namespace, outs: list) -> None:
    result = run_planner_bench(args.quick, args.repeats or PLANNER_REPEATS)
    print(planner_markdown(result))
    for out in outs:
        print(f"wrote {write_result(result, out)}")


def _study(args: argparse.Namespace, what: str) -> None:
    run_study(
        [what],
        args.out or "results",
        repeats=args.repeats or (QUICK_REPEATS if args.quick else STUDY_REPEATS),
        seed=args.seed,
        quick=args.quick,
        budget_scale=args.budget_scale,
        progress=show_progress(args.no_progress),
        workers=args.workers,
        address=args.ray_address,
    )


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark; returns the exit code."""
    _check(args)
    check_workers(args.workers)
    check_address(args.ray_address)
    set_threads(args.threads)
    if args.what == "planner":
        out = check_out(args.out)
        _planner(args, [out] if out is not None else [])
    elif args.what in ("env", "fleet", "state", "hindsight") and args.out is not None:
        raise ValueError(f"--out is not used by bench {args.what} (it prints its table)")
    elif args.what == "env":
        run_env_bench(
            args.config or "paper_60x60",
            args.duration,
            args.num_envs or DEFAULT_NUM_ENVS,
            planner=not args.no_planner,
        )
    elif args.what == "hindsight":
        if not (math.isfinite(args.time_limit) and args.time_limit > 0):
            raise ValueError(f"--time-limit must be positive and finite, got {args.time_limit}")
        configs = args.config.split(",") if args.config else list(DEFAULT_CONFIGS)
        run_hindsight_bench(configs, args.episodes, args.time_limit)
    elif args.what == "state":
        run_state_bench(args.config or "paper_60x60", args.duration)
    elif args.what == "fleet":
        fleets = args.num_envs or DEFAULT_FLEETS
        run_fleet_bench(args.config or "fleet/paper_60x60", args.duration, args.seed, fleets)
    elif args.what == "city":
        if args.incidents < 1:
            raise ValueError(f"--incidents must be a positive integer, got {args.incidents}")
        out = check_out(args.out)
        results = run_city_bench(args.quick, args.incidents, args.seed, duration=args.duration)
        print(city_markdown(results))
        if out is not None:
            print(f"wrote {write_city_result(results, out)}")
    elif args.what == "soak":
        return run_soak(args.steps, args.fleet_steps, not args.no_progress and sys.stderr.isatty())
    elif args.what == "full":
        folder = check_folder(args.out or "results")
        _planner(args, [folder / "planner.md", folder / "planner.json"])
        _study(args, "all")
    else:
        _study(args, args.what)
    return 0
