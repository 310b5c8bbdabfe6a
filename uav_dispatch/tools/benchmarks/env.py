"""Benchmark of the dispatch env: decisions per second and reset times (a script, not a test).

Measured as Gymnasium's ``gymnasium.utils.performance.benchmark_step`` does (a timed loop of
``step`` calls, resetting at episode end, for a target duration), but with the oracle policy
(``argmin(info["etas"])``, first index on ties) instead of random actions. One warm-up episode
runs first so the one-off distance computation (the Floyd-Warshall table of a fixed map) and
numba compilation are excluded. Prints the hardware and library versions with the numbers.

Then the vector envs, measured in the same run: decisions per second of the native batched
``DispatchVectorEnv`` (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``)
beside gymnasium's ``SyncVectorEnv`` over the single env, both with ``--num-envs`` envs,
under random actions and under the batched oracle (the native env's ``oracle_actions()``,
``soonest_rows`` of ``info["etas"]`` for the sync env), with their ratio and the machine's
load (``uptime``). Last, the planner against its peer: Floyd-Warshall on the paper's 60x60
field beside scipy, from the planner benchmark (:func:`~uav_dispatch.tools.benchmarks.planner.
floyd_warshall_lines`; ``--no-planner`` skips it).

Usage::

    uav-dispatch bench env                                 # all measurements
    uav-dispatch bench env --duration 2 --config paper_60x60
    uav-dispatch bench env --num-envs 64                   # vector envs of 64
    uav-dispatch bench env --no-planner                    # without Floyd-Warshall vs scipy
"""

from __future__ import annotations

import os
import platform
import subprocess
import time
from typing import Any

import gymnasium as gym
import numba
import numpy as np

import uav_dispatch
from uav_dispatch.envs import load_scenario
from uav_dispatch.envs.fleet_config import FLEET_ENV_ID
from uav_dispatch.planner.rule import soonest_rows
from uav_dispatch.tools.benchmarks.planner import floyd_warshall_lines

#: Targets (decisions per second on 60x60; reset times in seconds).
STEP_TARGET = 20_000
FIXED_RESET_TARGET = 1e-3
REGENERATE_RESET_TARGET = 50e-3
#: Targets of the native vector env (N=512 on 60x60): decisions/s and the ratio to sync.
VECTOR_TARGET = 500_000
VECTOR_RATIO_TARGET = 20.0
#: Default number of envs of the vector measurements.
DEFAULT_NUM_ENVS = 512


def hardware() -> dict[str, str]:
    """CPU model, core count and library versions."""
    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            model = next(line.split(":", 1)[1].strip() for line in info if "model name" in line)
    except (OSError, StopIteration):
        pass
    return {
        "cpu": model,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": f"{numba.__version__} ({numba.get_num_threads()} threads)",
        "gymnasium": gym.__version__,
        "uav_dispatch": uav_dispatch.__version__,
    }


def oracle_action(info: dict[str, Any]) -> int:
    """The oracle's choice: the first UAV with the smallest ETA."""
    return int(np.argmin(info["etas"]))


def benchmark_oracle_step(env: gym.Env, target_duration: float = 5.0, seed: int = 0) -> float:
    """Decisions per second of ``env.step`` under the oracle policy (resets included)."""
    _, info = env.reset(seed=seed)
    done = False
    while not done:  # warm-up episode: distance table, numba, caches
        _, _, terminated, truncated, info = env.step(oracle_action(info))
        done = terminated or truncated
    _, info = env.reset()
    steps = 0
    start = time.perf_counter()
    end = start
    while end - start < target_duration:
        for _ in range(256):
            _, _, terminated, truncated, info = env.step(oracle_action(info))
            if terminated or truncated:
                _, info = env.reset()
        steps += 256
        end = time.perf_counter()
    return steps / (end - start)


def benchmark_reset(env: gym.Env, target_duration: float = 2.0, seed: int = 0) -> float:
    """Mean seconds per ``env.reset()`` (a warm-up reset first)."""
    env.reset(seed=seed)
    resets = 0
    start = time.perf_counter()
    end = start
    while end - start < target_duration:
        env.reset()
        resets += 1
        end = time.perf_counter()
    return (end - start) / resets


def run_all(config: str, duration: float) -> list[tuple[str, float, str]]:
    """The three measurements: (name, value, verdict against the target)."""
    env_id, kwargs = load_scenario(config)
    rows = []
    for label, make in (
        ("gymnasium.make", lambda: gym.make(env_id, **kwargs)),
        ("unwrapped", lambda: gym.make(env_id, **kwargs).unwrapped),
    ):
        rate = benchmark_oracle_step(make(), duration)
        verdict = "ok" if rate >= STEP_TARGET else f"below {STEP_TARGET:,}"
        rows.append((f"step, oracle policy, {config} ({label}) [decisions/s]", rate, verdict))
    seconds = benchmark_reset(gym.make(env_id, **kwargs), duration / 2)
    verdict = "ok" if seconds < FIXED_RESET_TARGET else "above 1 ms"
    rows.append((f"reset, fixed map, {config} [ms]", seconds * 1e3, verdict))
    regenerate = gym.make("uav_dispatch/DispatchRandomField-v0")
    seconds = benchmark_reset(regenerate, duration / 2)
    verdict = "ok" if seconds < REGENERATE_RESET_TARGET else "above 50 ms"
    rows.append(("reset, new 20x20 field per episode [ms]", seconds * 1e3, verdict))
    return rows


