"""Trained stable-baselines3 models as policies: ``make_policy("sb3:runs/<run>/model.zip")``.

Importing this module registers the ``"sb3"`` scheme of
:func:`uav_dispatch.policies.dispatch.make_policy`
(:class:`SB3Policy`, for ``uav_dispatch/Dispatch-v0``); the fleet env's counterpart is
:class:`SB3FlightPolicy` (``make_flight_policy("sb3:...")``).

The algorithm is read from the model file (its policy class), so one scheme loads PPO, DQN
and MaskablePPO models. A policy checks at ``reset(env)`` that the model's observation and
action spaces are the env's, and raises a ``ValueError`` naming both otherwise (a model
trained on another scenario). Actions are the model's deterministic ones, masked with
``info["action_mask"]`` for MaskablePPO.

Usage::

    uav-dispatch evaluate --config tiny \\
        --policies oracle,nearest_straight_line,sb3:runs/ppo-tiny-s0/model.zip --out results/
"""

from __future__ import annotations

import importlib
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from uav_dispatch.policies.dispatch import DispatchPolicy, register_policy
from uav_dispatch.policies.flight import FlightPolicy
from uav_dispatch.world.files import check_input_file

if TYPE_CHECKING:
    # Only for the annotation: SB3 (and torch) are imported on first use, not with this module.
    from stable_baselines3.common.base_class import BaseAlgorithm

#: Algorithm name -> (module, class). DQN needs ``Discrete`` actions; MaskablePPO the mask.
ALGOS: dict[str, tuple[str, str]] = {
    "ppo": ("stable_baselines3", "PPO"),
    "dqn": ("stable_baselines3", "DQN"),
    "maskable_ppo": ("sb3_contrib", "MaskablePPO"),
}

#: ``(policy class module, a key only that algorithm saves) -> algorithm`` (:data:`ALGOS`).
_POLICY_MODULES: tuple[tuple[str, str | None, str], ...] = (
    ("sb3_contrib.common.maskable.policies", None, "maskable_ppo"),
    ("stable_baselines3.dqn.policies", None, "dqn"),
    ("stable_baselines3.common.policies", "clip_range", "ppo"),
)


def algo_class(name: str) -> type[BaseAlgorithm]:
    """The SB3 class of an algorithm name (``ValueError`` listing the known names)."""
    if name not in ALGOS:
        raise ValueError(f"unknown algorithm {name!r}; known algorithms: {', '.join(ALGOS)}")
    module, cls = ALGOS[name]
    return getattr(importlib.import_module(module), cls)


#: The largest model file loaded (4 GiB) and the largest JSON ``data`` entry in it (64 MiB).
MAX_MODEL_BYTES = 4 * 1024**3
MAX_MODEL_DATA_BYTES = 64 * 1024**2


def _model_data(path: Path) -> dict[str, Any]:
    """The JSON ``data`` entry of an SB3 zip (no unpickling)."""
    if not path.exists():
        raise FileNotFoundError(f"model file {str(path)!r} not found")
    check_input_file(path, "model file", MAX_MODEL_BYTES)  # no FIFO, device or folder
    try:
        with zipfile.ZipFile(path) as archive:
            if archive.getinfo("data").file_size > MAX_MODEL_DATA_BYTES:
                raise ValueError(f"{path}: its 'data' entry is too large for a model file")
            return json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError):
        raise ValueError(f"{path} is not a stable-baselines3 model file (.zip)") from None


def detect_algorithm(path: str | Path) -> str:
    """The algorithm (``ppo``, ``dqn``, ``maskable_ppo``) that saved a model file.

    Raises:
        FileNotFoundError: No such file.
        ValueError: Not an SB3 model, or one of an algorithm not supported here.
    """
    path = Path(path)
    data = _model_data(path)
    policy = data.get("policy_class") if isinstance(data, dict) else None
    module = policy.get("__module__") if isinstance(policy, dict) else None
    for name, key, algo in _POLICY_MODULES:
        if module == name and (key is None or key in data):
            return algo
    raise ValueError(f"{path}: model of an unsupported algorithm (policy module {module!r})")


def load_model(path: str | Path, algo: str | None = None, env: Any = None) -> Any:
    """Load a model file with its algorithm's class (on the CPU).

    Args:
        path: The ``.zip``.
        algo: Expected algorithm (``ValueError`` if the file is another's); ``None``: any.
        env: Env to attach (resume); SB3 then checks the spaces.
    """
    path = Path(path)
    found = detect_algorithm(path)
    if algo is not None and found != algo:
        raise ValueError(f"{path} is a {found} model, not {algo}")
    cls = algo_class(found)
    try:
        return cls.load(path, env=env, device="cpu")
    except (ValueError, KeyError) as error:
        raise ValueError(f"{path}: cannot load ({error})".replace("\n", " ")) from None
    except Exception as error:
        # A damaged entry of the zip (policy.pth, pytorch_variables.pth) fails deep in torch's
        # unpickler with RuntimeError, EOFError, UnpicklingError...: all mean a bad file.
        # torch's messages run to a paragraph: its first sentence names the problem.
        detail = " ".join(str(error).split()).split(". ")[0][:160]
        raise ValueError(
            f"{path}: cannot load the model, the file is damaged ({type(error).__name__}: {detail})"
        ) from None


