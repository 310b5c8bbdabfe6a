"""``uav_dispatch.fleet_v0``: the fleet environment, PettingZoo style.

Every UAV is an agent flying to its incidents over an obstacle field (see
:class:`~uav_dispatch.envs.fleet_env.FleetEnv` for spaces, rewards and arguments)::

    from uav_dispatch import fleet_v0

    env = fleet_v0.parallel_env(n_uavs=4, render_mode="rgb_array")   # ParallelEnv
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

    aec = fleet_v0.env(n_uavs=4)         # the AEC form (PettingZoo's conversion)

    vec = fleet_v0.vector_env(num_envs=256, n_uavs=4)   # N fleets, one compiled step
    observations, infos = vec.reset(seed=0)             # env i: seed 0 + i; (N, K, F)
    observations, rewards, terminations, truncations, infos = vec.step(actions)  # (N, K, 2)

The AEC form has no out-of-bounds wrapper: the env itself raises ``ValueError`` /
``TypeError`` for a bad action (``docs/DESIGN.md``, "Bad input") instead of clipping or
asserting, in the ``step`` of the agent whose action it is (:class:`CheckedAEC`), which
leaves the env as it was: that agent may act again.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from uav_dispatch.envs.fleet_config import FleetEnvConfig
from uav_dispatch.envs.fleet_env import FleetEnv
from uav_dispatch.envs.fleet_vector_env import FleetVectorEnv

__all__ = [
    "CheckedAEC",
    "FleetEnv",
    "FleetEnvConfig",
    "FleetVectorEnv",
    "env",
    "parallel_env",
    "raw_env",
    "vector_env",
]


def parallel_env(**kwargs: Any) -> FleetEnv:
    """The fleet environment as a PettingZoo ``ParallelEnv`` (keywords: :class:`FleetEnv`)."""
    return FleetEnv(**kwargs)


class CheckedAEC(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec_wrapper`` that checks each action in its agent's own
    ``step`` (the plain wrapper stores it and the parallel env refuses it only when the last
    agent acts: the error then names the wrong agent and the stored actions wedge the env)."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        live = not (self.terminations.get(agent) or self.truncations.get(agent))
        if action is not None and live:
            self.env.check_action(agent, action)  # raises before anything is stored
        super().step(action)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC form without wrappers (:class:`CheckedAEC`)."""
    return CheckedAEC(FleetEnv(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC form as ``parallel_to_aec`` makes it, with PettingZoo's
    ``OrderEnforcingWrapper`` around :class:`CheckedAEC`."""
    return OrderEnforcingWrapper(CheckedAEC(FleetEnv(**kwargs)))


def vector_env(num_envs: int = 1, **kwargs: Any) -> FleetVectorEnv:
    """``num_envs`` fleets stepped in one compiled call (:class:`FleetVectorEnv`; keywords:
    :class:`FleetEnvConfig` keys, ``config=``, ``copy=``)."""
    return FleetVectorEnv(num_envs, **kwargs)
