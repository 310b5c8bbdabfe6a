"""``uav-dispatch bench``: the planner benchmark and the paper's timing scenarios 2-4.

- ``uav-dispatch bench planner [--quick] [--repeats N] [--out table.md|table.json]
  [--overwrite]`` prints the planner table (this project's kernels against scipy and the
  paper's Python loop, the targets with PASS/FAIL, the machine); an existing ``--out`` file
  is refused before the run unless ``--overwrite``; see
  :mod:`uav_dispatch.tools.benchmarks.planner`.
- ``uav-dispatch bench scenario2|scenario3|scenario4|all [--quick] [--repeats N] [--seed S]
  [--budget-scale F] [--out results/]`` runs the timing study and writes CSV, fits, plots and
  ``summary.md`` into the folder; see :mod:`uav_dispatch.tools.benchmarks.study.timing`.
- ``uav-dispatch bench full --out results/`` is the published measurement
  (``docs/benchmarks.md``) in one command: the planner table (``planner.md`` and
  ``planner.json`` in the folder), then all three scenarios.
- ``uav-dispatch bench env [--config SCENARIO] [--duration S] [--num-envs N]``: dispatch env
  decisions per second and reset times, then the native vector env beside ``SyncVectorEnv``
  (N envs, default 512), then Floyd-Warshall on the 60x60 field against scipy
  (``--no-planner`` skips it); see :mod:`uav_dispatch.tools.benchmarks.env`.
- ``uav-dispatch bench fleet [--config SCENARIO] [--duration S] [--num-envs N]``: fleet env
  steps per second, single and batched (N fleets, default 256); see
  :mod:`uav_dispatch.tools.benchmarks.fleet`.
- ``uav-dispatch bench city [--quick] [--incidents N] [--sites N] [--sites-only]
  [--site-maps A,B] [--cache DIR] [--out city.md|city.json] [--overwrite]``: the exact oracle
  on the 256x256 city maps beside scipy and the dense engine, then the city envs on N
  demand-site trees (default 2,000) beside incidents anywhere and the 60x60 field, the
  targets with PASS/FAIL; see :mod:`uav_dispatch.tools.benchmarks.city`.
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

from uav_dispatch.tools.benchmarks.city import MAPS as CITY_MAPS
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
from uav_dispatch.tools.distributed import RAY_ADDRESS_HELP, check_worker_options
from uav_dispatch.tools.io import mark_written
from uav_dispatch.tools.options import MAX_STEPS, check_count, show_progress
from uav_dispatch.tools.threads import add_threads_argument, set_threads

#: The most repeats of one benchmark point.
MAX_REPEATS = 10_000
#: Defaults of the options that only some modes use.
CITY_INCIDENTS = 1000
CITY_SITES = 2000
DURATION = 3.0
_STUDIES = ("scenario2", "scenario3", "scenario4", "all", "full")
#: (option's dest, the modes that use it, its default).
OPTION_MODES = (
    ("steps", ("soak",), DISPATCH_STEPS),
    ("fleet_steps", ("soak",), FLEET_STEPS),
    ("incidents", ("city",), CITY_INCIDENTS),
    ("sites", ("city",), CITY_SITES),
    ("site_maps", ("city",), ",".join(CITY_MAPS)),
    ("duration", ("env", "fleet", "city", "state"), DURATION),
    ("budget_scale", _STUDIES, 1.0),
    ("episodes", ("hindsight",), DEFAULT_EPISODES),
    ("time_limit", ("hindsight",), DEFAULT_TIME_LIMIT),
)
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
    parser.add_argument("--steps", type=int, default=None, help="soak: dispatch steps (1,000,000)")
    parser.add_argument("--fleet-steps", type=int, default=None, help="soak: fleet steps (200,000)")
    parser.add_argument(
        "--incidents",
        type=int,
        default=None,
        help=f"city: dispatch calls per map and K (a new target each; {CITY_INCIDENTS})",
    )
    parser.add_argument(
        "--sites",
        type=int,
        default=None,
        help=f"city: demand sites per map for the site-tree part ({CITY_SITES}; 0 skips it)",
    )
    parser.add_argument("--sites-only", action="store_true", help="city: only the demand-site part")
    parser.add_argument(
        "--site-maps",
        default=None,
        help=f"city: maps of the demand-site part, comma-separated (default {','.join(CITY_MAPS)})",
    )
    parser.add_argument(
        "--cache",
        default=None,
        help="city: folder of the oracle and site-tree files (default: $UAV_DISPATCH_CACHE, "
        "else ~/.cache/uav-dispatch)",
    )
    parser.add_argument(
        "--config",
        default=None,
        help="env / fleet / state: a scenario name or YAML file (default: paper_60x60, "
        "fleet/paper_60x60)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help=f"env / fleet / city / state: seconds per measurement ({DURATION:g})",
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
        default=None,
        help=f"hindsight: episodes per scenario (default {DEFAULT_EPISODES})",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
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
        default=None,
        help="multiply every engine's time budget (study; default 1)",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="planner / city: a .md or .json file (default: print only), not an existing "
        "one unless --overwrite; study: a folder (default results/)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="study / full: write into --out even when another command or a person wrote "
        "it; planner / city: replace the --out file if it exists",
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
    # An option given to a mode that does not use it is an error, not silently ignored;
    # then the defaults of the options left out are filled in.
    for dest, modes, default in OPTION_MODES:
        value = getattr(args, dest)
        if value is not None and args.what not in modes:
            option = "--" + dest.replace("_", "-")
            raise ValueError(
                f"{option} is only for bench {' / '.join(modes)}, not bench {args.what}"
            )
        if value is None:
            setattr(args, dest, default)
    if args.repeats is not None:
        check_count(args.repeats, "--repeats", 1, MAX_REPEATS)
    check_count(args.steps, "--steps", 1, MAX_STEPS)
    check_count(args.fleet_steps, "--fleet-steps", 1, MAX_STEPS)
    check_count(args.incidents, "--incidents", 1, MAX_STEPS)
    check_count(args.episodes, "--episodes", 1, MAX_STEPS)
    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    if not (math.isfinite(args.budget_scale) and args.budget_scale > 0):
        raise ValueError(f"--budget-scale must be positive and finite, got {args.budget_scale}")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration must be positive and finite, got {args.duration}")
    for flag, given in (("--sites-only", args.sites_only), ("--cache", args.cache is not None)):
        if given and args.what != "city":
            raise ValueError(f"{flag} is only for bench city, not bench {args.what}")
    if args.no_planner and args.what != "env":
        raise ValueError(f"--no-planner is only for bench env, not bench {args.what}")
    if args.num_envs is not None and args.what not in ("env", "fleet"):
        raise ValueError(f"--num-envs is only for bench env and bench fleet, not bench {args.what}")
    if args.config is not None and args.what not in ("env", "fleet", "state", "hindsight"):
        raise ValueError(
            f"--config is only for bench env, fleet, state and hindsight, not bench {args.what}"
        )
    if args.overwrite and args.what in ("env", "fleet", "soak", "state", "hindsight"):
        raise ValueError(
            f"--overwrite is only for --out (bench planner, city, full, all, scenario2-4), "
            f"not bench {args.what}"
        )
    if args.overwrite and args.what in ("planner", "city") and args.out is None:
        raise ValueError(f"--overwrite needs --out (bench {args.what} writes only to --out)")


def _planner(args: argparse.Namespace, outs: list, recheck: bool = False) -> None:
    result = run_planner_bench(args.quick, args.repeats or PLANNER_REPEATS)
    print(planner_markdown(result))
    for out in outs:
        if recheck:  # a file may have been saved there while the benchmark ran
            check_out(out, args.overwrite)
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
        overwrite=args.overwrite,
    )


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark; returns the exit code."""
    _check(args)
    check_worker_options(args.workers, args.ray_address)
    set_threads(args.threads)
    if args.what == "planner":
        out = check_out(args.out, args.overwrite)
        _planner(args, [out] if out is not None else [], recheck=True)
    elif args.what in ("env", "fleet", "state", "hindsight") and args.out is not None:
        raise ValueError(f"--out is not used by bench {args.what} (it prints its table)")
    elif args.what == "env":
        run_env_bench(
            args.config or "paper_60x60",
            args.duration,
            DEFAULT_NUM_ENVS if args.num_envs is None else args.num_envs,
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
        fleets = DEFAULT_FLEETS if args.num_envs is None else args.num_envs
        run_fleet_bench(args.config or "fleet/paper_60x60", args.duration, args.seed, fleets)
    elif args.what == "city":
        if args.incidents < 1:
            raise ValueError(f"--incidents must be a positive integer, got {args.incidents}")
        if args.sites < 0:
            raise ValueError(f"--sites must be a non-negative integer, got {args.sites}")
        maps = tuple(m for m in args.site_maps.split(",") if m)
        unknown = [m for m in maps if m not in CITY_MAPS]
        if unknown or not maps:
            raise ValueError(f"--site-maps must name maps of {list(CITY_MAPS)}, got {unknown}")
        if args.sites_only and args.sites == 0:
            raise ValueError("--sites-only needs --sites >= 1")
        out = check_out(args.out, args.overwrite)
        results = run_city_bench(
            args.quick, args.incidents, args.seed, duration=args.duration, sites=args.sites,
            cache=args.cache, sites_only=args.sites_only, site_maps=maps,
        )  # fmt: skip
        print(city_markdown(results))
        if out is not None:
            check_out(out, args.overwrite)  # a file may have been saved there meanwhile
            print(f"wrote {write_city_result(results, out)}")
    elif args.what == "soak":
        return run_soak(args.steps, args.fleet_steps, not args.no_progress and sys.stderr.isatty())
    elif args.what == "full":
        folder = check_folder(args.out or "results", args.overwrite)
        _planner(args, [folder / "planner.md", folder / "planner.json"])
        mark_written(folder, ["planner.md", "planner.json"])
        _study(args, "all")
    else:
        _study(args, args.what)
    return 0
