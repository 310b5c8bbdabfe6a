"""Scenario files: the YAML scenarios shipped in ``uav_dispatch/scenarios``, by name or path.

A scenario names an env id and its keyword arguments::

    env_id: uav_dispatch/Dispatch-v0    # or uav_dispatch/Fleet-v0
    description: one line              # optional
    kwargs:                            # the env's config keys
      n_uavs: 5
      field: {kind: uniform, params: {height: 60, width: 60, n_obstacles: 100}, seed: 0}

Shipped scenarios are named by their path below ``uav_dispatch/scenarios`` without the
suffix: ``"hotspots"``, ``"fleet/tiny"``. Anything that is an existing file is read as a path.
This module only finds and reads the files; the env configs check the keyword arguments.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uav_dispatch.sim import checks
from uav_dispatch.sim.yaml_io import load_yaml
from uav_dispatch.world.files import check_input_file

#: The folder of the shipped scenarios.
SCENARIOS_DIR = Path(__file__).resolve().parents[1] / "scenarios"
#: Top-level keys of a scenario file.
SCENARIO_KEYS = ("env_id", "description", "kwargs")


def scenario_names() -> tuple[str, ...]:
    """Names of the shipped scenarios (``"tiny"``, ``"fleet/tiny"``, ...), sorted."""
    return tuple(
        sorted(
            path.relative_to(SCENARIOS_DIR).with_suffix("").as_posix()
            for path in SCENARIOS_DIR.rglob("*.yaml")
        )
    )


def resolve_scenario(spec: str | os.PathLike[str]) -> Path:
    """The file of a scenario: an existing path, or the shipped scenario of that name.

    Raises:
        TypeError: ``spec`` is neither a string nor a path.
        FileNotFoundError: Neither a file nor a shipped scenario (the names are listed).
    """
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"scenario must be a name or a path, got {type(spec).__name__}")
    path = Path(spec)
    if path.is_file():
        return path
    if path.exists() and not path.is_dir():
        return check_input_file(path, "scenario")  # a FIFO or device: refused by name
    if path.is_dir():
        raise FileNotFoundError(f"scenario {str(spec)!r} is a directory, not a YAML file")
    name = str(spec).removesuffix(".yaml")
    shipped = SCENARIOS_DIR / f"{name}.yaml"
    if not os.path.isabs(name) and ".." not in Path(name).parts and shipped.is_file():
        return shipped
    raise FileNotFoundError(
        f"scenario {str(spec)!r} not found: neither a file nor a shipped scenario "
        f"({', '.join(scenario_names())})"
    )


def read_scenario(spec: str | os.PathLike[str], default_env_id: str) -> tuple[str, dict[str, Any]]:
    """The ``env_id`` and ``kwargs`` of a scenario, with a relative ``field.path`` resolved
    against the file's folder; the caller checks the kwargs against its config class.

    Raises:
        FileNotFoundError: No such file or shipped scenario.
        ValueError: Not valid YAML, not a mapping, unknown top-level keys.
    """
    path = resolve_scenario(spec)
    data = load_yaml(path)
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
    env_id = data.get("env_id", default_env_id)
    if not isinstance(env_id, str):
        raise ValueError(f"{path}: env_id must be a string, got {env_id!r}")
    return env_id, kwargs
