"""Scenarios by name or file, checked against their env's configuration.

``load_scenario("hotspots")`` reads the shipped ``uav_dispatch/scenarios/hotspots.yaml``;
``load_scenario("fleet/tiny")`` a fleet scenario; any existing path is read as a file. The
kwargs are checked by building the env's config (a bad file fails here with the key named),
so ``gymnasium.make(env_id, **kwargs)`` or ``fleet_v0.parallel_env(**kwargs)`` cannot fail on
them later. Episode lengths follow the scenario: a dispatch env made with
:func:`uav_dispatch.envs.registry.make_env` gets a time limit of at least one step per
incident, and a fleet scenario whose ``max_cycles * dt`` ends before the mean arrival of its
last incident is refused (:func:`check_fleet_horizon`). Finding and reading the file is
:mod:`uav_dispatch.sim.scenario_files`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

from uav_dispatch.envs.config import check_dispatch_kwargs
from uav_dispatch.envs.fleet_config import FLEET_ENV_ID, FleetEnvConfig, check_fleet_kwargs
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
        check_fleet_horizon(kwargs, where)
    else:
        check_dispatch_kwargs(env_id, kwargs, where)
    return env_id, kwargs


def check_fleet_horizon(kwargs: Mapping[str, Any], where: str) -> None:
    """A fleet scenario's time limit (``max_cycles * dt``) must reach the mean arrival time of
    its last incident (``n_incidents / rate``): a shorter one cuts most episodes' incident
    streams short, which would only show as ``unfinished`` incidents.

    Raises:
        ValueError: The horizon is shorter, with both numbers and the ``max_cycles`` needed.
    """
    config = FleetEnvConfig.from_dict(dict(kwargs))
    horizon = config.max_cycles * config.dt
    arrival = config.incidents.n_incidents / config.incidents.rate
    if horizon < arrival:
        needed = math.ceil(arrival / config.dt)
        raise ValueError(
            f"{where}: max_cycles * dt = {horizon:g} is below the mean arrival time of the last "
            f"incident (n_incidents / rate = {arrival:g}): raise max_cycles to >= {needed} or "
            "lower incidents.n_incidents"
        )


def load_fleet_scenario(spec: str | os.PathLike[str]) -> tuple[str, dict[str, Any]]:
    """:func:`load_scenario` for the fleet env (the default env of a file without ``env_id``)."""
    env_id, kwargs = load_scenario(spec, FLEET_ENV_ID)
    if env_id != FLEET_ENV_ID:
        raise ValueError(f"{resolve_scenario(spec)}: env_id {env_id!r} is not {FLEET_ENV_ID!r}")
    return env_id, kwargs
