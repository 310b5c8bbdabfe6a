"""The city-map table of docs/benchmarks.md: the exact search on Berlin, Paris, den520d and scipy.

    python baselines/city_bench.py           # 1,000 targets per map and K (about 15 minutes)
    python baselines/city_bench.py --quick   # one small map, 20 targets

Writes ``baselines/results/city_bench/city.md`` (with the machine record and its load) through
``uav-dispatch bench city``.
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
    quick = ["--quick", "--incidents", "20"] if args.quick else []
    run_or_exit(["bench", "city", *quick, "--out", str(OUT / "city.md")])


if __name__ == "__main__":
    main()
