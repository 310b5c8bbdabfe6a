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
asserting.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from uav_dispatch.envs.fleet_config import FleetEnvConfig
from uav_dispatch.envs.fleet_env import FleetEnv
from uav_dispatch.envs.fleet_vector_env import FleetVectorEnv

__all__ = [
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


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC form without wrappers (``parallel_to_aec_wrapper``)."""
    return parallel_to_aec_wrapper(FleetEnv(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC form: ``parallel_to_aec`` (which adds PettingZoo's ``OrderEnforcingWrapper``)."""
    return parallel_to_aec(FleetEnv(**kwargs))


def vector_env(num_envs: int = 1, **kwargs: Any) -> FleetVectorEnv:
    """``num_envs`` fleets stepped in one compiled call (:class:`FleetVectorEnv`; keywords:
    :class:`FleetEnvConfig` keys, ``config=``, ``copy=``)."""
    return FleetVectorEnv(num_envs, **kwargs)
