"""The hindsight optimum of a ``Dispatch-v0`` episode: the best decision sequence knowing the
episode's whole incident stream, with a proven lower bound (``docs/hindsight.md``).

From an evaluation loop, for each episode seed::

    from uav_dispatch.policies.hindsight import HindsightPlan, solve_hindsight

    plan = solve_hindsight("hotspots", seed, time_limit=60.0)   # or a DispatchConfig, a dict
    plan.actions        # one UAV index per decision: replay them after env.reset(seed=seed)
    plan.value          # that replay's info["metrics"]["mean_response_time"], exactly
    plan.lower_bound    # no plan (mask UAVs only) has a lower mean
    plan.status         # "optimal" (value == bound within 1e-9 relative) or "gap"
    plan.seconds, plan.nodes, plan.gap, plan.greedy_value

``config_or_env`` may also be a :class:`~uav_dispatch.envs.DispatchEnv` (or a wrapper of
one): it is reset with ``seed`` and its simulator plays the plan through, so that
``env.sim.metrics()`` are the plan's. The solver is not an online policy: it reads the
episode's future.
"""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral
from typing import Any

from uav_dispatch.envs import DispatchConfig, DispatchEnv, load_scenario
from uav_dispatch.sim.hindsight import OPTIMAL_RTOL, HindsightPlan
from uav_dispatch.sim.hindsight_solve import solve_simulator

__all__ = ["OPTIMAL_RTOL", "HindsightPlan", "hindsight_env", "solve_hindsight"]


def hindsight_env(config_or_env: Any) -> DispatchEnv:
    """The :class:`DispatchEnv` a solve runs in: the env itself (unwrapped), or a new one
    from a :class:`DispatchConfig`, a config dict or a ``Dispatch-v0`` scenario name or
    YAML file.

    Raises:
        TypeError: Anything else.
        ValueError: A scenario of another env.
    """
    unwrapped = getattr(config_or_env, "unwrapped", None)
    if isinstance(unwrapped, DispatchEnv):
        return unwrapped
    if isinstance(config_or_env, (DispatchConfig, Mapping)):
        return DispatchEnv(config=config_or_env)
    if isinstance(config_or_env, str):
        env_id, kwargs = load_scenario(config_or_env)
        if env_id != "uav_dispatch/Dispatch-v0":
            raise ValueError(
                f"hindsight needs a Dispatch-v0 scenario, {config_or_env!r} is for {env_id}"
            )
        return DispatchEnv(**kwargs)
    raise TypeError(
        "config_or_env must be a DispatchEnv, a DispatchConfig, a config dict or a scenario "
        f"name, got {type(config_or_env).__name__}"
    )


def solve_hindsight(config_or_env: Any, seed: int, time_limit: float = 10.0) -> HindsightPlan:
    """The hindsight optimum of the episode ``reset(seed=seed)`` starts (see the module
    docstring); at most about ``time_limit`` seconds, then the best plan so far with status
    ``"gap"``.

    Raises:
        TypeError: A seed that is not an integer, or a bad ``config_or_env``.
        ValueError: A negative seed, or a time limit that is not positive and finite.
    """
    if isinstance(seed, bool) or not isinstance(seed, Integral):
        raise TypeError(f"seed must be an integer, got {type(seed).__name__} {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    env = hindsight_env(config_or_env)
    env.reset(seed=int(seed))
    plan = solve_simulator(env.sim, time_limit)
    return plan