def space_text(space: Any) -> str:
    """A short description of a space: ``Box(float32, (15,))``, ``Discrete(3)``."""
    if isinstance(space, spaces.Box):
        return f"Box({space.dtype}, {space.shape})"
    if isinstance(space, spaces.Discrete):
        return f"Discrete({int(space.n)})"
    if isinstance(space, spaces.Dict):
        return "Dict(" + ", ".join(f"{k}: {space_text(v)}" for k, v in space.items()) + ")"
    return repr(space)


def check_spaces(model: Any, observation_space: Any, action_space: Any, what: str, where: str):
    """``ValueError`` unless the model's spaces equal the env's.

    Args:
        model: The SB3 model.
        observation_space: The env's (per agent for the fleet env).
        action_space: Likewise.
        what: The model, for the message (its path).
        where: The env, for the message (its id or scenario).
    """
    for kind, mine, theirs in (
        ("observation", model.observation_space, observation_space),
        ("action", model.action_space, action_space),
    ):
        if mine != theirs:
            raise ValueError(
                f"model {what} does not fit {where}: it was trained on {kind} space "
                f"{space_text(mine)}, the env has {space_text(theirs)} (another scenario?)"
            )


def default_name(path: Path) -> str:
    """``<run>`` for ``runs/<run>/model.zip``, else ``<run>/<stem>`` (a checkpoint)."""
    path = Path(path)
    run = next((p for p in path.parents if (p / "config.yaml").is_file()), path.parent)
    if path.stem == "model" and path.parent == run:
        return run.name
    return f"{run.name}/{path.stem}"


def _env_label(env: Any) -> str:
    spec = getattr(env, "spec", None)
    return spec.id if spec is not None else type(env.unwrapped).__name__


class SB3Policy(DispatchPolicy):
    """A trained SB3 model (PPO, DQN, MaskablePPO) dispatching on ``Dispatch-v0``.

    Args:
        path: The model ``.zip``.
        name: Table name (default: the run folder's name, see :func:`default_name`).
        deterministic: Greedy actions (the default, as ``evaluate`` wants).

    Raises:
        FileNotFoundError: No such file.
        ValueError: Not a model file this module can load.
    """

    def __init__(self, path: str | Path, name: str | None = None, deterministic: bool = True):
        self.path = Path(path)
        self.algo = detect_algorithm(self.path)
        self.model = load_model(self.path, self.algo)
        self.name = name or default_name(self.path)
        self.deterministic = bool(deterministic)
        self.masked = self.algo == "maskable_ppo"

    def check(self, env: Any) -> None:
        """Check that the model fits the env (``ValueError`` otherwise); ``evaluate`` calls it
        before the first episode."""
        check_spaces(
            self.model, env.observation_space, env.action_space, str(self.path), _env_label(env)
        )

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Check that the model fits the env (``ValueError`` otherwise)."""
        self.check(env)

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        """The model's action for ``obs`` (masked by ``info["action_mask"]`` if it learned so)."""
        if self.masked:
            mask = np.asarray(info["action_mask"], dtype=bool)
            action, _ = self.model.predict(obs, deterministic=self.deterministic, action_masks=mask)
        else:
            action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return int(np.asarray(action).reshape(()))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r})"


register_policy("sb3", SB3Policy, scheme=True)


class SB3FlightPolicy(FlightPolicy):
    """A model trained with parameter sharing on the fleet env, acting for every agent.

    Observations are stacked in agent order (SuperSuit's slot order) and predicted in one
    deterministic batch.

    Args:
        path: The model ``.zip``.
        name: Table name (default: the run folder's name).
    """

    def __init__(self, path: str | Path, name: str | None = None) -> None:
        self.path = Path(path)
        self.model = load_model(self.path, detect_algorithm(self.path))
        self.name = name or default_name(self.path)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Check the spaces against the env's agents' (``ValueError`` otherwise)."""
        self.env = env
        self.check(env)

    def check(self, env: Any) -> None:
        """Check the spaces against the env's agents' (``ValueError`` otherwise);
        ``evaluate-fleet`` calls it before the first episode."""
        agent = env.possible_agents[0]
        check_spaces(
            self.model,
            env.observation_space(agent),
            env.action_space(agent),
            str(self.path),
            "uav_dispatch/Fleet-v0",
        )

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        """Every live agent's deterministic action."""
        agents = list(self.env.agents)
        batch = np.stack([np.asarray(observations[a]) for a in agents])
        actions, _ = self.model.predict(batch, deterministic=True)
        return {agent: actions[i] for i, agent in enumerate(agents)}
