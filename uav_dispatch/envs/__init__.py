"""Environments: thin Gymnasium / PettingZoo layers over :mod:`uav_dispatch.sim`.

The ids are registered by ``import uav_dispatch`` (from :mod:`uav_dispatch.envs.registry`);
the classes below load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uav_dispatch.envs.registry import ENV_IDS, ENV_SPECS, register_envs, registered_kwargs
from uav_dispatch.lazy import lazy_getattr

_EXPORTS: dict[str, str] = {
    "DispatchConfig": "uav_dispatch.envs.config",
    "DispatchEnv": "uav_dispatch.envs.dispatch_env",
    "FleetEnv": "uav_dispatch.envs.fleet_env",
    "FleetEnvConfig": "uav_dispatch.envs.fleet_config",
    "load_fleet_scenario": "uav_dispatch.envs.scenarios",
    "load_scenario": "uav_dispatch.envs.scenarios",
    "scenario_names": "uav_dispatch.envs.scenarios",
}

if TYPE_CHECKING:
    from uav_dispatch.envs.config import DispatchConfig
    from uav_dispatch.envs.dispatch_env import DispatchEnv
    from uav_dispatch.envs.fleet_config import FleetEnvConfig
    from uav_dispatch.envs.fleet_env import FleetEnv
    from uav_dispatch.envs.scenarios import load_fleet_scenario, load_scenario, scenario_names

__all__ = [
    "ENV_IDS",
    "ENV_SPECS",
    "DispatchConfig",
    "DispatchEnv",
    "FleetEnv",
    "FleetEnvConfig",
    "load_fleet_scenario",
    "load_scenario",
    "register_envs",
    "registered_kwargs",
    "scenario_names",
]


__getattr__ = lazy_getattr("uav_dispatch.envs", _EXPORTS)
