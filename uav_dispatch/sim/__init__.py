"""Simulation layer: fleet and incident simulation in continuous time (no Gymnasium).

- :mod:`~uav_dispatch.sim.config`: frozen configs of the field, the fleet and the incidents.
- :mod:`~uav_dispatch.sim.incidents`: the incident stream (Poisson arrivals, hotspots).
- :mod:`~uav_dispatch.sim.routes`: the oracle's distances and paths, cached per field.
- :mod:`~uav_dispatch.sim.fleet`: UAV timelines, ready states, interpolated positions.
- :mod:`~uav_dispatch.sim.simulator`: the event-driven dispatch episode.
"""

from uav_dispatch.sim.config import FieldConfig, FleetConfig, Hotspot, IncidentConfig
from uav_dispatch.sim.fleet import Fleet, Leg
from uav_dispatch.sim.incidents import IncidentSampler, IncidentStream, incident_weights
from uav_dispatch.sim.routes import Routes, routes_for
from uav_dispatch.sim.simulator import DispatchSimulator, Outcome, spawn_episode_generators

__all__ = [
    "DispatchSimulator",
    "FieldConfig",
    "Fleet",
    "FleetConfig",
    "Hotspot",
    "IncidentConfig",
    "IncidentSampler",
    "IncidentStream",
    "Leg",
    "Outcome",
    "Routes",
    "incident_weights",
    "routes_for",
    "spawn_episode_generators",
]
