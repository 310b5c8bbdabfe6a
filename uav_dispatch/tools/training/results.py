"""Collect finished training runs into a results folder: tables and plots for the docs.

Runs are grouped by scenario. For each dispatch scenario every run's model is evaluated next
to the baselines on the same seeded episodes of the *plain* scenario (``configs/<name>.yaml``,
without the training config's reward scaling: response times do not depend on it), with
:func:`uav_dispatch.tools.evaluation.evaluate.evaluate`; for each fleet scenario with
:func:`uav_dispatch.tools.evaluation.fleet.compare_fleet`. It replaces ``--out`` as a whole
(only a folder an earlier report wrote, unless ``--overwrite``: :mod:`uav_dispatch.tools.io`)
with::

    results.md                       Markdown tables (evaluation, then the training runs)
    training_runs.csv                one row per run: steps, wall time, steps/s, machine load
    runs/<run>/config.yaml, run.json each run's resolved config and record (machine, versions)
    <scenario>/summary.csv, .json    the evaluation (evaluate's files, fleet_* for the fleet)
    <scenario>/response_times.png    response-time distributions
    <scenario>/learning_curves.png   evaluation return per decision of every run, and the oracle
    <scenario>/decisions.json        dispatch: how each policy decides (decision_stats)

Usage::

    uav-dispatch report --runs runs/ppo-tiny-s0 runs/dqn-tiny-s0 \\
        --episodes 100 --out docs/results
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from uav_dispatch.envs.registry import make_env
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.dispatch import DispatchPolicy, OraclePolicy, make_policy
from uav_dispatch.policies.hindsight_replay import check_time_limit
from uav_dispatch.policies.learned import SB3Policy
from uav_dispatch.sim.yaml_io import load_yaml
from uav_dispatch.tools.evaluation.evaluate import add_overwrite_argument, evaluate, write_outputs
from uav_dispatch.tools.evaluation.fleet import compare_fleet
from uav_dispatch.tools.evaluation.hindsight import apply_time_limit
from uav_dispatch.tools.io import (
    check_output_folder,
    output_lock,
    save_figure,
    staged_folder,
    write_csv,
    write_json,
    write_text,
)
from uav_dispatch.tools.options import MAX_EPISODES, check_count
from uav_dispatch.tools.threads import add_threads_argument, set_threads
from uav_dispatch.tools.training.config import TrainSpec, spec_from_dict
from uav_dispatch.tools.training.report import (
    COMPARE_SEED,
    DISPATCH_BASELINES,
    fmt,
    read_evaluations,
    zoom,
)

RUN_FIELDS = (
    "run",
    "algo",
    "scenario",
    "num_timesteps",
    "wall_seconds",
    "steps_per_second",
    "n_envs",
    "load_average_1m",
    "cpu",
    "usable_cores",
)


def load_run(run_dir: Path) -> tuple[TrainSpec, dict[str, Any]]:
    """A finished run's spec and ``run.json`` (``ValueError`` if it did not finish)."""
    run_dir = Path(run_dir)
    if not (run_dir / "config.yaml").is_file():
        raise FileNotFoundError(f"{run_dir} is not a run folder (no config.yaml)")
    data = load_yaml(run_dir / "config.yaml")
    if not isinstance(data, dict):
        raise ValueError(f"{run_dir / 'config.yaml'}: a run config is a mapping of its keys")
    try:
        spec = spec_from_dict(data)
    except (TypeError, ValueError) as error:
        raise type(error)(f"{run_dir / 'config.yaml'}: {error}") from None
    try:
        record = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{run_dir / 'run.json'}: not valid JSON ({error})") from None
    if not isinstance(record, dict):
        raise ValueError(f"{run_dir / 'run.json'}: a run record is a JSON object")
    if record.get("status") != "finished":
        raise ValueError(f"{run_dir}: run status is {record.get('status')!r}, not finished")
    return spec, record


