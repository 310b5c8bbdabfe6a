"""The paper's scenarios 2-4 (Figures 6-8): time against cells, obstacles and UAVs.

    python baselines/timing_study.py           # 3 repeats (about 15 minutes)
    python baselines/timing_study.py --quick   # small sizes, 1 repeat

Writes the CSVs, fits, plots and ``summary.md`` into ``baselines/results/timing_study``
through ``uav-dispatch bench all``; ``docs/study`` holds the published run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_dispatch.cli import run_or_exit

OUT = Path(__file__).resolve().parent / "results" / Path(__file__).stem


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (CI smoke test)")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    quick = ["--quick"] if args.quick else []
    run_or_exit(["bench", "all", *quick, "--out", str(OUT), "--no-progress"])


if __name__ == "__main__":
    main()
