"""The one table of registered environments and the loop that registers them.

Gymnasium's ``envs/__init__.py`` style: every id is a row of :data:`ENV_SPECS`;
:func:`register_envs` (run by ``import uav_dispatch``) registers each row not yet known, so
``gymnasium.make("uav_dispatch/Dispatch-v0")`` and
``gymnasium.make("uav_dispatch:uav_dispatch/Dispatch-v0")`` both work. A behaviour change gets
a new version here; the old row stays.
"""

from __future__ import annotations

import copy
from typing import Any

#: One row per registered id: ``gymnasium.register`` keyword arguments.
ENV_SPECS: tuple[dict[str, Any], ...] = (
    {
        # The paper's small field: 10x10, 20 uniform obstacles, fixed (seed 0), 3 UAVs.
        "id": "uav_dispatch/Dispatch-v0",
        "entry_point": "uav_dispatch.envs.dispatch_env:DispatchEnv",
        "max_episode_steps": 1000,
        "kwargs": {},
    },
    {
        # A new 20x20 uniform field every episode (the per-episode regeneration path).
        "id": "uav_dispatch/DispatchRandomField-v0",
        "entry_point": "uav_dispatch.envs.dispatch_env:DispatchEnv",
        "max_episode_steps": 1000,
        "kwargs": {
            "n_uavs": 4,
            "field": {
                "kind": "uniform",
                "params": {"height": 20, "width": 20, "n_obstacles": 60},
                "regenerate": True,
            },
            "incidents": {"rate": 0.3, "n_incidents": 100, "service_time": 1.0},
        },
    },
)

#: Every registered id, in table order.
ENV_IDS: tuple[str, ...] = tuple(spec["id"] for spec in ENV_SPECS)

#: PettingZoo environments (not Gymnasium ids): id -> module with ``parallel_env`` and ``env``.
PARALLEL_ENVS: dict[str, str] = {"uav_dispatch/Fleet-v0": "uav_dispatch.fleet_v0"}


def registered_kwargs(env_id: str) -> dict[str, Any]:
    """A copy of the keyword arguments an id is registered with."""
    for spec in ENV_SPECS:
        if spec["id"] == env_id:
            return copy.deepcopy(spec["kwargs"])
    raise ValueError(f"unknown env id {env_id!r}; registered ids: {list(ENV_IDS)}")


def register_envs() -> None:
    """Register every row of :data:`ENV_SPECS` with Gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    for spec in ENV_SPECS:
        if spec["id"] not in registry:
            register(**copy.deepcopy(spec))
