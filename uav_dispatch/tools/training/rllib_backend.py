"""``uav-dispatch train --backend rllib``: RLlib PPO on ``Dispatch-v0`` and on the fleet env.

The config files (``configs/train/rllib_*.yml``) have the blocks of the SB3 ones (``default:``,
then the env id's, then the scenario's, merged key by key; see
:mod:`uav_dispatch.tools.training.config`); their keys are the run keys of :data:`RUN_KEYS`,
``training:`` (keywords of RLlib's ``PPOConfig.training``) and ``model:`` (fields of RLlib's
``DefaultModelConfig``), both checked against RLlib before anything runs.

- ``Dispatch-v0``: the env is wrapped by
  :class:`~uav_dispatch.policies.rllib_policy.MaskedDispatchEnv` and trained with RLlib's
  action-masking RLModule (``ray.rllib.examples.rl_modules.classes.action_masking_rlm``),
  whose logits are masked by ``info["action_mask"]``.
- The fleet env (PettingZoo Parallel) goes through RLlib's ``ParallelPettingZooEnv``; every
  UAV maps to the one module ``shared`` (parameter sharing, like the SB3 fleet runs).

Steps are env steps (fleet: one step moves every UAV; ``run.json`` also counts agent steps).
Ray starts on this machine (``ray.init()``) unless ``--ray-address`` names a cluster;
``num_env_runners`` (``--env-runners``) sampling processes, 0: sampling in this process.

The run folder is the SB3 run's (see :mod:`uav_dispatch.tools.training.command`), with RLlib
checkpoints (folders) in place of the ``.zip`` files::

    model/                      the final checkpoint (evaluate with --policies rllib:<run>/model)
    config.yaml                 the resolved spec (backend: rllib)
    run.json                    command, steps, wall time, status, machine and versions
    logs/progress.csv           one row per training iteration (steps, returns, steps/s)
    checkpoints/ppo_<steps>_steps/   every save_freq env steps
    learning_curve.png          training return per decision (per agent: fleet) vs the oracle
    evaluation/                 with --eval-episodes: the comparison with the baselines

``--resume runs/<run>/checkpoints/ppo_<steps>_steps`` continues a checkpoint into a new folder
until ``n_timesteps``. Every checkpoint folder appears whole (written beside, then renamed).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import inspect
import json
import os
import shutil
import sys
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, cast

import gymnasium as gym

from uav_dispatch import fleet_v0
from uav_dispatch.envs.config import check_dispatch_kwargs
from uav_dispatch.envs.fleet_config import check_fleet_kwargs
from uav_dispatch.envs.registry import PARALLEL_ENVS
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.learned import space_text
from uav_dispatch.policies.rllib_policy import (
    DISPATCH_MODULE,
    FLEET_MODULE,
    META_FILE,
    MaskedDispatchEnv,
    read_meta,
)
from uav_dispatch.sim import checks
from uav_dispatch.sim.scenario_files import resolve_scenario
from uav_dispatch.tools.distributed import check_address, connect
from uav_dispatch.tools.evaluation.evaluate import evaluate, format_table, write_outputs
from uav_dispatch.tools.evaluation.fleet import compare_fleet, format_fleet_table
from uav_dispatch.tools.io import save_figure, write_csv, write_json, write_mark
from uav_dispatch.tools.machine import machine_info
from uav_dispatch.tools.options import MAX_EPISODES, check_count
from uav_dispatch.tools.signals import interruption
from uav_dispatch.tools.training.command import check_run_dir, new_run_dir
from uav_dispatch.tools.training.config import read_blocks
from uav_dispatch.tools.training.envs import env_spaces, limit_threads
from uav_dispatch.tools.training.report import (
    COMPARE_SEED,
    DISPATCH_BASELINES,
    oracle_reference,
    zoom,
)
from uav_dispatch.tools.training.run import library_versions, write_yaml

#: Run keys of a block, with their defaults (``training`` and ``model`` go to RLlib).
RUN_KEYS: dict[str, Any] = {
    "algo": "ppo",
    "scenario": None,
    "env_id": None,
    "env_kwargs": {},
    "n_timesteps": 100_000,
    "seed": 0,
    "num_env_runners": 0,
    "num_envs_per_env_runner": 1,
    "save_freq": 50_000,
    "n_eval_episodes": 10,
    "training": {},
    "model": {},
}
ALGOS = ("ppo",)
#: Registered env names (RLlib's env registry).
DISPATCH_ENV, FLEET_ENV = "uav_dispatch_masked", "uav_dispatch_fleet"
PROGRESS_FIELDS = (
    "iteration",
    "env_steps",
    "agent_steps",
    "episodes",
    "episode_return_mean",
    "episode_len_mean",
    "seconds",
    "env_steps_per_second",
)


@dataclasses.dataclass(frozen=True)
class RLlibSpec:
    """One RLlib run, resolved (plain data, saved as the run's ``config.yaml``).

    Attributes:
        algo: ``ppo``.
        env_id: ``uav_dispatch/Dispatch-v0`` or the fleet env's id.
        scenario: The scenario file (``None``: the id's registered kwargs).
        env_kwargs: The env's keyword arguments (scenario kwargs with ``env_kwargs`` on top).
        n_timesteps: Env steps to train for (a resumed run counts its old ones).
        seed: RLlib's seed (``debugging(seed=...)``: modules and env runners).
        num_env_runners: Sampling processes (0: sample in the driver).
        num_envs_per_env_runner: Envs each sampler steps.
        save_freq: Env steps between checkpoints (0: none).
        n_eval_episodes: Episodes of the oracle's reference return.
        training: ``PPOConfig.training`` keywords.
        model: ``DefaultModelConfig`` fields.
        config_path: The file.
        blocks: The blocks merged, in order.
    """

    algo: str
    env_id: str
    scenario: str | None
    env_kwargs: dict[str, Any]
    n_timesteps: int
    seed: int
    num_env_runners: int
    num_envs_per_env_runner: int
    save_freq: int
    n_eval_episodes: int
    training: dict[str, Any]
    model: dict[str, Any]
    config_path: str
    blocks: tuple[str, ...]

    @property
    def is_fleet(self) -> bool:
        """Whether the env is the PettingZoo fleet env."""
        return self.env_id in PARALLEL_ENVS

    @property
    def scenario_name(self) -> str:
        """The scenario's stem, or the env id's name."""
        return Path(self.scenario).stem if self.scenario else self.env_id.rsplit("/", 1)[-1]

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.yaml`` (with ``backend: rllib``)."""
        data = json.loads(json.dumps(dataclasses.asdict(self)))
        return {"backend": "rllib", **data}


# ---------------------------------------------------------------------------- config
def load_rllib_config(
    path: str | os.PathLike[str], *, scenario: str | None = None, **overrides: Any
) -> RLlibSpec:
    """Resolve an RLlib config file (checked against RLlib: fails before anything runs).

    Args:
        path: The YAML file.
        scenario: Replaces the config's scenario (relative to cwd, or a shipped name).
        **overrides: ``n_timesteps``, ``seed``, ``num_env_runners`` (``None``: the file's).

    Raises:
        FileNotFoundError: The config or scenario file is missing.
        ValueError: Unknown keys, RLlib options or env kwargs; bad values.
    """
    path = Path(path)
    blocks = read_blocks(path)
    merged = {**RUN_KEYS, **blocks.get("default", {})}
    used = ["default"] if "default" in blocks else []
    if scenario is not None:
        merged["scenario"] = str(scenario)
    elif isinstance(merged.get("scenario"), str):
        beside = path.parent / merged["scenario"]
        merged["scenario"] = str(beside) if beside.is_file() else merged["scenario"]
    if merged["scenario"] is None:
        raise ValueError(f"{path}: no 'scenario' (a shipped scenario name or a YAML file)")
    scenario_path = resolve_scenario(merged["scenario"])
    env_id, env_kwargs = load_scenario(scenario_path)
    for key in (env_id, Path(scenario_path).stem):
        if key in blocks and key != "default":
            merged.update(blocks[key])
            used.append(key)
    merged.update({k: v for k, v in overrides.items() if v is not None})
    unknown = sorted(set(merged) - set(RUN_KEYS))
    if unknown:
        raise ValueError(
            f"{path}: unknown key(s) {unknown}; known: {', '.join(RUN_KEYS)} "
            "(RLlib options go under training: and model:)"
        )
    env_kwargs = {**env_kwargs, **_mapping(merged["env_kwargs"], "env_kwargs", path)}
    where = f"{path}: env_kwargs"
    if env_id in PARALLEL_ENVS:
        check_fleet_kwargs(env_kwargs, where)
    else:
        check_dispatch_kwargs(env_id, env_kwargs, where)
    return _make_spec(merged, env_id, os.path.normpath(scenario_path), env_kwargs, path, used)


def _mapping(value: Any, name: str, path: Path) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{path}: {name} must be a mapping, got {value!r}")
    return dict(value)


def _make_spec(merged, env_id, scenario, env_kwargs, path, used) -> RLlibSpec:
    if merged["algo"] not in ALGOS:
        algos = ", ".join(ALGOS)
        raise ValueError(f"{path}: the rllib backend trains {algos}, got {merged['algo']!r}")
    for key, minimum in (("n_timesteps", 1), ("n_eval_episodes", 1), ("seed", 0),
                         ("num_env_runners", 0), ("num_envs_per_env_runner", 1),
                         ("save_freq", 0)):  # fmt: skip
        try:
            checks.check_int(merged[key], key, minimum)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{path}: {error}") from None
    training = _mapping(merged["training"], "training", path)
    model = _mapping(merged["model"], "model", path)
    check_rllib_options(training, model, f"{path} [{' > '.join(used)}]")
    return RLlibSpec(
        algo=merged["algo"],
        env_id=env_id,
        scenario=scenario,
        env_kwargs=env_kwargs,
        n_timesteps=int(merged["n_timesteps"]),
        seed=int(merged["seed"]),
        num_env_runners=int(merged["num_env_runners"]),
        num_envs_per_env_runner=int(merged["num_envs_per_env_runner"]),
        save_freq=int(merged["save_freq"]),
        n_eval_episodes=int(merged["n_eval_episodes"]),
        training=training,
        model=model,
        config_path=str(path),
        blocks=tuple(used),
    )


def check_rllib_options(training: Mapping[str, Any], model: Mapping[str, Any], where: str):
    """Every ``training`` key must be a ``PPOConfig.training`` keyword and every ``model`` key
    a ``DefaultModelConfig`` field (``ValueError`` listing the known ones otherwise)."""
    # Imported here: RLlib is the optional `ray` extra and takes seconds to import.
    from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    # PPOConfig.training passes its **kwargs on to AlgorithmConfig.training (lr, gamma, ...).
    allowed = {
        name
        for method in (PPOConfig.training, AlgorithmConfig.training)
        for name in inspect.signature(method).parameters
    } - {"self", "kwargs"}
    fields = {f.name for f in dataclasses.fields(DefaultModelConfig)}
    for kind, given, known in (("training", training, allowed), ("model", model, fields)):
        unknown = sorted(set(given) - known)
        if unknown:
            raise ValueError(
                f"{where}: unknown RLlib {kind} option(s) {unknown}; known: "
                f"{', '.join(sorted(known))}"
            )


# ---------------------------------------------------------------------------- envs
def make_rllib_env(env_config: Mapping[str, Any]) -> Any:
    """The env RLlib samples from (module level: env runners import it by name)."""
    kwargs = dict(env_config["env_kwargs"])
    if env_config["fleet"]:
        # Imported here: RLlib is the optional `ray` extra.
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

        return ParallelPettingZooEnv(fleet_v0.parallel_env(**kwargs))
    return MaskedDispatchEnv(gym.make(env_config["env_id"], disable_env_checker=True, **kwargs))


def shared_policy(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    """Every UAV flies with the one shared module."""
    return FLEET_MODULE


def build_algorithm(spec: RLlibSpec) -> Any:
    """RLlib's PPO for the spec (Ray must be running); ``ValueError`` if RLlib rejects it."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.examples.rl_modules.classes.action_masking_rlm import (
        ActionMaskingTorchRLModule,
    )
    from ray.tune.registry import register_env

    name = FLEET_ENV if spec.is_fleet else DISPATCH_ENV
    register_env(name, make_rllib_env)
    env_config = {"env_id": spec.env_id, "env_kwargs": spec.env_kwargs, "fleet": spec.is_fleet}
    config = (
        PPOConfig()
        .environment(name, env_config=env_config)
        .env_runners(
            num_env_runners=spec.num_env_runners,
            num_envs_per_env_runner=spec.num_envs_per_env_runner,
        )
        .learners(num_learners=0)
        .debugging(seed=spec.seed)
        .reporting(metrics_num_episodes_for_smoothing=20)
    )
    if spec.is_fleet:
        config = config.multi_agent(policies={FLEET_MODULE}, policy_mapping_fn=shared_policy)
        config = config.rl_module(model_config=dict(spec.model))
    else:
        module = RLModuleSpec(module_class=ActionMaskingTorchRLModule, model_config=spec.model)
        config = config.rl_module(rl_module_spec=module)
    try:
        config = config.training(**spec.training)
        return config.build_algo()
    except (TypeError, ValueError, KeyError, AssertionError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
        raise ValueError(f"{spec.config_path}: RLlib rejects the config: {message}") from None


# ---------------------------------------------------------------------------- checkpoints
def spaces_of(spec: RLlibSpec) -> dict[str, str]:
    """The (per agent) spaces a checkpoint of the spec acts in, as text."""
    observation, action = env_spaces(cast("Any", spec))
    return {"observation_space": space_text(observation), "action_space": space_text(action)}


def save_checkpoint(algo: Any, path: Path, spec: RLlibSpec, steps: int) -> Path:
    """``algo.save_to_path`` into ``path`` (a new folder), with ``uav_dispatch.json``; the
    folder appears only when complete (written beside it, then renamed)."""
    temporary = path.with_name(f".{path.name}.tmp")
    shutil.rmtree(temporary, ignore_errors=True)
    algo.save_to_path(str(temporary.resolve()))
    meta = {"backend": "rllib", "algo": spec.algo, "env_id": spec.env_id,
            "scenario": spec.scenario, "fleet": spec.is_fleet, "steps": steps,
            "module": FLEET_MODULE if spec.is_fleet else DISPATCH_MODULE,
            **spaces_of(spec), "config": spec.to_dict()}  # fmt: skip
    write_json(temporary / META_FILE, meta)
    if path.exists():
        shutil.rmtree(path)
    os.replace(temporary, path)
    return path


@dataclasses.dataclass(frozen=True)
class RLlibResume:
    """A checked checkpoint to continue."""

    path: Path
    steps: int


def check_resume(spec: RLlibSpec, path: str | Path | None) -> RLlibResume | None:
    """Check a checkpoint before anything is written: this project's, same env and spaces,
    fewer steps than ``n_timesteps`` (``FileNotFoundError`` / ``ValueError`` otherwise)."""
    if path is None:
        return None
    meta = read_meta(path)
    wanted = spaces_of(spec)
    if meta.get("env_id") != spec.env_id or {k: meta.get(k) for k in wanted} != wanted:
        raise ValueError(
            f"checkpoint {path} was trained on {meta.get('env_id')} "
            f"({meta.get('observation_space')}), not on this config's env"
        )
    steps = int(meta["steps"])
    if steps >= spec.n_timesteps:
        raise ValueError(
            f"checkpoint {path} has {steps} steps, n_timesteps is {spec.n_timesteps}: "
            "nothing to resume (raise --timesteps)"
        )
    return RLlibResume(Path(path), steps)


# ---------------------------------------------------------------------------- training
@dataclasses.dataclass(frozen=True)
class RLlibResult:
    """What a finished run produced (``model_path``: the final checkpoint folder)."""

    run_dir: Path
    model_path: Path
    num_timesteps: int
    wall_seconds: float
    table: str | None = None


def train_rllib(
    spec: RLlibSpec,
    out: str | Path = "runs",
    *,
    name: str | None = None,
    resume: str | Path | None = None,
    threads: int = 1,
    eval_episodes: int = 0,
    address: str | None = None,
    overwrite: bool = False,
) -> RLlibResult:
    """Train one RLlib run (see the module docstring for its folder).

    Raises:
        FileNotFoundError, ValueError: Bad input, before the run folder is created.
    """
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    check_count(eval_episodes, "--eval-episodes", 0, MAX_EPISODES)
    address = check_address(address)
    checked = check_resume(spec, resume)
    fleet = "fleet-" if spec.is_fleet else ""
    base = name or f"rllib_{spec.algo}-{fleet}{spec.scenario_name}-s{spec.seed}"
    if checked is not None and name is None:
        base = f"{checked.path.resolve().parent.parent.name}-resume"
    keep = checked.path if checked is not None else None
    check_run_dir(out, base, explicit=name is not None, overwrite=overwrite, keep=keep)
    with limit_threads(threads), _ray_session(address):
        algo = build_algorithm(spec)
        try:
            if checked is not None:
                algo.restore_from_path(str(checked.path.resolve()))
            run_dir = new_run_dir(out, base, explicit=name is not None, overwrite=overwrite)
            for folder in ("logs", "checkpoints"):
                (run_dir / folder).mkdir()
            record = _record(spec, checked, threads, address)
            write_yaml(run_dir / "config.yaml", spec.to_dict())
            write_json(run_dir / "run.json", record)
            steps, wall = _train_loop(algo, spec, run_dir, record, checked)
            model = save_checkpoint(algo, run_dir / "model", spec, steps)
        finally:
            algo.stop()
    table = _finish(spec, run_dir, record, eval_episodes, model)
    write_mark(run_dir, "train")  # lists what the finished run wrote
    return RLlibResult(run_dir, model, steps, wall, table)


@contextlib.contextmanager
def _ray_session(address: str | None) -> Iterator[None]:
    import ray

    started = connect(ray, address)
    try:
        yield
    finally:
        if started:
            ray.shutdown()


def _record(spec: RLlibSpec, resume: RLlibResume | None, threads: int, address) -> dict:
    import ray

    return {
        "status": "running",
        "backend": "rllib",
        "command": list(sys.argv),
        "algo": spec.algo,
        "env_id": spec.env_id,
        "scenario": spec.scenario,
        "n_timesteps": spec.n_timesteps,
        "seed": spec.seed,
        "num_env_runners": spec.num_env_runners,
        "num_envs_per_env_runner": spec.num_envs_per_env_runner,
        "ray_address": address or "local",
        "ray_cluster_cpus": ray.cluster_resources().get("CPU"),
        "resumed_from": None if resume is None else str(resume.path),
        "resumed_at_steps": None if resume is None else resume.steps,
        "threads": threads,
        "started_at": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "versions": {**library_versions(), "ray": ray.__version__},
        "machine": machine_info(),
    }


def _train_loop(algo, spec, run_dir, record, resume) -> tuple[int, float]:
    steps = agent_steps = 0 if resume is None else resume.steps
    progress: list[dict[str, Any]] = []
    next_save = _next_multiple(steps, spec.save_freq)
    start = time.perf_counter()
    try:
        while steps < spec.n_timesteps:
            tick = time.perf_counter()
            runners = algo.train()["env_runners"]
            seconds = time.perf_counter() - tick
            steps += int(runners.get("num_env_steps_sampled", 0))
            agent_steps += _agent_steps(runners)
            progress.append(_progress_row(len(progress) + 1, steps, agent_steps, runners, seconds))
            write_csv(run_dir / "logs" / "progress.csv", progress, PROGRESS_FIELDS)
            if spec.save_freq and steps >= next_save:
                save_checkpoint(algo, run_dir / "checkpoints" / f"ppo_{steps}_steps", spec, steps)
                next_save = _next_multiple(steps, spec.save_freq)
    except BaseException as error:
        _fail(algo, spec, run_dir, record, error, steps, time.perf_counter() - start)
        raise
    wall = time.perf_counter() - start
    trained = steps - (0 if resume is None else resume.steps)
    record.update(
        status="finished",
        num_timesteps=steps,
        agent_steps=agent_steps,
        iterations=len(progress),
        wall_seconds=round(wall, 2),
        steps_per_second=round(trained / wall, 1),
        finished_at=time.strftime("%Y-%m-%d %H:%M:%S %z"),
    )
    write_json(run_dir / "run.json", record)
    return steps, wall


def _agent_steps(runners: Mapping[str, Any]) -> int:
    """Agent steps of one iteration (RLlib counts them per agent id for a multi-agent env)."""
    counts = runners.get("num_agent_steps_sampled")
    if isinstance(counts, Mapping):
        return int(sum(counts.values()))
    return int(runners.get("num_env_steps_sampled", 0))


def _next_multiple(steps: int, every: int) -> int:
    return (steps // every + 1) * every if every else 0


def _progress_row(iteration, steps, agent_steps, runners, seconds) -> dict[str, Any]:
    sampled = int(runners.get("num_env_steps_sampled", 0))
    return {
        "iteration": iteration,
        "env_steps": steps,
        "agent_steps": agent_steps,
        "episodes": int(runners.get("num_episodes_lifetime", 0)),
        "episode_return_mean": float(runners.get("episode_return_mean", float("nan"))),
        "episode_len_mean": float(runners.get("episode_len_mean", float("nan"))),
        "seconds": round(seconds, 4),
        "env_steps_per_second": round(sampled / seconds, 1) if seconds > 0 else None,
    }


def _fail(algo, spec, run_dir, record, error, steps, wall) -> None:
    """Record why the run stopped; an interrupted run leaves a checkpoint to resume."""
    interrupted = interruption(error) is not None
    record.update(
        status="interrupted" if interrupted else "failed",
        error=repr(error)[:500],
        num_timesteps=steps,
        wall_seconds=round(wall, 2),
    )
    if interrupted and steps:
        path = run_dir / "checkpoints" / f"ppo_{steps}_steps"
        record["checkpoint"] = str(save_checkpoint(algo, path, spec, steps))
    write_json(run_dir / "run.json", record)


# ---------------------------------------------------------------------------- reports
def _finish(spec, run_dir, record, eval_episodes, model) -> str | None:
    # oracle_reference reads only the env id, kwargs, seed and is_fleet of its spec.
    reference = oracle_reference(cast("Any", spec), episodes=max(spec.n_eval_episodes, 5))
    record["oracle_reference"] = reference
    write_json(run_dir / "run.json", record)
    write_learning_curve(run_dir, reference, _agents(spec))
    if not eval_episodes:
        return None
    record["evaluation"], table = compare_checkpoint(model, spec, eval_episodes)
    write_json(run_dir / "run.json", record)
    return table


def compare_checkpoint(
    model: Path, spec: RLlibSpec, episodes: int, seed: int = COMPARE_SEED
) -> tuple[list[dict[str, Any]], str]:
    """The checkpoint against the baselines on the same paired seeds, written into
    ``<run>/evaluation`` (as an SB3 run's comparison)."""
    out = model.parent / "evaluation"
    policy = f"rllib:{model}"
    if spec.is_fleet:
        names = ["oracle_flight", "straight_line", policy]
        summary = compare_fleet(spec.env_kwargs, names, episodes, seed, out)
        return summary, format_fleet_table(summary)
    result = evaluate(spec.env_id, spec.env_kwargs, [*DISPATCH_BASELINES, policy], episodes, seed)
    write_outputs(result, out, {"model": str(model), "scenario": spec.scenario})
    return result.summary(), format_table(result)


def _agents(spec: RLlibSpec) -> int:
    if not spec.is_fleet:
        return 1
    env = fleet_v0.parallel_env(**spec.env_kwargs)
    try:
        return len(env.possible_agents)
    finally:
        env.close()


def write_learning_curve(run_dir: Path, reference: Mapping[str, Any], agents: int = 1) -> Path:
    """``learning_curve.png`` from ``logs/progress.csv`` with the oracle's level (fleet: the
    return per agent, RLlib's episode return summed over ``agents``, divided by them)."""
    # Imported here: matplotlib loads slowly and only this report draws.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with (run_dir / "logs" / "progress.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    fleet = reference.get("per") == "agent"
    x = [int(r["env_steps"]) for r in rows]
    per = [agents if fleet else max(float(r["episode_len_mean"]), 1.0) for r in rows]
    y = [float(r["episode_return_mean"]) / p for r, p in zip(rows, per, strict=True)]
    figure = Figure(figsize=(6.4, 3.8), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    ax.plot(x, y, "o-", ms=3, lw=1.2, label="training (RLlib, mean of the last 20 episodes)")
    level = reference["episode_return"] if fleet else reference["return_per_step"]
    ax.axhline(level, color="black", ls="--", lw=1, label=f"{reference['policy']} (reference)")
    zoom(ax, level)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return per agent and episode" if fleet else "return per decision")
    ax.set_title(run_dir.name, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return save_figure(figure, run_dir / "learning_curve.png", dpi=110)


# ---------------------------------------------------------------------------- command line
def run(args: argparse.Namespace) -> int:
    """``uav-dispatch train --backend rllib``: resolve, train, print where everything went."""
    for option, value in (("--algo", args.algo), ("--n-envs", args.n_envs), ("--vec", args.vec)):
        if value is not None:
            raise ValueError(f"{option} is an sb3 option; the rllib config sets its own")
    spec = load_rllib_config(
        args.config,
        scenario=args.scenario,
        n_timesteps=args.timesteps,
        seed=args.seed,
        num_env_runners=args.env_runners,
    )
    result = train_rllib(
        spec,
        args.out,
        name=args.name,
        resume=args.resume,
        threads=args.threads,
        eval_episodes=args.eval_episodes,
        address=args.ray_address,
        overwrite=args.overwrite,
    )
    if result.table:
        print(result.table)
    print(f"run folder: {result.run_dir}")
    print(
        f"model: {result.model_path} ({result.num_timesteps} steps, "
        f"{result.wall_seconds:.1f} s); evaluate with --policies rllib:{result.model_path}"
    )
    return 0
