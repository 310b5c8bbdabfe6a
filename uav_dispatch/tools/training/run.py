"""One training run inside its (new, empty) run folder: envs, callbacks, ``learn``, outputs.

Called by :func:`uav_dispatch.tools.training.command.train` once every input is checked; see
:mod:`uav_dispatch.tools.training.command` for the folder layout.

``run.json`` says honestly how the run ended: ``"running"`` while it runs (and forever after
a SIGKILL, which nothing can record), ``"finished"``, ``"interrupted"`` (SIGINT or SIGTERM:
a final checkpoint is saved and named under ``"checkpoint"``) or ``"failed"`` (an exception:
its message under ``"error"``, and a final checkpoint when the model exists). ``"stage"``
says whether it stopped in ``"training"`` or in the ``"report"`` after it (then ``model.zip``
is complete). Every checkpoint and model file is written atomically
(:mod:`uav_dispatch.tools.training.checkpoints`).
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import yaml

from uav_dispatch.tools.io import write_json, write_text
from uav_dispatch.tools.machine import machine_info
from uav_dispatch.tools.signals import interruption
from uav_dispatch.tools.training.checkpoints import (
    AtomicCheckpointCallback,
    SaveBestCallback,
    save_checkpoint,
    save_model,
)
from uav_dispatch.tools.training.config import TrainSpec, algo_class, build_hyperparams
from uav_dispatch.tools.training.envs import make_eval_env, make_train_env
from uav_dispatch.tools.training.report import compare_run, oracle_reference, write_learning_curve

if TYPE_CHECKING:
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """What a finished run produced.

    Attributes:
        run_dir: The run folder.
        model_path: ``run_dir / "model.zip"``.
        num_timesteps: The model's step count (including a resumed checkpoint's).
        wall_seconds: Time spent in ``learn``.
        table: The comparison with the baselines as text (``None``: not asked for).
    """

    run_dir: Path
    model_path: Path
    num_timesteps: int
    wall_seconds: float
    table: str | None = None


@dataclasses.dataclass(frozen=True)
class Resume:
    """A checked checkpoint to continue: its path, step count, replay buffer (DQN), the
    status its own run recorded, and what to tell the user about it."""

    path: Path
    steps: int
    replay_buffer: Path | None
    source_status: str | None = None
    note: str = ""


#: Libraries whose versions every run records (beside
#: :func:`uav_dispatch.tools.machine.machine_info`).
LIBRARIES = (
    "stable_baselines3",
    "sb3_contrib",
    "torch",
    "gymnasium",
    "pettingzoo",
    "supersuit",
    "numpy",
    "uav_dispatch",
)


def library_versions() -> dict[str, str]:
    """``{library: version}`` of the training stack."""
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = str(importlib.import_module(name).__version__)
        except (ImportError, AttributeError):
            out[name] = "not installed"
    out["python"] = sys.version.split()[0]
    return out


__all__ = ["Resume", "TrainResult", "library_versions", "run_training", "save_model"]


def write_yaml(path: Path, data: Any) -> Path:
    """Plain data as YAML, atomically."""
    return write_text(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def _record(spec: TrainSpec, resume: Resume | None, threads: int, env_seed: int) -> dict:
    return {
        "status": "running",
        "command": list(sys.argv),
        "algo": spec.algo,
        "env_id": spec.env_id,
        "scenario": spec.scenario,
        "n_timesteps": spec.n_timesteps,
        "seed": spec.seed,
        "env_seed": env_seed,
        "resumed_from": None if resume is None else str(resume.path),
        "resumed_at_steps": None if resume is None else resume.steps,
        "resumed_source_status": None if resume is None else resume.source_status,
        "threads": threads,
        "started_at": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "versions": library_versions(),
        "machine": machine_info(),
    }


def _model(spec: TrainSpec, env: Any, run_dir: Path, resume: Resume | None) -> Any:
    cls = algo_class(spec.algo)
    tb = str(run_dir / "tb")
    if resume is None:
        return cls(
            spec.policy,
            env,
            seed=spec.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=tb,
            **build_hyperparams(spec.hyperparams),
        )
    model = cls.load(resume.path, env=env, device="cpu", tensorboard_log=tb)
    if resume.replay_buffer is not None:
        # CheckpointCallback saves a replay buffer only for DQN, an off-policy algorithm.
        cast("OffPolicyAlgorithm", model).load_replay_buffer(resume.replay_buffer)
    return model


def _callbacks(spec: TrainSpec, run_dir: Path, eval_env: Any, n_slots: int) -> list[BaseCallback]:
    from stable_baselines3.common.callbacks import EvalCallback

    callbacks: list[BaseCallback] = []
    if spec.save_freq:
        callbacks.append(
            AtomicCheckpointCallback(
                save_freq=max(spec.save_freq // n_slots, 1),
                save_path=str(run_dir / "checkpoints"),
                name_prefix=spec.algo,
                save_replay_buffer=spec.algo == "dqn",
            )
        )
    if eval_env is not None:
        from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback

        cls = MaskableEvalCallback if spec.algo == "maskable_ppo" else EvalCallback
        callbacks.append(
            cls(
                eval_env,
                n_eval_episodes=spec.n_eval_episodes,
                eval_freq=max(spec.eval_freq // n_slots, 1),
                log_path=str(run_dir / "eval"),
                # best_model.zip through an atomic save, not the callback's in-place one.
                callback_on_new_best=SaveBestCallback(run_dir / "eval" / "best_model.zip"),
                deterministic=True,
                verbose=0,
            )
        )
    return callbacks


def _learn(model: Any, spec: TrainSpec, resume: Resume | None, callbacks: list, progress: bool):
    remaining = spec.n_timesteps - (0 if resume is None else resume.steps)
    model.learn(
        total_timesteps=remaining,
        callback=callbacks,
        progress_bar=progress,
        reset_num_timesteps=resume is None,
        tb_log_name=spec.algo,
    )


def run_training(
    spec: TrainSpec,
    run_dir: Path,
    resume: Resume | None,
    *,
    progress: bool,
    eval_episodes: int,
    threads: int,
) -> TrainResult:
    """Train into ``run_dir`` (new and empty); see
    :func:`uav_dispatch.tools.training.command.train`."""

    env_seed = spec.seed + (0 if resume is None else resume.steps)
    record = _record(spec, resume, threads, env_seed)
    write_yaml(run_dir / "config.yaml", spec.to_dict())
    write_json(run_dir / "run.json", record)
    env = make_train_env(spec, seed=env_seed, monitor_dir=run_dir / "monitor", threads=threads)
    eval_env = make_eval_env(spec, run_dir / "eval") if spec.eval_freq else None
    start = time.perf_counter()
    model = None
    try:
        model = _model(spec, env, run_dir, resume)
        _learn(model, spec, resume, _callbacks(spec, run_dir, eval_env, env.num_envs), progress)
        wall = time.perf_counter() - start
        save_model(model, run_dir / "model.zip")
    except BaseException as error:
        _fail(run_dir, record, error, model, time.perf_counter() - start, "training")
        raise
    finally:
        env.close()
        if eval_env is not None:
            eval_env.close()
    record.update(
        num_timesteps=int(model.num_timesteps),
        wall_seconds=round(wall, 2),
        steps_per_second=round((model.num_timesteps - (resume.steps if resume else 0)) / wall, 1),
    )
    try:
        table = _finish(spec, run_dir, record, eval_episodes)
    except BaseException as error:
        _fail(run_dir, record, error, None, wall, "report")
        raise
    return TrainResult(run_dir, run_dir / "model.zip", int(model.num_timesteps), wall, table)


def _fail(
    run_dir: Path, record: dict, error: BaseException, model: Any, wall: float, stage: str
) -> None:
    """Record why the run stopped (``interrupted`` or ``failed``, the message, the stage), with
    a final checkpoint of ``model`` to resume from when there is one."""
    interrupted = interruption(error) is not None
    record.update(
        status="interrupted" if interrupted else "failed",
        stage=stage,
        error=_message(error),
        stopped_at=time.strftime("%Y-%m-%d %H:%M:%S %z"),
    )
    record.setdefault("wall_seconds", round(wall, 2))
    if model is not None and getattr(model, "num_timesteps", 0) > 0:
        try:
            path = save_checkpoint(
                model, run_dir / "checkpoints", record["algo"], record["algo"] == "dqn"
            )
            record["checkpoint"] = str(path)
        except Exception as save_error:  # the run's own error is the one to report
            record["checkpoint_error"] = _message(save_error)
    write_json(run_dir / "run.json", record)


def _message(error: BaseException) -> str:
    """One line naming the error: ``SIGTERM`` for an interruption, else type and message."""
    stop = interruption(error)
    if stop is not None:
        return getattr(stop, "name", "SIGINT")
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}"[:500] if text else type(error).__name__


def _finish(spec: TrainSpec, run_dir: Path, record: dict, eval_episodes: int) -> str | None:
    """Oracle reference, learning curve, optional comparison (its table is returned); then
    the final ``run.json``."""
    record["oracle_reference"] = oracle_reference(spec, episodes=max(spec.n_eval_episodes, 5))
    write_learning_curve(run_dir, record["oracle_reference"])
    table = None
    if eval_episodes:
        record["evaluation"], table = compare_run(run_dir, spec, eval_episodes)
    record.update(status="finished", finished_at=time.strftime("%Y-%m-%d %H:%M:%S %z"))
    write_json(run_dir / "run.json", record)
    return table
