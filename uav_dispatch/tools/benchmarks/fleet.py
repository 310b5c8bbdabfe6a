"""Benchmark of the fleet env: parallel steps per second (a script, not a test).

Measured as Gymnasium's ``benchmark_step`` does (a timed loop of ``step`` calls for a target
duration, resetting at episode end) on the reference scenario: 10 UAVs on the seed paper's 60x60
field (``fleet/paper_60x60``). One warm-up runs first, so numba compilation and
the one-off Floyd-Warshall table are excluded (its time is printed apart). Rows:

- ``random (pre-drawn)``: random continuous actions drawn in one array beforehand, the
  action dict built per step (the target: >= 5,000 steps/s, 50,000 agent-steps/s);
- ``random (space.sample)``: each agent's action from ``action_space(agent).sample()``;
- ``random discrete``: the same scenario with ``Discrete(17)`` headings;
- ``oracle flight``: ``OracleFlightPolicy`` (planner waypoints at full speed);
- ``AEC form``: ``fleet_v0.env()``, one ``step`` per agent (reported per parallel step).

Then the batched env, ``fleet_v0.vector_env(num_envs=N)`` (``--num-envs``, default 256),
with pre-drawn random actions ``(N, K, 2)``, measured right after the single env's
pre-drawn row in the same process: both as agent-steps per second of wall time and of
process CPU time (the CPU-time ratio is the one that other processes on a shared machine
disturb least), with their ratio, the CPU-microseconds per agent-step and ``uptime`` printed
beside them. Its target: >= 1,000,000
agent-steps/s and >= 20x the single env at N = 256, K = 10, 60x60.

Prints the machine record and library versions with the numbers (shared machines: the load
average says how busy it was).

Usage::

    uav-dispatch bench fleet                                   # all rows, 3 s each
    uav-dispatch bench fleet --duration 1 --config fleet/tiny
    uav-dispatch bench fleet --num-envs 64
"""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from uav_dispatch import fleet_v0
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.policies.flight import OracleFlightPolicy
from uav_dispatch.tools.machine import machine_info, machine_markdown

#: Target: parallel-env steps per second with random actions, 10 UAVs on 60x60.
STEP_TARGET = 5_000
#: Fleets of the batched env measurement unless ``--num-envs`` says otherwise.
DEFAULT_FLEETS = 256
#: Targets of the batched env at N = 256: agent-steps per second, and its ratio to the single env.
VECTOR_TARGET = 1_000_000
VECTOR_RATIO_TARGET = 20.0


def timed(step: Callable[[], None], duration: float, batch: int = 100) -> tuple[int, float]:
    """Call ``step`` until ``duration`` seconds have passed; ``(calls, seconds)``."""
    return timed_cpu(step, duration, batch)[:2]


def timed_cpu(
    step: Callable[[], None], duration: float, batch: int = 100
) -> tuple[int, float, float]:
    """:func:`timed` with the process CPU seconds too: ``(calls, seconds, cpu seconds)``."""
    calls, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:
        for _ in range(batch):
            step()
        calls += batch
        elapsed = time.perf_counter() - start
        if elapsed >= duration:
            return calls, elapsed, time.process_time() - cpu


