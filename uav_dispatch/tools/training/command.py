"""``uav-dispatch train``: train a stable-baselines3 policy from a YAML hyperparameter file.

PPO, DQN and MaskablePPO (sb3-contrib, with the env's ``action_masks()``) on the dispatch
env; PPO with parameter sharing on the fleet env through SuperSuit. The hyperparameter files
(``configs/train/*.yml``) follow rl-baselines3-zoo: see :mod:`uav_dispatch.tools.training.config`.

Each run writes into one new folder ``<out>/<algo>-<scenario>-s<seed>`` (``-2``, ``-3``, ...
when taken; an explicit ``--name`` that exists is an error unless it is empty or
``--overwrite`` is given; a name is one folder inside ``--out``), never into an existing one,
and marks it as ``train``'s (``.uav-dispatch.json``, :mod:`uav_dispatch.tools.io`)::

    model.zip            the final model (written atomically)
    config.yaml          the resolved spec (algorithm, env kwargs, hyperparameters, run keys)
    run.json             command, steps, wall time, status, machine and library versions
    monitor/             SB3 Monitor CSVs of the training envs
    eval/                EvalCallback's evaluations.npz, best_model.zip, its monitor CSV
    checkpoints/         <algo>_<steps>_steps.zip (+ DQN replay buffers), each written atomically
    tb/                  TensorBoard logs
    learning_curve.png   training and evaluation return per incident against the oracle
    evaluation/          with --eval-episodes: the comparison with the baselines

``--resume runs/<run>/checkpoints/<algo>_<steps>_steps.zip`` continues a checkpoint into a new
run folder until the step count reaches ``n_timesteps`` (``reset_num_timesteps=False``);
``--resume runs/<run>`` takes that run's last complete checkpoint (temporary files of a save
cut short are deleted, incomplete zips skipped). Resuming a run whose ``run.json`` still says
``running`` (killed by SIGKILL, or still going) works, and says so.
Every input is checked before a folder is created.

Usage::

    uav-dispatch train --config configs/train/ppo.yml --scenario tiny \\
        --timesteps 50000 --seed 0 --n-envs 4 --vec subproc --out runs/
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import sys
from pathlib import Path

from uav_dispatch.policies.learned import check_spaces, detect_algorithm, load_model
from uav_dispatch.tools.distributed import require_ray
from uav_dispatch.tools.io import NAME_LIMIT, write_mark
from uav_dispatch.tools.options import MAX_EPISODES, check_count, out_folder
from uav_dispatch.tools.threads import add_threads_argument
from uav_dispatch.tools.training.checkpoints import (
    is_complete,
    last_checkpoint,
    remove_temporaries,
)
from uav_dispatch.tools.training.config import (
    ALGOS,
    VEC_ENVS,
    VEC_KINDS,
    TrainSpec,
    algo_class,
    build_hyperparams,
    load_train_config,
    vec_overrides,
)
from uav_dispatch.tools.training.envs import env_spaces, limit_threads, make_train_env
from uav_dispatch.tools.training.run import Resume, TrainResult, run_training

DESCRIPTION = "train a stable-baselines3 policy from a YAML config"


def check_resume(spec: TrainSpec, path: str | Path | None) -> Resume | None:
    """Check a checkpoint before anything is written: exists and is complete, same algorithm,
    same spaces, fewer steps than ``spec.n_timesteps``. A run folder stands for its last
    complete checkpoint.

    Raises:
        FileNotFoundError: No such file, or a run folder without a complete checkpoint.
        ValueError: An incomplete zip, another algorithm, another env's spaces, or nothing
            left to train.
    """
    if path is None:
        return None

    path, notes = _checkpoint_of(Path(path))
    if (path.parent.parent / "run.json").is_file():
        # A run killed while writing its report leaves e.g. ``.learning_curve.png.*.tmp.png``.
        remove_temporaries(path.parent.parent)
    algo = detect_algorithm(path)
    if algo != spec.algo:
        raise ValueError(f"checkpoint {path} is a {algo} model; the config trains {spec.algo}")
    model = load_model(path, algo)
    check_spaces(model, *env_spaces(spec), str(path), spec.scenario or spec.env_id)
    steps = int(model.num_timesteps)
    if steps >= spec.n_timesteps:
        raise ValueError(
            f"checkpoint {path} has {steps} steps, n_timesteps is {spec.n_timesteps}: "
            "nothing to resume (raise --timesteps)"
        )
    # CheckpointCallback's name for the replay buffer saved with this checkpoint.
    buffer = path.with_name(f"{algo}_replay_buffer_{steps}_steps.pkl")
    status = _source_status(path)
    if status == "running":
        notes.append(
            f"note: {path.parent.parent / 'run.json'} still says 'running' (the run was killed "
            "or is still going); resuming from its checkpoint"
        )
    notes.append(f"resuming from {path} ({steps} steps)")
    return Resume(path, steps, buffer if buffer.is_file() else None, status, "\n".join(notes))


def _checkpoint_of(path: Path) -> tuple[Path, list[str]]:
    """``path`` itself (a complete zip), or a run folder's last complete checkpoint."""
    if path.is_dir():
        folder = path / "checkpoints" if (path / "checkpoints").is_dir() else path
        found, skipped = last_checkpoint(folder)
        notes = [f"note: skipped incomplete checkpoint {p}" for p in skipped]
        if found is None:
            raise FileNotFoundError(f"--resume {str(path)!r}: no complete checkpoint in {folder}")
        return found, notes
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} not found")
    found, _ = last_checkpoint(path.parent)
    if not is_complete(path):
        other = f"; the last complete one there is {found}" if found else ""
        raise ValueError(
            f"checkpoint {path} is not a stable-baselines3 model file, or an incomplete one "
            f"(a save cut short?){other}"
        )
    return path, []


