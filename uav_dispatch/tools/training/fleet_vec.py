"""An SB3 ``VecEnv`` over ``fleet_v0.vector_env``: one row per agent of every fleet.

Parameter sharing as SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``
do it (``uav_dispatch/tools/training/envs.py``), without their per-agent Python loop: the
N fleets step in one compiled call and the ``N * K`` rows are reshapes of its arrays. Row
``i * K + k`` is agent ``uav_k`` of fleet ``i`` (SuperSuit's order). A fleet's agents end
together; the batch resets it in the same step (its ``SAME_STEP`` autoreset), so each of its
rows is ``done`` with ``info["terminal_observation"]`` (and ``"TimeLimit.truncated"`` when
the episode was cut by ``max_cycles``), as SB3 expects.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from uav_dispatch import fleet_v0


class FleetVecEnv(VecEnv):
    """``num_envs * n_uavs`` SB3 rows over one :class:`~uav_dispatch.envs.fleet_vector_env.
    FleetVectorEnv`; every row shares the per-agent spaces (one policy flies every UAV).

    Args:
        num_envs: Fleets N.
        seed: Seed of the first reset: fleet ``i`` gets ``seed + i`` (as the SuperSuit path).
        **kwargs: ``fleet_v0.vector_env`` keywords (the scenario).
    """

    def __init__(self, num_envs: int, seed: int | None = None, **kwargs: Any) -> None:
        self.fleets = fleet_v0.vector_env(num_envs=num_envs, copy=False, **kwargs)
        agent = self.fleets.possible_agents[0]
        self.n_agents = self.fleets.n_agents
        super().__init__(
            num_envs * self.n_agents,
            self.fleets.observation_space(agent),
            self.fleets.action_space(agent),
        )
        self._next_seed = seed
        self._actions: np.ndarray | None = None
        self.render_mode = None

    def _rows(self, array: np.ndarray) -> np.ndarray:
        """``(N, K, ...)`` -> ``(N * K, ...)``."""
        return array.reshape(self.num_envs, *array.shape[2:])

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset (fleet ``i``: ``seed + i``)."""
        self._next_seed = seed
        return [None if seed is None else seed + i // self.n_agents for i in range(self.num_envs)]

    def reset(self) -> VecEnvObs:
        """Reset every fleet (seeded when a seed is pending); ``(N * K, F)`` observations."""
        seed, self._next_seed = self._next_seed, None
        obs, _ = self.fleets.reset(seed=seed)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._rows(obs).copy()

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the ``(N * K, ...)`` actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """One step of every fleet; rows of ended fleets carry their terminal observation."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        shape = self.fleets.action_shape
        if actions.size != int(np.prod(shape)):
            raise ValueError(
                f"actions must have {self.num_envs} rows (one per agent) of "
                f"{self.action_space.shape}, got shape {actions.shape}"
            )
        obs, rewards, terminated, truncated, infos = self.fleets.step(actions.reshape(shape))
        k = self.n_agents
        dones = np.repeat(terminated | truncated, k)
        row_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if infos:
            final = infos["final_obs"]
            for i in np.flatnonzero(infos["_final_obs"]).tolist():
                cut = bool(truncated[i] and not terminated[i])
                metrics = infos["final_info"][i]["metrics"]
                for a in range(k):
                    row_infos[i * k + a].update(
                        terminal_observation=final[i, a].copy(),
                        metrics=metrics,
                        **{"TimeLimit.truncated": cut},
                    )
        return (
            self._rows(obs).copy(),
            self._rows(rewards).astype(np.float32),
            dones,
            row_infos,
        )

    def close(self) -> None:
        """Nothing to release."""
        self.fleets.close()

    # ------------------------------------------------------------------ VecEnv plumbing
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the vector env, once per row (``render_mode``: ``None``)."""
        value = None if attr_name == "render_mode" else getattr(self.fleets, attr_name)
        return [value] * len(list(self._indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Rows share one env: set it there."""
        setattr(self.fleets, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Call a method of the vector env once, reported for every row asked."""
        result = getattr(self.fleets, method_name)(*method_args, **kwargs)
        return [result] * len(list(self._indices(indices)))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No row is wrapped (``VecMonitor`` records the episodes)."""
        return [False] * len(list(self._indices(indices)))

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)
