"""Benchmark of the dispatch env's snapshots: ``get_state`` + ``set_state`` round trips (a
script, not a test).

Mid-episode (after a fifth of the incidents, under the oracle), times the env's round trip
(``env.get_state()`` then ``env.set_state(state)``), the simulator's (what a planner that
branches without observations pays), and beside them, in the same run, one oracle
``env.step`` (the peer: a round trip's cost in steps). Prints the median of ``repeats`` timed
loops, the target (50 us on the 60x60 field) and ``uptime``.

Usage::

    uav-dispatch bench state                       # paper_60x60
    uav-dispatch bench state --config hotspots --duration 1
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from uav_dispatch.envs import DispatchEnv, load_scenario
from uav_dispatch.tools.benchmarks.env import uptime

#: Target of the env's round trip on the 60x60 field, seconds.
ROUND_TRIP_TARGET = 50e-6
#: Timed loops per measurement (the median is reported).
REPEATS = 7


def _per_call(work: Callable[[], object], duration: float) -> float:
    """Median seconds per call over :data:`REPEATS` loops of about ``duration / REPEATS`` s."""
    start, calls = time.perf_counter(), 0
    while time.perf_counter() - start < 0.05:
        work()
        calls += 1
    per_loop = max(1, int(calls * duration / REPEATS / 0.05))
    samples = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(per_loop):
            work()
        samples.append((time.perf_counter() - start) / per_loop)
    return float(np.median(samples))


def measure_state(config: str = "paper_60x60", duration: float = 2.0) -> dict[str, float]:
    """Seconds per env round trip, simulator round trip and oracle step on ``config``."""
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"--duration must be positive and finite, got {duration}")
    env_id, kwargs = load_scenario(config)
    if env_id != "uav_dispatch/Dispatch-v0":
        raise ValueError(f"bench state needs a Dispatch-v0 scenario, got {config!r} ({env_id})")
    env = DispatchEnv(**kwargs)
    _, info = env.reset(seed=0)
    for _ in range(max(1, env.config.incidents.n_incidents // 5)):
        _, _, _, _, info = env.step(int(np.argmin(info["etas"])))
    state, sim_state = env.get_state(), env.sim.get_state()

    def env_round_trip() -> None:
        env.set_state(env.get_state())

    def sim_round_trip() -> None:
        env.sim.set_state(env.sim.get_state())

    def step() -> None:
        # A step from the same snapshot each time: the peer measures one decision.
        env.sim.set_state(sim_state)
        env.step(int(np.argmin(env.sim.etas)))

    out = {
        "env_round_trip": _per_call(env_round_trip, duration / 3),
        "sim_round_trip": _per_call(sim_round_trip, duration / 3),
        "step_with_sim_restore": _per_call(step, duration / 3),
    }
    env.set_state(state)
    return out


def run_state_bench(config: str = "paper_60x60", duration: float = 2.0) -> None:
    """Print the measurements (``uav-dispatch bench state``)."""
    print(f"uptime: {uptime()}")
    result = measure_state(config, duration)
    trip, sim, step = (
        result["env_round_trip"],
        result["sim_round_trip"],
        result["step_with_sim_restore"],
    )
    verdict = "PASS" if trip <= ROUND_TRIP_TARGET else "FAIL"
    print(f"{trip * 1e6:10.2f} us  env get_state + set_state on {config} "
          f"(target <= {ROUND_TRIP_TARGET * 1e6:.0f} us: {verdict})")  # fmt: skip
    print(f"{sim * 1e6:10.2f} us  simulator get_state + set_state")
    print(f"{step * 1e6:10.2f} us  simulator set_state + one oracle env.step (the peer); "
          f"the env round trip costs {trip / step:.2f} of it")  # fmt: skip
    print(f"uptime: {uptime()}")
