"""An SB3 ``VecEnv`` over the native batched dispatch env (``uav-dispatch train --vec native``).

:class:`NativeVecEnv` adapts a Gymnasium vector env in ``AutoresetMode.SAME_STEP``
(:class:`~uav_dispatch.envs.dispatch_vector_env.DispatchVectorEnv`) to stable-baselines3's
``VecEnv`` contract: ``step_wait`` returns the next episode's first observation for an env
that ended, its last one in ``infos[i]["terminal_observation"]``, ``dones = terminated |
truncated`` and ``infos[i]["TimeLimit.truncated"]`` (SB3's own autoreset convention, as its
``DummyVecEnv`` does). ``env_method("action_masks")`` and ``get_attr("action_masks")`` give
each env's mask (sb3-contrib's MaskablePPO asks for them every step).

``infos[i]`` is kept small on purpose (a dict per env and step costs more than the kernel):
only an ending env's gets ``terminal_observation``, ``TimeLimit.truncated`` and, when it
terminated, ``metrics``; the batched info of the last step is :attr:`NativeVecEnv.last_info`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn


class NativeVecEnv(VecEnv):
    """SB3 ``VecEnv`` over a SAME_STEP Gymnasium vector env (see the module docstring).

    Args:
        venv: The vector env (``metadata["autoreset_mode"]`` must be ``SAME_STEP``).

    Raises:
        ValueError: Another autoreset mode.
    """

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        mode = venv.metadata.get("autoreset_mode")
        if mode is not AutoresetMode.SAME_STEP:
            raise ValueError(
                f"NativeVecEnv needs a vector env with autoreset_mode SAME_STEP, got {mode!r}"
            )
        self.venv = venv
        self.render_mode = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.last_info: dict[str, Any] = {}

    def reset(self) -> np.ndarray:
        """Reset every env (with the seeds given to :meth:`seed`, then unseeded)."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, self.last_info = self.venv.reset(seed=seeds)  # type: ignore[arg-type]  # per env
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step the batch; SB3's dones, float32 rewards and per-env infos."""
        if self._actions is None:
            raise RuntimeError("NativeVecEnv.step_wait() called without step_async(actions)")
        actions, self._actions = self._actions, None
        obs, reward, terminated, truncated, info = self.venv.step(actions)
        self.last_info = info
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        metrics = info.get("final_info", {}).get("metrics", {})
        for i in np.flatnonzero(dones).tolist():
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if terminated[i] and metrics:
                infos[i]["metrics"] = {
                    key: value[i] for key, value in metrics.items() if not key.startswith("_")
                }
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    # ------------------------------------------------------------------ attributes, methods
    def _targets(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``action_masks``: each env's mask method; ``render_mode``: ``None``; otherwise the
        vector env's attribute, once per env."""
        targets = self._targets(indices)
        if attr_name == "render_mode":
            return [None] * len(targets)
        value = getattr(self.venv.unwrapped, attr_name)
        return [value] * len(targets)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Attributes are the batch's, not per env: refused."""
        raise AttributeError(f"NativeVecEnv cannot set {attr_name!r} per env")

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """``action_masks``: each env's bool ``(K,)`` mask; other methods are refused."""
        if method_name != "action_masks":
            raise AttributeError(
                f"NativeVecEnv supports env_method('action_masks') only, got {method_name!r}"
            )
        masks = self.venv.unwrapped.action_masks()  # type: ignore[attr-defined]
        return [masks[i] for i in self._targets(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No env of the batch is a wrapped single env."""
        return [False] * len(self._targets(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No rendering: the vector env does not render."""
        return [None] * self.num_envs
