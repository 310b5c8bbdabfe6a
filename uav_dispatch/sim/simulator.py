"""The event-driven dispatch simulator: one decision per incident, in arrival order.

Episode life cycle::

    sim = DispatchSimulator(field_config, uav_config, incident_config)
    sim.reset(rng)                 # field (fixed or drawn), bases, the whole incident stream
    while not sim.done:
        k = int(np.argmin(sim.etas))   # the oracle's choice (the paper's rule)
        outcome = sim.decide(k)        # queue incident on UAV k, advance to the next arrival
    sim.metrics()

At each decision (time ``sim.time``, the arrival time of incident ``sim.index`` at cell
``sim.incident``) the simulator exposes, per UAV ``k``, the cell ``uav_cells[k]`` where it next
becomes free and the time ``ready_times[k]`` when (see :mod:`uav_dispatch.sim.timelines`), and its
arrival time at the incident ``etas[k] = ready_times[k] + distance(uav_cells[k], incident) /
speeds[k]`` (``inf``: it cannot reach it). ``decide(k)`` queues the incident on UAV ``k``: its
response time is ``etas[k] - time``. When ``etas[k]`` is infinite the incident is dropped and
UAV ``k`` is left as it was.

Snapshots: :meth:`DispatchSimulator.get_state` returns a :class:`SimState` from which
:meth:`~DispatchSimulator.set_state` restores the episode exactly, on this simulator or on
another one of the same UAVs and field; a planner branches with them (get, ``decide`` down one
branch, set, ``decide`` down the next) at about ten microseconds a snapshot, without building
observations.

Randomness: :meth:`reset` takes one generator (an environment's ``np_random``) and draws three
child seeds from it, for the field, the bases and the incident stream, so that the episode
depends on that generator's state only, never on the decisions, and e.g. changing the number of
UAVs keeps the incidents of a seed.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from uav_dispatch.planner import Oracle
from uav_dispatch.sim import checks
from uav_dispatch.sim.config import FieldConfig, IncidentConfig, UavConfig
from uav_dispatch.sim.incidents import IncidentSampler, IncidentStream
from uav_dispatch.sim.routes import Routes, routes_for_config, use_demand_sites
from uav_dispatch.sim.timelines import TimelinesState, UavTimelines
from uav_dispatch.world import Field


class Outcome(NamedTuple):
    """Result of one decision.

    Attributes:
        uav: The UAV the incident was given to.
        served: Whether that UAV can reach it (``False``: dropped).
        response_time: UAV arrival minus incident arrival (``inf`` when dropped).
        distance: Planner distance the UAV flies to the incident (``inf`` when dropped).
    """

    uav: int
    served: bool
    response_time: float
    distance: float


class SimState(NamedTuple):
    """A snapshot of a :class:`DispatchSimulator` mid-episode
    (:meth:`DispatchSimulator.get_state`). Opaque: copies of every array the simulator
    changes, the immutable parts of the episode (field, routes, incident stream) shared.
    Restoring it never changes it, so one snapshot can be restored any number of times.
    Immutable (a named tuple: cheap to build)."""

    uav_config: UavConfig
    field: Field
    routes: Routes
    sampler: IncidentSampler
    stream: IncidentStream
    timelines: TimelinesState
    decided: int
    time: float
    incident: int
    uav_cells: np.ndarray
    ready_times: np.ndarray
    etas: np.ndarray
    dist: np.ndarray
    assigned_to: np.ndarray
    response_times: np.ndarray
    distances: np.ndarray


def episode_seeds(rng: np.random.Generator) -> list[int]:
    """The seeds of an episode's three generators (field, bases, incidents): exactly three
    integers drawn from ``rng`` whatever the configuration."""
    seeds: list[int] = rng.integers(0, 2**63 - 1, size=3, dtype=np.int64).tolist()
    return seeds


def spawn_episode_generators(rng: np.random.Generator) -> tuple[np.random.Generator, ...]:
    """Three independent generators (field, bases, incidents) seeded by
    :func:`episode_seeds`."""
    return tuple(np.random.default_rng(seed) for seed in episode_seeds(rng))


class DispatchSimulator:
    """UAVs, field and incident stream of a dispatch episode (no Gymnasium involved).

    Args:
        field: Where the field comes from (fixed: built and planned once, here).
        uavs: The UAVs.
        incidents: The incident stream.

    Attributes:
        field: The current episode's field.
        routes: Its distances and paths (``routes.oracle`` is the :class:`Oracle`).
        timelines: The UAV timelines (:class:`~uav_dispatch.sim.timelines.UavTimelines`), after
            :meth:`reset`.
        stream: The episode's incidents, after :meth:`reset`.
        index: Number of incidents decided so far (the one to decide now).

    The pending decision is in the attributes ``time``, ``incident``, ``uav_cells``,
    ``ready_times`` and ``etas`` (see the module docstring).
    """

    def __init__(self, field: FieldConfig, uavs: UavConfig, incidents: IncidentConfig) -> None:
        self.field_config = field
        self.uav_config = uavs
        self.incident_config = incidents
        self.speeds = uavs.speed_array()
        self.field: Field | None = None
        self.routes: Routes | None = None
        self._sampler: IncidentSampler | None = None
        if not field.regenerate:
            self._use_field(field.build())
        self.timelines: UavTimelines | None = None
        self.stream: IncidentStream | None = None
        self.index = 0
        self.time = 0.0
        self.incident = -1

    def _use_field(self, field: Field) -> None:
        if field is self.field:
            return
        self.uav_config.check_field(field)
        self.field = field
        self.routes = routes_for_config(self.field_config, field)
        self._sampler = IncidentSampler(field, self.incident_config)
        if self._sampler.sites is not None:
            # Demand sites: every ETA and path is a look-up of a site's or base's tree.
            cache = self.field_config.cache_folder
            self.routes = use_demand_sites(self.routes, self._sampler.sites, self.uav_config, cache)
        elif not self.field_config.regenerate:
            self.routes.prepare()  # once per fixed field (the routes are cached per field)
            self._warm_base_trees(field)

    def _warm_base_trees(self, field: Field) -> None:
        """Without an all-pairs table, compute the single-target tree of every fixed base once:
        a UAV at its base then needs no search (its tree holds its distance to any target)
        and its way home is read off the tree (the oracle keeps them per field)."""
        bases = self.uav_config.bases
        oracle = self.routes.oracle if self.routes is not None else None
        if oracle is None or oracle.engine == "floyd_warshall" or not isinstance(bases, tuple):
            return
        for i, spec in enumerate(bases):
            oracle.free_distances_to(checks.resolve_cell(spec, field.shape, f"bases[{i}]"))

    # ------------------------------------------------------------------ episode
    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: draw the field (if regenerated), the bases and all incidents."""
        field_rng, base_rng, incident_rng = spawn_episode_generators(rng)
        if self.field_config.regenerate:
            self._use_field(self.field_config.build(field_rng))
        # A fixed field is used in __init__, a regenerated one just above: all three are set.
        assert self.field is not None and self.routes is not None and self._sampler is not None
        bases = self.uav_config.draw_bases(self.field, base_rng)
        self.timelines = UavTimelines(
            self.routes, bases, self.speeds, self.uav_config.after_service
        )
        self.stream = stream = self._sampler.draw(incident_rng)
        n = len(stream)
        self.index = 0
        self.assigned_to = np.full(n, -1, dtype=np.int64)
        self.response_times = np.full(n, np.inf)
        self.distances = np.full(n, np.inf)
        self._prepare(float(stream.times[0]), int(stream.cells[0]))

    @property
    def done(self) -> bool:
        """Whether every incident of the episode has been decided."""
        return self.stream is not None and self.index >= len(self.stream)

    def _prepare(self, t: float, target: int) -> None:
        """Compute the pending decision at time ``t`` for an incident at ``target`` (-1: none)."""
        # Only reset() and decide() prepare decisions, after reset() has set both.
        assert self.timelines is not None and self.routes is not None
        self.time = t
        self.incident = target
        self.uav_cells, self.ready_times = self.timelines.ready_state(t)
        if target < 0:
            self._dist = np.full(self.timelines.n_uavs, np.inf)
            self.etas = self._dist.copy()
        else:
            self._dist = self.routes.distances(self.uav_cells, target)
            self.etas = self.ready_times + self._dist / self.speeds

    def decide(self, k: int) -> Outcome:
        """Give the pending incident to UAV ``k`` (a valid index) and advance to the next one."""
        # reset() sets both together; testing both tells the type checker.
        if self.stream is None or self.timelines is None:
            raise RuntimeError("call reset() before decide()")
        if self.done:
            raise RuntimeError("the episode is over: every incident has been decided; reset()")
        i = self.index
        distance = float(self._dist[k])
        served = distance != np.inf
        response = np.inf
        if served:
            arrival = self.timelines.assign(
                k,
                self.incident,
                int(self.uav_cells[k]),
                float(self.ready_times[k]),
                distance,
                float(self.stream.service[i]),
            )
            response = arrival - self.time
            self.response_times[i] = response
            self.distances[i] = distance
            self.assigned_to[i] = k
        self.index = i + 1
        if self.index < len(self.stream):
            self._prepare(float(self.stream.times[i + 1]), int(self.stream.cells[i + 1]))
        else:
            self._prepare(self.time, -1)
        return Outcome(k, served, response, distance)

    # ------------------------------------------------------------------ snapshots
    def get_state(self) -> SimState:
        """A snapshot of the episode so far, for :meth:`set_state`.

        Raises:
            RuntimeError: Before the first :meth:`reset`.
        """
        if self.timelines is None or self.stream is None:
            raise RuntimeError("call reset() before get_state()")
        assert self.field is not None and self.routes is not None and self._sampler is not None
        return SimState(
            self.uav_config,
            self.field,
            self.routes,
            self._sampler,
            self.stream,
            self.timelines.get_state(),
            self.index,
            self.time,
            self.incident,
            self.uav_cells.copy(),
            self.ready_times.copy(),
            self.etas.copy(),
            self._dist.copy(),
            self.assigned_to.copy(),
            self.response_times.copy(),
            self.distances.copy(),
        )

    def set_state(self, state: SimState) -> None:
        """Restore a :meth:`get_state` snapshot: the episode continues exactly as it did from
        there (same ready states, ETAs, outcomes and metrics for the same decisions).

        The snapshot may come from another simulator of equal UAV options on the same field
        (equal grids; on a regenerated field the snapshot's own field is taken over).

        Raises:
            TypeError: ``state`` is not a :class:`SimState`.
            ValueError: Its UAV options or its fixed field differ from this simulator's.
        """
        if not isinstance(state, SimState):
            raise TypeError(
                f"state must be a SimState from get_state(), got {type(state).__name__}"
            )
        if state.uav_config is not self.uav_config and state.uav_config != self.uav_config:
            raise ValueError(
                "state is from a simulator with other UAV options (n_uavs, speeds, bases, "
                f"after_service): {state.uav_config} against this one's {self.uav_config}"
            )
        if state.field is not self.field:
            if not self.field_config.regenerate and state.field != self.field:
                raise ValueError(
                    f"state is from another field ({state.field!r}) than this simulator's fixed "
                    f"field ({self.field!r})"
                )
            if self.field_config.regenerate:
                self.field, self.routes, self._sampler = state.field, state.routes, state.sampler
        if self.timelines is None:
            self.timelines = UavTimelines.from_state(state.timelines)
        else:
            self.timelines.set_state(state.timelines)
        # An equal fixed field keeps this simulator's own routes (the cache shares them).
        assert self.routes is not None
        self.timelines.routes = self.routes
        self.stream = state.stream
        self.index = state.decided
        self.time = state.time
        self.incident = state.incident
        self.uav_cells = state.uav_cells.copy()
        self.ready_times = state.ready_times.copy()
        self.etas = state.etas.copy()
        self._dist = state.dist.copy()
        self.assigned_to = state.assigned_to.copy()
        self.response_times = state.response_times.copy()
        self.distances = state.distances.copy()

    # ------------------------------------------------------------------ read-outs
    def idle(self) -> np.ndarray:
        """Bool ``(K,)``: UAVs free at the decision time (``ready_times <= time``)."""
        return self.ready_times <= self.time

    def pending_incidents(self, t: float | None = None) -> list[int]:
        """Cells of the decided, served incidents whose UAV has not arrived by ``t``."""
        if self.stream is None:
            raise RuntimeError("call reset() before pending_incidents()")
        t = self.time if t is None else t
        decided = slice(0, self.index)
        arrival = self.stream.times[decided] + self.response_times[decided]
        waiting = np.isfinite(arrival) & (arrival > t)
        return self.stream.cells[decided][waiting].tolist()

    def metrics(self) -> dict[str, Any]:
        """Episode metrics so far (served incidents' response times, counts, distances)."""
        if self.timelines is None:
            raise RuntimeError("call reset() before metrics()")
        i = self.index
        return episode_metrics(
            self.response_times[:i], self.distances[:i], self.assigned_to[:i], self.timelines.n_uavs
        )

    # ------------------------------------------------------------------ pickling
    @property
    def oracle(self) -> Oracle | None:
        """The current field's oracle (``None`` before the first field)."""
        return None if self.routes is None else self.routes.oracle

    def __getstate__(self) -> dict[str, Any]:
        # The oracle's tables are rebuilt (or found in the cache) on unpickling.
        state = self.__dict__.copy()
        state["routes"] = None
        if self.timelines is not None:
            state["timelines"] = {**self.timelines.__dict__, "routes": None}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        timeline_state = state.pop("timelines")
        self.__dict__.update(state)
        if self.field is not None:
            self.routes = routes_for_config(self.field_config, self.field)
            if self._sampler is not None and self._sampler.sites is not None:
                cache = self.field_config.cache_folder
                sites, uavs = self._sampler.sites, self.uav_config
                self.routes = use_demand_sites(self.routes, sites, uavs, cache)
        self.timelines = None
        if timeline_state is not None:
            # Timelines exist only after reset(), which set the field: routes were rebuilt above.
            assert self.routes is not None
            timelines = UavTimelines.__new__(UavTimelines)
            timelines.__dict__.update(timeline_state)
            timelines.routes = self.routes
            self.timelines = timelines