def run_row(run_dir: Path, spec: TrainSpec, record: dict[str, Any]) -> dict[str, Any]:
    """The ``training_runs.csv`` row of a run."""
    machine = record.get("machine", {})
    return {
        "run": run_dir.name,
        "algo": spec.algo,
        "scenario": spec.scenario_name,
        "num_timesteps": record["num_timesteps"],
        "wall_seconds": record["wall_seconds"],
        "steps_per_second": record["steps_per_second"],
        "n_envs": spec.n_envs,
        "load_average_1m": machine.get("load_average_1m"),
        "cpu": machine.get("cpu"),
        "usable_cores": machine.get("usable_cores"),
    }


def plot_curves(runs: Sequence[tuple[Path, dict[str, Any]]], title: str):
    """Evaluation return per decision (fleet: per agent and episode) of several runs."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 3.8), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    per_step = runs[0][1]["oracle_reference"]["per"] == "episode"
    for run_dir, _ in runs:
        evals = read_evaluations(run_dir / "eval" / "evaluations.npz")
        if evals is None:
            continue
        value = evals["results"] / evals["ep_lengths"] if per_step else evals["results"]
        ax.plot(evals["timesteps"], value.mean(axis=1), "o-", ms=3, lw=1, label=run_dir.name)
    reference = runs[0][1]["oracle_reference"]
    level = reference["return_per_step"] if per_step else reference["episode_return"]
    ax.axhline(level, color="black", ls="--", lw=1, label=reference["policy"])
    zoom(ax, level)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return per decision" if per_step else "return per agent")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return figure


def evaluate_group(
    scenario: str,
    runs: list,
    episodes: int,
    seed: int,
    out: Path,
    hindsight_time_limit: float | None = None,
) -> tuple[list[dict], list[dict] | None]:
    """Evaluate one scenario's models with the baselines (and, given its time limit, the
    hindsight optimum of each episode: regret and gap-closed columns, ``hindsight/plans.jsonl``)
    and write its files; the summary rows and (dispatch env) the :func:`decision_stats` rows."""

    spec = runs[0][1]
    env_id, kwargs = load_scenario(spec.scenario)
    folder = out / scenario
    folder.mkdir(parents=True, exist_ok=True)
    models = [str(run_dir / "model.zip") for run_dir, _, _ in runs]
    if spec.is_fleet:
        policies = ["oracle_flight", "straight_line", *(f"sb3:{m}" for m in models)]
        summary, decisions = compare_fleet(kwargs, policies, episodes, seed, folder), None
    else:
        baselines: list[str | DispatchPolicy] = list(DISPATCH_BASELINES)
        if hindsight_time_limit is not None:
            hindsight = make_policy("hindsight")
            apply_time_limit([hindsight], hindsight_time_limit)
            baselines.append(hindsight)
        candidates: list[str | DispatchPolicy] = [*baselines, *(SB3Policy(m) for m in models)]
        result = evaluate(env_id, kwargs, candidates, episodes, seed)
        write_outputs(result, folder, {"scenario": spec.scenario, "models": models})
        summary = result.summary()
        decisions = decision_stats(env_id, kwargs, ["oracle", *candidates[-len(models):]],
                                   min(episodes, 20), seed)  # fmt: skip
        write_json(folder / "decisions.json", decisions)
    curves = plot_curves(
        [(r, rec) for r, _, rec in runs], f"{scenario}: evaluation during training"
    )
    save_figure(curves, folder / "learning_curves.png", dpi=110)
    return summary, decisions


def _decisions(env: Any, policy: Any, episodes: int, seed: int):
    """Per decision of ``policy``: agrees with the oracle, ETA given up, UAV, distance."""
    oracle, out = OraclePolicy(), []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        policy.reset(env, seed + i)
        oracle.reset(env, seed + i)
        bases, width = np.array(info["uav_cells"]), env.unwrapped.field.width
        done = False
        while not done:
            action, etas = policy.act(obs, info), np.asarray(info["etas"], dtype=float)
            gap = np.subtract(
                divmod(int(info["incident"]), width), divmod(int(bases[action]), width)
            )
            # An incident no UAV reaches is dropped whatever the choice: NaN, left out of the
            # mean below like an unreachable choice (inf), without numpy's inf - inf warning.
            best = etas.min()
            given_up = np.nan if np.isinf(best) else float(etas[action] - best)
            out.append((action == oracle.act(obs, info), given_up, action,
                        float(np.hypot(*gap))))  # fmt: skip
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
    return out


def decision_stats(
    env_id: str, kwargs: dict, policies: Sequence[Any], episodes: int, seed: int
) -> list[dict[str, Any]]:
    """How each policy decides, on the evaluation episodes: the share of decisions equal to
    the oracle's greedy choice, the mean immediate ETA given up (``etas[a] - min(etas)``),
    and per UAV its share of the incidents and the mean straight-line distance (cells) from
    its base (``info["uav_cells"]`` at reset) to them."""

    env = make_env(env_id, disable_env_checker=True, **kwargs)
    rows = []
    for policy in [make_policy(p) if isinstance(p, str) else p for p in policies]:
        decisions = _decisions(env, policy, episodes, seed)
        agree, extra, chosen, far = (np.array(column) for column in zip(*decisions, strict=True))
        if not isinstance(env.action_space, spaces.Discrete):
            raise TypeError(f"{env_id} is not a dispatch env: its actions are not Discrete")
        uavs = range(env.action_space.n)
        rows.append({
            "policy": policy.name, "decisions": int(agree.size),
            "agree_with_oracle": float(agree.mean()),
            "mean_extra_eta": float(extra[np.isfinite(extra)].mean()),
            "assigned_share": [round(float(np.mean(chosen == u)), 3) for u in uavs],
            "mean_distance_from_base": [round(float(far[chosen == u].mean()), 2)
                                        if (chosen == u).any() else None for u in uavs],
        })  # fmt: skip
    env.close()
    return rows


def decisions_table(rows: Sequence[dict[str, Any]]) -> str:
    """A Markdown table of :func:`decision_stats`."""
    lines = ["| policy | agrees with oracle | ETA given up per decision | share per UAV | "
             "mean distance from base per UAV |", "|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['policy']} | {r['agree_with_oracle']:.3f} | "
                     f"{r['mean_extra_eta']:.3f} | {r['assigned_share']} | "
                     f"{r['mean_distance_from_base']} |")  # fmt: skip
    return "\n".join(lines)


def dispatch_table(
    scenario: str, summary: Sequence[dict[str, Any]], episodes: int, seed: int
) -> str:
    """A Markdown table of one dispatch scenario's evaluation."""
    lines = [
        f"### {scenario} ({episodes} episodes, seeds {seed}..{seed + episodes - 1})",
        "",
        "| policy | mean RT | 95% CI | p90 | served | dropped | regret vs oracle | 95% CI |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        lines.append(
            f"| {r['policy']} | {fmt(r['mean_response_time'], 3)} | "
            f"[{fmt(r['ci95_low'], 3)}, {fmt(r['ci95_high'], 3)}] | "
            f"{fmt(r['p90_response_time'], 3)} | {r['served']} | {r['dropped']} | "
            f"{fmt(r['regret'], 3)} | [{fmt(r['regret_ci95_low'], 3)}, "
            f"{fmt(r['regret_ci95_high'], 3)}] |"
        )
    return "\n".join(lines)


