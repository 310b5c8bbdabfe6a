"""Simulation layer: the dispatch and flight simulators in continuous time (no Gymnasium).

- :mod:`~uav_dispatch.sim.config`: frozen configs of the field, the UAVs and the incidents,
  and the scenario / flight configs both envs extend.
- :mod:`~uav_dispatch.sim.scenario_files`: the shipped YAML scenarios, by name or path.
- :mod:`~uav_dispatch.sim.incidents`: the incident stream (Poisson arrivals, hotspots).
- :mod:`~uav_dispatch.sim.routes`: the oracle's distances and paths, cached per field.
- :mod:`~uav_dispatch.sim.timelines`: UAV timelines, ready states, interpolated positions.
- :mod:`~uav_dispatch.sim.simulator`: the event-driven dispatch episode.
- :mod:`~uav_dispatch.sim.flight` and :mod:`~uav_dispatch.sim.flight_state`: the flight
  kernels and the state of UAVs flying step by step (the fleet env).

The names below load their modules on first use (the simulators compile numba kernels).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uav_dispatch.lazy import lazy_getattr

_EXPORTS: dict[str, str] = {
    "DispatchSimulator": "uav_dispatch.sim.simulator",
    "FieldConfig": "uav_dispatch.sim.config",
    "FlightConfig": "uav_dispatch.sim.config",
    "FlightState": "uav_dispatch.sim.flight_state",
    "Hotspot": "uav_dispatch.sim.config",
    "IncidentConfig": "uav_dispatch.sim.config",
    "IncidentSampler": "uav_dispatch.sim.incidents",
    "IncidentStream": "uav_dispatch.sim.incidents",
    "Leg": "uav_dispatch.sim.timelines",
    "ScenarioConfig": "uav_dispatch.sim.config",
    "UavConfig": "uav_dispatch.sim.config",
    "UavTimelines": "uav_dispatch.sim.timelines",
    "Outcome": "uav_dispatch.sim.simulator",
    "SimState": "uav_dispatch.sim.simulator",
    "TimelinesState": "uav_dispatch.sim.timelines",
    "Routes": "uav_dispatch.sim.routes",
    "incident_weights": "uav_dispatch.sim.incidents",
    "routes_for": "uav_dispatch.sim.routes",
    "spawn_episode_generators": "uav_dispatch.sim.simulator",
}

if TYPE_CHECKING:
    from uav_dispatch.sim.config import (
        FieldConfig,
        FlightConfig,
        Hotspot,
        IncidentConfig,
        ScenarioConfig,
        UavConfig,
    )
    from uav_dispatch.sim.flight_state import FlightState
    from uav_dispatch.sim.incidents import IncidentSampler, IncidentStream, incident_weights
    from uav_dispatch.sim.routes import Routes, routes_for
    from uav_dispatch.sim.simulator import (
        DispatchSimulator,
        Outcome,
        SimState,
        spawn_episode_generators,
    )
    from uav_dispatch.sim.timelines import Leg, TimelinesState, UavTimelines

__all__ = [
    "DispatchSimulator",
    "FieldConfig",
    "FlightConfig",
    "FlightState",
    "Hotspot",
    "IncidentConfig",
    "IncidentSampler",
    "IncidentStream",
    "Leg",
    "Outcome",
    "Routes",
    "ScenarioConfig",
    "SimState",
    "TimelinesState",
    "UavConfig",
    "UavTimelines",
    "incident_weights",
    "routes_for",
    "spawn_episode_generators",
]


__getattr__ = lazy_getattr("uav_dispatch.sim", _EXPORTS)