def episode_metrics(
    response_times: np.ndarray, distances: np.ndarray, assigned_to: np.ndarray, n_uavs: int
) -> dict[str, Any]:
    """The metrics of the decided incidents of an episode (the vector env shares this).

    Args:
        response_times: Response time of each decided incident (``inf``: dropped).
        distances: Distance flown to each (``inf``: dropped).
        assigned_to: UAV of each (-1: dropped).
        n_uavs: K.
    """
    finite = np.isfinite(response_times)
    served = response_times[finite]
    flown = distances[finite]
    nan = float("nan")
    ordered = np.sort(served)
    return {
        "response_times": served.tolist(),
        "mean_response_time": float(served.mean()) if served.size else nan,
        "p50_response_time": sorted_quantile(ordered, 0.5) if served.size else nan,
        "p90_response_time": sorted_quantile(ordered, 0.9) if served.size else nan,
        "max_response_time": float(ordered[-1]) if served.size else nan,
        "served": int(served.size),
        "dropped": int(response_times.size - served.size),
        "n_incidents": int(response_times.size),
        "mean_flight_distance": float(flown.mean()) if flown.size else nan,
        "total_flight_distance": float(flown.sum()),
        "assigned_per_uav": np.bincount(assigned_to[finite], minlength=n_uavs).tolist(),
    }


def sorted_quantile(ordered: np.ndarray, q: float) -> float:
    """``np.percentile(values, 100 * q)`` (``"linear"``) of finite values given sorted, with
    numpy's own arithmetic (so the same float): ``np.median`` for ``q = 0.5``, whose mean of
    the two middle values is ``(a + b) / 2``. Twenty times cheaper than the numpy calls,
    which dominated an episode's end in the vector env; ``tests/sim`` checks it against them.
    """
    n = ordered.size
    if q == 0.5:
        middle = n // 2
        if n % 2:
            return float(ordered[middle])
        return float((ordered[middle - 1] + ordered[middle]) / 2.0)
    virtual = (n - 1) * q
    if virtual >= n - 1:
        return float(ordered[-1])
    below = math.floor(virtual)
    gamma = virtual - below
    a, b = float(ordered[below]), float(ordered[below + 1])
    diff = b - a
    # numpy's _lerp: from the nearer end, so that the interpolation is monotone.
    return b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma
