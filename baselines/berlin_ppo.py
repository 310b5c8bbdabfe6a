"""``docs/results/berlin/``: PPO on the Berlin street map beside the oracle and nearest-idle.

    python baselines/berlin_ppo.py           # 1 M and 3 M steps, 100 paired episodes
    python baselines/berlin_ppo.py --quick   # 8,192 steps, 5 episodes (checks it still works)

Trains PPO (``configs/train/ppo.yml``, its ``berlin`` block: 16 envs of the native batched
``DispatchVectorEnv`` on the 2,000 demand-site trees) on the ``berlin`` scenario
(``uav_dispatch/Dispatch-Berlin-v1``: 256x256 map, 20 UAVs, 200 incidents an episode) for
1 M and for 3 M steps into ``baselines/results/berlin_ppo/runs``, then evaluates both models
beside the baselines (oracle, nearest straight line, nearest idle, random) on 100 paired
episodes (seeds 20000..20099, disjoint from training) with ``uav-dispatch report``, into
``baselines/results/berlin_ppo/report``: ``results.md`` (mean response time with its 95 %
interval, regret vs the oracle with its paired interval), ``berlin/learning_curves.png``
(evaluation return during training beside the oracle's) and the rest. ``docs/results/berlin/``
keeps a copy of that folder (models left out).

The site trees are read from the cache folder (``$UAV_DISPATCH_CACHE``, else the user cache
dir); the first run on a machine builds them (7 to 30 minutes on two cores, by their load).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_dispatch.cli import run_or_exit

OUT = Path(__file__).resolve().parent / "results" / Path(__file__).stem
CONFIG = Path(__file__).resolve().parents[1] / "configs" / "train" / "ppo.yml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (CI smoke test)")
    args = parser.parse_args()
    runs = OUT / "runs"
    # (run name, steps): the config's berlin block trains for 3 M steps; the 1 M run is the
    # same config with its own learning-rate schedule (linear to 0 at 1 M).
    plan = [("ppo-berlin-quick-s0", 8192)] if args.quick else [
        ("ppo-berlin-1m-s0", 1_000_000), ("ppo-berlin-s0", None)]  # fmt: skip
    done = []
    for name, steps in plan:
        if not (runs / name / "model.zip").is_file():
            length = [] if steps is None else ["--timesteps", str(steps)]
            run_or_exit(["train", "--config", str(CONFIG), "--scenario", "berlin", "--seed",
                         "0", *length, "--out", str(runs), "--name", name,
                         "--eval-episodes", "0", "--no-progress"])  # fmt: skip
        done.append(str(runs / name))
    episodes = "5" if args.quick else "100"
    run_or_exit(["report", "--runs", *done, "--episodes", episodes,
                 "--out", str(OUT / ("report-quick" if args.quick else "report"))])  # fmt: skip


if __name__ == "__main__":
    main()
