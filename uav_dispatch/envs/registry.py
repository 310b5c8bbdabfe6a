"""The one table of registered environments and the loop that registers them.

Gymnasium's ``envs/__init__.py`` style: every id is a row of :data:`ENV_SPECS`;
:func:`register_envs` (run by ``import uav_dispatch``) registers each row not yet known, so
``gymnasium.make("uav_dispatch/Dispatch-v0")`` and
``gymnasium.make("uav_dispatch:uav_dispatch/Dispatch-v0")`` both work. A behaviour change gets
a new version here; the old row stays.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import gymnasium
from gymnasium.envs.registration import register, registry
from gymnasium.envs.registration import spec as gym_spec

from uav_dispatch.sim.scenario_files import read_scenario

#: ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``: the
#: batched env (one numba call steps all N episodes).
VECTOR_ENTRY_POINT = "uav_dispatch.envs.dispatch_vector_env:DispatchVectorEnv"

#: The base ids: ``gymnasium.register`` keyword arguments.
BASE_SPECS: tuple[dict[str, Any], ...] = (
    {
        # The paper's small field: 10x10, 20 uniform obstacles, fixed (seed 0), 3 UAVs.
        "id": "uav_dispatch/Dispatch-v0",
        "entry_point": "uav_dispatch.envs.dispatch_env:DispatchEnv",
        "vector_entry_point": VECTOR_ENTRY_POINT,
        "max_episode_steps": 1000,
        "kwargs": {},
    },
    {
        # A new 20x20 uniform field every episode (the per-episode regeneration path).
        "id": "uav_dispatch/DispatchRandomField-v0",
        "entry_point": "uav_dispatch.envs.dispatch_env:DispatchEnv",
        "vector_entry_point": VECTOR_ENTRY_POINT,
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

#: Shipped dispatch scenarios (``uav_dispatch/scenarios/<name>.yaml``) registered as ids of
#: their own: scenario name -> id. ``gymnasium.make(id)`` then builds exactly that scenario.
SCENARIO_IDS: dict[str, str] = {
    "tiny": "uav_dispatch/Dispatch-Tiny-v0",
    "paper_10x10": "uav_dispatch/Dispatch-Paper10x10-v0",
    "paper_60x60": "uav_dispatch/Dispatch-Paper60x60-v0",
    "city": "uav_dispatch/Dispatch-City-v0",
    "rooms": "uav_dispatch/Dispatch-Rooms-v0",
    "hotspots": "uav_dispatch/Dispatch-Hotspots-v0",
    # v1: incidents at 2,000 demand sites, one exact tree each, cached on disk.
    "berlin": "uav_dispatch/Dispatch-Berlin-v1",
    "paris": "uav_dispatch/Dispatch-Paris-v1",
    "den520d": "uav_dispatch/Dispatch-Den520d-v1",
}
#: The first version of the city ids: the same scenario with incidents anywhere (no
#: ``incidents.sites``) and no cache folder, each decision an exact search.
ANYWHERE_IDS: dict[str, str] = {
    "berlin": "uav_dispatch/Dispatch-Berlin-v0",
    "paris": "uav_dispatch/Dispatch-Paris-v0",
    "den520d": "uav_dispatch/Dispatch-Den520d-v0",
}
#: City ids with demand sites: each builds (or loads from the cache) 2,000 site trees, so
#: the tests make them with a few sites only.
SITE_IDS: tuple[str, ...] = tuple(SCENARIO_IDS[name] for name in ANYWHERE_IDS)
#: Ids on the 256x256 benchmark maps (seconds to prepare their oracle: slow-tier tests).
CITY_IDS: tuple[str, ...] = (*ANYWHERE_IDS.values(), *SITE_IDS)


def without_sites(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Scenario kwargs with incidents anywhere: ``incidents.sites`` and the cache folder
    that only the site trees needed removed (the v0 city ids)."""
    out = copy.deepcopy(dict(kwargs))
    incidents = dict(out.get("incidents") or {})
    incidents.pop("sites", None)
    out["incidents"] = incidents
    field = dict(out.get("field") or {})
    field.pop("oracle_cache", None)
    out["field"] = field
    return out


def _scenario_spec(name: str, env_id: str, anywhere: bool = False) -> dict[str, Any]:
    base_id, kwargs = read_scenario(name, "uav_dispatch/Dispatch-v0")
    if anywhere:
        kwargs = without_sites(kwargs)
    base = next(spec for spec in BASE_SPECS if spec["id"] == base_id)
    n_incidents = (kwargs.get("incidents") or {}).get("n_incidents", 0)
    # One step per incident: the time limit must never cut a scenario's stream short.
    steps = max(int(base["max_episode_steps"]), int(n_incidents))
    spec = {**base, "id": env_id, "max_episode_steps": steps, "kwargs": kwargs}
    if anywhere:
        # No all-pairs table and no site trees: make_vec keeps its default (sync) there.
        del spec["vector_entry_point"]
    return spec


#: One row per registered id: the base ids, the scenario ids, then the v0 city ids.
ENV_SPECS: tuple[dict[str, Any], ...] = (
    BASE_SPECS
    + tuple(_scenario_spec(name, env_id) for name, env_id in SCENARIO_IDS.items())
    + tuple(_scenario_spec(name, env_id, anywhere=True) for name, env_id in ANYWHERE_IDS.items())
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


def episode_steps(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> int | None:
    """The time limit an episode of ``env_id`` with ``env_kwargs`` needs: the registered
    ``max_episode_steps``, raised to the incident count (one step per incident), so the limit
    never cuts a stream short. ``None`` for an id without a limit."""
    spec = gym_spec(env_id)
    if spec.max_episode_steps is None:
        return None
    merged = {**(spec.kwargs or {}), **dict(env_kwargs or {})}
    return max(int(spec.max_episode_steps), incident_count(merged))


def incident_count(env_kwargs: Mapping[str, Any]) -> int:
    """``incidents.n_incidents`` of dispatch kwargs; 0 when unset (the config's default, 50,
    is below every registered limit: the registry tests check it; importing the config here
    would compile numba kernels on ``import uav_dispatch``)."""
    config = env_kwargs.get("config")
    incidents = getattr(config, "incidents", None) or env_kwargs.get("incidents")
    if isinstance(incidents, Mapping):
        return int(incidents.get("n_incidents", 0))
    return int(getattr(incidents, "n_incidents", 0))


def make_env(env_id: str, max_episode_steps: int | None = None, **kwargs: Any) -> Any:
    """``gymnasium.make`` with a time limit that follows the scenario (:func:`episode_steps`).

    Raises:
        ValueError: An explicit ``max_episode_steps`` below the incident count (the episode
            would end before its last incident, without ``info["metrics"]``).
    """
    needed = episode_steps(env_id, kwargs)
    if max_episode_steps is not None and (
        isinstance(max_episode_steps, bool)
        or not isinstance(max_episode_steps, int)
        or max_episode_steps < 1
    ):
        raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
    if max_episode_steps is not None and needed is not None:
        n = incident_count({**(gym_spec(env_id).kwargs or {}), **kwargs})
        if max_episode_steps < n:
            raise ValueError(
                f"max_episode_steps={max_episode_steps} is below incidents.n_incidents={n} "
                "(one step per incident): the episode would be cut short"
            )
        needed = max_episode_steps
    return gymnasium.make(env_id, max_episode_steps=needed, **kwargs)


def register_envs() -> None:
    """Register every row of :data:`ENV_SPECS` with Gymnasium (idempotent)."""
    for spec in ENV_SPECS:
        if spec["id"] not in registry:
            register(**copy.deepcopy(spec))
