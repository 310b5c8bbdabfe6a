"""Soak benchmark: many steps with resets, and the process's memory (RSS) along the way.

``uav-dispatch bench soak`` plays ``--steps`` dispatch steps (default 1,000,000: the paper's
10x10 ``Dispatch-v0``, the oracle's choice ``argmin(info["etas"])``, a new seed every episode)
and ``--fleet-steps`` fleet steps (default 200,000: ``fleet/tiny``, the oracle flight policy,
a new seed every episode). Each phase reads the resident set size at ``CHECKPOINTS`` evenly
spaced points (after a garbage collection). The first ``WARMUP`` of a phase's steps are
warm-up (numba compilation, the distance table, caches filling); the growth is measured from
the first checkpoint after it to the phase's end and must stay below ``MAX_GROWTH`` (1 %),
else the command exits with code 1. A tqdm bar shows progress only on a terminal.
"""

from __future__ import annotations

import gc
import os
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from uav_dispatch import fleet_v0
from uav_dispatch.envs.registry import make_env
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.policies.flight import OracleFlightPolicy

__all__ = ["SoakPhase", "rss_bytes", "run_soak", "soak_dispatch", "soak_fleet"]

DISPATCH_STEPS = 1_000_000
FLEET_STEPS = 200_000
#: RSS readings per phase (the last one at the phase's end).
CHECKPOINTS = 10
#: Share of a phase's steps that are warm-up, not counted in the growth.
WARMUP = 0.1
#: Largest allowed RSS growth after warm-up, in percent.
MAX_GROWTH = 1.0


def rss_bytes() -> int:
    """The current resident set size (Linux ``/proc/self/statm``; elsewhere the peak, from
    ``getrusage``, which can only overstate a growth)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak if sys.platform == "darwin" else peak * 1024


@dataclass
class SoakPhase:
    """One phase: its readings ``(step, rss bytes)``, episodes and time."""

    name: str
    steps: int
    warmup: float = WARMUP
    readings: list[tuple[int, int]] = field(default_factory=list)
    episodes: int = 0
    seconds: float = 0.0

    @property
    def baseline(self) -> tuple[int, int]:
        """The first reading after warm-up."""
        start = self.warmup * self.steps
        return next(r for r in self.readings if r[0] >= start)

    @property
    def growth(self) -> float:
        """RSS growth from :attr:`baseline` to the end, in percent."""
        base = self.baseline[1]
        return 100.0 * (self.readings[-1][1] - base) / base

    @property
    def passed(self) -> bool:
        """Growth below :data:`MAX_GROWTH`."""
        return self.growth < MAX_GROWTH


def _checkpoints(steps: int, warmup: float) -> list[int]:
    """Step counts at which RSS is read: the warm-up's end, then evenly to ``steps``."""
    warm = max(1, int(warmup * steps))
    points = np.linspace(warm, steps, CHECKPOINTS).round().astype(int)
    return sorted(set(points.tolist()))


def _soak(phase: SoakPhase, step: Callable[[], bool], progress: bool) -> SoakPhase:
    """Call ``step`` (returns whether an episode ended) ``phase.steps`` times, reading RSS."""
    points = _checkpoints(phase.steps, phase.warmup)
    bar = tqdm(total=phase.steps, desc=phase.name, unit="step", disable=not progress,
               file=sys.stderr, mininterval=1.0, dynamic_ncols=True)  # fmt: skip
    start, done = time.perf_counter(), 0
    with bar:
        for point in points:
            block = point - done
            for _ in range(block):
                phase.episodes += step()
            done = point
            bar.update(block)
            gc.collect()
            phase.readings.append((done, rss_bytes()))
    phase.seconds = time.perf_counter() - start
    return phase


def soak_dispatch(steps: int, progress: bool = False, warmup: float = WARMUP) -> SoakPhase:
    """``steps`` dispatch steps on ``Dispatch-v0`` with the oracle's choice and resets."""
    env = make_env("uav_dispatch/Dispatch-v0", disable_env_checker=True)
    state: dict[str, Any] = {"episode": 0}
    _, state["info"] = env.reset(seed=0)

    def step() -> bool:
        _, _, terminated, truncated, info = env.step(int(np.argmin(state["info"]["etas"])))
        if terminated or truncated:
            state["episode"] += 1
            _, info = env.reset(seed=state["episode"])
        state["info"] = info
        return bool(terminated or truncated)

    try:
        return _soak(SoakPhase("dispatch", steps, warmup), step, progress)
    finally:
        env.close()


def soak_fleet(steps: int, progress: bool = False, warmup: float = WARMUP) -> SoakPhase:
    """``steps`` fleet steps on ``fleet/tiny`` with the oracle flight policy and resets."""
    _, kwargs = load_fleet_scenario("fleet/tiny")
    env = fleet_v0.parallel_env(**kwargs)
    policy = OracleFlightPolicy()
    state: dict[str, Any] = {"episode": 0}

    def reset() -> None:
        state["obs"], state["infos"] = env.reset(seed=state["episode"])
        policy.reset(env, state["episode"])

    def step() -> bool:
        state["obs"], _, _, _, state["infos"] = env.step(policy.act(state["obs"], state["infos"]))
        if env.agents:
            return False
        state["episode"] += 1
        reset()
        return True

    reset()
    try:
        return _soak(SoakPhase("fleet", steps, warmup), step, progress)
    finally:
        env.close()


def format_phase(phase: SoakPhase) -> str:
    """The readings and the verdict of one phase, as text lines."""
    rate = phase.steps / max(phase.seconds, 1e-9)
    lines = [
        f"{phase.name}: {phase.steps} steps, {phase.episodes} episodes, "
        f"{phase.seconds:.1f} s ({rate:,.0f} steps/s)"
    ]
    base_step = phase.baseline[0]
    for step, rss in phase.readings:
        mark = "  <- baseline (first after warm-up)" if step == base_step else ""
        lines.append(f"  step {step:>9}: RSS {rss / 2**20:9.2f} MiB{mark}")
    verdict = "PASS" if phase.passed else "FAIL"
    lines.append(f"  growth after warm-up: {phase.growth:+.3f} % (limit {MAX_GROWTH} %): {verdict}")
    return "\n".join(lines)


def run_soak(
    steps: int = DISPATCH_STEPS,
    fleet_steps: int = FLEET_STEPS,
    progress: bool = False,
    warmup: float = WARMUP,
) -> int:
    """Both phases, printed; the exit code: 0 when every growth is below the limit, else 1.

    ``warmup`` is the share of each phase before the baseline reading (a short run needs a
    larger one: the dispatch env's caches fill over its first ~100,000 steps).

    Raises:
        ValueError: A step count below :data:`CHECKPOINTS` (too few to read RSS along).
    """
    for name, value in (("--steps", steps), ("--fleet-steps", fleet_steps)):
        if isinstance(value, bool) or not isinstance(value, int) or value < CHECKPOINTS:
            raise ValueError(f"{name} must be an integer >= {CHECKPOINTS}, got {value!r}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    if not 0 <= warmup < 1:
        raise ValueError(f"warmup must be in [0, 1), got {warmup!r}")
    phases = [soak_dispatch(steps, progress, warmup), soak_fleet(fleet_steps, progress, warmup)]
    for phase in phases:
        print(format_phase(phase), flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if all(p.passed for p in phases) else 1
