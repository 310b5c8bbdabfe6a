"""``uav_dispatch.fleet_v0``: every UAV is an agent flying to its incident (PettingZoo Parallel)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Protocol

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from uav_dispatch.envs.base import UavEnvBase
from uav_dispatch.envs.fleet_config import FleetEnvConfig
from uav_dispatch.planner.rule import soonest
from uav_dispatch.sim import flight
from uav_dispatch.sim.flight_state import FlightState

#: Relative ETA tolerance of the default dispatcher before it knows the oracle (float32 tables).
DEFAULT_TIE_RTOL = 1e-5


class Dispatcher(Protocol):
    """A dispatcher object: ``act(obs, info)`` gives the UAV (checked by the env)."""

    def act(self, obs: Any, info: Mapping[str, Any]) -> object:
        """The UAV to send to ``info["incident"]``."""
        ...


class OracleRule:
    """The default dispatcher, the paper's rule (:func:`uav_dispatch.planner.rule.soonest`):
    the UAV with the smallest ETA, ties to the lowest index."""

    name = "oracle"

    def __init__(self) -> None:
        self.tie_rtol = DEFAULT_TIE_RTOL

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Take the oracle's tie tolerance."""
        self.tie_rtol = float(env.unwrapped.oracle.tie_rtol)

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        """The UAV to send (0 when none can reach the incident: it is dropped anyway)."""
        chosen = soonest(info["etas"], self.tie_rtol)
        return 0 if chosen is None else chosen


