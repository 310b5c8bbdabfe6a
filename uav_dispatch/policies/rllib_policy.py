"""Trained RLlib checkpoints as policies: ``make_policy("rllib:runs/<run>/model")``.

Importing this module registers the ``"rllib"`` scheme of
:func:`uav_dispatch.policies.dispatch.make_policy` (:class:`RLlibPolicy`, for
``uav_dispatch/Dispatch-v0``); the fleet env's counterpart is :class:`RLlibFlightPolicy`
(``make_flight_policy("rllib:...")``). A checkpoint is the folder ``Algorithm.save_to_path``
wrote (a run's ``model/`` or one of its ``checkpoints/ppo_<steps>_steps/``); beside RLlib's
files it holds ``uav_dispatch.json`` (the run's env and step count), written by
:mod:`uav_dispatch.tools.training.rllib_backend`.

Dispatch models are trained on :class:`MaskedDispatchEnv`, RLlib's action-masking pattern
(``ray/rllib/examples/rl_modules/classes/action_masking_rlm.py``): the observation is a dict
of the env's observation and ``info["action_mask"]``, and the module adds ``log(mask)`` to
its logits, so it never picks a UAV that cannot reach the incident. Actions here are greedy
(the arg max of the masked logits; the mean of a continuous fleet action, clipped to the
space). Only the RLModule is restored (no Ray session is needed), on the CPU.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_dispatch.policies.dispatch import DispatchPolicy, register_policy
from uav_dispatch.policies.flight import FlightPolicy
from uav_dispatch.policies.learned import space_text

#: The file beside RLlib's in every checkpoint this project writes.
META_FILE = "uav_dispatch.json"
#: Module ids: the dispatch env's single policy, and the one policy all UAVs share.
DISPATCH_MODULE = "default_policy"
FLEET_MODULE = "shared"


def masked_observation(obs: Any, info: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The dict observation of :class:`MaskedDispatchEnv`."""
    return {
        "action_mask": np.asarray(info["action_mask"], dtype=np.float32),
        "observations": np.asarray(obs, dtype=np.float32),
    }


class MaskedDispatchEnv(gym.Wrapper):
    """``Dispatch-v0`` with ``{"action_mask": mask, "observations": obs}`` observations."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        n = int(env.action_space.n)  # type: ignore[attr-defined]
        self.observation_space = spaces.Dict(
            {
                "action_mask": spaces.Box(0.0, 1.0, (n,), dtype=np.float32),
                "observations": env.observation_space,
            }
        )

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """The env's reset, observation masked."""
        obs, info = self.env.reset(**kwargs)
        return masked_observation(obs, info), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """The env's step, observation masked."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return masked_observation(obs, info), float(reward), terminated, truncated, info


def read_meta(path: str | Path) -> dict[str, Any]:
    """A checkpoint folder's ``uav_dispatch.json``.

    Raises:
        FileNotFoundError: No such folder.
        ValueError: A folder that is not a checkpoint of this project.
    """
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"RLlib checkpoint {str(path)!r} not found (a folder)")
    try:
        return json.loads((path / META_FILE).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        raise ValueError(
            f"{path} is not an RLlib checkpoint of uav-dispatch (no readable {META_FILE})"
        ) from None


def load_module(path: str | Path, module_id: str) -> Any:
    """The RLModule ``module_id`` of a checkpoint, on the CPU, in eval mode."""
    # Imported here: RLlib is the optional `ray` extra and takes seconds to import.
    from ray.rllib.core.rl_module.rl_module import RLModule

    folder = Path(path) / "learner_group" / "learner" / "rl_module" / module_id
    if not folder.is_dir():
        raise ValueError(f"{path}: checkpoint has no RLModule {module_id!r}")
    module: Any = RLModule.from_checkpoint(folder.resolve())
    module.eval()  # a torch module: no dropout or batch-norm updates while acting
    return module


def greedy_actions(module: Any, obs: Any, action_space: spaces.Space) -> np.ndarray:
    """The module's greedy actions for a batch of observations (array or dict of arrays)."""
    # Imported here: torch is the optional `rl` extra.
    import torch

    def tensor(x: Any) -> Any:
        if isinstance(x, Mapping):
            return {k: tensor(v) for k, v in x.items()}
        return torch.as_tensor(np.asarray(x, dtype=np.float32))

    with torch.no_grad():
        out = module.forward_inference({"obs": tensor(obs)})
    logits = out["action_dist_inputs"].numpy()
    if isinstance(action_space, spaces.Discrete):
        return logits.argmax(axis=-1)
    if not isinstance(action_space, spaces.Box):
        raise ValueError(f"cannot act in {space_text(action_space)}")
    size = int(np.prod(action_space.shape))
    mean = logits[..., :size].reshape(-1, *action_space.shape)
    return np.clip(mean, action_space.low, action_space.high).astype(action_space.dtype)


