"""``uav_dispatch/Dispatch-v0``: a dispatcher sends one of K UAVs to each incident."""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_dispatch.envs.base import UavEnvBase
from uav_dispatch.envs.config import DispatchConfig
from uav_dispatch.sim import kernels
from uav_dispatch.sim.checks import check_keys
from uav_dispatch.sim.simulator import DispatchSimulator, SimState

#: Per-UAV observation features, in order (``eta`` only with ``oracle_features``).
UAV_FEATURES = ("x", "y", "wait", "speed", "idle", "eta")
#: Features after the K UAV blocks.
GLOBAL_FEATURES = ("incident_x", "incident_y", "progress")
#: Image channels of the ``obstacle_image`` observation.
IMAGE_CHANNELS = ("obstacles", "uavs", "incident")
#: Value of the ``eta`` feature for a UAV that cannot reach the incident.
UNREACHABLE = -1.0


class DispatchEnvState(NamedTuple):
    """A snapshot of a :class:`DispatchEnv` (:meth:`DispatchEnv.get_state`). Opaque: the
    simulator's :class:`~uav_dispatch.sim.simulator.SimState`, the ``np_random`` bit generator
    state and the env's own per-decision arrays, all copies. Immutable (a named tuple: cheap
    to build)."""

    config: DispatchConfig
    sim: SimState
    bit_generator: type[np.random.BitGenerator]
    rng_state: Mapping[str, Any]
    rng_seed: int | None
    mask: np.ndarray
    idle: np.ndarray


