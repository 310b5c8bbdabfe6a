"""Flight policies for ``uav_dispatch.fleet_v0``: the oracle, naive baselines, and their interface.

A flight policy drives every agent of a fleet env at once: ``act(observations, infos)``
returns the actions dict after ``reset(env, seed)``. The oracle reads the env's state (its
UAVs' positions and targets) and the planner, as Minigrid's BabyAI bot reads its env.

Example:
    >>> from uav_dispatch import fleet_v0
    >>> env = fleet_v0.parallel_env(n_uavs=2, incidents={"rate": 0.5, "n_incidents": 3})
    >>> metrics = run_episode(env, OracleFlightPolicy(), seed=0)
    >>> metrics["served"], metrics["blocked_moves"]
    (3, 0)
"""

from __future__ import annotations

import abc
import importlib
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uav_dispatch.sim import flight


class FlightPolicy(abc.ABC):
    """The interface of every flight policy.

    Attributes:
        name: Short name used in tables and result files.
    """

    name: str = "flight_policy"

    def reset(self, env: Any, seed: int | None = None) -> None:  # noqa: B027 (optional hook)
        """Start an episode; ``env`` is the (possibly wrapped) env just reset with ``seed``."""

    @abc.abstractmethod
    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        """One action per live agent."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def _velocity(step: float, dx: int, dy: int) -> np.ndarray:
    """The ``Box(-1, 1, (2,))`` command that moves by lattice ``(dx, dy)`` in one step of
    ``step`` lattice units, or at full speed that way (the scaled components lie in
    ``[-1, 1]`` up to a rounding of the division; clamped in float64 before the float32
    cast, which is the same as clipping after it: the cast is monotone and keeps +-1)."""
    length = math.hypot(dx, dy)
    scale = 1.0 / max(length, step) if length else 0.0
    vx = min(max(dx * scale, -1.0), 1.0)
    vy = min(max(dy * scale, -1.0), 1.0)
    return np.array((vx, vy), dtype=np.float32)


def _heading(dx: float, dy: float) -> int:
    """The discrete heading nearest to the direction ``(dx, dy)`` (16: hover when zero)."""
    if dx == 0 and dy == 0:
        return 16
    return round(math.atan2(dy, dx) / (math.pi / 8)) % 16


class _StateReader(FlightPolicy):
    """Shared plumbing: the env's state and its action type."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env.unwrapped
        self.sim = self.env.sim
        self.discrete = self.env.config.action_type == "discrete"

    def _command(self, k: int, dx: int, dy: int) -> Any:
        """The action that moves UAV ``k`` by lattice ``(dx, dy)``, or at full speed that way."""
        if self.discrete:
            return _heading(float(dx), float(dy))
        return _velocity(float(self.sim.step_len[k]) * flight.LATTICE, dx, dy)

    def _hover(self) -> Any:
        return 16 if self.discrete else np.zeros(2, dtype=np.float32)


