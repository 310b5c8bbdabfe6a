"""Scenarios by name or file, checked against their env's configuration.

``load_scenario("hotspots")`` reads the shipped ``uav_dispatch/scenarios/hotspots.yaml``;
``load_scenario("fleet/tiny")`` a fleet scenario; any existing path is read as a file. The
kwargs are checked by building the env's config (a bad file fails here with the key named),
so ``gymnasium.make(env_id, **kwargs)`` or ``fleet_v0.parallel_env(**kwargs)`` cannot fail on
them later. Finding and reading the file is :mod:`uav_dispatch.sim.scenario_files`.
"""

from __future__ import annotations

import os
from typing import Any

from uav_dispatch.envs.config import check_dispatch_kwargs
from uav_dispatch.envs.fleet_config import FLEET_ENV_ID, check_fleet_kwargs
from uav_dispatch.sim.scenario_files import read_scenario, resolve_scenario, scenario_names

#: The env id a scenario file without ``env_id`` is for.
DEFAULT_ENV_ID = "uav_dispatch/Dispatch-v0"

__all__ = ["DEFAULT_ENV_ID", "load_fleet_scenario", "load_scenario", "scenario_names"]


def load_scenario(
    spec: str | os.PathLike[str], default_env_id: str = DEFAULT_ENV_ID
) -> tuple[str, dict[str, Any]]:
    """A dispatch or fleet scenario: ``(env_id, kwargs)``, checked for its env.

    Args:
        spec: A shipped scenario's name (:func:`scenario_names`) or a YAML file.
        default_env_id: The env of a file without an ``env_id`` key.

    Raises:
        FileNotFoundError: Neither a file nor a shipped scenario.
        ValueError: Bad YAML, unknown keys, bad values, an unknown env id.
    """
    where = str(resolve_scenario(spec))
    env_id, kwargs = read_scenario(spec, default_env_id)
    if env_id == FLEET_ENV_ID:
        check_fleet_kwargs(kwargs, where)
    else:
        check_dispatch_kwargs(env_id, kwargs, where)
    return env_id, kwargs


def load_fleet_scenario(spec: str | os.PathLike[str]) -> tuple[str, dict[str, Any]]:
    """:func:`load_scenario` for the fleet env (the default env of a file without ``env_id``)."""
    env_id, kwargs = load_scenario(spec, FLEET_ENV_ID)
    if env_id != FLEET_ENV_ID:
        raise ValueError(f"{resolve_scenario(spec)}: env_id {env_id!r} is not {FLEET_ENV_ID!r}")
    return env_id, kwargs
