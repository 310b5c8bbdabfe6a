"""Benchmark of the hindsight solver: gap, share solved to optimality and time per episode (a
script, not a test).

For each scenario, episodes with seeds ``0 .. episodes - 1``: the solver's value, lower bound,
status, gap ``(value - lower_bound) / value``, seconds and the greedy (oracle) value; then the
median and largest gap, the share optimal and the median and largest time, beside the targets
(``tiny``: optimal on every episode within 1 s; ``paper_10x10``, ``hotspots``: median gap at
most 2 % within 60 s). ``uptime`` before and after.

Usage::

    uav-dispatch bench hindsight                                  # tiny, paper_10x10, hotspots
    uav-dispatch bench hindsight --config tiny --episodes 10 --time-limit 1
"""

from __future__ import annotations

import statistics

from uav_dispatch.policies.hindsight import hindsight_env, solve_hindsight
from uav_dispatch.sim.hindsight_solve import warm_up
from uav_dispatch.tools.benchmarks.env import uptime

#: Scenarios of the default run.
DEFAULT_CONFIGS = ("tiny", "paper_10x10", "hotspots")
#: Default episodes per scenario and seconds per episode.
DEFAULT_EPISODES = 10
DEFAULT_TIME_LIMIT = 60.0
#: Targets: median gap on the larger scenarios.
GAP_TARGET = 0.02


def run_hindsight_bench(
    configs: tuple[str, ...] | list[str] = DEFAULT_CONFIGS,
    episodes: int = DEFAULT_EPISODES,
    time_limit: float = DEFAULT_TIME_LIMIT,
) -> list[dict[str, object]]:
    """Solve and print every episode; returns one summary dict per scenario."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"--episodes must be a positive integer, got {episodes!r}")
    print(f"uptime: {uptime()}")
    summaries = []
    for config in configs:
        env = hindsight_env(config)
        warm_up()  # numba compiles (or loads) the kernels outside the timings
        print(f"{config}: {episodes} episodes, time limit {time_limit:g} s")
        gaps, seconds, optimal = [], [], 0
        for seed in range(episodes):
            plan = solve_hindsight(env, seed, time_limit=time_limit)
            gaps.append(plan.gap)
            seconds.append(plan.seconds)
            optimal += plan.status == "optimal"
            print(
                f"  seed {seed:3d}  value {plan.value:9.5f}  bound {plan.lower_bound:9.5f}  "
                f"gap {100 * plan.gap:6.2f} %  {plan.status:7s}  {plan.seconds:6.2f} s  "
                f"greedy {plan.greedy_value:9.5f}  nodes {plan.nodes:,}"
            )
        summary: dict[str, object] = {
            "config": config,
            "episodes": episodes,
            "time_limit": time_limit,
            "median_gap": statistics.median(gaps),
            "max_gap": max(gaps),
            "share_optimal": optimal / episodes,
            "median_seconds": statistics.median(seconds),
            "max_seconds": max(seconds),
        }
        summaries.append(summary)
        print(
            f"  median gap {100 * statistics.median(gaps):.2f} %, largest "
            f"{100 * max(gaps):.2f} %, optimal {optimal}/{episodes}, time median "
            f"{statistics.median(seconds):.2f} s, largest {max(seconds):.2f} s"
        )
    print(f"uptime: {uptime()}")
    return summaries