class OracleFlightPolicy(_StateReader):
    """Follows the planner's waypoints (cell centres of ``oracle.path``) at full speed.

    On a new target a UAV first flies to its entry cell, the centre in its 3 x 3 block that
    it sees and that minimises ``|pos - centre| + distance(centre, target)`` (a UAV can start
    off a centre: after arriving within the arrival radius, or when reassigned on its way
    home), then along ``oracle.path(entry, target)``. It stops on every waypoint (a step
    never cuts a corner), so with continuous actions it flies exactly the planner's distance
    from there and is never blocked: a segment between centres that see each other meets no
    obstacle, and the env's lattice lands it on each centre exactly.

    With discrete headings a UAV cannot stop on a waypoint (every move is a full step along
    one of 16 headings), so it plans in the lattice of moves it actually flies: each step it
    takes, among the headings whose move is not blocked, the one whose landing point is
    nearest the target by the planner's distance from a point (:func:`flight.entry`: the
    straight line to a centre it sees, then the planner), never landing twice on one point
    of the current leg (no oscillation). It is never blocked and serves every reachable
    incident of the shipped scenarios (tested on each).
    """

    name = "oracle_flight"

    def reset(self, env: Any, seed: int | None = None) -> None:
        super().reset(env, seed)
        k = self.env.config.n_uavs
        self._plans: list[list[list[int]] | None] = [None] * k
        self._targets = [-1] * k
        self._next = [0] * k
        # Discrete headings: the target's distance column, this leg's landing points, the
        # moves of the 16 headings.
        self._column: list[np.ndarray | None] = [None] * k
        self._visited: list[set[tuple[int, int]]] = [set() for _ in range(k)]
        self._moves: list[np.ndarray | None] = [None] * k
        self._exact = [True] * k  # whether the leg's column is the oracle's float64 one

    def plan(self, k: int) -> np.ndarray:
        """Lattice waypoints ``(N, 2)`` of UAV ``k`` from where it is to its target."""
        sim = self.sim
        target = int(sim.targets[k])
        # The simulator's own column and path: the target's tree with demand sites.
        column = sim.distance_column(target)
        _, start = flight.entry(sim.grid, sim.pos[k, 0], sim.pos[k, 1], column)
        if start < 0:
            return np.empty((0, 2), dtype=np.int64)
        cells = sim.path(int(start), target)
        return flight.cell_centers_lattice(np.array(cells), self.env.field.width)

    def heading_moves(self, k: int) -> np.ndarray:
        """The lattice move ``(16, 2)`` of each heading for UAV ``k``, rounded exactly as the
        env's flight kernel rounds it (:func:`flight._move_one`)."""
        scale = float(self.sim.step_len[k]) * flight.LATTICE
        moves = np.empty((16, 2), dtype=np.int64)
        for h in range(16):
            ax, ay = float(flight.HEADINGS[h, 0]), float(flight.HEADINGS[h, 1])
            factor = scale / max(math.hypot(ax, ay), 1.0)
            moves[h] = (math.floor(ax * factor + 0.5), math.floor(ay * factor + 0.5))
        return moves

    #: Relative gap below which two headings' values read from a float32 site tree are a
    #: near tie that the exact float64 column decides (far above float32 rounding, 6e-8).
    TREE_TIE_RTOL = 1e-6

    def discrete_heading(self, k: int) -> int:
        """UAV ``k``'s heading: the unblocked move that lands nearest its target by the
        planner's distance from a point, avoiding points already visited on this leg.

        The distances are the oracle's exact float64 column of the target. A target with a
        site tree (demand sites, fixed bases) first reads the tree's column (a look-up; the
        exact column is a full search, a quarter of a second on a city map): float32 rounding
        is monotone and changes a value by far less than :attr:`TREE_TIE_RTOL`, so a choice
        that beats every other candidate by more is the exact column's choice too; otherwise
        the leg switches to the exact column, and the choice is always the exact one.
        """
        sim = self.sim
        target = int(sim.targets[k])
        if self._targets[k] != target or self._column[k] is None:
            self._targets[k] = target
            tree = sim.routes.tree(target) if sim.routes is not None else None
            self._exact[k] = tree is None
            self._column[k] = (
                self.env.oracle.distances_to(target)
                if tree is None
                else sim.distance_column(target)
            )
            self._visited[k] = set()
            self._moves[k] = self.heading_moves(k)
        column, moves, visited = self._column[k], self._moves[k], self._visited[k]
        if column is None or moves is None:  # set together above
            raise RuntimeError("OracleFlightPolicy: no plan for this leg")
        x0, y0 = int(sim.pos[k, 0]), int(sim.pos[k, 1])
        visited.add((x0, y0))
        landings = []  # (heading, unvisited, x, y) of each unblocked move
        for h in range(16):
            x1, y1 = x0 + int(moves[h, 0]), y0 + int(moves[h, 1])
            if not flight.segment_blocked(sim.grid, x0, y0, x1, y1):
                landings.append((h, (x1, y1) not in visited, x1, y1))
        while True:
            values = [flight.entry(sim.grid, x1, y1, column)[0] for _, _, x1, y1 in landings]
            chosen, clear = _heading_choice(landings, values, self.TREE_TIE_RTOL)
            if clear or self._exact[k]:
                return chosen
            column = self._column[k] = self.env.oracle.distances_to(target)
            self._exact[k] = True

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        sim, env = self.sim, self.env
        if self.discrete:
            return {
                agent: self._hover() if sim.serving[k] else self.discrete_heading(k)
                for agent, k in ((agent, env.agent_index(agent)) for agent in env.agents)
            }
        # Continuous: the fleet's state read once as Python numbers (a step of a 20-UAV
        # fleet on a city map is a few hundred microseconds; per-element numpy calls were
        # half of it). Waypoints are lists of (x, y) lattice pairs.
        serving, targets = sim.serving.tolist(), sim.targets.tolist()
        positions, step_lens = sim.pos.tolist(), sim.step_len.tolist()
        actions: dict[str, Any] = {}
        for agent in env.agents:
            k = env.agent_index(agent)
            if serving[k]:
                actions[agent] = np.zeros(2, dtype=np.float32)
                continue
            if self._plans[k] is None or self._targets[k] != targets[k]:
                self._plans[k] = self.plan(k).tolist()
                self._targets[k] = targets[k]
                self._next[k] = 0
            waypoints, (x, y) = self._plans[k], positions[k]
            i, n = self._next[k], len(waypoints)
            while i < n and waypoints[i][0] == x and waypoints[i][1] == y:
                i += 1
            self._next[k] = i
            if i == n:
                actions[agent] = np.zeros(2, dtype=np.float32)
            else:
                step = step_lens[k] * flight.LATTICE
                actions[agent] = _velocity(step, waypoints[i][0] - x, waypoints[i][1] - y)
        return actions


