"""The dispatch environment's configuration and the YAML scenario files.

:class:`DispatchConfig` is a frozen dataclass: every key is also a ``gymnasium.make`` keyword,
the sub-configs ``field`` and ``incidents`` are given as nested dicts (a nested dict *replaces*
the default sub-config, it is not merged with it). Fleet options are top-level keys::

    gymnasium.make(
        "uav_dispatch/Dispatch-v0",
        n_uavs=5,
        speeds=[1.0, 1.0, 1.5, 1.5, 2.0],
        field={"kind": "city", "params": {"height": 32, "width": 32}, "seed": 3},
        incidents={"rate": 0.4, "n_incidents": 100, "hotspots": [[[8, 8], 3.0, 20.0]]},
    )

A scenario file (``configs/*.yaml``) names the env id and its keyword arguments::

    env_id: uav_dispatch/Dispatch-v0    # optional, this is the default
    description: one line              # optional
    kwargs:                            # DispatchConfig keys
      n_uavs: 5
      field: {kind: uniform, params: {height: 60, width: 60, n_obstacles: 100}, seed: 0}
      incidents: {rate: 0.5, n_incidents: 200, service_time: 2.0}

A relative ``field.path`` (a MovingAI map) is resolved against the YAML file's folder.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import yaml

from uav_dispatch.sim import checks
from uav_dispatch.sim.config import (
    AfterService,
    CellSpec,
    ConfigMixin,
    FieldConfig,
    FleetConfig,
    IncidentConfig,
    sub_config,
)

#: The env id a scenario file without ``env_id`` is for.
DEFAULT_ENV_ID = "uav_dispatch/Dispatch-v0"
#: Top-level keys of a scenario file.
SCENARIO_KEYS = ("env_id", "description", "kwargs")


@dataclasses.dataclass(frozen=True)
class DispatchConfig(ConfigMixin):
    """Everything that defines a ``Dispatch`` environment (see the env's docstring).

    Args:
        field: The field (:class:`~uav_dispatch.sim.config.FieldConfig` or its dict).
        incidents: The incident stream (:class:`~uav_dispatch.sim.config.IncidentConfig` or
            its dict).
        n_uavs: Number of UAVs K.
        speeds: One speed, or one per UAV (cells per unit time).
        bases: ``"random"`` or one cell (index or ``[row, col]``) per UAV.
        after_service: ``"return"`` to base (interruptible) or ``"stay"``.
        reward_scale: Reward of a served incident is ``-reward_scale * response_time``.
        drop_penalty: Reward of a dropped incident is ``-drop_penalty``.
        oracle_features: Add each UAV's ETA to the observation.
        obstacle_image: Observe a ``Dict`` with an obstacle image beside the vector.
        image_scale: Pixels per cell side of the image (CnnPolicy wants >= 36 pixels a side).
        time_scale: Duration at which the observation's squashed time features reach 0.5;
            ``None``: the time to fly across the field, ``max(height, width) / mean(speeds)``.
    """

    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    incidents: IncidentConfig = dataclasses.field(default_factory=IncidentConfig)
    n_uavs: int = 3
    speeds: float | tuple[float, ...] = 1.0
    bases: str | tuple[CellSpec, ...] = "random"
    after_service: AfterService = "return"
    reward_scale: float = 1.0
    drop_penalty: float = 100.0
    oracle_features: bool = True
    obstacle_image: bool = False
    image_scale: int = 1
    time_scale: float | None = None

    OWNER: ClassVar[str] = "DispatchConfig"

    def __post_init__(self) -> None:
        object.__setattr__(self, "field", sub_config(self.field, FieldConfig, "field"))
        incidents = sub_config(self.incidents, IncidentConfig, "incidents")
        object.__setattr__(self, "incidents", incidents)
        fleet = self.fleet  # validates n_uavs, speeds, bases, after_service
        object.__setattr__(self, "speeds", fleet.speeds)
        object.__setattr__(self, "bases", fleet.bases)
        checks.check_real(self.reward_scale, "reward_scale", 0.0)
        checks.check_real(self.drop_penalty, "drop_penalty", 0.0)
        checks.check_bool(self.oracle_features, "oracle_features")
        checks.check_bool(self.obstacle_image, "obstacle_image")
        checks.check_int(self.image_scale, "image_scale", minimum=1)
        if self.time_scale is not None:
            checks.check_real(self.time_scale, "time_scale", 0.0, strict=True)
        sample = self.field.sample()
        if self.field.regenerate and isinstance(fleet.bases, tuple):
            raise ValueError(
                "bases: fixed bases need a fixed field (field.regenerate is true); "
                "use bases: random"
            )
        fleet.check_field(sample)
        incidents.check_field(sample.shape)

    @functools.cached_property
    def fleet(self) -> FleetConfig:
        """The fleet options as a :class:`~uav_dispatch.sim.config.FleetConfig`."""
        return FleetConfig(
            n_uavs=self.n_uavs,
            speeds=self.speeds,
            bases=self.bases,
            after_service=self.after_service,
        )

    @property
    def resolved_time_scale(self) -> float:
        """The observation's time unit (``time_scale`` or its default)."""
        if self.time_scale is not None:
            return float(self.time_scale)
        height, width = self.field.sample().shape
        return max(height, width) / float(self.fleet.speed_array().mean())

    def __getstate__(self) -> dict[str, Any]:
        # Drop the cached ``fleet``; it is rebuilt on first use.
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)


def load_scenario(path: str | os.PathLike[str]) -> tuple[str, dict[str, Any]]:
    """Read a scenario YAML file: ``(env_id, kwargs)`` for ``gymnasium.make``.

    The kwargs are checked by building a :class:`DispatchConfig` from them (merged over the
    env id's registered kwargs), so a bad file fails here with the key named.

    Raises:
        FileNotFoundError: No such file.
        ValueError: Not a mapping, unknown top-level or config keys, bad values, unknown id.
    """
    from uav_dispatch.envs.registry import ENV_IDS, registered_kwargs

    path = Path(path)
    env_id, kwargs = read_scenario_file(path, DEFAULT_ENV_ID)
    if env_id not in ENV_IDS:
        raise ValueError(f"{path}: env_id {env_id!r} is not one of {list(ENV_IDS)}")
    try:
        DispatchConfig.from_dict({**registered_kwargs(env_id), **kwargs})
    except (TypeError, ValueError) as error:
        raise type(error)(f"{path}: {error}") from None
    return env_id, kwargs


def read_scenario_file(path: Path, default_env_id: str) -> tuple[str, dict[str, Any]]:
    """The ``env_id`` and ``kwargs`` of a scenario YAML file, with ``field.path`` resolved
    against the file's folder; the caller checks the kwargs against its config class."""
    with path.open(encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: a scenario file must be a mapping with a 'kwargs' block")
    try:
        checks.check_keys(data, SCENARIO_KEYS, "scenario")
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    kwargs = data.get("kwargs") or {}
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"{path}: 'kwargs' must be a mapping of config keys")
    kwargs = dict(kwargs)
    field = kwargs.get("field")
    if isinstance(field, Mapping) and isinstance(field.get("path"), str):
        map_path = Path(field["path"])
        if not map_path.is_absolute():
            kwargs["field"] = {**field, "path": str(path.parent / map_path)}
    return data.get("env_id", default_env_id), kwargs