class FleetEnv(UavEnvBase, ParallelEnv):
    """Multi-UAV flight over an obstacle field: each UAV is an agent flying to its incidents.

    ## Description
    K UAVs fly in continuous 2-D space over an H x W obstacle field, in cell units (the centre
    of cell ``(row, col)`` is ``(col + 0.5, row + 0.5)``; positions are kept on a lattice of
    2^20 points per cell so that every test is exact). Incidents arrive as in
    ``uav_dispatch/Dispatch-v0`` (Poisson arrivals at free cells, hotspots, service times) and
    a dispatcher assigns each, when it arrives, to a UAV (default: the paper's oracle rule on
    the UAVs' current positions and readiness; a busy UAV queues it). A UAV flies to its
    incident, has arrived within ``arrival_radius`` of its centre, serves it for its service
    time (holding still; its actions are ignored), then flies to its next incident or back to
    its base (``after_service="return"``) or holds where it is (``"stay"``). A move whose
    segment meets a closed obstacle square, touching an edge or corner included (the planner's
    rule), or leaves the field, is not made: the UAV hovers and is penalised. The oracle
    flight policy (``uav_dispatch.policies.flight.OracleFlightPolicy``) follows the planner's
    waypoints at full speed and is never blocked.

    ## Action Space
    ``action_type="continuous"``: ``Box(-1, 1, (2,), float32)``, a velocity ``(vx, vy)`` in
    units of the UAV's maximum speed; its norm is clipped to 1, so a UAV moves at most
    ``speed * dt`` cells a step. ``"discrete"``: ``Discrete(17)``, heading ``i < 16`` at full
    speed in direction ``2 pi i / 16`` from +x (``y`` points to higher rows), 16 hovers.

    ## Observation Space
    ``Box(float32, (F,))`` per agent, ``F = 12 + 2 * waypoint_obs + patch_size**2 +
    3 * n_neighbors`` (``S = max(H, W)``; all distances in cells):

    | index | feature | range |
    |---|---|---|
    | 0, 1 | position ``x / W``, ``y / H`` | [0, 1] |
    | 2, 3 | position inside its cell, ``x - floor(x)``, ``y - floor(y)`` | [0, 1] |
    | 4, 5 | last move made, as a share of ``speed * dt`` (0 when blocked) | [-1, 1] |
    | 6 | maximum speed / fastest UAV's | (0, 1] |
    | 7, 8 | vector to the target's centre / S | [-1, 1] |
    | 9 | planner distance ``d`` to the target (below), ``d / (d + S)`` (1: unreachable) | [0, 1] |
    | 10, 11 | flying to an incident; serving one | {0, 1} |
    | 12, 13 | next oracle waypoint, relative, shrunk to length <= 1 (``waypoint_obs``) | [-1, 1] |
    | then | ``patch_size**2`` cells around the UAV's, row-major; 1: obstacle or outside | {0, 1} |
    | then | per neighbour, nearest first: ``dx / S``, ``dy / S``, present (0: padding) | [-1, 1] |

    The target is the UAV's current incident, or its base (or hold point) when it has none.
    The waypoint is tracked along the planner's path: the first centre of the path from the
    UAV's position (see ``d``), then the path's next cell once within ``arrival_radius`` of a
    waypoint; it restarts when the waypoint goes out of sight.

    ## Rewards
    Per agent and step: ``gamma * Phi(s') - Phi(s)`` with ``Phi = -progress_scale * d``, where
    ``d = min over the 3 x 3 cells c around the UAV whose centre it sees of |pos - centre(c)|
    + planner_distance(c, target)`` (at a centre: the planner's distance; ``Phi = 0`` in the
    terminal state). Potential-based shaping (Ng et al. 1999): it keeps the optimal policy of
    the rest, which is ``+arrival_bonus`` on reaching an assigned incident, ``-blocked_penalty``
    per blocked move and ``-conflict_penalty`` per step closer than ``min_separation`` to
    another UAV. A new target changes ``d``, and so ``Phi``, by the new distance.

    ## Starting State
    At reset the field (fixed, or drawn when ``field.regenerate``), the bases and the whole
    incident stream are drawn from the env's generator (seeded by ``reset(seed=...)``), never
    from global state. The UAVs start at rest at their bases' centres at time 0.

    ## Episode End
    All agents end together: ``terminations`` when every incident is served (its service over)
    or dropped (no UAV could reach it); ``truncations`` after ``max_cycles`` steps. The last
    ``infos`` hold ``"metrics"``: ``response_times``, ``mean/p50/p90/max_response_time``,
    ``served``, ``dropped``, ``unfinished``, ``n_incidents``, ``leg_flown`` /
    ``leg_planner`` / ``leg_residual`` (per served incident: length flown from assignment to
    arrival, ``d`` at assignment, distance left to the centre on arrival), ``path_ratio``,
    ``flown_length``, ``blocked_moves``, ``blocked_per_uav``, ``conflicts`` (pair-steps),
    ``conflict_steps_per_uav``, ``steps``, ``time``.

    ## Arguments
    ``fleet_v0.parallel_env(render_mode=None, config=None, dispatcher=None,
    render_size=(512, 512), **kwargs)``: the keywords are
    :class:`~uav_dispatch.envs.fleet_config.FleetEnvConfig` keys (or ``config=``). The
    dispatcher is an object with ``act(obs, info) -> int`` (and optionally ``reset(env,
    seed)``), such as any policy of :mod:`uav_dispatch.policies.dispatch`, or a callable
    ``info -> int``; its
    ``info`` has ``etas``, ``action_mask``, ``incident``, ``uav_cells``, ``ready_times``,
    ``speeds``, ``time``, ``idle`` as in the dispatch env. ``reset(options=...)`` takes no
    option (other keys are ignored: PettingZoo's API test passes some).

    ## Attributes
    ``config`` (the resolved :class:`FleetEnvConfig`), ``dispatcher``, ``field`` and
    ``oracle`` (the current episode's), and ``sim``, the gym-free episode state
    (:class:`~uav_dispatch.sim.flight_state.FlightState`: lattice positions ``pos``, ``targets``,
    ``seeking``, ``serving``, the latest ``motion`` and ``request``, running ``totals``), which
    the oracle flight policy and the tests read.

    ## Version History
    * v0: Initial version.
    """

    CONFIG = FleetEnvConfig
    metadata: ClassVar[dict[str, Any]] = {
        "name": "uav_dispatch_fleet_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        config: FleetEnvConfig | Mapping[str, Any] | None = None,
        dispatcher: Any = None,
        render_size: tuple[int, int] = (512, 512),
        **kwargs: Any,
    ) -> None:
        self.config: FleetEnvConfig = self._setup(render_mode, render_size, config, kwargs)
        # Returns are typed object: _dispatch checks whatever a user's dispatcher gives back.
        self.dispatcher: Dispatcher | Callable[[Mapping[str, Any]], object] = (
            OracleRule() if dispatcher is None else dispatcher
        )
        if not (hasattr(self.dispatcher, "act") or callable(self.dispatcher)):
            raise TypeError(
                "dispatcher must have an act(obs, info) method or be a callable info -> int, "
                f"got {type(self.dispatcher).__name__}"
            )
        k = self.config.n_uavs
        self.possible_agents = [f"uav_{i}" for i in range(k)]
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self.sim = FlightState(self.config, keep_next_hops=self.config.waypoint_obs)
        self._n_features = (
            len(flight.BASE_FEATURES)
            + 2 * self.config.waypoint_obs
            + self.config.patch_size**2
            + len(flight.NEIGHBOR_FEATURES) * self.config.n_neighbors
        )
        self._rng: np.random.Generator | None = None
        self._obs: np.ndarray | None = None

    # ------------------------------------------------------------------ public state
    @property
    def np_random(self) -> np.random.Generator:
        """The env's generator (seeded by ``reset(seed=...)``)."""
        if self._rng is None:
            self._rng, _ = seeding.np_random()
        return self._rng

    # ------------------------------------------------------------------ spaces
    def agent_index(self, agent: str) -> int:
        """The index ``k`` of agent ``uav_k`` (``ValueError`` for an unknown name)."""
        try:
            return self._index[agent]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown agent {agent!r}; agents are {self.possible_agents}"
            ) from None

    @functools.cache  # noqa: B019 - PettingZoo's habit: one space object per agent
    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object on every call)."""
        self.agent_index(agent)
        cfg = self.config
        low = [0.0] * 4 + [-1.0] * 2 + [0.0] + [-1.0] * 2 + [0.0] * 3
        low += [-1.0] * (2 * cfg.waypoint_obs) + [0.0] * cfg.patch_size**2
        low += [-1.0, -1.0, 0.0] * cfg.n_neighbors
        return spaces.Box(np.array(low, np.float32), np.float32(1.0), dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        """The agent's action space (the same object on every call)."""
        self.agent_index(agent)
        if self.config.action_type == "discrete":
            return spaces.Discrete(len(flight.HEADINGS))
        return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    # ------------------------------------------------------------------ PettingZoo API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode. ``options`` must be a mapping or ``None``; its keys are not used
        (and, unlike the dispatch env's, not refused: PettingZoo's own ``api_test`` and
        ``parallel_api_test`` reset with ``options={"options": 1}`` and require it to work)."""
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        if seed is not None:
            self._rng, _ = seeding.np_random(seed)
        dispatcher_seed = self.sim.reset(self.np_random)
        self.agents = self.possible_agents[:]
        if hasattr(self.dispatcher, "reset"):
            self.dispatcher.reset(self, dispatcher_seed)
        self._obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return self._obs_dict(), {agent: {} for agent in self.agents}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Move every UAV by its action for ``dt``; assign the incidents that arrived."""
        if not self.agents:
            if self._obs is None:
                raise RuntimeError("FleetEnv.step() called before reset(); call reset() first")
            raise RuntimeError("FleetEnv.step(): the episode is over; call reset()")
        sim = self.sim
        phi_before = sim.phi.copy()
        motion = sim.move(self._parse_actions(actions))
        sim.handle_events(self._dispatch)
        self._obs = self._observe()
        terminated = sim.finished
        truncated = sim.steps >= self.config.max_cycles
        phi_after = np.zeros_like(phi_before) if terminated else sim.phi
        cfg = self.config
        rewards = (
            cfg.progress_scale * (phi_before - cfg.gamma * phi_after)
            + cfg.arrival_bonus * motion[:, flight.ARRIVED]
            - cfg.blocked_penalty * motion[:, flight.BLOCKED]
            - cfg.conflict_penalty * motion[:, flight.CONFLICT]
        )
        agents = self.agents
        observations = self._obs_dict()
        reward_dict = dict(zip(agents, rewards.tolist(), strict=True))
        infos: dict[str, dict[str, Any]] = {agent: {} for agent in agents}
        if terminated or truncated:
            metrics = sim.metrics()
            for info in infos.values():
                info["metrics"] = metrics
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return (
            observations,
            reward_dict,
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            infos,
        )

    def _observe(self) -> np.ndarray:
        cfg = self.config
        return self.sim.observe(self._n_features, cfg.patch_size, cfg.n_neighbors)

    def _obs_dict(self) -> dict[str, np.ndarray]:
        obs = self._obs
        if obs is None:
            raise RuntimeError("FleetEnv has no observation before reset(); call reset() first")
        return {agent: obs[i] for i, agent in enumerate(self.possible_agents)}

    # ------------------------------------------------------------------ actions
    def _parse_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        """Validate the action dict; the ``(K, 2)`` float64 velocity commands."""
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
        if actions.keys() != self._index.keys():
            unknown = [a for a in actions if a not in self._index]
            if unknown:
                raise ValueError(f"unknown agent(s) {unknown}; agents are {self.agents}")
            missing = [a for a in self.agents if a not in actions]
            raise ValueError(f"missing actions for agent(s) {missing}: every live agent acts")
        values = [actions[agent] for agent in self.possible_agents]
        if self.config.action_type == "discrete":
            return self._discrete(values)
        try:
            array = np.array(values, dtype=np.float64)
        except (TypeError, ValueError):
            array = None
        # np.array reads True as 1.0: name the agent instead. (Float arrays, what policies
        # return, are checked by type alone: the general test costs a tenth of a city step.)
        floats = all(type(value) is np.ndarray and value.dtype.kind == "f" for value in values)
        if array is not None and not floats and any(_has_bool(value) for value in values):
            array = None
        if array is None or array.shape != (len(values), 2) or not (np.abs(array) <= 1).all():
            for agent, value in zip(self.possible_agents, values, strict=True):
                _check_box_action(agent, value)
            raise ValueError(f"actions must be {len(values)} arrays of shape (2,), got {values!r}")
        return array

    def check_action(self, agent: str, action: Any) -> None:
        """Check one agent's action as :meth:`step` would (the AEC form calls it in that
        agent's own ``step``, so a bad action is blamed on it and the env stays usable).

        Raises:
            ValueError: An unknown agent, or an action outside the agent's space.
            TypeError: An action of the wrong type (a bool, a string, ...).
        """
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        if self.config.action_type == "discrete":
            values = [0] * len(self.possible_agents)
            values[self._index[agent]] = action
            self._discrete(values)
        else:
            _check_box_action(agent, action)

    def _discrete(self, values: list[Any]) -> np.ndarray:
        n = len(flight.HEADINGS)
        # Each value is checked before numpy sees the list: np.array([True, 3]) would read the
        # bool as heading 1, and a list among integers fails with no agent named.
        for agent, value in zip(self.possible_agents, values, strict=True):
            value = value[()] if isinstance(value, np.ndarray) and value.shape == () else value
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise TypeError(
                    f"actions[{agent!r}] must be an integer heading in 0..{n - 1} "
                    f"(Discrete({n})), got {type(value).__name__} {value!r}"
                )
        array = np.array([int(np.asarray(value)) for value in values], dtype=np.int64)
        outside = (array < 0) | (array >= n)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            agent = self.possible_agents[i]
            raise ValueError(f"actions[{agent!r}]={array[i]} is outside Discrete({n}): 0..{n - 1}")
        return flight.HEADINGS[array.astype(np.int64)]

    # ------------------------------------------------------------------ dispatch
    def _dispatch(self, info: dict[str, Any]) -> int:
        dispatcher = self.dispatcher
        choice = dispatcher.act(None, info) if hasattr(dispatcher, "act") else dispatcher(info)
        if isinstance(choice, np.ndarray) and choice.shape == ():
            choice = choice[()]
        k_count = self.config.n_uavs
        if isinstance(choice, (bool, np.bool_)) or not isinstance(choice, (int, np.integer)):
            raise TypeError(
                f"dispatcher {self.dispatcher!r} returned {choice!r}: expected a UAV index"
            )
        if not 0 <= int(choice) < k_count:
            raise ValueError(
                f"dispatcher {self.dispatcher!r} returned UAV {choice}: expected 0..{k_count - 1}"
            )
        return int(choice)

    # ------------------------------------------------------------------ rendering
    def _is_started(self) -> bool:
        return self._obs is not None

    def _frame_data(self) -> dict[str, Any]:
        sim = self.sim
        return {
            "bases": sim.bases.tolist(),
            "uav_positions": sim.positions,
            "paths": sim.planned_paths(),
            "incidents": sim.open_incidents(),
            "time": sim.time,
            "title": f"served {sim.n_served}/{sim.n_incidents}",
            "target_legend": False,  # no incident is being dispatched in a fleet frame
        }

    def close(self) -> None:
        """Nothing to release (the shared window stays open for other envs)."""


def _has_bool(value: Any) -> bool:
    """Whether an action holds booleans (``True`` would pass as ``1.0``)."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == np.bool_
    if isinstance(value, (list, tuple)):
        return any(isinstance(item, (bool, np.bool_)) for item in value)
    return False


def _check_box_action(agent: str, value: Any) -> None:
    """Raise the error that explains why ``value`` is not a ``Box(-1, 1, (2,))`` action."""
    if _has_bool(value):
        raise TypeError(
            f"actions[{agent!r}] must be a numeric array of shape (2,), got booleans {value!r}"
        )
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(
            f"actions[{agent!r}] must be a numeric array of shape (2,), "
            f"got {type(value).__name__} {value!r}"
        ) from None
    if array.shape != (2,):
        raise ValueError(f"actions[{agent!r}] must have shape (2,), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"actions[{agent!r}]={array.tolist()} is not finite")
    if not (np.abs(array) <= 1).all():
        raise ValueError(f"actions[{agent!r}]={array.tolist()} is outside Box(-1, 1, (2,))")