def benchmark_vector(
    env: Any, policy: str, target_duration: float = 3.0, seed: int = 0
) -> tuple[float, float]:
    """Decisions (steps x envs) per second of wall time and per second of this process's
    CPU time, of a Gymnasium vector env under ``policy``: ``"random"`` (uniform UAV indices)
    or ``"oracle"`` (the batched rule: the native env's ``oracle_actions()``, computed in its
    step kernel; ``soonest_rows(info["etas"])`` for another vector env). A warm-up of a few
    steps first (numba, caches); autoresets are part of the timing. On a shared machine the CPU-time
    rate leaves out the time other processes held the cores (not their cache pressure)."""
    rng = np.random.default_rng(seed)
    n, k = env.num_envs, int(env.single_action_space.n)
    _, info = env.reset(seed=seed)

    native = getattr(env.unwrapped, "oracle_actions", None)

    def act(info: dict[str, Any]) -> np.ndarray:
        if policy == "oracle":
            # The native env computes the batched oracle in its step kernel.
            return native() if native is not None else soonest_rows(info["etas"], 1e-5)
        return rng.integers(0, k, n)

    for _ in range(3):
        info = env.step(act(info))[4]
    steps = 0
    start, cpu = time.perf_counter(), time.process_time()
    end = start
    while end - start < target_duration:
        info = env.step(act(info))[4]
        steps += 1
        end = time.perf_counter()
    return steps * n / (end - start), steps * n / (time.process_time() - cpu)


def uptime() -> str:
    """The ``uptime`` line (load averages), or ``os.getloadavg`` where it is missing."""
    try:
        out = subprocess.run(["uptime"], capture_output=True, text=True, timeout=5, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average: " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def run_vector(config: str, duration: float, num_envs: int) -> list[tuple[str, float, str]]:
    """Native vector env beside SyncVectorEnv, random and oracle actions, with the ratios."""
    env_id, kwargs = load_scenario(config)
    native = gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )
    sync = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync", **kwargs)
    rows = []
    for policy in ("random", "oracle"):
        fast, fast_cpu = benchmark_vector(native, policy, duration)
        slow, slow_cpu = benchmark_vector(sync, policy, duration)
        label = f"{config}, N={num_envs}, {policy} actions [decisions/s]"
        verdict = "ok" if fast >= VECTOR_TARGET else f"below {VECTOR_TARGET:,}"
        verdict += f"; {fast_cpu:,.0f} per CPU second"
        rows.append((f"native DispatchVectorEnv, {label}", fast, verdict))
        slow_verdict = f"peer; {slow_cpu:,.0f} per CPU second"
        rows.append((f"SyncVectorEnv over the single env, {label}", slow, slow_verdict))
        ratio_ok = fast / slow >= VECTOR_RATIO_TARGET
        verdict = "ok" if ratio_ok else f"below {VECTOR_RATIO_TARGET:.0f}x"
        rows.append((f"ratio native / sync, {policy} actions", fast / slow, verdict))
    native.close()
    sync.close()
    return rows


def run_env_bench(
    config: str, duration: float, num_envs: int = DEFAULT_NUM_ENVS, planner: bool = True
) -> None:
    """Print hardware, versions and the measurements (``uav-dispatch bench env``); with
    ``planner``, then the paper field's Floyd-Warshall against scipy (about 90 s more)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"--num-envs must be a positive integer, got {num_envs!r}")
    env_id, _ = load_scenario(config)
    if env_id == FLEET_ENV_ID:
        raise ValueError(
            f"--config {str(config)!r} is a fleet scenario: bench env times the dispatch env; "
            "use bench fleet for it"
        )
    for key, text in hardware().items():
        print(f"{key:>13}: {text}")
    print("note: timings on a shared machine vary; compare numbers from one run")
    print(f"uptime: {uptime()}")
    for name, value, verdict in run_all(config, duration):
        print(f"{value:12,.3f}  {name}  ({verdict})")
    for name, value, verdict in run_vector(config, duration, num_envs):
        print(f"{value:12,.3f}  {name}  ({verdict})")
    print(f"uptime: {uptime()}")
    if planner:
        for name, value, verdict in floyd_warshall_lines():
            print(f"{value:12,.3f}  {name}  ({verdict})")
        print(f"uptime: {uptime()}")
