"""Compare flight policies on the fleet env, trained models included (paired, seeded episodes).

``uav-dispatch evaluate`` covers the dispatch env; this is its fleet counterpart. Episode
``i`` is reset with seed ``seed + i`` for every policy, so the policies fly the same incident
streams. Per policy it reports the mean response time (95 % t interval over episodes), p90,
served / dropped / unfinished incidents, the flown length (all UAVs, whole episode) and its
paired excess over the oracle flight policy's, the path ratio (flown / planner length over
the legs of served incidents: 1.0 is the oracle's optimum), blocked moves and conflicts.

Usage::

    uav-dispatch evaluate-fleet --config fleet/tiny \\
        --policies oracle_flight,straight_line,sb3:runs/ppo-fleet_tiny-s0/model.zip \\
        --episodes 20 --seed 20000 --out results/fleet

Like ``uav-dispatch evaluate``, the command checks ``--out`` first, keeps every finished
episode in ``<out>.progress.jsonl`` (``--resume`` continues an interrupted run of the same
command) and replaces the output folder as a whole at the end.
"""

from __future__ import annotations

import argparse
import functools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uav_dispatch import fleet_v0
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.policies.flight import FlightPolicy, make_flight_policy
from uav_dispatch.render.charts import plot_response_times
from uav_dispatch.tools.distributed import (
    check_address,
    check_worker_options,
    check_workers,
    run_episodes,
)
from uav_dispatch.tools.evaluation.evaluate import (
    add_run_arguments,
    check_policies,
    mean_interval,
    run_logged,
)
from uav_dispatch.tools.evaluation.progress import EpisodeLog, normal, progress_path
from uav_dispatch.tools.io import (
    check_output_folder,
    output_lock,
    save_figure,
    staged_folder,
    write_csv,
    write_json,
)
from uav_dispatch.tools.options import MAX_EPISODES, check_count
from uav_dispatch.tools.threads import set_threads

REFERENCE = "oracle_flight"
EPISODE_FIELDS = (
    "policy",
    "episode",
    "seed",
    "n_incidents",
    "served",
    "dropped",
    "unfinished",
    "mean_response_time",
    "p90_response_time",
    "flown_length",
    "leg_flown",
    "leg_planner",
    "path_ratio",
    "blocked_moves",
    "conflicts",
    "steps",
    "agent_return",
)
SUMMARY_FIELDS = (
    "policy",
    "episodes",
    "mean_response_time",
    "ci95_low",
    "ci95_high",
    "p90_response_time",
    "served",
    "dropped",
    "unfinished",
    "n_incidents",
    "flown_length",
    "flown_ci95_low",
    "flown_ci95_high",
    "flown_excess",
    "flown_excess_ci95_low",
    "flown_excess_ci95_high",
    "path_ratio",
    "blocked_moves",
    "conflicts",
    "agent_return",
)


def fleet_episode(env: Any, policy: FlightPolicy, index: int, seed: int) -> dict[str, Any]:
    """Play one seeded episode; its :data:`EPISODE_FIELDS` row (and ``response_times``)."""
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    total = 0.0
    while env.agents:
        observations, rewards, _, _, infos = env.step(policy.act(observations, infos))
        total += float(sum(rewards.values()))
    m = next(iter(infos.values()))["metrics"]
    row = {key: m[key] for key in EPISODE_FIELDS if key in m and not isinstance(m[key], list)}
    row.update(
        policy=policy.name,
        episode=index,
        seed=seed,
        leg_flown=float(sum(m["leg_flown"])),
        leg_planner=float(sum(m["leg_planner"])),
        agent_return=total / len(env.possible_agents),
        response_times=list(m["response_times"]),
    )
    return row


