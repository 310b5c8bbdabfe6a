"""The baseline ladder (``docs/baselines.md``): every rung from random to the hindsight optimum.

    python baselines/hindsight_ladder.py             # every scenario of SCENARIOS (hours)
    python baselines/hindsight_ladder.py --scenarios tiny,paper_10x10,hotspots --episodes 20
    python baselines/hindsight_ladder.py --quick     # 2 episodes of tiny (a smoke run)
    python baselines/hindsight_ladder.py --table-only  # table.md from the folders already run

The long scenarios (``LONG``: the 60x60 field, rooms, city and the Berlin street map) run at
most their own number of episodes and hindsight seconds per episode, whatever ``--episodes``
and ``--hindsight-time-limit`` say; the solver table gives each scenario's episodes and limit.

For each scenario it runs

    uav-dispatch evaluate --config <scenario> --policies <LADDER> --episodes N --seed S \\
        --hindsight-time-limit T --out baselines/results/hindsight_ladder/<scenario>

(the same seeded episodes for every policy), then writes ``table.md``: per policy the mean
response time, the regret against the hindsight optimum and the share of the greedy-to-hindsight
gap it closes, each with its 95 % interval, and per scenario the hindsight solver's gaps
``(value - lower_bound) / value``, its share of episodes solved to optimality and its time, with
the machine's load.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from uav_dispatch.cli import run_or_exit
from uav_dispatch.envs.registry import SCENARIO_IDS
from uav_dispatch.policies.dispatch import make_policy
from uav_dispatch.tools.evaluation.progress import progress_path
from uav_dispatch.tools.evaluation.scores import gap_closed_interval, mean_interval
from uav_dispatch.tools.io import (
    MARK_NAME,
    atomic_open,
    claim_folder,
    folder_entries,
    mark_written,
)

OUT = Path(__file__).resolve().parent / "results" / Path(__file__).stem
#: Earlier evaluations of the learned dispatchers (``docs/TRAINING.md``, seeds 20000-20099).
LEARNED = Path(__file__).resolve().parents[1] / "docs" / "results"

SCENARIOS = ("tiny", "paper_10x10", "hotspots", "paper_60x60", "rooms", "city", "berlin")
#: Most episodes and hindsight seconds per episode of the long scenarios (200 incidents and 8
#: UAVs on the 60x60 field, 150 incidents and 6 UAVs on rooms and city, 200 incidents and 20
#: UAVs on the Berlin map): every policy of the ladder runs on each episode.
LONG = {"paper_60x60": (10, 30), "rooms": (10, 30), "city": (10, 30), "berlin": (5, 30)}
LADDER = "random,nearest_idle,nearest_straight_line,oracle,coverage,rollout,hindsight"
#: The command the ladder's folder mark names.
LADDER_COMMAND = "baselines/hindsight_ladder.py"


def fmt(x: float | None, sign: bool = False) -> str:
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:+.3f}" if sign else f"{x:.3f}"


def interval(low: float | None, high: float | None, sign: bool = False) -> str:
    if low is None or not np.isfinite(low):
        return ""
    return f" [{fmt(low, sign)}, {fmt(high, sign)}]"


def ladder_table(folder: Path, scenarios: tuple[str, ...]) -> str:
    """The Markdown ladder from each scenario's ``summary.json``."""
    lines = [
        "| scenario | policy | mean response time [95 % CI] | regret vs hindsight [95 % CI] "
        "| share of the greedy-to-hindsight gap closed [95 % CI] |",
        "|---|---|---|---|---|",
    ]
    for name in scenarios:
        for row in json.loads((folder / name / "summary.json").read_text())["summary"]:
            regret = (row["hindsight_regret_ci95_low"], row["hindsight_regret_ci95_high"])
            lines.append(
                f"| {name} | {row['policy']} | {fmt(row['mean_response_time'])}"
                f"{interval(row['ci95_low'], row['ci95_high'])} | "
                f"{fmt(row['hindsight_regret'], True)}"
                f"{interval(*regret, True)}"
                f" | {fmt(row['gap_closed'])}"
                f"{interval(row['gap_closed_ci95_low'], row['gap_closed_ci95_high'])} |"
            )
    return "\n".join(lines)


def _episode_means(path: Path) -> dict[str, dict[int, float]]:
    """Policy -> seed -> mean response time, from a ``results.csv``."""
    means: dict[str, dict[int, float]] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            means.setdefault(row["policy"], {})[int(row["seed"])] = float(row["mean_response_time"])
    return means


