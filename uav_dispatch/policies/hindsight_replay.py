"""``hindsight``: the episode's clairvoyant optimum, replayed as a policy.

Not an online policy: at ``reset(env, seed)`` it solves the whole episode of that seed (every
incident known in advance) with the hindsight solver, then ``act`` replays the plan, one UAV
index per decision. Its mean response time is the plan's ``value``, the yardstick of the
evaluation's regret and gap-closed scores (``uav_dispatch.tools.evaluation.scores``);
:meth:`HindsightPolicy.episode_record` checks that the replay gave exactly that value and
returns the plan as one line of ``hindsight/plans.jsonl``.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np
from tqdm import tqdm

from uav_dispatch.policies.dispatch import DispatchPolicy, register_policy

#: Seconds the solver may spend on one episode unless told otherwise.
DEFAULT_TIME_LIMIT = 10.0
#: ``module:function`` of the solver: ``function(config, seed, time_limit=...)`` returns a plan
#: with ``actions``, ``value``, ``lower_bound``, ``status`` and ``seconds``.
SOLVER = "uav_dispatch.policies.hindsight:solve_hindsight"
#: Keys of a plan record (``hindsight/plans.jsonl``), in order.
PLAN_KEYS = ("seed", "actions", "value", "lower_bound", "status", "seconds")


def check_time_limit(value: object, name: str = "time_limit") -> float:
    """``value`` as a float > 0 (a finite number of seconds)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number of seconds, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number of seconds > 0, got {value}")
    return float(value)


@contextlib.contextmanager
def solve_bar(seconds: float, desc: str, enabled: bool) -> Iterator[None]:
    """A tqdm bar (stderr, below the evaluation's own) that counts the seconds of a solve up
    to its time limit, ticked by a thread while the block runs; nothing when not ``enabled``."""
    if not enabled:
        yield
        return
    stop = threading.Event()
    bar = tqdm(
        total=round(seconds, 1), desc=desc, unit="s", file=sys.stderr, leave=False, position=1,
        dynamic_ncols=True, bar_format="{desc}: {bar} {n:.0f}/{total:.0f} s",
    )  # fmt: skip

    def tick() -> None:
        start = time.perf_counter()
        while not stop.wait(0.5):
            bar.n = min(round(time.perf_counter() - start, 1), bar.total)
            bar.refresh()

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        stop.set()
        ticker.join()
        bar.close()


def default_solver() -> Callable[..., Any]:
    """The package's hindsight solver (imported on first use: it is heavy)."""
    module, _, function = SOLVER.partition(":")
    return getattr(importlib.import_module(module), function)


class HindsightPolicy(DispatchPolicy):
    """Solve the episode at reset, then replay the plan.

    Args:
        time_limit: Seconds per episode for the solver (> 0).
        solver: ``solver(config, seed, time_limit=...)`` (default :func:`default_solver`).
        name: Name in tables.
    """

    def __init__(
        self,
        time_limit: float = DEFAULT_TIME_LIMIT,
        solver: Callable[..., Any] | None = None,
        name: str = "hindsight",
    ) -> None:
        self.time_limit = check_time_limit(time_limit)
        self.solver = solver
        self.name = name
        self.plan: Any = None
        self.seed: int | None = None
        self._step = 0
        #: Show a tqdm bar of the solve's seconds on stderr (the evaluation CLI sets it).
        self.progress = False

    def __repr__(self) -> str:
        return f"HindsightPolicy(time_limit={self.time_limit})"

    def reset(self, env: Any, seed: int | None = None) -> None:
        if seed is None:
            raise ValueError("the hindsight policy solves the episode of a seed: reset(env, seed)")
        solver = self.solver if self.solver is not None else default_solver()
        with solve_bar(self.time_limit, f"hindsight seed {seed}", self.progress):
            self.plan = solver(env.unwrapped.config, int(seed), time_limit=self.time_limit)
        self.seed = int(seed)
        self._step = 0

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        if self.plan is None:
            raise RuntimeError(f"{type(self).__name__}.reset(env, seed) must be called before act")
        actions = self.plan.actions
        if self._step >= len(actions):
            raise RuntimeError(
                f"the hindsight plan of seed {self.seed} has {len(actions)} actions; the episode "
                "asks for more (was the env reset with another seed or config?)"
            )
        action = int(actions[self._step])
        self._step += 1
        return action

    def episode_record(self, metrics: Mapping[str, Any]) -> dict[str, Any]:
        """The plan as a ``plans.jsonl`` record, after checking the replay against it.

        Raises:
            RuntimeError: The replay did not use every action, or its mean response time is
                not exactly the plan's value.
        """
        plan = self.plan
        replayed = float(metrics["mean_response_time"])
        value = float(plan.value)
        same = replayed == value or (math.isnan(replayed) and math.isnan(value))
        if self._step != len(plan.actions) or not same:
            raise RuntimeError(
                f"hindsight plan of seed {self.seed} replayed to mean response time {replayed!r} "
                f"after {self._step} of {len(plan.actions)} actions; the plan's value is {value!r}"
            )
        return {
            "seed": self.seed,
            "actions": [int(a) for a in plan.actions],
            "value": value,
            "lower_bound": float(plan.lower_bound),
            "status": str(plan.status),
            "seconds": float(plan.seconds),
        }


register_policy("hindsight", HindsightPolicy)