def fleet_table(scenario: str, summary: Sequence[dict[str, Any]], episodes: int, seed: int) -> str:
    """A Markdown table of one fleet scenario's evaluation."""
    lines = [
        f"### fleet {scenario} ({episodes} episodes, seeds {seed}..{seed + episodes - 1})",
        "",
        "| policy | mean RT | 95% CI | served | dropped | unfinished | flown length | "
        "excess vs oracle | 95% CI | path ratio | blocked moves |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        lines.append(
            f"| {r['policy']} | {fmt(r['mean_response_time'])} | [{fmt(r['ci95_low'])}, "
            f"{fmt(r['ci95_high'])}] | {r['served']} | {r['dropped']} | {r['unfinished']} | "
            f"{fmt(r['flown_length'])} | {fmt(r['flown_excess'])} | "
            f"[{fmt(r['flown_excess_ci95_low'])}, {fmt(r['flown_excess_ci95_high'])}] | "
            f"{fmt(r['path_ratio'], 3)} | {r['blocked_moves']} |"
        )
    return "\n".join(lines)


def runs_table(rows: Sequence[dict[str, Any]]) -> str:
    """A Markdown table of the training runs."""
    lines = [
        "| run | algo | steps | wall (s) | steps/s | n_envs | load (1 min) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['algo']} | {r['num_timesteps']} | "
            f"{fmt(r['wall_seconds'], 1)} | {fmt(r['steps_per_second'], 0)} | "
            f"{r['n_envs']} | {r['load_average_1m']} |"
        )
    return "\n".join(lines)