def learned_rows(folder: Path, name: str, earlier: Path) -> list[str]:
    """Ladder rows of the learned dispatchers of an earlier evaluation of the same seeds.

    The models are not rerun: their per-episode results are paired with this run's oracle and
    hindsight on the seeds where the earlier run's oracle gave exactly this run's result (the
    same episode), and scored with the same statistics.
    """
    now, before = _episode_means(folder / name / "results.csv"), _episode_means(earlier)
    oracle, hindsight = now["oracle"], now["hindsight"]
    seeds = [s for s in oracle if before.get("oracle", {}).get(s) == oracle[s]]
    rows = []
    for policy, values in before.items():
        if policy in LADDER.split(",") or not all(s in values for s in seeds) or not seeds:
            continue
        o, h = np.array([oracle[s] for s in seeds]), np.array([hindsight[s] for s in seeds])
        p = np.array([values[s] for s in seeds])
        mean, low, high = mean_interval(p)
        regret = mean_interval(p - h)
        share = gap_closed_interval(o, p, h)
        rows.append(
            f"| {name} | {policy} (earlier run, {len(seeds)} of {len(oracle)} episodes) | "
            f"{fmt(mean)}{interval(low, high)} | {fmt(regret[0], True)}"
            f"{interval(*regret[1:], True)} | {fmt(share[0])}{interval(*share[1:])} |"
        )
    return rows


def claim_ladder_folder(folder: Path, overwrite: bool) -> Path:
    """Claim ``folder`` for the ladder (:func:`~uav_dispatch.tools.io.claim_folder`), or stop
    in one line naming why it is refused."""
    try:
        return claim_folder(folder, overwrite=overwrite, command=LADDER_COMMAND)
    except (ValueError, PermissionError) as error:
        raise SystemExit(f"hindsight_ladder.py: {error}") from None


def written_entries(out: Path, scenarios: tuple[str, ...]) -> list[str]:
    """What the ladder's runs wrote into ``out``: each scenario's evaluation folder with
    everything in it, and its progress file beside it."""
    entries: list[str] = []
    for name in scenarios:
        # Everything in it, evaluate's own mark included.
        inside = [*(folder_entries(out / name) or []), MARK_NAME]
        entries += [f"{name}/{entry}" for entry in inside if (out / name / entry).exists()]
        entries.append(name)
        if progress_path(out / name).is_file():
            entries.append(progress_path(out / name).name)
    return entries


def learned_results(name: str) -> Path | None:
    """The earlier evaluation of scenario ``name``'s learned dispatchers: ``docs/results/<name>/``
    (the training comparison), or the ``<name>/`` folder of its own report there (Berlin's)."""
    for path in (LEARNED / name / "results.csv", LEARNED / name / name / "results.csv"):
        if path.is_file():
            return path
    return None


def settings(name: str, episodes: int, limit: float) -> tuple[int, float]:
    """Episodes and hindsight seconds per episode of scenario ``name`` (``LONG`` caps both)."""
    most_episodes, most_seconds = LONG.get(name, (episodes, limit))
    return min(episodes, most_episodes), min(limit, most_seconds)


def solver_table(folder: Path, scenarios: tuple[str, ...], limits: dict[str, float]) -> str:
    """Per scenario: the distribution of the solver's relative gaps, optimal share, time."""
    lines = [
        "| scenario | episodes | time limit | optimal | gap median | gap p90 | gap max | "
        "seconds median | seconds max |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name in scenarios:
        path = folder / name / "hindsight" / "plans.jsonl"
        plans = [json.loads(line) for line in path.read_text().splitlines()]
        value = np.array([p["value"] for p in plans])
        bound = np.array([p["lower_bound"] for p in plans])
        gaps = (value - bound) / value
        seconds = np.array([p["seconds"] for p in plans])
        optimal = sum(p["status"] == "optimal" for p in plans)
        lines.append(
            f"| {name} | {len(plans)} | {limits[name]:g} s | {optimal} | {np.median(gaps):.2%} | "
            f"{np.percentile(gaps, 90):.2%} | {gaps.max():.2%} | {np.median(seconds):.2f} | "
            f"{seconds.max():.2f} |"
        )
    return "\n".join(lines)


def decision_rates(scenario: str, policies: list[str], episodes: int, seed: int) -> str:
    """Decisions per second of each online policy on the same episodes, and the ratio to
    the oracle's, measured in this run (the env's step included)."""
    env = gym.make(SCENARIO_IDS[scenario])

    def play(policy, episode_seed: int) -> int:
        obs, info = env.reset(seed=episode_seed)
        policy.reset(env, seed=episode_seed)
        steps, done = 0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            steps, done = steps + 1, terminated or truncated
        return steps

    rates = {}
    for spec in policies:
        policy = make_policy(spec)
        play(policy, seed + episodes)  # untimed: compiles kernels, builds per-field tables
        start = time.perf_counter()
        steps = sum(play(policy, seed + i) for i in range(episodes))
        rates[spec] = steps / (time.perf_counter() - start)
    lines = ["| policy | decisions/s | vs oracle |", "|---|---:|---:|"]
    lines += [f"| {p} | {r:,.0f} | {r / rates['oracle']:.3f} |" for p, r in rates.items()]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (CI smoke test)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS), help="comma-separated")
    parser.add_argument("--episodes", type=int, default=20, help="paired episodes (20)")
    parser.add_argument(
        "--seed", type=int, default=20_000, help="seed of episode 0 (20000: the learned runs')"
    )
    parser.add_argument("--hindsight-time-limit", default="60", help="seconds per episode (60)")
    parser.add_argument(
        "--out", type=Path, default=OUT, help="output folder (default baselines/results/...)"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="write into --out even when another command or a person wrote it",
    )
    parser.add_argument(
        "--table-only",
        action="store_true",
        help="no evaluation: table.md from the scenarios' folders of earlier runs (the same "
        "--episodes and --hindsight-time-limit), e.g. after running scenarios one by one",
    )
    args = parser.parse_args()
    scenarios = ("tiny",) if args.quick else tuple(args.scenarios.split(","))
    episodes = "2" if args.quick else str(args.episodes)
    limit = "5" if args.quick else args.hindsight_time_limit
    # The folder is the ladder's: a user's folder is refused before any work (unless
    # --overwrite); each scenario's folder is then evaluate's own, checked by evaluate.
    if args.table_only:
        for name in scenarios:
            if not (args.out / name / "summary.json").is_file():
                raise SystemExit(f"--table-only: {args.out / name} holds no evaluation; run it")
    out = claim_ladder_folder(args.out, args.overwrite)
    limits = {}
    for name in scenarios:
        count, seconds = settings(name, int(episodes), float(limit))
        limits[name] = seconds
        if args.table_only:
            continue
        run_or_exit(["evaluate", "--config", name, "--policies", LADDER, "--episodes",
                     str(count), "--seed", str(args.seed), "--hindsight-time-limit",
                     f"{seconds:g}", "--out", str(out / name), "--no-progress"])  # fmt: skip
        # Listed at once, so that a rerun after an interruption may replace it.
        mark_written(out, written_entries(out, (name,)), LADDER_COMMAND)
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    command = (
        f"python baselines/hindsight_ladder.py --scenarios {','.join(scenarios)} --episodes "
        f"{episodes} --seed {args.seed} --hindsight-time-limit {limit}"
        + (" --table-only" if args.table_only else "")
    )
    speed_scenario = "hotspots" if "hotspots" in scenarios else scenarios[-1]
    online = ["oracle", "coverage", "rollout"]
    rates = decision_rates(speed_scenario, online, 1 if args.quick else 3, args.seed)
    learned = [
        row
        for name in scenarios
        if (earlier := learned_results(name)) is not None
        for row in learned_rows(out, name, earlier)
    ]
    ladder = "\n".join([ladder_table(out, scenarios), *learned])
    text = (
        f"{ladder}\n\nHindsight solver:\n\n"
        f"{solver_table(out, scenarios, limits)}\n\n"
        f"Online policies' speed on {speed_scenario}:\n\n"
        f"{rates}\n\nCommand: `{command}`; machine: {platform.machine()}, "
        f"{os.cpu_count()} cores; load average when it ended (1, 5, 15 min): {load}\n"
    )
    with atomic_open(out / "table.md", encoding="utf-8") as handle:
        handle.write(text)
    mark_written(out, [*written_entries(out, scenarios), "table.md"], LADDER_COMMAND)
    print(text)


if __name__ == "__main__":
    main()