def _source_status(checkpoint: Path) -> str | None:
    """The ``status`` in the ``run.json`` of the run a checkpoint belongs to (if any)."""
    record = checkpoint.parent.parent / "run.json"
    try:
        return json.loads(record.read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def dry_build(spec: TrainSpec) -> None:
    """Build the model on one plain env, so a bad hyperparameter fails before any file."""
    env = make_train_env(spec, n_envs=1, vec_env="dummy")
    try:
        algo_class(spec.algo)(
            spec.policy, env, device="cpu", verbose=0, **build_hyperparams(spec.hyperparams)
        )
    except (TypeError, ValueError, AssertionError, KeyError, RuntimeError) as error:
        raise ValueError(f"{spec.config_path}: {spec.algo} rejects the config: {error}") from None
    finally:
        env.close()


def check_run_name(name: str, option: str = "--name") -> str:
    """A run folder name: one plain path component (no ``/``, ``..`` or ``.``), so that the
    run folder stays inside ``--out``, within the file system's 255-byte name limit."""
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{option} must be a non-empty folder name, got {name!r}")
    if name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
        raise ValueError(
            f"{option} {name!r} must be one folder name inside --out (no '/', '..' or '.')"
        )
    if len(os.fsencode(name)) > NAME_LIMIT:
        raise ValueError(f"{option} is {len(os.fsencode(name))} bytes long, over {NAME_LIMIT}")
    return name


def check_run_dir(
    out: str | Path,
    base: str,
    explicit: bool = False,
    overwrite: bool = False,
    keep: Path | None = None,
) -> Path:
    """Check, before any work, that a run folder ``out/base`` can be made; returns ``out``
    resolved (a link is followed once: the run goes into its target, the link stays).

    ``out`` is the parent folder of runs (anything may be in it; nothing there is touched).
    An explicit name that exists is refused unless it is an empty folder, or ``overwrite``
    (then the folder is replaced; never the one holding ``keep``, the checkpoint resumed).

    Raises:
        ValueError: A bad name, ``out`` or a parent is a file, or ``out/base`` is taken.
    """
    check_run_name(base)
    given = Path(out)
    if not str(out).strip():
        raise ValueError("--out is empty: give the parent folder of the runs")
    folder = Path(os.path.realpath(given))
    out_folder(folder, create=False)
    candidate = folder / base
    if explicit and (candidate.exists() or candidate.is_symlink()):
        if candidate.is_symlink() or not candidate.is_dir():
            raise ValueError(f"run folder {str(candidate)!r} exists and is not a folder")
        if keep is not None and Path(os.path.realpath(keep)).is_relative_to(candidate):
            raise ValueError(
                f"run folder {str(candidate)!r} holds the checkpoint --resume continues: "
                "choose another --name"
            )
        if any(candidate.iterdir()) and not overwrite:
            raise ValueError(
                f"run folder {str(candidate)!r} exists: choose another --name, or add "
                "--overwrite to replace it and everything in it"
            )
    return folder


def new_run_dir(
    out: str | Path, base: str, explicit: bool = False, overwrite: bool = False
) -> Path:
    """Create and return a new run folder ``out/base`` (``-2``, ``-3`` ... when taken), marked
    as ``train``'s (:func:`uav_dispatch.tools.io.write_mark`).

    Raises:
        ValueError: As :func:`check_run_dir`.
    """
    out = check_run_dir(out, base, explicit, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    for index in range(1, 10_000):
        candidate = out / (base if index == 1 else f"{base}-{index}")
        try:
            candidate.mkdir()
        except FileExistsError:
            if not explicit:
                continue
            # check_run_dir let it through: an empty folder, or --overwrite.
            if any(candidate.iterdir()):
                shutil.rmtree(candidate)
                candidate.mkdir()
        write_mark(candidate, "train", files=[])
        return candidate
    raise ValueError(f"too many runs named {base!r} in {out}")


def train(
    spec: TrainSpec,
    out: str | Path = "runs",
    *,
    name: str | None = None,
    resume: str | Path | None = None,
    progress: bool = False,
    threads: int = 1,
    eval_episodes: int = 0,
    overwrite: bool = False,
) -> TrainResult:
    """Train one run (see the module docstring for the folder it writes).

    Args:
        spec: The resolved spec (:func:`~uav_dispatch.tools.training.config.load_train_config`).
        out: Parent folder of the run folder.
        name: Run folder name (default ``<algo>-<scenario>-s<seed>``; must not exist).
        resume: A checkpoint to continue until ``spec.n_timesteps``.
        progress: Show SB3's progress bar.
        threads: torch and numba threads here and numba threads in env workers (see
            :func:`~uav_dispatch.tools.training.envs.limit_threads`).
        eval_episodes: After training, compare with the baselines on this many episodes.
        overwrite: An explicit ``name`` that exists is replaced (else refused).

    Raises:
        FileNotFoundError, ValueError: Bad input, before anything is written.
    """

    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    check_count(eval_episodes, "--eval-episodes", 0, MAX_EPISODES)
    if name is not None:
        check_run_name(name)
    checked = check_resume(spec, resume)
    fleet = "fleet-" if spec.is_fleet else ""
    base = name or f"{spec.algo}-{fleet}{spec.scenario_name}-s{spec.seed}"
    if checked is not None and name is None:
        base = f"{checked.path.parent.parent.name}-resume"
    keep = checked.path if checked is not None else None
    check_run_dir(out, base, explicit=name is not None, overwrite=overwrite, keep=keep)
    if checked is None:
        dry_build(spec)
    elif checked.note:
        print(checked.note, flush=True)
    run_dir = new_run_dir(out, base, explicit=name is not None, overwrite=overwrite)
    with limit_threads(threads):
        result = run_training(
            spec, run_dir, checked, progress=progress, eval_episodes=eval_episodes, threads=threads
        )
    write_mark(run_dir, "train")  # lists what the finished run wrote
    return result


# ---------------------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the train options to its subcommand parser."""
    parser.add_argument("--config", required=True, help="hyperparameters (configs/train/*.yml)")
    parser.add_argument("--scenario", help="scenario YAML, replaces the config's scenario")
    parser.add_argument("--algo", choices=list(ALGOS), help="override the config's algorithm")
    parser.add_argument("--timesteps", type=int, help="total environment steps (n_timesteps)")
    parser.add_argument("--seed", type=int, help="seed (default: the config's, else 0)")
    parser.add_argument("--n-envs", type=int, help="parallel envs (n_envs)")
    parser.add_argument(
        "--vec",
        choices=(*VEC_ENVS, *VEC_KINDS),
        help="vector env: dummy or subproc (SB3's, over single envs; sb3: the config's), "
        "native (the batched env of either kind, one numba call per step)",
    )
    parser.add_argument("--out", default="runs", help="parent folder of the run (./runs)")
    parser.add_argument(
        "--name",
        help="run folder name inside --out (default <algo>-<scenario>-s<seed>; must not exist)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run folder --name when it exists (deleting what is in it)",
    )
    parser.add_argument(
        "--resume",
        help="checkpoint .zip to continue (same config), or a run folder: its last complete one",
    )
    add_threads_argument(parser, default=1, help="torch and numba threads (default 1)")
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=20,
        help="compare with the baselines on this many episodes after training "
        "(default 20; 0: skip)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(parser)


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and the rllib backend's options
    (:mod:`uav_dispatch.tools.training.rllib_backend`)."""
    parser.add_argument(
        "--backend",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3 (stable-baselines3, default) or rllib (Ray RLlib: configs/train/rllib_*.yml)",
    )
    parser.add_argument(
        "--env-runners", type=int, help="rllib: sampling processes (num_env_runners)"
    )
    parser.add_argument(
        "--ray-address", help="rllib: Ray cluster address (default: a local Ray on this machine)"
    )


def run(args: argparse.Namespace) -> int:
    """Resolve the config, train, print where everything went."""
    if args.backend == "rllib":
        require_ray("--backend rllib")
        # By name: rllib_backend imports this module (new_run_dir), and needs the ray extra.
        return importlib.import_module("uav_dispatch.tools.training.rllib_backend").run(args)
    spec = load_train_config(
        args.config,
        scenario=args.scenario,
        algo=args.algo,
        n_timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        **vec_overrides(args.vec),
    )
    progress = not args.no_progress and sys.stderr.isatty()
    result = train(
        spec,
        args.out,
        name=args.name,
        resume=args.resume,
        progress=progress,
        threads=args.threads,
        eval_episodes=args.eval_episodes,
        overwrite=args.overwrite,
    )
    if result.table:
        print(result.table)
    print(f"run folder: {result.run_dir}")
    print(f"model: {result.model_path} ({result.num_timesteps} steps, {result.wall_seconds:.1f} s)")
    return 0
