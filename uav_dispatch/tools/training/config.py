"""Training configs: rl-baselines3-zoo style hyperparameter files, resolved to a ``TrainSpec``.

One YAML file per algorithm (``configs/train/ppo.yml``, ``dqn.yml``, ``maskable_ppo.yml``,
``ppo_fleet.yml``). Its top-level keys are env ids or scenario names (the scenario file's stem,
``tiny`` for ``tiny``) plus a ``default:`` block; each block is a flat mapping::

    default:                      # applies to every env
      algo: ppo                   # ppo | dqn | maskable_ppo
      scenario: ../tiny.yaml      # scenario file, relative to this file (or --scenario)
      n_timesteps: 200000
      policy: MlpPolicy
      n_envs: 4
      learning_rate: lin_3e-4     # 'lin_<x>': linear decay from x to 0 (rl-zoo's notation)
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}
    uav_dispatch/Dispatch-v0:     # merged over default for this env id
      n_steps: 256
    hotspots:                     # then merged for this scenario
      n_timesteps: 500000

A block is merged key by key over the one before (``default``, then the env id's, then the
scenario's); the command line's ``--algo``, ``--timesteps``, ``--seed``, ``--n-envs`` and
``--vec`` (``vec_env``, or ``vec`` for ``sb3``/``native``) win over all. Keys in
:data:`RUN_KEYS` configure the run; every other key is a keyword of the algorithm's
constructor, checked against its signature. ``policy_kwargs`` is plain data:
``activation_fn`` is a name from :data:`ACTIVATIONS`, never evaluated code.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uav_dispatch.envs.config import check_dispatch_kwargs
from uav_dispatch.envs.fleet_config import check_fleet_kwargs
from uav_dispatch.envs.registry import ENV_IDS, PARALLEL_ENVS
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.learned import ALGOS, algo_class
from uav_dispatch.sim import checks
from uav_dispatch.sim.scenario_files import resolve_scenario
from uav_dispatch.sim.yaml_io import load_yaml

#: Keys of a block that configure the run rather than the algorithm, with their defaults.
RUN_KEYS: dict[str, Any] = {
    "algo": None,
    "scenario": None,
    "env_id": None,
    "env_kwargs": {},
    "n_timesteps": 100_000,
    "policy": "MlpPolicy",
    "n_envs": 1,
    "vec_env": "dummy",
    "vec": "sb3",
    "seed": 0,
    "eval_freq": 10_000,
    "n_eval_episodes": 10,
    "save_freq": 50_000,
}
#: ``policy_kwargs.activation_fn`` names -> ``torch.nn`` class names.
ACTIVATIONS: dict[str, str] = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "elu": "ELU",
    "leaky_relu": "LeakyReLU",
}
#: Constructor arguments the trainer sets itself (never from a config).
MANAGED_ARGS = (
    "self",
    "policy",
    "env",
    "seed",
    "device",
    "tensorboard_log",
    "verbose",
    "_init_setup_model",
)
VEC_ENVS = ("dummy", "subproc")
#: ``vec``: SB3's vector envs over single envs (``vec_env`` picks which), or the native
#: batched env (``uav_dispatch/tools/training/native_vec.py``).
VEC_KINDS = ("sb3", "native")
#: Hyperparameters that may be a ``lin_<x>`` schedule.
SCHEDULE_KEYS = ("learning_rate", "clip_range")
DEFAULT_ENV_ID = "uav_dispatch/Dispatch-v0"


@dataclasses.dataclass(frozen=True)
class TrainSpec:
    """Everything one training run needs, resolved (plain data: it is saved beside the run).

    Attributes:
        algo: A key of :data:`ALGOS`.
        env_id: ``uav_dispatch/Dispatch-v0``, another registered id, or the fleet env's id.
        scenario: The scenario file the env came from (``None``: the id's registered kwargs).
        env_kwargs: Keyword arguments of the env (scenario kwargs with ``env_kwargs`` on top).
        n_timesteps: Total environment steps to train for (a resumed run counts its old ones).
        policy: SB3 policy name (``MlpPolicy``, ``MultiInputPolicy``).
        n_envs: Parallel envs (fleet env: copies of the whole fleet; each agent is a slot).
        vec_env: ``dummy`` (one process) or ``subproc`` (one process per env).
        seed: Seed of the model and of env ``i`` (``seed + i``); eval envs use ``seed + 10000``.
        eval_freq: Environment steps between evaluations (0: none).
        n_eval_episodes: Episodes per evaluation.
        save_freq: Environment steps between checkpoints (0: none).
        hyperparams: Algorithm keyword arguments as written in the config.
        config_path: The hyperparameter file.
        blocks: The blocks merged, in order.
        vec: ``sb3`` (SB3's vector envs over single envs; SuperSuit's for the fleet env) or
            ``native`` (the batched env: ``DispatchVectorEnv``, or ``fleet_v0.vector_env``
            with every agent of every fleet one row).
    """

    algo: str
    env_id: str
    scenario: str | None
    env_kwargs: dict[str, Any]
    n_timesteps: int
    policy: str
    n_envs: int
    vec_env: str
    seed: int
    eval_freq: int
    n_eval_episodes: int
    save_freq: int
    hyperparams: dict[str, Any]
    config_path: str
    blocks: tuple[str, ...]
    vec: str = "sb3"

    @property
    def is_fleet(self) -> bool:
        """Whether the env is the PettingZoo fleet env (trained through SuperSuit)."""
        return self.env_id in PARALLEL_ENVS

    @property
    def scenario_name(self) -> str:
        """The scenario's stem, or the env id's name (``Dispatch-v0``)."""
        return Path(self.scenario).stem if self.scenario else self.env_id.rsplit("/", 1)[-1]

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.yaml``; :func:`spec_from_dict` reads it back."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def spec_from_dict(data: Mapping[str, Any]) -> TrainSpec:
    """The :class:`TrainSpec` saved by :meth:`TrainSpec.to_dict` (a run's ``config.yaml``)."""
    names = [f.name for f in dataclasses.fields(TrainSpec)]
    optional = {
        f.name for f in dataclasses.fields(TrainSpec) if f.default is not dataclasses.MISSING
    }
    missing = [n for n in names if n not in data and n not in optional]
    if missing:
        raise ValueError(f"run config lacks key(s) {missing}")
    values = {n: data[n] for n in names if n in data}
    values["blocks"] = tuple(values["blocks"])
    return TrainSpec(**values)


def read_blocks(path: Path) -> dict[str, dict[str, Any]]:
    """The blocks of a hyperparameter file (``FileNotFoundError``, ``ValueError`` when bad)."""
    if not path.exists() or path.is_dir():
        raise FileNotFoundError(f"training config {str(path)!r} not found")
    data = load_yaml(path)  # a FIFO or a device is refused there, by name
    if not isinstance(data, Mapping) or not data:
        raise ValueError(f"{path}: a training config is a mapping of env id / scenario -> block")
    for key, block in data.items():
        if not isinstance(block, Mapping):
            raise ValueError(f"{path}: block {key!r} must be a mapping, got {block!r}")
    return {str(key): dict(block) for key, block in data.items()}


def load_train_config(
    path: str | os.PathLike[str],
    *,
    scenario: str | os.PathLike[str] | None = None,
    **overrides: Any,
) -> TrainSpec:
    """Resolve a hyperparameter file into a :class:`TrainSpec` (checked: fails before training).

    Args:
        path: The YAML file.
        scenario: A scenario file that replaces the config's ``scenario`` (relative to cwd).
        **overrides: Run keys (``algo``, ``n_timesteps``, ``seed``, ``n_envs``, ``vec_env``)
            that win over the file; ``None`` values are ignored.

    Raises:
        FileNotFoundError: The config or scenario file is missing.
        ValueError: Unknown algorithm, env id, hyperparameter or run key; bad values.
    """
    path = Path(path)
    blocks = read_blocks(path)
    merged, used = dict(blocks.get("default", {})), ["default"] if "default" in blocks else []
    if scenario is not None:
        merged["scenario"] = str(scenario)
    elif isinstance(merged.get("scenario"), str):
        # A file beside the config, else a shipped scenario's name.
        beside = path.parent / merged["scenario"]
        merged["scenario"] = str(beside) if beside.is_file() else merged["scenario"]
    env_id, scenario_path, env_kwargs = _scenario(merged, path)
    for key in (env_id, Path(scenario_path).stem if scenario_path else None):
        if key in blocks and key != "default":
            block = dict(blocks[key])
            if isinstance(block.get("scenario"), str) and scenario is None:
                raise ValueError(f"{path}: 'scenario' may only be set in the default block")
            merged.update(block)
            used.append(key)
    merged.update({k: v for k, v in overrides.items() if v is not None})
    extra = merged.get("env_kwargs") or {}
    if not isinstance(extra, Mapping):
        raise ValueError(f"{path}: env_kwargs must be a mapping, got {extra!r}")
    env_kwargs = {**env_kwargs, **extra}
    _check_env_kwargs(env_id, env_kwargs, path)
    return _make_spec(merged, env_id, scenario_path, env_kwargs, path, tuple(used))


def _scenario(merged: Mapping[str, Any], path: Path) -> tuple[str, str | None, dict[str, Any]]:
    """``(env_id, scenario path, kwargs)`` from the merged ``scenario`` / ``env_id`` keys."""
    scenario = merged.get("scenario")
    env_id = merged.get("env_id")
    if scenario is None:
        env_id = env_id or DEFAULT_ENV_ID
        if env_id not in ENV_IDS and env_id not in PARALLEL_ENVS:
            known = [*ENV_IDS, *PARALLEL_ENVS]
            raise ValueError(f"{path}: unknown env id {env_id!r}; known ids: {known}")
        return env_id, None, {}
    scenario_path = resolve_scenario(scenario)
    file_id, kwargs = load_scenario(scenario_path)
    if env_id is not None and env_id != file_id:
        raise ValueError(f"{path}: env_id {env_id!r} but {scenario_path} is for {file_id!r}")
    return file_id, os.path.normpath(scenario_path), kwargs


def _check_env_kwargs(env_id: str, kwargs: Mapping[str, Any], path: Path) -> None:
    where = f"{path}: env_kwargs"
    if env_id in PARALLEL_ENVS:
        check_fleet_kwargs(kwargs, where)
    else:
        check_dispatch_kwargs(env_id, kwargs, where)


def _make_spec(merged, env_id, scenario, env_kwargs, path, used) -> TrainSpec:
    algo = merged.get("algo")
    if algo is None:
        raise ValueError(f"{path}: no 'algo' key (one of {', '.join(ALGOS)})")
    if algo not in ALGOS:
        raise ValueError(
            f"{path}: unknown algorithm {algo!r}; known algorithms: {', '.join(ALGOS)}"
        )
    run = {key: merged.get(key, default) for key, default in RUN_KEYS.items()}
    hyperparams = {k: v for k, v in merged.items() if k not in RUN_KEYS}
    check_hyperparams(algo, hyperparams, f"{path} [{' > '.join(used) or 'no block'}]")
    for key in ("n_timesteps", "n_envs", "n_eval_episodes"):
        _check_int(run[key], key, 1, path)
    for key in ("seed", "eval_freq", "save_freq"):
        _check_int(run[key], key, 0, path)
    if run["vec_env"] not in VEC_ENVS:
        raise ValueError(f"{path}: vec_env must be one of {VEC_ENVS}, got {run['vec_env']!r}")
    if run["vec"] not in VEC_KINDS:
        raise ValueError(f"{path}: vec must be one of {VEC_KINDS}, got {run['vec']!r}")
    if not isinstance(run["policy"], str):
        raise ValueError(f"{path}: policy must be an SB3 policy name, got {run['policy']!r}")
    return TrainSpec(
        algo=algo,
        env_id=env_id,
        scenario=scenario,
        env_kwargs=dict(env_kwargs),
        n_timesteps=int(run["n_timesteps"]),
        policy=run["policy"],
        n_envs=int(run["n_envs"]),
        vec_env=run["vec_env"],
        vec=run["vec"],
        seed=int(run["seed"]),
        eval_freq=int(run["eval_freq"]),
        n_eval_episodes=int(run["n_eval_episodes"]),
        save_freq=int(run["save_freq"]),
        hyperparams=hyperparams,
        config_path=str(path),
        blocks=used,
    )


def _check_int(value: Any, name: str, minimum: int, path: Path) -> None:
    try:
        checks.check_int(value, name, minimum)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def check_hyperparams(algo: str, hyperparams: Mapping[str, Any], where: str) -> None:
    """Every key must be a constructor argument of the algorithm (``ValueError`` otherwise)."""
    signature = inspect.signature(algo_class(algo).__init__)
    allowed = sorted(set(signature.parameters) - set(MANAGED_ARGS))
    unknown = sorted(set(hyperparams) - set(allowed))
    if unknown:
        raise ValueError(
            f"{where}: unknown {algo} hyperparameter(s) {unknown}; known: {', '.join(allowed)}"
        )
    for key, value in hyperparams.items():
        _check_type(key, value, signature.parameters[key].default, where)
        _check_range(key, value, where)
    build_hyperparams(hyperparams, where)


#: Hyperparameter -> (low, high, low included, high included); SB3 checks none of these
#: until ``learn`` runs, or never (a gamma of 2 trains, on nonsense).
HYPERPARAMETER_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "gamma": (0.0, 1.0, False, True),
    "gae_lambda": (0.0, 1.0, True, True),
    "learning_rate": (0.0, math.inf, False, False),
    "clip_range": (0.0, math.inf, False, False),
    "clip_range_vf": (0.0, math.inf, False, False),
    "ent_coef": (0.0, math.inf, True, False),
    "vf_coef": (0.0, math.inf, True, False),
    "max_grad_norm": (0.0, math.inf, False, False),
    "target_kl": (0.0, math.inf, False, False),
    "tau": (0.0, 1.0, False, True),
    "exploration_fraction": (0.0, 1.0, True, True),
    "exploration_initial_eps": (0.0, 1.0, True, True),
    "exploration_final_eps": (0.0, 1.0, True, True),
    "n_steps": (1, math.inf, True, False),
    "batch_size": (1, math.inf, True, False),
    "n_epochs": (1, math.inf, True, False),
    "buffer_size": (1, math.inf, True, False),
    "learning_starts": (0, math.inf, True, False),
    "target_update_interval": (1, math.inf, True, False),
}


def _check_range(key: str, value: Any, where: str) -> None:
    """A number within its :data:`HYPERPARAMETER_RANGES` entry (a schedule string, a
    ``None`` or another type is checked elsewhere)."""
    bounds = HYPERPARAMETER_RANGES.get(key)
    if bounds is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    low, high, low_in, high_in = bounds
    above = value >= low if low_in else value > low
    below = value <= high if high_in else value < high
    if not (math.isfinite(value) and above and below):
        span = f"{'[' if low_in else '('}{low:g}, {high:g}{']' if high_in else ')'}"
        raise ValueError(f"{where}: {key} must be in {span}, got {value!r}")


def _check_type(key: str, value: Any, default: Any, where: str) -> None:
    """A value must have its default's type (SB3 checks nothing until ``learn`` runs)."""
    if key in SCHEDULE_KEYS and isinstance(value, str):
        return  # checked by _schedule
    if key == "train_freq" and isinstance(value, list):
        value = value[0] if len(value) == 2 and isinstance(value[1], str) else None
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    expected = None
    if isinstance(default, bool):
        expected = None if isinstance(value, bool) else "true or false"
    elif isinstance(default, int):
        expected = None if number and isinstance(value, int) else "an integer"
    elif isinstance(default, float):
        expected = None if number else "a number"
    elif isinstance(default, str):
        expected = None if isinstance(value, str) else "a string"
    if expected is not None:
        raise ValueError(f"{where}: {key} must be {expected}, got {value!r}")


def build_hyperparams(hyperparams: Mapping[str, Any], where: str = "config") -> dict[str, Any]:
    """The constructor keywords: ``lin_<x>`` schedules and ``policy_kwargs`` made objects."""
    out = dict(hyperparams)
    for key in SCHEDULE_KEYS:
        if isinstance(out.get(key), str):
            out[key] = _schedule(out[key], f"{where}: {key}")
    if isinstance(out.get("train_freq"), list):
        out["train_freq"] = tuple(out["train_freq"])  # SB3 wants (n, "step" | "episode")
    if "policy_kwargs" in out:
        out["policy_kwargs"] = _policy_kwargs(out["policy_kwargs"], where)
    return out


def _schedule(text: str, where: str) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    prefix, _, number = text.partition("_")
    try:
        start = float(number)
    except ValueError:
        start = None
    if prefix != "lin" or start is None or start <= 0:
        raise ValueError(f"{where}: a schedule is 'lin_<positive number>', got {text!r}")
    return LinearSchedule(start=start, end=0.0, end_fraction=1.0)


def _policy_kwargs(value: Any, where: str) -> dict[str, Any]:
    import torch

    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: policy_kwargs must be a mapping, got {value!r}")
    out = dict(value)
    if "activation_fn" in out:
        name = out["activation_fn"]
        if name not in ACTIVATIONS:
            raise ValueError(
                f"{where}: policy_kwargs.activation_fn must be one of {list(ACTIVATIONS)}, "
                f"got {name!r}"
            )
        out["activation_fn"] = getattr(torch.nn, ACTIVATIONS[name])
    return out


def vec_overrides(flag: str | None) -> dict[str, str | None]:
    """The run keys of the command line's ``--vec``: ``dummy`` / ``subproc`` (SB3's vector
    env over single envs), ``sb3`` (the config's ``vec_env``) or ``native``."""
    if flag is None:
        return {"vec_env": None, "vec": None}
    if flag in VEC_ENVS:
        return {"vec_env": flag, "vec": "sb3"}
    if flag in VEC_KINDS:
        return {"vec_env": None, "vec": flag}
    raise ValueError(f"--vec must be one of {[*VEC_ENVS, *VEC_KINDS]}, got {flag!r}")