def _check_env(meta: Mapping[str, Any], path: Path, observation: Any, action: Any, where: str):
    for kind, theirs in (("observation", observation), ("action", action)):
        mine = meta.get(f"{kind}_space")
        if mine != space_text(theirs):
            raise ValueError(
                f"checkpoint {path} does not fit {where}: it was trained on {kind} space "
                f"{mine}, the env has {space_text(theirs)} (another scenario?)"
            )


def default_name(path: Path) -> str:
    """``rllib:<run>`` for ``runs/<run>/model``, else ``rllib:<run>/<checkpoint>``."""
    path = Path(path).resolve()
    if path.name == "model":
        return f"rllib:{path.parent.name}"
    return f"rllib:{path.parent.parent.name}/{path.name}"


class RLlibPolicy(DispatchPolicy):
    """An RLlib PPO checkpoint dispatching on ``Dispatch-v0`` (greedy, masked).

    Args:
        path: The checkpoint folder.
        name: Table name (default ``rllib:<run>``).

    Raises:
        FileNotFoundError: No such folder.
        ValueError: Not a dispatch checkpoint of this project.
    """

    def __init__(self, path: str | Path, name: str | None = None) -> None:
        self.path = Path(path)
        self.meta = read_meta(self.path)
        if self.meta.get("fleet"):
            raise ValueError(f"{path} is a fleet-env checkpoint; use it in evaluate-fleet")
        self.module = load_module(self.path, DISPATCH_MODULE)
        self.name = name or default_name(self.path)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Check that the checkpoint fits the env (``ValueError`` otherwise)."""
        self.check(env)

    def check(self, env: Any) -> None:
        """Check that the checkpoint fits the env (``ValueError`` otherwise); ``evaluate``
        calls it before the first episode."""
        self.action_space = env.action_space
        label = env.spec.id if getattr(env, "spec", None) is not None else "the env"
        _check_env(self.meta, self.path, env.observation_space, env.action_space, label)

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        """The greedy action among the UAVs ``info["action_mask"]`` allows."""
        batch = {k: v[None] for k, v in masked_observation(obs, info).items()}
        return int(greedy_actions(self.module, batch, self.action_space)[0])

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r})"


register_policy("rllib", RLlibPolicy, scheme=True)


class RLlibFlightPolicy(FlightPolicy):
    """An RLlib checkpoint of the fleet env's shared policy, acting for every live agent.

    Args:
        path: The checkpoint folder.
        name: Table name (default ``rllib:<run>``).
    """

    def __init__(self, path: str | Path, name: str | None = None) -> None:
        self.path = Path(path)
        self.meta = read_meta(self.path)
        if not self.meta.get("fleet"):
            raise ValueError(f"{path} is a dispatch-env checkpoint; use it in evaluate")
        self.module = load_module(self.path, FLEET_MODULE)
        self.name = name or default_name(self.path)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Check the spaces against the env's agents' (``ValueError`` otherwise)."""
        self.env = env
        self.check(env)

    def check(self, env: Any) -> None:
        """Check the spaces against the env's agents' (``ValueError`` otherwise);
        ``evaluate-fleet`` calls it before the first episode."""
        agent = env.possible_agents[0]
        self.action_space = env.action_space(agent)
        _check_env(
            self.meta,
            self.path,
            env.observation_space(agent),
            self.action_space,
            "uav_dispatch/Fleet-v0",
        )

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        """Every live agent's greedy action, predicted in one batch."""
        agents = list(self.env.agents)
        batch = np.stack([np.asarray(observations[a]) for a in agents])
        actions = greedy_actions(self.module, batch, self.action_space)
        return {agent: actions[i] for i, agent in enumerate(agents)}
