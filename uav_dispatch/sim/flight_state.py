"""The flight simulator: lattice positions, targets, queues and incidents of one episode."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from uav_dispatch.planner import Oracle
from uav_dispatch.sim import flight
from uav_dispatch.sim.config import FlightConfig
from uav_dispatch.sim.incidents import IncidentSampler
from uav_dispatch.sim.routes import Routes, routes_for_config, use_demand_sites
from uav_dispatch.sim.simulator import spawn_episode_generators
from uav_dispatch.world import Field

#: Distance columns (and next-hop columns) kept per field, by target cell.
COLUMN_CACHE_SIZE = 256
#: Incident states.
WAITING, QUEUED, REACHED, DONE, DROPPED = 0, 1, 2, 3, -1
#: Tolerance of the event times (arrivals of incidents, ends of service).
EVENT_EPS = 1e-9


class FlightState:
    """The UAVs, their targets and queues, and the incidents of one episode (no PettingZoo).

    Args:
        config: The scenario and the flight options.
        keep_next_hops: Keep each UAV's next-hop column towards its target (for observing
            the oracle's next waypoint).

    Attributes:
        pos: Lattice positions ``(K, 2)`` int64 (:data:`~uav_dispatch.sim.flight.LATTICE`
            per cell).
        targets: Each UAV's target cell: its current incident, else its home.
        seeking, serving: Flying to an incident; serving one.
        phi: Potential distance to the target at the latest :meth:`observe`.
        motion: The latest step, per UAV: length moved, blocked, arrived, conflict, move x, y.
        request: The lattice point each UAV asked to move to in the latest step.
        totals: Running sums per UAV: flown, flown on the leg, blocked moves, conflict steps.
    """

    def __init__(self, config: FlightConfig, keep_next_hops: bool = True) -> None:
        self.config = config
        self.keep_next_hops = keep_next_hops
        self.uavs = config.uavs
        self.speeds = self.uavs.speed_array()
        self.step_len = self.speeds * config.dt
        self.speed_feature = self.speeds / self.speeds.max()
        self.field: Field | None = None
        self.oracle: Oracle | None = None
        self.routes: Routes | None = None
        k = self.uavs.n_uavs
        self.pos = np.zeros((k, 2), dtype=np.int64)
        self.goal = np.zeros((k, 2), dtype=np.int64)
        self.targets = np.zeros(k, dtype=np.int64)
        self.home = np.zeros(k, dtype=np.int64)
        self.seeking = np.zeros(k, dtype=np.bool_)
        self.serving = np.zeros(k, dtype=np.bool_)
        self.serve_until = np.zeros(k)
        self.waypoint = np.full(k, -1, dtype=np.int64)
        self.replan = np.ones(k, dtype=np.bool_)
        self.motion = np.zeros((k, 6))
        self.request = np.zeros((k, 2), dtype=np.int64)
        self.totals = np.zeros((k, 4))
        self.phi = np.zeros(k)
        self.leg_plan = np.zeros(k)
        self._leg_new = np.zeros(k, dtype=np.bool_)
        self.steps = 0
        if not config.field.regenerate:
            self._use_field(config.field.build())

    @property
    def _world(self) -> tuple[Field, Oracle]:
        """The field and its oracle (set together when a field is taken into use)."""
        if self.field is None or self.oracle is None:
            raise RuntimeError("the flight state has no field yet: call reset() first")
        return self.field, self.oracle

    def _use_field(self, field: Field) -> None:
        if field is self.field:
            return
        self.uavs.check_field(field)
        self.field = field
        self._sampler = IncidentSampler(field, self.config.incidents)
        self._attach_routes(field)
        self.grid = field.obstacles.astype(np.uint8)
        k, n = self.uavs.n_uavs, field.n_cells
        self.dist = np.full((k, n), np.inf)
        self.hops = np.full((k, n if self.keep_next_hops else 0), -1, dtype=np.int64)
        self._columns: dict[int, np.ndarray] = {}
        self._hop_columns: dict[int, np.ndarray] = {}

    def _attach_routes(self, field: Field) -> None:
        """The field's routes and oracle; with demand sites, the trees of the sites and of
        fixed bases (every target of a flight is then one of them: its distance column and
        next hops are rows of a tree, no search)."""
        self.routes = routes_for_config(self.config.field, field)
        self.oracle = self.routes.oracle
        sites = self._sampler.sites
        if sites is None:
            return
        self.routes = use_demand_sites(
            self.routes, sites, self.uavs, self.config.field.cache_folder
        )

    # ------------------------------------------------------------------ episode
    def reset(self, rng: np.random.Generator) -> int:
        """Draw the field (if regenerated), bases and incidents; returns a dispatcher seed."""
        field_rng, base_rng, incident_rng = spawn_episode_generators(rng)
        dispatcher_seed = int(rng.integers(0, 2**63 - 1))
        if self.config.field.regenerate:
            self._use_field(self.config.field.build(field_rng))
        field, _ = self._world
        self.bases = self.uavs.draw_bases(field, base_rng)
        self.stream = self._sampler.draw(incident_rng)
        n = len(self.stream)
        self.inc_uav = np.full(n, -1, dtype=np.int64)
        self.inc_state = np.full(n, WAITING, dtype=np.int64)
        self.inc_reached = np.full(n, np.nan)
        self.inc_legs = np.full((n, 3), np.nan)  # flown, planner distance, residual
        self.next_incident = 0
        self.n_finished = 0
        k = self.uavs.n_uavs
        self.queues: list[list[int]] = [[] for _ in range(k)]
        self.costs: list[list[float]] = [[] for _ in range(k)]
        self.pos[:] = flight.cell_centers_lattice(self.bases, field.width)
        self.home[:] = self.bases
        for array in (self.seeking, self.serving, self.motion, self.totals, self.leg_plan):
            array[...] = 0
        self.conflict_pairs = 0
        self.steps = 0
        for i in range(k):
            self._set_target(i, int(self.bases[i]))
        return dispatcher_seed

    @property
    def time(self) -> float:
        """Simulation time (``steps * dt``)."""
        return self.steps * self.config.dt

    @property
    def positions(self) -> np.ndarray:
        """``(K, 2)`` float64 positions ``(x, y)`` in cell units."""
        return self.pos / flight.LATTICE

    @property
    def n_incidents(self) -> int:
        """Incidents in the episode."""
        return len(self.stream)

    @property
    def n_served(self) -> int:
        """Incidents reached so far."""
        return int(np.count_nonzero(self.inc_state >= REACHED))

    @property
    def finished(self) -> bool:
        """Whether every incident is served (service over) or dropped."""
        return self.n_finished == len(self.stream)

    # ------------------------------------------------------------------ dynamics
    def move(self, actions: np.ndarray) -> np.ndarray:
        """One step of flight for velocity commands ``(K, 2)``; returns :attr:`motion`."""
        cfg = self.config
        self.conflict_pairs += flight.advance(
            self.grid, self.pos, actions, self.step_len, ~self.serving, self.goal,
            self.seeking, cfg.arrival_radius, cfg.min_separation, self.motion, self.request,
            self.totals,
        )  # fmt: skip
        self.steps += 1
        return self.motion

    def handle_events(self, dispatch: Callable[[dict[str, Any]], int]) -> None:
        """Arrivals, ends of service, then the incidents that arrived by now, in that order."""
        t = self.time
        if self.motion[:, flight.ARRIVED].any():
            for k in np.flatnonzero(self.motion[:, flight.ARRIVED]).tolist():
                self._arrive(k, t)
        if self.serving.any():
            for k in np.flatnonzero(self.serving & (self.serve_until <= t + EVENT_EPS)).tolist():
                self._end_service(k)
        times = self.stream.times
        while self.next_incident < len(times) and times[self.next_incident] <= t + EVENT_EPS:
            self._dispatch(self.next_incident, dispatch)
            self.next_incident += 1

    def observe(self, n_features: int, patch_size: int, n_neighbors: int) -> np.ndarray:
        """A new ``(K, n_features)`` float32 observation array (an egocentric obstacle patch of
        ``patch_size`` cells a side, the ``n_neighbors`` nearest UAVs); updates :attr:`phi`."""
        obs = np.empty((self.uavs.n_uavs, n_features), dtype=np.float32)
        flight.observe(
            self.grid, self.pos, self.motion, self.speed_feature, self.targets, self.seeking,
            self.serving, self.dist, self.hops, self.waypoint, self.replan, patch_size,
            n_neighbors, self.config.arrival_radius, obs, self.phi,
        )  # fmt: skip
        if self._leg_new.any():
            self.leg_plan[self._leg_new] = self.phi[self._leg_new]
            self._leg_new[:] = False
        return obs

    # ------------------------------------------------------------------ targets
    def _set_target(self, k: int, cell: int) -> None:
        self.targets[k] = cell
        field, oracle = self._world
        # cell_centers_lattice of one cell, in Python numbers (numpy's per-call cost was a
        # third of a new target's on the city maps).
        row, col = divmod(int(cell), field.width)
        half = flight.LATTICE // 2
        self.goal[k] = (col * flight.LATTICE + half, row * flight.LATTICE + half)
        self.dist[k] = self._column(cell)
        if self.keep_next_hops:
            hops = self._hop_columns.get(cell)
            if hops is None:
                tree = self.routes.tree(cell) if self.routes is not None else None
                hop = oracle.next_hops(cell) if tree is None else tree.next_hops(cell)
                hops = _remember(self._hop_columns, cell, hop)
            self.hops[k] = hops
        self.replan[k] = True

    def distance_column(self, cell: int) -> np.ndarray:
        """Read-only float64 ``(n_cells,)`` distances to ``cell`` (the site's or base's tree
        with demand sites, else the oracle's), cached per target."""
        return self._column(cell)

    def path(self, source: int, target: int) -> np.ndarray | None:
        """A shortest path of cells from ``source`` to ``target`` (``None``: unreachable):
        the walk of the target's tree when it has one, else the oracle's path."""
        tree = self.routes.tree(target) if self.routes is not None else None
        if tree is not None:
            return tree.path(source, target)
        cells = self._world[1].path(source, target)
        return None if cells is None else np.array(cells, dtype=np.int64)

    def _column(self, cell: int) -> np.ndarray:
        column = self._columns.get(cell)
        if column is None:
            tree = self.routes.tree(cell) if self.routes is not None else None
            values = self._world[1].distances_to(cell) if tree is None else tree.distances_to(cell)
            column = _remember(self._columns, cell, values)
        return column

    def _start_leg(self, k: int, cell: int) -> None:
        self._set_target(k, cell)
        self.seeking[k] = True
        self.totals[k, flight.FLOWN_ON_LEG] = 0.0
        self._leg_new[k] = True

    def _arrive(self, k: int, t: float) -> None:
        i = self.queues[k][0]
        self.inc_state[i] = REACHED
        self.inc_reached[i] = t
        residual = math.hypot(*(self.pos[k] - self.goal[k])) / flight.LATTICE
        self.inc_legs[i] = (self.totals[k, flight.FLOWN_ON_LEG], self.leg_plan[k], residual)
        self.seeking[k] = False
        self.serving[k] = True
        self.serve_until[k] = t + self.stream.service[i]

    def _end_service(self, k: int) -> None:
        i = self.queues[k].pop(0)
        self.costs[k].pop(0)
        self.inc_state[i] = DONE
        self.n_finished += 1
        self.serving[k] = False
        if self.queues[k]:
            self._start_leg(k, int(self.stream.cells[self.queues[k][0]]))
            return
        if self.config.after_service == "stay":
            self.home[k] = self.stream.cells[i]
        self._set_target(k, int(self.home[k]))

    # ------------------------------------------------------------------ dispatch
    def dispatch_info(self, cell: int) -> dict[str, Any]:
        """What a dispatcher sees for an incident at ``cell`` now (the dispatch env's keys).

        An idle UAV (no incident queued, also on its way home) is ready now where it is and
        ``uav_cells`` is its entry cell towards the incident; a busy one is ready when its
        queue is done (estimated at full speed), at its last queued incident.
        """
        t, speeds = self.time, self.speeds
        column = self._column(cell)
        dist, cells = flight.entries(self.grid, self.pos, column)
        ready = np.full(self.uavs.n_uavs, t)
        etas = t + dist / speeds
        idle = np.ones(self.uavs.n_uavs, dtype=np.bool_)
        for k, queue in enumerate(self.queues):
            if not queue:
                continue
            idle[k] = False
            if self.serving[k]:
                r = float(self.serve_until[k])
            else:
                head, _ = flight.entry(self.grid, self.pos[k, 0], self.pos[k, 1], self.dist[k])
                r = t + head / speeds[k] + float(self.stream.service[queue[0]])
            ready[k] = r + sum(self.costs[k][1:])
            cells[k] = self.stream.cells[queue[-1]]
            etas[k] = ready[k] + column[cells[k]] / speeds[k]
        mask = np.isfinite(etas)
        if not mask.any():
            mask[:] = True
        return {
            "etas": etas, "action_mask": mask, "incident": cell, "uav_cells": cells,
            "ready_times": ready, "speeds": speeds.copy(), "time": t, "idle": idle,
        }  # fmt: skip

    def _dispatch(self, i: int, dispatch: Callable[[dict[str, Any]], int]) -> None:
        cell = int(self.stream.cells[i])
        info = self.dispatch_info(cell)
        k = dispatch(info)
        if not math.isfinite(info["etas"][k]):
            self.inc_state[i] = DROPPED
            self.n_finished += 1
            return
        self.inc_uav[i] = k
        self.inc_state[i] = QUEUED
        queue = self.queues[k]
        if queue:
            leg = self._column(cell)[info["uav_cells"][k]] / self.speeds[k]
            self.costs[k].append(float(leg + self.stream.service[i]))
        else:
            self.costs[k].append(0.0)
        queue.append(i)
        if len(queue) == 1:
            self._start_leg(k, cell)

    # ------------------------------------------------------------------ read-outs
    def metrics(self) -> dict[str, Any]:
        """Episode metrics so far (see the env's docstring)."""
        return episode_metrics(
            self.stream.times, self.inc_state, self.inc_reached, self.inc_legs, self.totals,
            self.conflict_pairs, self.steps, self.time,
        )  # fmt: skip

    def open_incidents(self) -> list[int]:
        """Cells of the incidents assigned and not yet served."""
        return self.stream.cells[(self.inc_state == QUEUED) | (self.inc_state == REACHED)].tolist()

    def planned_paths(self) -> list[np.ndarray]:
        """Each UAV's remaining oracle route as ``(N, 2)`` points: its position, then the
        planner's path from its entry cell to its target (for rendering)."""
        field, _ = self._world
        centers = flight.cell_centers_lattice(np.arange(field.n_cells), field.width)
        paths = []
        for k in range(self.uavs.n_uavs):
            _, start = flight.entry(self.grid, self.pos[k, 0], self.pos[k, 1], self.dist[k])
            cells = self.path(int(start), int(self.targets[k])) if start >= 0 else None
            points = [self.pos[k]] + ([] if cells is None else [centers[c] for c in cells])
            paths.append(np.array(points) / flight.LATTICE)
        return paths

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        # The oracle's tables are found again in the per-field cache (or rebuilt) on unpickling.
        state = self.__dict__.copy()
        state.update(oracle=None, routes=None, _columns={}, _hop_columns={})
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self.field is not None:
            self._attach_routes(self.field)


def episode_metrics(
    times: np.ndarray, inc_state: np.ndarray, inc_reached: np.ndarray, inc_legs: np.ndarray,
    totals: np.ndarray, conflict_pairs: int, steps: int, time: float,
) -> dict[str, Any]:  # fmt: skip
    """The fleet env's episode metrics from the incidents' states (arrival ``times``, state,
    time reached, legs) and the UAVs' running ``totals`` (shared with the batched
    simulation, :mod:`uav_dispatch.sim.flight_batch`)."""
    reached = inc_state >= REACHED
    response = inc_reached[reached] - times[reached]
    legs = inc_legs[reached]

    def stat(fn: Callable[[np.ndarray], Any], values: np.ndarray) -> float:
        return float(fn(values)) if values.size else float("nan")

    dropped = int(np.count_nonzero(inc_state == DROPPED))
    return {
        "response_times": response.tolist(),
        "mean_response_time": stat(np.mean, response),
        "p50_response_time": stat(np.median, response),
        "p90_response_time": stat(lambda v: np.percentile(v, 90), response),
        "max_response_time": stat(np.max, response),
        "served": int(reached.sum()),
        "dropped": dropped,
        "unfinished": int(len(times) - reached.sum() - dropped),
        "n_incidents": len(times),
        "leg_flown": legs[:, 0].tolist(),
        "leg_planner": legs[:, 1].tolist(),
        "leg_residual": legs[:, 2].tolist(),
        "path_ratio": _path_ratio(legs),
        "flown_length": float(totals[:, flight.FLOWN].sum()),
        "blocked_moves": int(totals[:, flight.BLOCKED_MOVES].sum()),
        "blocked_per_uav": totals[:, flight.BLOCKED_MOVES].astype(int).tolist(),
        "conflicts": int(conflict_pairs),
        "conflict_steps_per_uav": totals[:, flight.CONFLICT_STEPS].astype(int).tolist(),
        "steps": steps,
        "time": time,
    }


def _remember(cache: dict[int, np.ndarray], key: int, value: np.ndarray) -> np.ndarray:
    """Store ``value`` read-only under ``key``, dropping the oldest entry past the cache size."""
    value.setflags(write=False)
    cache[key] = value
    if len(cache) > COLUMN_CACHE_SIZE:
        del cache[next(iter(cache))]
    return value


def _path_ratio(legs: np.ndarray) -> float:
    """Flown length over planner distance of the served legs; ``nan`` when the planner
    distance is zero (no legs, or every incident at its UAV's own cell)."""
    planner = float(legs[:, 1].sum()) if legs.size else 0.0
    return float(legs[:, 0].sum()) / planner if planner > 0 else float("nan")
