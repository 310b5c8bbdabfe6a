"""``docs/TRAINING.md``: learned dispatchers (PPO, DQN, MaskablePPO) against the oracle.

    python baselines/learned_vs_oracle.py           # the published runs (about an hour)
    python baselines/learned_vs_oracle.py --quick   # one tiny PPO run, 5 episodes

Trains each configuration of ``configs/train/`` on its scenario into
``baselines/results/learned_vs_oracle/runs``, then evaluates every finished run against the
baselines on 100 paired episodes (seeds 20000..20099, disjoint from training) with
``uav-dispatch report``, into ``baselines/results/learned_vs_oracle/report``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_dispatch.cli import run_or_exit

OUT = Path(__file__).resolve().parent / "results" / Path(__file__).stem

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "train"
#: (training config, scenario, seed): the runs of docs/TRAINING.md.
RUNS = (
    ("ppo", "tiny", 0),
    ("ppo", "paper_10x10", 0),
    ("ppo", "hotspots", 0),
    ("ppo", "hotspots", 1),
    ("ppo", "hotspots", 2),
    ("dqn", "hotspots", 0),
    ("maskable_ppo", "hotspots", 0),
    ("ppo_fleet", "fleet/tiny", 0),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (CI smoke test)")
    args = parser.parse_args()
    folder = OUT
    runs = folder / "runs"
    plan = (("ppo", "tiny", 0),) if args.quick else RUNS
    extra = ["--timesteps", "512"] if args.quick else []
    done = []
    for config, scenario, seed in plan:
        name = f"{config}-{scenario.replace('/', '_')}-s{seed}"
        if not (runs / name / "model.zip").is_file():
            config_file = str(CONFIGS / f"{config}.yml")
            run_or_exit(["train", "--config", config_file, "--scenario", scenario, "--seed",
                         str(seed), "--out", str(runs), "--name", name, *extra])  # fmt: skip
        done.append(str(runs / name))
    episodes = "5" if args.quick else "100"
    run_or_exit(
        ["report", "--runs", *done, "--episodes", episodes, "--out", str(folder / "report")]
    )


if __name__ == "__main__":
    main()
