"""``fleet_v0.vector_env``: N fleets stepped together in one compiled call."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from uav_dispatch.envs.fleet_config import FleetEnvConfig
from uav_dispatch.envs.fleet_env import FleetEnv
from uav_dispatch.sim import flight
from uav_dispatch.sim.flight_batch import FlightBatch

#: The single env's options that the batch kernel reads (see ``flight_batch.FLOAT_PARAMS``).
_ENV_PARAMS = (
    "gamma", "progress_scale", "arrival_bonus", "blocked_penalty", "conflict_penalty",
    "max_cycles", "patch_size", "n_neighbors", "waypoint_obs",
)  # fmt: skip


class FleetVectorEnv:
    """N copies of ``fleet_v0.parallel_env``, stepped by one numba kernel over the batch.

    ## Description
    Env ``i`` reset with seed ``s + i`` replays exactly the episodes of a
    ``fleet_v0.parallel_env`` reset with seed ``s + i`` under the same actions: observations,
    rewards, ends and the final ``metrics``, bitwise, also across resets (the batch draws
    each episode with the single env's calls on the env's own generator). The whole step
    (flight, arrivals, ends of service, the oracle rule's dispatch, observation, rewards) is
    :func:`uav_dispatch.sim.flight_batch.step_batch`; only a reset runs Python, for the
    envs that ended.

    ## Spaces
    Per agent as the single env (``observation_space(agent)``, ``action_space(agent)``).
    Batched: observations ``(N, K, F)`` float32; actions ``(N, K, 2)`` (continuous, any
    real dtype, ``|a| <= 1``) or ``(N, K)`` integers (discrete headings); rewards ``(N, K)``
    float64; ``terminations`` and ``truncations`` ``(N,)`` bool, one per env, since all
    agents of a fleet end together.

    ## Autoreset
    ``SAME_STEP`` (``metadata["autoreset_mode"]``): an env whose episode ends in a step is
    reset inside that step; the returned observation is the new episode's first, and
    ``infos`` holds ``final_obs`` ``(N, K, F)`` and ``final_info`` (``{"metrics": ...}``,
    the single env's last ``infos`` entry) with the masks ``_final_obs`` and
    ``_final_info``. Chosen because SB3, the trainer, expects it (``terminal_observation``)
    and because no kernel step is spent on a dead fleet (``NEXT_STEP`` would idle every
    ended fleet for one step). ``infos`` is ``{}`` in a step where no env ended.

    ## Arguments
    ``fleet_v0.vector_env(num_envs=1, config=None, copy=True, parallel=None, **kwargs)``: the
    keywords are :class:`~uav_dispatch.envs.fleet_config.FleetEnvConfig` keys. The dispatcher
    is always the default oracle rule (it runs inside the kernel); the field's oracle must be
    the Floyd-Warshall table (fixed fields up to 4,096 free cells, regenerated ones up to 1,024).
    ``copy=False`` returns the env's observation buffer itself (overwritten by the next step).
    ``parallel=True`` spreads the envs over numba's threads, ``False`` keeps one; the default
    ``None`` uses threads from 256 agents (envs x UAVs) when more than one numba thread is set
    (about 2x on an idle 2-core machine; on a busy one the serial kernel is faster, so pass
    ``False`` or call ``uav_dispatch.planner.threads.set_threads(1)``). Results are the same.

    ## Version History
    * v0: Initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "uav_dispatch_fleet_vector_v0",
        "autoreset_mode": "SameStep",
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        config: FleetEnvConfig | Mapping[str, Any] | None = None,
        copy: bool = True,
        parallel: bool | None = None,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if "dispatcher" in kwargs or "render_mode" in kwargs:
            bad = "dispatcher" if "dispatcher" in kwargs else "render_mode"
            raise ValueError(
                f"fleet_v0.vector_env takes no {bad}: it dispatches by the oracle rule inside "
                "its kernel and does not render (use fleet_v0.parallel_env)"
            )
        self.single = FleetEnv(config=config, **kwargs)
        self.config: FleetEnvConfig = self.single.config
        self.num_envs = int(num_envs)
        self.copy = bool(copy)
        self.possible_agents = self.single.possible_agents
        self.n_agents = len(self.possible_agents)
        cfg = self.config
        params = {name: getattr(cfg, name) for name in _ENV_PARAMS}
        self.batch = FlightBatch(cfg, self.num_envs, params, parallel=parallel)
        n, k, f = self.num_envs, self.n_agents, self.single._n_features
        self._obs = np.zeros((n, k, f), dtype=np.float32)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._started = False
        self.discrete = cfg.action_type == "discrete"

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        """One agent's observation space (the single env's)."""
        return self.single.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space:
        """One agent's action space (the single env's)."""
        return self.single.action_space(agent)

    @property
    def action_shape(self) -> tuple[int, ...]:
        """Shape of a batch of actions: ``(N, K)`` discrete, ``(N, K, 2)`` continuous."""
        return (self.num_envs, self.n_agents) + (() if self.discrete else (2,))

    # ------------------------------------------------------------------ API
    def reset(
        self,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env: env ``i`` with ``seed + i`` (an int), ``seed[i]`` (a sequence),
        or its own generator continued (``None``). ``options`` are accepted and unused."""
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        for e, s in enumerate(self._seeds(seed)):
            if s is not None:
                self._rngs[e], _ = seeding.np_random(s)
            self.batch.reset_env(e, self._rng(e))
        self.batch.observe(np.arange(self.num_envs, dtype=np.int64), self._obs)
        self._started = True
        return self._out(self._obs), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every env; the ended ones are reset in the same step (see above)."""
        if not self._started:
            raise RuntimeError("FleetVectorEnv.step() called before reset(); call reset() first")
        velocities = self._parse_actions(actions)
        # The kernel writes every entry of these, so new arrays need no zeros and nothing is
        # copied after the step (a copy of the observations was 3 % of the step at N = 256).
        obs = self._obs if not self.copy else np.empty_like(self._obs)
        rewards = np.empty((self.num_envs, self.n_agents))
        terminated = np.empty(self.num_envs, dtype=np.bool_)
        truncated = np.empty(self.num_envs, dtype=np.bool_)
        self.batch.step(velocities, obs, rewards, terminated, truncated)
        done = np.flatnonzero(terminated | truncated)
        infos: dict[str, Any] = {}
        if done.size:
            infos = self._autoreset(done, obs)
        return obs, rewards, terminated, truncated, infos

    def close(self) -> None:
        """Nothing to release."""

    # ------------------------------------------------------------------ helpers
    def _out(self, obs: np.ndarray) -> np.ndarray:
        return obs.copy() if self.copy else obs

    def _rng(self, e: int) -> np.random.Generator:
        rng = self._rngs[e]
        if rng is None:
            rng, _ = seeding.np_random()
            self._rngs[e] = rng
        return rng

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + e for e in range(n)]
        if isinstance(seed, Sequence) and not isinstance(seed, str) and len(seed) == n:
            return list(seed)
        raise TypeError(f"seed must be None, an int or a sequence of {n} seeds, got {seed!r}")

    def _autoreset(self, done: np.ndarray, obs: np.ndarray) -> dict[str, Any]:
        """Reset the envs ``done`` inside the step: their last observations move to
        ``final_obs`` and ``obs`` gets their new episodes' first."""
        n = self.num_envs
        final_obs = np.zeros_like(obs)
        final_obs[done] = obs[done]
        final_info = np.array([{} for _ in range(n)], dtype=object)
        mask = np.zeros(n, dtype=np.bool_)
        mask[done] = True
        for e in done.tolist():
            final_info[e] = {"metrics": self.batch.metrics(e)}
            self.batch.reset_env(e, self._rng(e))
        self.batch.observe(done.astype(np.int64), obs)
        return {
            "final_obs": final_obs,
            "_final_obs": mask,
            "final_info": final_info,
            "_final_info": mask.copy(),
        }

    def _parse_actions(self, actions: Any) -> np.ndarray:
        """Check a batch of actions (before any kernel runs): the ``(N, K, 2)`` float64
        velocity commands."""
        try:
            array = np.asarray(actions)
        except (TypeError, ValueError):
            array = np.asarray(actions, dtype=object)
        shape = self.action_shape
        kinds = "iu" if self.discrete else "iuf"
        what = "integer headings" if self.discrete else "real velocity commands"
        if array.dtype.kind not in kinds:
            raise TypeError(
                f"actions must be an array of {what} of shape {shape}, got dtype {array.dtype}"
                + (" (a bool is not a heading)" if array.dtype.kind == "b" else "")
            )
        if array.shape != shape:
            raise ValueError(
                f"actions must have shape {shape} (num_envs, n_agents"
                f"{'' if self.discrete else ', 2'}), got {array.shape}"
            )
        if self.discrete:
            return self._headings(array)
        values = array.astype(np.float64)
        if not (np.abs(values) <= 1).all():  # also false for nan
            finite = np.asarray(np.isfinite(values).all(axis=2))
            e, k = map(int, np.argwhere(~finite | (np.abs(values) > 1).any(axis=2))[0])
            reason = "is not finite" if not finite[e, k] else "is outside Box(-1, 1, (2,))"
            raise ValueError(
                f"actions[{e}, {k}] (env {e}, agent 'uav_{k}') = {values[e, k].tolist()} {reason}"
            )
        return values

    def _headings(self, array: np.ndarray) -> np.ndarray:
        n = len(flight.HEADINGS)
        outside = (array < 0) | (array >= n)
        if outside.any():
            e, k = map(int, np.argwhere(outside)[0])
            raise ValueError(
                f"actions[{e}, {k}] (env {e}, agent 'uav_{k}') = {array[e, k]} is outside "
                f"Discrete({n}): 0..{n - 1}"
            )
        return flight.HEADINGS[array.astype(np.int64)]