def collect(
    run_dirs: Sequence[Path],
    episodes: int,
    out: Path,
    seed: int = COMPARE_SEED,
    hindsight_time_limit: float | None = None,
) -> Path:
    """Evaluate and tabulate the runs into ``out`` (see the module docstring); with
    ``hindsight_time_limit`` the dispatch scenarios get the ``hindsight`` policy too."""
    loaded = [(Path(d), *load_run(Path(d))) for d in run_dirs]
    groups: dict[str, list] = {}
    for run_dir, spec, record in loaded:
        key = ("fleet-" if spec.is_fleet else "") + spec.scenario_name
        groups.setdefault(key, []).append((run_dir, spec, record))
    sections = []
    for scenario, runs in groups.items():
        summary, decisions = evaluate_group(
            scenario, runs, episodes, seed, out, hindsight_time_limit
        )
        if decisions is None:
            sections.append(fleet_table(scenario.removeprefix("fleet-"), summary, episodes, seed))
            continue
        sections.append(dispatch_table(scenario, summary, episodes, seed))
        sections.append(
            f"How they decide ({min(episodes, 20)} of those episodes):\n\n"
            + decisions_table(decisions)
        )
    rows = [run_row(d, s, r) for d, s, r in loaded]
    write_csv(out / "training_runs.csv", rows, RUN_FIELDS)
    for run_dir, _, _ in loaded:  # the resolved config and record beside the results
        (out / "runs" / run_dir.name).mkdir(parents=True, exist_ok=True)
        for name in ("config.yaml", "run.json"):
            write_text(out / "runs" / run_dir.name / name, (run_dir / name).read_text("utf-8"))
    text = "\n\n".join(["## Evaluation", *sections, "## Training runs", runs_table(rows)])
    return write_text(out / "results.md", text + "\n")


DESCRIPTION = "evaluate finished training runs against the baselines: tables and plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the report options to its subcommand parser."""
    parser.add_argument("--runs", nargs="+", required=True, help="run folders")
    parser.add_argument("--episodes", type=int, default=100, help="paired episodes per policy")
    parser.add_argument("--seed", type=int, default=COMPARE_SEED, help="seed of episode 0")
    parser.add_argument("--out", default="docs/results", help="output folder, replaced as a whole")
    parser.add_argument(
        "--hindsight-time-limit",
        type=float,
        default=None,
        metavar="S",
        help="also evaluate the hindsight optimum of each episode (dispatch runs), S seconds "
        "per episode (> 0; off by default)",
    )
    add_overwrite_argument(parser)
    add_threads_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Collect the runs into tables and plots; returns the exit code."""
    check_count(args.episodes, "--episodes", 1, MAX_EPISODES)
    check_count(args.seed, "--seed", 0)
    if args.hindsight_time_limit is not None:
        check_time_limit(args.hindsight_time_limit, "--hindsight-time-limit")
    out = check_output_folder(args.out, overwrite=args.overwrite)
    for run_dir in args.runs:  # read now: a bad run is refused before any folder is made
        load_run(Path(run_dir))
    set_threads(args.threads)
    # Written into a staging folder that then replaces --out as a whole (no earlier
    # report's sub-folders left beside a results.md that no longer lists them).
    with output_lock(out), staged_folder(out, overwrite=args.overwrite) as staging:
        path = collect(
            [Path(r) for r in args.runs],
            args.episodes,
            staging,
            args.seed,
            args.hindsight_time_limit,
        )
    print(f"wrote {out / path.name}")
    return 0