class DispatchEnv(UavEnvBase, gym.Env):
    """Multi-UAV dispatch over an obstacle field with the exact Floyd-Warshall oracle.

    ## Description
    Incidents arrive one by one (Poisson arrivals at free cells, optional hotspots) on an
    H x W obstacle field (the seed paper's cost model: straight flights between cell centres
    that see each other, shortest obstacle-free paths from the planner). K UAVs wait at base
    cells. Each step decides the oldest undecided incident: which UAV takes it. A busy UAV
    takes it after its queued work; then the simulation runs to the next arrival (UAVs fly at
    their speed, serve for the service time, then fly back to base, interruptibly, or stay,
    as configured). The paper's rule, the *oracle*, sends the UAV with the earliest arrival
    ``argmin(info["etas"])``; anticipating future incidents (hotspots) can beat it.

    ## Action Space
    ``Discrete(K)``: the index of the UAV that takes the incident. Any UAV may be chosen;
    one that cannot reach the incident (another connected component) drops it.

    ## Observation Space
    ``Box(float32, (K * F + 3,))``: K blocks of F per-UAV features, then 3 global ones.
    Per UAV k, about the cell ``uav_cells[k]`` where it next becomes free:

    | feature | meaning | range |
    |---|---|---|
    | ``x``, ``y`` | ``(col + 0.5) / W``, ``(row + 0.5) / H`` of that cell | ``[0, 1]`` |
    | ``wait`` | ``squash(ready_times[k] - time)`` | ``[0, 1)`` |
    | ``speed`` | ``speeds[k] / max(speeds)`` | ``[0, 1]`` |
    | ``idle`` | 1 if free now | ``{0, 1}`` |
    | ``eta`` | ``squash(etas[k] - time)``, ``-1``: unreachable | ``[-1, 1)`` |

    Durations are squashed to ``[0, 1)`` by ``squash(d) = d / (d + time_scale)`` (0.5 at one
    ``time_scale``; monotone, so the ETA order is kept). ``eta`` is there only with
    ``oracle_features`` (default on): F is 6, else 5. Global: the incident's ``x``, ``y`` (0
    after the last incident) and ``progress``, the fraction of the episode's incidents
    decided. With ``obstacle_image=True`` the observation is a ``Dict`` with that vector as
    ``"vector"`` and ``"image"``: ``uint8 (3, H * s, W * s)``, channel-first (SB3
    ``CnnPolicy`` layout; ``s = image_scale``), channels obstacles, UAV free cells, incident
    (255 where set).

    ## Rewards
    ``-reward_scale * response_time`` for a served incident (response time = arrival of the
    UAV at the incident minus arrival of the incident), ``-drop_penalty`` for a dropped one.

    ## Starting State
    At reset the field (fixed, or drawn when ``field.regenerate``), the bases (fixed or K
    distinct random free cells) and the whole incident stream are drawn from ``np_random``
    only: an episode depends on the seed, never on the actions. UAVs start idle at base at
    time 0; the first observation is the first incident's decision.

    ## Episode End
    ``terminated`` on the step that decides the last of ``incidents.n_incidents`` incidents
    (each incident is one step, served or dropped); ``truncated`` by ``max_episode_steps``
    (1000 at registration). The final ``info`` has ``"metrics"``.

    ## Info
    Every reset and step: ``etas`` (float64 (K,), ``inf`` = unreachable), ``action_mask``
    (bool (K,), UAVs that can reach the incident; all ``True`` when none can, and after the
    last incident, as every choice is then equivalent), ``incident`` (cell to decide; ``-1``
    after the last), ``uav_cells`` (int64 (K,)), ``ready_times``, ``speeds`` (float64 (K,)),
    ``time`` (the decision time: the incident's arrival), ``idle`` (bool (K,),
    ``ready_times <= time``). After the last incident ``etas`` are ``inf`` and the other
    arrays describe the fleet at the last decision time. Steps also give ``response_time``
    (``inf`` if dropped) and ``dropped`` of the incident just decided. The terminal step
    adds ``metrics``: ``response_times``, ``mean/p50/p90/max_response_time``, ``served``,
    ``dropped``, ``n_incidents``, ``mean_flight_distance``, ``total_flight_distance``,
    ``assigned_per_uav``.

    ## State
    ``get_state()`` returns an opaque, immutable :class:`DispatchEnvState`; ``set_state(state)``
    restores it, on this env or on another of an equal config: the env then continues bit for
    bit as it did from there (observations, rewards, infos, terminal metrics, and the episodes
    after the next ``reset()`` without a seed, since ``np_random`` is part of the state). A
    snapshot stays valid for any number of restores; the round trip costs tens of
    microseconds (``uav-dispatch bench state``), so planners, rollouts and tree searches can
    branch on the env itself. Wrappers' own counters (``TimeLimit``'s elapsed steps) are not
    part of it: call the methods on ``env.unwrapped``.

    ## Arguments
    ``gymnasium.make("uav_dispatch/Dispatch-v0", render_mode=None, **config)`` where the
    keywords are :class:`~uav_dispatch.envs.config.DispatchConfig` keys (nested dicts for
    ``field`` and ``incidents``), or ``config=DispatchConfig(...)``; ``render_size=(W, H)``
    pixels for ``render()``.

    ## Version History
    * v0: Initial version.
    """

    CONFIG = DispatchConfig
    # Narrower than gym.Env's ``Space``: the action checks and messages use ``.n``.
    action_space: spaces.Discrete

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        config: DispatchConfig | Mapping[str, Any] | None = None,
        render_size: tuple[int, int] = (512, 512),
        **kwargs: Any,
    ) -> None:
        self.config: DispatchConfig = self._setup(render_mode, render_size, config, kwargs)
        self.sim = DispatchSimulator(self.config.field, self.config.uavs, self.config.incidents)
        k = self.config.n_uavs
        self._n_uav_features = 6 if self.config.oracle_features else 5
        self._speeds = self.sim.speeds
        self._speed_feature = (self._speeds / self._speeds.max()).astype(np.float32)
        self._tau = self.config.resolved_time_scale
        self._shape = self.config.field.sample().shape
        self.action_space = spaces.Discrete(k)
        self.observation_space = self._make_observation_space()
        self._mask = np.ones(k, dtype=np.bool_)
        self._field_seen = None
        self._started = False

    # ------------------------------------------------------------------ public state
    def action_masks(self) -> np.ndarray:
        """The current ``info["action_mask"]`` (for sb3-contrib's ``MaskablePPO``)."""
        return self._mask.copy()

    def get_state(self) -> DispatchEnvState:
        """A snapshot of the episode (see "State" in the class docstring).

        Raises:
            RuntimeError: Before the first ``reset()``.
        """
        if not self._started:
            raise RuntimeError("DispatchEnv.get_state() called before reset(); call reset() first")
        rng = self.np_random
        return DispatchEnvState(
            self.config,
            self.sim.get_state(),
            type(rng.bit_generator),
            rng.bit_generator.state,
            self._np_random_seed,
            self._mask.copy(),
            self._idle.copy(),
        )

    def set_state(self, state: DispatchEnvState) -> None:
        """Restore a :meth:`get_state` snapshot of this env or of one of an equal config; the
        next ``step`` continues from it (the current observation is the one the snapshot's
        env had last returned).

        Raises:
            TypeError: ``state`` is not a :class:`DispatchEnvState`.
            ValueError: It comes from an env of another config or field.
        """
        if not isinstance(state, DispatchEnvState):
            raise TypeError(
                f"state must be a DispatchEnvState from DispatchEnv.get_state(), got "
                f"{type(state).__name__}"
            )
        if state.config is not self.config and state.config != self.config:
            raise ValueError(
                "state is from a DispatchEnv of another config; set it on an env of an equal "
                f"config (its n_uavs={state.config.n_uavs}, this env's {self.config.n_uavs})"
            )
        self.sim.set_state(state.sim)
        if self.sim.field is not self._field_seen:
            self._on_new_field()
        rng = self._np_random
        if rng is None or type(rng.bit_generator) is not state.bit_generator:
            rng = self._np_random = np.random.Generator(state.bit_generator())
        rng.bit_generator.state = state.rng_state
        self._np_random_seed = state.rng_seed
        self._mask = state.mask.copy()
        self._idle = state.idle.copy()
        self._started = True

    # ------------------------------------------------------------------ spaces
    def _make_observation_space(self) -> spaces.Space:
        k, f = self.config.n_uavs, self._n_uav_features
        low = np.zeros((k, f), dtype=np.float32)
        high = np.ones((k, f), dtype=np.float32)
        if self.config.oracle_features:
            low[:, 5] = UNREACHABLE
        low = np.concatenate([low.ravel(), np.zeros(3, dtype=np.float32)])
        high = np.concatenate([high.ravel(), np.ones(3, dtype=np.float32)])
        vector = spaces.Box(low, high, dtype=np.float32)
        if not self.config.obstacle_image:
            return vector
        s = self.config.image_scale
        shape = (len(IMAGE_CHANNELS), self._shape[0] * s, self._shape[1] * s)
        image = spaces.Box(0, 255, shape, dtype=np.uint8)
        return spaces.Dict({"vector": vector, "image": image})

    def _on_new_field(self) -> None:
        field = self.sim.field
        self._xy = feature_xy(field)
        self._field_seen = field
        if self.config.obstacle_image:
            s = self.config.image_scale
            self._obstacle_pixels = np.kron(field.obstacles, np.ones((s, s), dtype=np.bool_))

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode; ``options`` takes no keys (``None`` or ``{}``)."""
        super().reset(seed=seed)
        if options:
            check_keys(options, [], "reset options")
        self.sim.reset(self.np_random)
        if self.sim.field is not self._field_seen:
            self._on_new_field()
        self._started = True
        obs, info = self._observe(), self._info()
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Give the pending incident to UAV ``action``; advance to the next incident."""
        if not self._started:
            raise RuntimeError("DispatchEnv.step() called before reset(); call reset() first")
        if self.sim.done:
            raise RuntimeError("DispatchEnv.step(): the episode has terminated; call reset()")
        outcome = self.sim.decide(self._check_action(action))
        if outcome.served:
            reward = -self.config.reward_scale * outcome.response_time
        else:
            reward = -self.config.drop_penalty
        terminated = self.sim.done
        obs, info = self._observe(), self._info()
        info["response_time"] = outcome.response_time
        info["dropped"] = not outcome.served
        if terminated:
            info["metrics"] = self.sim.metrics()
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, False, info

    def _check_action(self, action: Any) -> int:
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action[()]
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, Integral):
            raise TypeError(
                f"action must be an integer UAV index (Discrete({self.action_space.n})), "
                f"got {type(action).__name__} {action!r}"
            )
        k = int(action)
        if not 0 <= k < self.action_space.n:
            raise ValueError(
                f"action={k} is outside Discrete({self.action_space.n}): "
                f"UAV indices are 0..{self.action_space.n - 1}"
            )
        return k

    # ------------------------------------------------------------------ observation, info
    def _observe(self) -> Any:
        """The observation; also stores the idle flags and the action mask for ``_info``."""
        sim = self.sim
        vector, self._idle, self._mask = kernels.decision_features(
            self._xy,
            sim.uav_cells,
            sim.ready_times,
            sim.etas,
            sim.time,
            self._tau,
            self._speed_feature,
            self.config.oracle_features,
            sim.incident,
            sim.index / len(sim.stream),
        )
        if not self.config.obstacle_image:
            return vector
        return {"vector": vector, "image": self._image()}

    def _image(self) -> np.ndarray:
        s = self.config.image_scale
        image = np.zeros((len(IMAGE_CHANNELS), *self._obstacle_pixels.shape), dtype=np.uint8)
        image[0][self._obstacle_pixels] = 255
        width = self.sim.field.width
        for channel, cells in ((1, self.sim.uav_cells), (2, [self.sim.incident])):
            for cell in cells:
                if cell >= 0:
                    row, col = divmod(int(cell), width)
                    image[channel, row * s : (row + 1) * s, col * s : (col + 1) * s] = 255
        return image

    def _info(self) -> dict[str, Any]:
        """The info dict of the current decision (call after :meth:`_observe`)."""
        sim = self.sim
        return {
            "etas": sim.etas,
            "action_mask": self._mask,
            "incident": sim.incident,
            "uav_cells": sim.uav_cells,
            "ready_times": sim.ready_times,
            "speeds": self._speeds.copy(),
            "time": sim.time,
            "idle": self._idle,
        }

    # ------------------------------------------------------------------ rendering
    def _is_started(self) -> bool:
        return self._started

    def _frame_data(self) -> dict[str, Any]:
        sim, t = self.sim, self.sim.time
        return {
            "bases": sim.timelines.bases.tolist(),
            "uav_positions": sim.timelines.positions_at(t),
            "paths": [sim.timelines.flight_path_xy(k, t) for k in range(sim.timelines.n_uavs)],
            "incidents": sim.pending_incidents(t),
            "target": sim.incident if sim.incident >= 0 else None,
            "time": t,
            "title": f"incident {sim.index}/{len(sim.stream)}",
        }


def feature_xy(field: Any) -> np.ndarray:
    """float64 ``(n_cells, 2)``: the ``x``, ``y`` observation features of every cell, ``(col +
    0.5) / W`` and ``(row + 0.5) / H`` (the vector env uses the same table)."""
    rows, cols = np.divmod(np.arange(field.n_cells), field.width)
    return np.stack([(cols + 0.5) / field.width, (rows + 0.5) / field.height], axis=1)
