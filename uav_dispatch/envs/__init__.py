"""Environments: thin Gymnasium / PettingZoo layers over :mod:`uav_dispatch.sim`.

Importing this package registers every id of :data:`ENV_SPECS` with Gymnasium.
"""

from uav_dispatch.envs.config import DispatchConfig, load_scenario
from uav_dispatch.envs.dispatch_env import DispatchEnv
from uav_dispatch.envs.registry import ENV_IDS, ENV_SPECS, register_envs, registered_kwargs

register_envs()

__all__ = [
    "ENV_IDS",
    "ENV_SPECS",
    "DispatchConfig",
    "DispatchEnv",
    "load_scenario",
    "register_envs",
    "registered_kwargs",
]