def _heading_choice(
    landings: list[tuple[int, bool, int, int]], values: list[float], rtol: float
) -> tuple[int, bool]:
    """The heading of :meth:`OracleFlightPolicy.discrete_heading` from each unblocked move's
    ``(heading, unvisited, x, y)`` and value: the first smallest value among the unvisited
    landings, else among all, else hover (16); and whether that minimum beats every other
    value of its set by more than ``rtol`` (relative, at least absolute below 1)."""
    for among_unvisited in (True, False):
        pool = [(value, h) for (h, fresh, _, _), value in zip(landings, values, strict=True)
                if fresh or not among_unvisited]  # fmt: skip
        best, best_h = math.inf, 16
        for value, h in pool:
            if value < best:
                best, best_h = value, h
        if best < math.inf:
            limit = best + rtol * max(1.0, best)
            clear = all(value > limit for value, h in pool if h != best_h)
            return best_h, clear
    return 16, True  # nothing reaches the target: hover, whatever the column


class StraightLineFlightPolicy(_StateReader):
    """Flies straight at its target at full speed, ignoring obstacles (and gets blocked)."""

    name = "straight_line"

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        sim = self.sim
        actions = {}
        for agent in self.env.agents:
            k = self.env.agent_index(agent)
            dx, dy = (sim.goal[k] - sim.pos[k]).tolist()
            actions[agent] = self._hover() if sim.serving[k] else self._command(k, dx, dy)
        return actions


class RandomFlightPolicy(FlightPolicy):
    """Uniform random actions from its own generator (seeded by ``reset``)."""

    name = "random"

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        agents = self.env.agents
        space = self.env.action_space(agents[0]) if agents else None
        if space is not None and space.shape == (2,):
            values = self.rng.uniform(-1.0, 1.0, (len(agents), 2)).astype(np.float32)
            return dict(zip(agents, values, strict=True))
        return {agent: int(self.rng.integers(17)) for agent in agents}


#: Policy name -> factory taking no argument.
FLIGHT_POLICIES: dict[str, Callable[[], FlightPolicy]] = {
    "oracle_flight": OracleFlightPolicy,
    "straight_line": StraightLineFlightPolicy,
    "random": RandomFlightPolicy,
}


def make_flight_policy(spec: str | FlightPolicy) -> FlightPolicy:
    """A new flight policy by name (:data:`FLIGHT_POLICIES`), ``"sb3:<model.zip>"`` (a model
    trained with parameter sharing), or the policy object itself.

    Raises:
        TypeError: ``spec`` is neither a string nor a :class:`FlightPolicy`.
        ValueError: An unknown name (the message lists the known ones and the scheme).
    """
    if isinstance(spec, FlightPolicy):
        return spec
    if not isinstance(spec, str):
        raise TypeError(
            f"flight policy must be a name or a FlightPolicy, got {type(spec).__name__}"
        )
    name = spec.strip()
    scheme, sep, argument = name.partition(":")
    if sep and scheme == "sb3" and argument:
        # Imported on use: the sb3 loaders need stable-baselines3 and torch (the rl extra).
        learned = importlib.import_module("uav_dispatch.policies.learned")
        return learned.SB3FlightPolicy(argument)
    if sep and scheme == "rllib" and argument:
        # Imported on use: RLlib checkpoints need ray and torch (the ray extra).
        return importlib.import_module("uav_dispatch.policies.rllib_policy").RLlibFlightPolicy(
            argument
        )
    if name not in FLIGHT_POLICIES:
        known = ", ".join(FLIGHT_POLICIES)
        raise ValueError(
            f"unknown flight policy {spec!r}; known: {known}, sb3:PATH (a trained model "
            "file), rllib:PATH (an RLlib run's model folder)"
        )
    return FLIGHT_POLICIES[name]()


def run_episode(env: Any, policy: FlightPolicy, seed: int | None = None) -> dict[str, Any]:
    """Play one episode of a parallel fleet env with ``policy``; returns its metrics."""
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed)
    while env.agents:
        actions = policy.act(observations, infos)
        observations, _, _, _, infos = env.step(actions)
    return next(iter(infos.values()))["metrics"]
