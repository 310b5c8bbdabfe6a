"""The "Baseline results" table of docs/evaluation.md: every dispatch policy on every scenario.

    python baselines/dispatch_baselines.py            # 20 paired episodes per scenario
    python baselines/dispatch_baselines.py --quick    # 2 episodes, two scenarios

Runs ``uav-dispatch evaluate`` on seeds 0..19 (the same episodes for every policy) for each
scenario, then writes ``baselines/results/dispatch_baselines/table.md`` in docs/evaluation.md's
format, with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from uav_dispatch.cli import run_or_exit

OUT = Path(__file__).resolve().parent / "results" / Path(__file__).stem

SCENARIOS = ("paper_10x10", "paper_60x60", "city", "rooms", "hotspots")
POLICIES = "oracle,nearest_straight_line,nearest_idle,random"


def table(folder: Path, scenarios: tuple[str, ...]) -> str:
    """The Markdown table from each scenario's ``summary.json``."""
    lines = [
        "| scenario | policy | mean response time [95 % CI] | p90 | dropped "
        "| regret vs oracle [95 % CI] |",
        "|---|---|---|---:|---:|---|",
    ]
    for name in scenarios:
        summary = json.loads((folder / name / "summary.json").read_text())["summary"]
        for row in summary:
            lines.append(
                f"| {name} | {row['policy']} | {row['mean_response_time']:.2f} "
                f"[{row['ci95_low']:.2f}, {row['ci95_high']:.2f}] | "
                f"{row['p90_response_time']:.2f} | {row['dropped']} | "
                f"{row['regret']:+.2f} [{row['regret_ci95_low']:+.2f}, "
                f"{row['regret_ci95_high']:+.2f}] |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (CI smoke test)")
    args = parser.parse_args()
    folder = OUT
    scenarios = SCENARIOS[:2] if args.quick else SCENARIOS
    episodes = "2" if args.quick else "20"
    for name in scenarios:
        run_or_exit(["evaluate", "--config", name, "--policies", POLICIES, "--episodes", episodes,
                "--seed", "0", "--out", str(folder / name), "--no-progress"])  # fmt: skip
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    text = table(folder, scenarios) + f"\n\nLoad average while it ran (1, 5, 15 min): {load}\n"
    (folder / "table.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
