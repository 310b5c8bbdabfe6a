"""The planner table of docs/benchmarks.md: Floyd-Warshall and the other engines against scipy.

    python baselines/planner_bench.py           # the full table (about 5 minutes)
    python baselines/planner_bench.py --quick   # small sizes only

Writes ``baselines/results/planner_bench/planner.md`` (with the machine record) through
``uav-dispatch bench planner``.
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
    folder = OUT
    quick = ["--quick"] if args.quick else []
    run_or_exit(["bench", "planner", *quick, "--out", str(folder / "planner.md")])
    run_or_exit(
        ["bench", "planner", *quick, "--repeats", "1", "--out", str(folder / "planner.json")]
    )


if __name__ == "__main__":
    main()
