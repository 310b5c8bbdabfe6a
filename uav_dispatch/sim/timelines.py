"""The fleet: where each UAV is, when it becomes free, and what it does meanwhile.

Continuous time, cell units. A UAV's future is a FIFO of *legs* (fly to an incident, serve it,
fly back towards base); the simulator reads two numbers per UAV at each decision, computed by
:meth:`UavTimelines.ready_state`:

- a busy UAV (its queued work ends after ``t``) becomes free at its last queued incident's
  cell when that service ends;
- an idle UAV becomes free at its current cell, now (``ready_time == t``);
- a UAV flying back to base (``after_service="return"``) can be interrupted: it becomes free
  at the next waypoint cell of its return path, when it reaches it. Paths run from cell centre
  to cell centre, so this is exact within the cost model (``docs/DESIGN.md``, "The cost
  model"): the UAV never turns between waypoints.

Positions are interpolated along the planner's paths (:meth:`UavTimelines.position_at`), for the
renderer and the fleet environment; the hot path (:meth:`ready_state`, :meth:`assign`) only
does arithmetic on arrays and expands a path only for a UAV on its way back to base.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from uav_dispatch.sim import kernels
from uav_dispatch.sim.routes import Routes

UAVState = Literal["idle", "flying", "serving", "returning"]


class Leg(NamedTuple):
    """One piece of a UAV's timeline: from ``start`` to ``end`` it flies or serves.

    A flight follows ``routes.route(source, target)``, cut after waypoint ``stop`` when the
    flight was interrupted (``stop=None``: the whole route). A service stays at ``source``.
    """

    start: float
    end: float
    kind: Literal["flying", "serving", "returning"]
    source: int
    target: int
    stop: int | None = None


class TimelinesState(NamedTuple):
    """A snapshot of a :class:`UavTimelines` (:meth:`UavTimelines.get_state`): copies of its
    mutable arrays and leg lists, the read-only ones (routes, bases, speeds) shared. Opaque:
    only :meth:`UavTimelines.set_state` reads it. Immutable; a named tuple because it is
    built at every planning branch (0.3 us against 4 us for a frozen dataclass)."""

    routes: Routes
    bases: np.ndarray
    speeds: np.ndarray
    returns: bool
    free_cell: np.ndarray
    free_time: np.ndarray
    legs: tuple[tuple[Leg, ...], ...]
    time: float
    plan_cells: np.ndarray
    plan_times: np.ndarray
    plan_len: np.ndarray
    pending: np.ndarray
    stop: np.ndarray


class UavTimelines:
    """State of K UAVs during one episode.

    Args:
        routes: The field's distances and paths.
        bases: Base cell of each UAV (int64 ``(K,)``); every UAV starts there, idle, at time 0.
        speeds: Speed of each UAV in cells per unit time (float64 ``(K,)``).
        after_service: ``"return"`` (fly back to base, interruptible) or ``"stay"``.

    Attributes:
        free_cell: Cell where each UAV's queued work ends (its last incident, or its base).
        free_time: Time at which each UAV's queued work ends.
        legs: Each UAV's queued (and recent) flights and services, in time order; the return
            home after the last one is not a leg until it is interrupted (see
            :meth:`timeline`).
        time: The latest decision time.
    """

    def __init__(
        self,
        routes: Routes,
        bases: np.ndarray,
        speeds: np.ndarray,
        after_service: Literal["return", "stay"] = "return",
    ) -> None:
        self.routes = routes
        self.bases = np.array(bases, dtype=np.int64)
        self.bases.setflags(write=False)
        self.speeds = np.array(speeds, dtype=np.float64)
        self.speeds.setflags(write=False)
        self.n_uavs = k = int(self.bases.size)
        self.returns = after_service == "return"
        self.free_cell = self.bases.copy()
        self.free_time = np.zeros(k)
        self.legs: list[list[Leg]] = [[] for _ in range(k)]
        self.time = 0.0
        # Pending return home of each UAV (after its queued work): waypoints and their times.
        self._plan_cells = np.zeros((k, 8), dtype=np.int64)
        self._plan_times = np.zeros((k, 8))
        self._plan_len = np.zeros(k, dtype=np.int64)
        # A return follows the queued work; its plan is made when first needed (lazily: a
        # UAV that gets more work before its service ends never flies it).
        self._pending = np.zeros(k, dtype=np.bool_)
        self._stop = np.full(k, -1, dtype=np.int64)

    # ------------------------------------------------------------------ snapshots
    def get_state(self) -> TimelinesState:
        """A snapshot from which :meth:`set_state` restores this fleet exactly (a few
        microseconds: K-sized array copies and K short leg lists)."""
        return TimelinesState(
            self.routes,
            self.bases,
            self.speeds,
            self.returns,
            self.free_cell.copy(),
            self.free_time.copy(),
            tuple(map(tuple, self.legs)),
            self.time,
            self._plan_cells.copy(),
            self._plan_times.copy(),
            self._plan_len.copy(),
            self._pending.copy(),
            self._stop.copy(),
        )

    def set_state(self, state: TimelinesState) -> None:
        """Restore a :meth:`get_state` snapshot (of this fleet or of one on the same routes);
        the snapshot stays valid for further restores (its arrays are copied in)."""
        self.routes = state.routes
        self.bases = state.bases
        self.speeds = state.speeds
        self.n_uavs = int(state.bases.size)
        self.returns = state.returns
        self.free_cell = state.free_cell.copy()
        self.free_time = state.free_time.copy()
        self.legs = list(map(list, state.legs))
        self.time = state.time
        self._plan_cells = state.plan_cells.copy()
        self._plan_times = state.plan_times.copy()
        self._plan_len = state.plan_len.copy()
        self._pending = state.pending.copy()
        self._stop = state.stop.copy()

    @classmethod
    def from_state(cls, state: TimelinesState) -> UavTimelines:
        """A new fleet restored from a snapshot."""
        timelines = cls.__new__(cls)
        timelines.set_state(state)
        return timelines

    # ------------------------------------------------------------------ decisions
    def ready_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Where (``int64 (K,)``) and when (``float64 (K,)``) each UAV next becomes free.

        ``t`` is the decision time; it must not decrease between calls.
        """
        self.time = t
        cells, ready, missing = self._ready_kernel(t)
        if missing:
            for k in np.flatnonzero(self._stop == -2).tolist():
                self._plan_return(k)
            cells, ready, _ = self._ready_kernel(t)
        return cells, ready

    def _ready_kernel(self, t: float) -> tuple[np.ndarray, np.ndarray, int]:
        return kernels.ready_state(
            t,
            self.free_cell,
            self.free_time,
            self.bases,
            self._plan_cells,
            self._plan_times,
            self._plan_len,
            self._pending,
            self._stop,
        )

    def assign(
        self,
        k: int,
        target: int,
        ready_cell: int,
        ready_time: float,
        distance: float,
        service: float,
    ) -> float:
        """Queue an incident at ``target`` for UAV ``k``; returns its arrival time there.

        ``ready_cell`` and ``ready_time`` are UAV ``k``'s entries of the latest
        :meth:`ready_state`, ``distance`` the planner distance from ``ready_cell`` to
        ``target`` (finite).
        """
        stop = int(self._stop[k])
        if stop > 0:
            # Interrupted on the way home: it flies its return path up to waypoint ``stop``.
            leg = Leg(float(self._plan_times[k, 0]), float(self._plan_times[k, stop]),
                      "returning", int(self.free_cell[k]), int(self.bases[k]), stop)  # fmt: skip
            self.legs[k].append(leg)
        arrival = ready_time + distance / self.speeds[k]
        if target != ready_cell:
            self.legs[k].append(Leg(ready_time, arrival, "flying", ready_cell, target))
        end = arrival + service
        self.legs[k].append(Leg(arrival, end, "serving", target, target))
        self.free_cell[k] = target
        self.free_time[k] = end
        self._plan_len[k] = 0
        self._stop[k] = -1
        self._pending[k] = self.returns and target != self.bases[k]
        self._prune(k)
        return arrival

    def _plan_return(self, k: int) -> None:
        """Plan UAV ``k``'s pending return home: waypoints and times from its free time."""
        cell, start = int(self.free_cell[k]), float(self.free_time[k])
        route = self.routes.route(cell, int(self.bases[k]))
        if route is None:  # cannot happen: a UAV never leaves its base's component
            self._pending[k] = False
            return
        cells, cumulative = route
        n = cells.size
        if n > self._plan_cells.shape[1]:
            width = max(n, 2 * self._plan_cells.shape[1])
            self._plan_cells = _widen(self._plan_cells, width)
            self._plan_times = _widen(self._plan_times, width)
        self._plan_cells[k, :n] = cells
        self._plan_times[k, :n] = start + cumulative / self.speeds[k]
        self._plan_len[k] = n

    def _prune(self, k: int) -> None:
        legs = self.legs[k]
        cut = 0
        while cut < len(legs) - 1 and legs[cut].end < self.time:
            cut += 1
        if cut:
            del legs[:cut]

    # ------------------------------------------------------------------ trajectories
    def timeline(self, k: int) -> list[Leg]:
        """UAV ``k``'s legs plus, while a return home is pending, that return as a last leg."""
        legs = self.legs[k]
        if self._pending[k] and self._plan_len[k] == 0:
            self._plan_return(k)
        n = int(self._plan_len[k])
        if n == 0:
            return legs
        home = Leg(float(self._plan_times[k, 0]), float(self._plan_times[k, n - 1]),
                   "returning", int(self.free_cell[k]), int(self.bases[k]))  # fmt: skip
        return [*legs, home]

    def _leg_at(self, k: int, t: float) -> Leg | None:
        """The leg UAV ``k`` is on at time ``t`` (``None``: idle)."""
        self._check_time(t)
        for leg in reversed(self.timeline(k)):
            if leg.start <= t < leg.end:
                return leg
            if leg.end <= t:
                return None
        return None

    def _check_time(self, t: float) -> None:
        if not t >= self.time - 1e-9 * max(1.0, abs(self.time)):
            raise ValueError(f"t={t} is before the fleet's current time {self.time}")

    def _route_of(self, leg: Leg) -> tuple[np.ndarray, np.ndarray]:
        route = self.routes.route(leg.source, leg.target)
        if route is None:  # pragma: no cover - legs are only made for reachable targets
            raise RuntimeError(f"no route from {leg.source} to {leg.target}")
        cells, cumulative = route
        if leg.stop is not None:
            return cells[: leg.stop + 1], cumulative[: leg.stop + 1]
        return cells, cumulative

    def state_at(self, k: int, t: float) -> UAVState:
        """``"idle"``, ``"flying"`` (to an incident), ``"serving"`` or ``"returning"``."""
        leg = self._leg_at(k, t)
        return "idle" if leg is None else leg.kind

    def cell_at(self, k: int, t: float) -> int:
        """The cell UAV ``k`` rests at when idle, or the cell its current leg started from."""
        leg = self._leg_at(k, t)
        if leg is not None:
            return leg.source
        # Idle: no flight is queued after ``t``, so it waits where its work (or return) ended.
        return int(self.bases[k] if self._pending[k] else self.free_cell[k])

    def position_at(self, k: int, t: float) -> tuple[float, float]:
        """Continuous ``(x, y)`` of UAV ``k`` at time ``t`` (``t >= time``), in cell units."""
        leg = self._leg_at(k, t)
        centers = self.routes.centers
        if leg is None:
            x, y = centers[self.cell_at(k, t)]
            return float(x), float(y)
        if leg.kind == "serving":
            x, y = centers[leg.source]
            return float(x), float(y)
        cells, cumulative = self._route_of(leg)
        travelled = (t - leg.start) * self.speeds[k]
        x = np.interp(travelled, cumulative, centers[cells, 0])
        y = np.interp(travelled, cumulative, centers[cells, 1])
        return float(x), float(y)

    def positions_at(self, t: float) -> np.ndarray:
        """``(K, 2)`` float64 positions ``(x, y)`` of all UAVs at time ``t``."""
        return np.array([self.position_at(k, t) for k in range(self.n_uavs)], dtype=np.float64)

    def flight_path(self, k: int, t: float) -> list[int]:
        """Cells UAV ``k`` will still fly through after ``t``: the waypoint it last passed (or
        its current cell), then every remaining waypoint of its queued flights in order."""
        path: list[int] = []
        for leg in self.timeline(k):
            if leg.end <= t or leg.kind == "serving":
                continue
            cells, cumulative = self._route_of(leg)
            if leg.start <= t:
                passed = int(np.searchsorted(cumulative, (t - leg.start) * self.speeds[k], "right"))
                cells = cells[max(passed - 1, 0) :]
            for cell in cells.tolist():
                if not path or cell != path[-1]:
                    path.append(cell)
        return path or [self.cell_at(k, t)]

    def flight_path_xy(self, k: int, t: float) -> np.ndarray:
        """``(N, 2)`` points ``(x, y)``: UAV ``k``'s position at ``t``, then the centres of the
        waypoints it has still to reach (what a renderer draws as its remaining path)."""
        cells = self.flight_path(k, t)
        points = np.empty((len(cells), 2))
        points[0] = self.position_at(k, t)
        points[1:] = self.routes.centers[cells[1:]]
        return points


def _widen(array: np.ndarray, width: int) -> np.ndarray:
    out = np.zeros((array.shape[0], width), dtype=array.dtype)
    out[:, : array.shape[1]] = array
    return out