def evaluate_fleet(
    env_kwargs: Mapping[str, Any],
    policies: Sequence[str | FlightPolicy],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    address: str | None = None,
    log: EpisodeLog | None = None,
) -> list[dict[str, Any]]:
    """Every policy on episodes seeded ``seed, seed + 1, ...``; rows episode-major (on
    ``workers`` Ray workers, same rows: see :mod:`uav_dispatch.tools.distributed`).

    ``log`` records each finished episode, and supplies those it already holds (a resumed
    run gives the rows of an uninterrupted one: every row goes through the same JSON form).
    """

    made = [make_flight_policy(p) for p in policies]
    names = [p.name for p in made]
    if not made or len(set(names)) != len(names):
        raise ValueError(f"policy names must be given and unique, got {names}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if episodes > MAX_EPISODES:
        raise ValueError(f"episodes must be at most {MAX_EPISODES}, got {episodes}")
    workers, address = check_workers(workers, "workers"), check_address(address)
    env = fleet_v0.parallel_env(**dict(env_kwargs))
    check_policies(env, made)  # a model that does not fit fails before the first episode
    if workers == 1:
        setup = functools.partial(tuple, (env, made))
    else:
        setup = functools.partial(_fleet_state, dict(env_kwargs), made)
    tasks = [(i, seed + i) for i in range(episodes)]
    try:
        done: dict[tuple[int, int], dict[str, Any]] = {}
        todo = []
        for i, episode_seed in tasks:
            for p, policy in enumerate(made):
                row = None if log is None else log.get(policy.name, i)
                if row is not None and row["seed"] == episode_seed:
                    done[i, p] = row
                else:
                    todo.append((i, episode_seed, p))
        played = run_episodes(todo, workers, address, setup=setup, work=_fleet_task)
        for (i, _, p), row in zip(todo, played, strict=True):
            done[i, p] = normal(row) if log is None else log.append(row)
        return [done[i, p] for i in range(episodes) for p in range(len(made))]
    finally:
        env.close()


def _fleet_state(env_kwargs: dict[str, Any], policies: list[FlightPolicy]) -> tuple:
    """A Ray worker's env and policies."""
    return fleet_v0.parallel_env(**env_kwargs), policies


def _fleet_task(state: tuple, task: tuple[int, int, int]) -> dict[str, Any]:
    """Policy ``p`` on episode ``index`` seeded ``seed``: ``task = (index, seed, p)``."""
    env, policies = state
    index, seed, p = task
    return fleet_episode(env, policies[p], index, seed)


def summarize_fleet(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One :data:`SUMMARY_FIELDS` row per policy (excess: paired, vs the oracle flight policy).

    The response times are over served incidents only: a policy that leaves incidents
    unfinished is not penalised there (see ``unfinished``).
    """
    names = list(dict.fromkeys(r["policy"] for r in rows))
    reference = [r for r in rows if r["policy"] == REFERENCE]
    return [_summary_row(name, [r for r in rows if r["policy"] == name], reference)
            for name in names]  # fmt: skip


def _summary_row(name: str, runs: list, reference: list) -> dict[str, Any]:
    mean, low, high = mean_interval([r["mean_response_time"] for r in runs])
    times = np.concatenate([np.asarray(r["response_times"], float) for r in runs])
    flown = mean_interval([r["flown_length"] for r in runs])
    excess = (math.nan,) * 3
    if reference:
        pairs = zip(runs, reference, strict=True)
        excess = mean_interval([a["flown_length"] - b["flown_length"] for a, b in pairs])
    planner = sum(r["leg_planner"] for r in runs)
    row: dict[str, Any] = {"policy": name, "episodes": len(runs), "mean_response_time": mean,
                           "ci95_low": low, "ci95_high": high}  # fmt: skip
    row["p90_response_time"] = float(np.percentile(times, 90)) if times.size else math.nan
    for key in ("served", "dropped", "unfinished", "n_incidents"):
        row[key] = sum(r[key] for r in runs)
    row.update(zip(("flown_length", "flown_ci95_low", "flown_ci95_high"), flown, strict=True))
    keys = ("flown_excess", "flown_excess_ci95_low", "flown_excess_ci95_high")
    row.update(zip(keys, excess, strict=True))
    row["path_ratio"] = sum(r["leg_flown"] for r in runs) / planner if planner else math.nan
    row["blocked_moves"] = sum(r["blocked_moves"] for r in runs)
    row["conflicts"] = sum(r["conflicts"] for r in runs)
    row["agent_return"] = float(np.mean([r["agent_return"] for r in runs]))
    return row


def format_fleet_table(summary: Sequence[Mapping[str, Any]]) -> str:
    """The summary as an aligned text table."""

    def num(x: float) -> str:
        return f"{x:9.2f}" if isinstance(x, float) and math.isfinite(x) else f"{'-':>9}"

    header = (
        f"{'policy':<28}{'mean RT':>9}{'p90':>9}{'served':>7}{'drop':>6}{'unfin':>6}"
        f"{'flown':>9}{'excess':>9}{'ratio':>9}{'blocked':>8}"
    )
    lines = [header, "-" * len(header)]
    for r in summary:
        lines.append(
            f"{r['policy']:<28}{num(r['mean_response_time'])}{num(r['p90_response_time'])}"
            f"{r['served']:>7}{r['dropped']:>6}{r['unfinished']:>6}"
            f"{num(r['flown_length'])}{num(r['flown_excess'])}{num(r['path_ratio'])}"
            f"{r['blocked_moves']:>8}"
        )
    lines.append(
        f"excess: paired flown length minus {REFERENCE}'s; ratio: flown / planner length "
        "over served legs"
    )
    return "\n".join(lines)


def compare_fleet(
    env_kwargs: Mapping[str, Any],
    policies: Sequence[str | FlightPolicy],
    episodes: int,
    seed: int,
    out: str | Path,
    workers: int = 1,
    address: str | None = None,
) -> list[dict[str, Any]]:
    """Evaluate, write ``fleet_results.csv``, ``fleet_summary.csv`` / ``.json`` and
    ``fleet_response_times.png`` into ``out`` (atomically); returns the summary rows."""

    rows = evaluate_fleet(env_kwargs, policies, episodes, seed, workers, address)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    return write_fleet_outputs(rows, env_kwargs, episodes, seed, folder)


def write_fleet_outputs(
    rows: Sequence[Mapping[str, Any]],
    env_kwargs: Mapping[str, Any],
    episodes: int,
    seed: int,
    folder: Path,
) -> list[dict[str, Any]]:
    """Write the four result files of :func:`compare_fleet` into ``folder`` (each
    atomically); returns the summary rows."""
    summary = summarize_fleet(rows)
    write_csv(folder / "fleet_results.csv", rows, EPISODE_FIELDS)
    write_csv(folder / "fleet_summary.csv", summary, SUMMARY_FIELDS)
    write_json(
        folder / "fleet_summary.json",
        {
            "env_kwargs": env_kwargs,
            "episodes": episodes,
            "seeds": [seed + i for i in range(episodes)],
            "summary": summary,
        },
    )
    names = [r["policy"] for r in summary]
    samples = [[t for r in rows if r["policy"] == n for t in r["response_times"]] for n in names]
    means = [(r["mean_response_time"], r["ci95_low"], r["ci95_high"]) for r in summary]
    figure = plot_response_times(names, samples, means, title=f"fleet env, {episodes} episodes")
    save_figure(figure, folder / "fleet_response_times.png", dpi=110)
    return summary


DESCRIPTION = "run flight policies on the same seeded fleet-env episodes and compare"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the fleet-evaluation options to its subcommand parser."""
    parser.add_argument("--config", required=True, help="fleet scenario name or YAML file")
    parser.add_argument(
        "--policies",
        default="oracle_flight,straight_line,random",
        help="comma-separated flight policies (names or sb3:<model.zip>)",
    )
    parser.add_argument("--episodes", type=int, default=20, help="episodes per policy")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0")
    parser.add_argument("--out", default="results/fleet", help="output folder")
    add_run_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Check the inputs and ``--out``, evaluate (logging each episode), write the folder as a
    whole, print the table; returns the exit code."""
    workers, address = check_worker_options(args.workers, args.ray_address)
    _, kwargs = load_fleet_scenario(args.config)
    policies = [p for p in args.policies.split(",") if p.strip()]
    made = [make_flight_policy(p) for p in policies]
    names = [p.name for p in made]
    if isinstance(args.seed, bool) or args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    check_count(args.episodes, "--episodes", 1, MAX_EPISODES)
    out = check_output_folder(args.out, overwrite=args.overwrite)
    with output_lock(out):
        fingerprint = {"command": "evaluate-fleet", "env_kwargs": kwargs, "policies": names,
                       "seed": args.seed}  # fmt: skip
        log = EpisodeLog(progress_path(out), fingerprint, resume=args.resume)
        if log.resumed:
            print(f"resuming: {log.resumed} episodes done in {log.path}")
        set_threads(args.threads)
        with log:
            rows = run_logged(
                log, lambda: evaluate_fleet(kwargs, made, args.episodes, args.seed, workers,
                                            address, log)
            )  # fmt: skip
        with staged_folder(out, then=log.discard, overwrite=args.overwrite) as staging:
            summary = write_fleet_outputs(rows, kwargs, args.episodes, args.seed, staging)
        print(format_fleet_table(summary))
    return 0