def uptime() -> str:
    """The ``uptime`` line (load averages), or the load averages alone."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def vector_vs_single(
    kwargs: dict[str, Any], num_envs: int, duration: float, seed: int
) -> list[tuple[str, float, float]]:
    """``(row, agent-steps/s wall, agent-steps/s CPU)``: the single env with pre-drawn
    actions, then the batched env of ``num_envs`` fleets, one after the other."""
    env, actions = random_rows(kwargs, seed)["random (pre-drawn)"]
    k = len(env.possible_agents)
    step = parallel_loop(env, actions, seed)
    timed(step, min(0.5, duration))
    calls, wall, cpu = timed_cpu(step, duration)
    rows = [("single parallel_env", k * calls / wall, k * calls / max(cpu, 1e-9))]
    vec = fleet_v0.vector_env(num_envs=num_envs, **kwargs)
    vec.reset(seed=seed)
    pool = np.random.default_rng(seed).uniform(-1, 1, (16, *vec.action_shape)).astype(np.float32)
    counter = iter(range(2**62))

    def vector_step() -> None:
        vec.step(pool[next(counter) % len(pool)])

    timed(vector_step, min(0.5, duration), batch=5)
    calls, wall, cpu = timed_cpu(vector_step, duration, batch=5)
    per = num_envs * k
    rows.append((f"vector_env, N={num_envs}", per * calls / wall, per * calls / max(cpu, 1e-9)))
    return rows


def parallel_loop(env: Any, make_actions: Callable[[], dict], seed: int) -> Callable[[], None]:
    """One parallel step per call, resetting at episode end."""
    env.reset(seed=seed)

    def step() -> None:
        if not env.agents:
            env.reset()
        env.step(make_actions())

    return step


def random_rows(kwargs: dict[str, Any], seed: int) -> dict[str, tuple[Any, Callable]]:
    """The env and action makers of the random-action rows."""
    env = fleet_v0.parallel_env(**kwargs)
    agents = env.possible_agents
    rng = np.random.default_rng(seed)
    pool = rng.uniform(-1, 1, (4096, len(agents), 2)).astype(np.float32)
    counter = iter(range(2**62))

    def predrawn() -> dict:
        return dict(zip(agents, pool[next(counter) % len(pool)], strict=True))

    sampled_env = fleet_v0.parallel_env(**kwargs)
    for i, agent in enumerate(agents):
        sampled_env.action_space(agent).seed(seed + i)

    def sampled() -> dict:
        return {agent: sampled_env.action_space(agent).sample() for agent in sampled_env.agents}

    discrete_env = fleet_v0.parallel_env(**{**kwargs, "action_type": "discrete"})
    headings = rng.integers(0, 17, (4096, len(agents)))

    def discrete() -> dict:
        return dict(zip(agents, headings[next(counter) % len(headings)].tolist(), strict=True))

    return {
        "random (pre-drawn)": (env, predrawn),
        "random (space.sample)": (sampled_env, sampled),
        "random discrete": (discrete_env, discrete),
    }


def bench(kwargs: dict[str, Any], duration: float, seed: int) -> list[tuple[str, int, float]]:
    """``(row, steps, seconds)`` for every row (see the module docstring)."""
    results = []
    for name, (env, actions) in random_rows(kwargs, seed).items():
        step = parallel_loop(env, actions, seed)
        timed(step, min(0.5, duration))  # warm-up: compile, first columns
        results.append((name, *timed(step, duration)))
    env = fleet_v0.parallel_env(**kwargs)
    policy = OracleFlightPolicy()
    obs, infos = env.reset(seed=seed)
    # The latest observations and infos, shared with oracle_step (which replaces them).
    state: dict[str, Mapping[str, Any]] = {"obs": obs, "infos": infos}

    def oracle_step() -> None:
        if not env.agents:
            state["obs"], state["infos"] = env.reset()
            policy.reset(env)
        state["obs"], _, _, _, state["infos"] = env.step(policy.act(state["obs"], state["infos"]))

    policy.reset(env)
    timed(oracle_step, min(0.5, duration))
    results.append(("oracle flight", *timed(oracle_step, duration)))
    results.append(("AEC form", *_bench_aec(kwargs, duration, seed)))
    return results


def _bench_aec(kwargs: dict[str, Any], duration: float, seed: int) -> tuple[int, float]:
    aec = fleet_v0.env(**kwargs)
    aec.reset(seed=seed)
    rng = np.random.default_rng(seed)
    k = len(aec.possible_agents)

    def cycle() -> None:  # one parallel step: every agent acts once
        if not aec.agents:
            aec.reset()
        for _ in range(k):
            done = aec.terminations[aec.agent_selection] or aec.truncations[aec.agent_selection]
            aec.step(None if done else rng.uniform(-1, 1, 2).astype(np.float32))

    timed(cycle, min(0.5, duration))
    return timed(cycle, duration)


def run_fleet_bench(
    config: str | Path, duration: float, seed: int = 0, num_envs: int = DEFAULT_FLEETS
) -> None:
    """Print the machine record and the rows (``uav-dispatch bench fleet``)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"--num-envs must be a positive integer, got {num_envs!r}")
    config = Path(config)
    _, kwargs = load_fleet_scenario(config)
    info = machine_info()
    for module in ("gymnasium", "pettingzoo", "supersuit"):
        info[module] = importlib.metadata.version(module)
    print("## Machine\n" + machine_markdown(info) + "\n")
    start = time.perf_counter()
    env = fleet_v0.parallel_env(**kwargs)
    env.reset(seed=seed)
    env.oracle.distance(int(env.field.free_cells[0]), int(env.field.free_cells[-1]))
    setup = time.perf_counter() - start
    k = env.config.n_uavs
    print(f"## Fleet env: {config.name}, {k} UAVs on {env.field!r}")
    print(f"first construction + reset + planner table: {setup:.2f} s (once per process)\n")
    print("| row | steps/s | agent-steps/s |\n|---|---:|---:|")
    rows = bench(kwargs, duration, seed)
    for name, steps, seconds in rows:
        print(f"| {name} | {steps / seconds:,.0f} | {k * steps / seconds:,.0f} |")
    rate = rows[0][1] / rows[0][2]
    verdict = "met" if rate >= STEP_TARGET else "NOT met"
    print(f"\ntarget >= {STEP_TARGET:,} steps/s with random actions: {verdict} ({rate:,.0f})")
    print_vector_rows(kwargs, num_envs, duration, seed)


def print_vector_rows(kwargs: dict[str, Any], num_envs: int, duration: float, seed: int) -> None:
    """The batched env against the single env, measured one after the other, with the load."""
    print(f"\n## Batched env: fleet_v0.vector_env(num_envs={num_envs}), pre-drawn random actions")
    print(f"before: {uptime()}\n")
    rows = vector_vs_single(kwargs, num_envs, duration, seed)
    print("| row | agent-steps/s (wall) | agent-steps/s (CPU time) |\n|---|---:|---:|")
    for name, wall, cpu in rows:
        print(f"| {name} | {wall:,.0f} | {cpu:,.0f} |")
    (_, single_wall, single_cpu), (_, wall, cpu) = rows
    print(
        f"\nratio vector / single: {wall / single_wall:.1f}x wall, {cpu / single_cpu:.1f}x CPU time"
    )
    print(f"CPU-microseconds per agent-step: single {1e6 / single_cpu:.2f}, vector {1e6 / cpu:.2f}")
    print(f"after: {uptime()}")
    met = wall >= VECTOR_TARGET and wall / single_wall >= VECTOR_RATIO_TARGET
    print(
        f"target >= {VECTOR_TARGET:,} agent-steps/s and >= {VECTOR_RATIO_TARGET:.0f}x the single "
        f"env (N = 256, K = 10, 60x60): {'met' if met else 'NOT met'}"
    )
