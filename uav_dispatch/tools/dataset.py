"""``uav-dispatch dataset``: record a policy's episodes as a Minari dataset (offline RL data).

Episode ``i`` is reset with seed ``seed + i`` (as in ``evaluate``) and played by the policy;
every step's observation, action, reward, termination and truncation is kept, with two small
infos per step (``etas``: the candidates' arrival times, ``action_mask``), in a `Minari
<https://minari.farama.org>`_ dataset (hdf5 storage), the Farama standard for offline RL.
The ``hindsight`` policy solves each episode from its seed and replays the plan (its actions
are the clairvoyant optimum's; ``--hindsight-time-limit`` per episode): the data for imitation
learning (``docs/imitation.md``). Each episode's Minari ``seed`` is its reset seed.

``--out DIR`` is a Minari datasets root: the dataset lands in ``DIR/<dataset id>/data`` and
loads back with ``MINARI_DATASETS_PATH=DIR``::

    uav-dispatch dataset --config hotspots --policy hindsight --episodes 200 --seed 1000 \\
        --hindsight-time-limit 2 --out data/hotspots-hindsight

    import os, minari
    os.environ["MINARI_DATASETS_PATH"] = "data/hotspots-hindsight"
    data = minari.load_dataset("uav_dispatch/hotspots/hindsight-v0")

or without the variable, :func:`load_dataset` ``(DIR)``. Nothing is written outside ``DIR``
(the command points Minari at its staging folder while it writes). The folder is written as
a whole, like ``evaluate``'s (:func:`uav_dispatch.tools.io.staged_folder`), with
``dataset.json`` (the command, the env, the seeds, the policy) and, for ``hindsight``,
``hindsight/plans.jsonl``. Minari is the optional extra ``dataset``
(``pip install 'uav-dispatch[dataset]'``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from uav_dispatch.envs.registry import make_env, registered_kwargs
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.dispatch import DispatchPolicy, make_policy
from uav_dispatch.sim.scenario_files import resolve_scenario
from uav_dispatch.tools.evaluation.hindsight import (
    add_hindsight_argument,
    apply_time_limit,
    write_plans,
)
from uav_dispatch.tools.io import check_output_folder, output_lock, staged_folder, write_json
from uav_dispatch.tools.options import MAX_EPISODES, check_count
from uav_dispatch.tools.threads import add_threads_argument, set_threads

DESCRIPTION = "record a policy's episodes as a Minari dataset (imitation / offline RL data)"
#: The one line printed when Minari (or its hdf5 storage) is missing.
MISSING_EXTRA = (
    "the dataset command needs minari with hdf5 storage: pip install 'uav-dispatch[dataset]'"
)
#: The infos kept per step (small arrays of fixed shape: Minari stores them as columns).
INFO_KEYS = ("etas", "action_mask")
#: The side file with the command's own record.
RECORD_FILE = "dataset.json"


def import_minari() -> Any:
    """The ``minari`` module, checked to have its hdf5 storage; ``ValueError`` naming the
    extra otherwise (the CLI prints it in one line)."""
    try:
        import h5py  # noqa: F401 (Minari's default storage: checked before any episode runs)
        import minari
    except ImportError:
        raise ValueError(MISSING_EXTRA) from None
    return minari


def dataset_id(scenario: str, policy: str) -> str:
    """``uav_dispatch/<scenario>/<policy>-v0``, each part reduced to Minari's id characters."""

    def part(text: str) -> str:
        return re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_") or "x"

    return f"uav_dispatch/{part(scenario)}/{part(policy)}-v0"


@contextlib.contextmanager
def datasets_path(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Point Minari at ``folder`` (``MINARI_DATASETS_PATH``) inside the block, then restore
    the variable: Minari finds datasets only through it, and must not write into ``~``."""
    saved = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = os.fspath(folder)
    try:
        yield Path(folder)
    finally:
        if saved is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = saved


def load_dataset(folder: str | os.PathLike[str], dataset: str | None = None) -> Any:
    """The Minari dataset a ``dataset`` command wrote into ``folder`` (its only one, or the
    id ``dataset``), loaded with ``minari.load_dataset``.

    Raises:
        ValueError: Minari missing, or ``folder`` holds no dataset of this command.
    """
    minari = import_minari()
    folder = Path(folder)
    if dataset is None:
        record = folder / RECORD_FILE
        if not record.is_file():
            raise ValueError(f"{str(folder)!r} is not a folder written by uav-dispatch dataset")
        dataset = str(json.loads(record.read_text(encoding="utf-8"))["dataset_id"])
    with datasets_path(folder):
        return minari.load_dataset(dataset)


def play_episode(env: Any, policy: DispatchPolicy, seed: int) -> tuple[Any, dict[str, Any]]:
    """One episode of ``policy`` from ``reset(seed=seed)`` as a Minari ``EpisodeBuffer``, and
    the env's final ``info["metrics"]``."""
    from minari.data_collector import EpisodeBuffer

    obs, info = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    observations = [obs]
    infos: dict[str, list[Any]] = {key: [np.asarray(info[key])] for key in INFO_KEYS}
    actions, rewards, terminations, truncations = [], [], [], []
    done = False
    while not done:
        action = policy.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(int(action))
        rewards.append(float(reward))
        terminations.append(bool(terminated))
        truncations.append(bool(truncated))
        for key in INFO_KEYS:
            infos[key].append(np.asarray(info[key]))
        done = terminated or truncated
    if "metrics" not in info:
        raise RuntimeError(f"the episode of seed {seed} ended without info['metrics']")
    buffer = EpisodeBuffer(
        id=None,
        seed=seed,
        observations=np.stack(observations),
        actions=np.asarray(actions, dtype=np.int64),
        rewards=rewards,
        terminations=terminations,
        truncations=truncations,
        infos={key: np.stack(values) for key, values in infos.items()},
    )
    return buffer, info["metrics"]


def write_dataset(
    folder: str | os.PathLike[str],
    env_id: str,
    env_kwargs: Mapping[str, Any],
    policy: DispatchPolicy,
    episodes: int,
    seed: int,
    dataset: str,
    progress: bool = False,
) -> dict[str, Any]:
    """Play ``episodes`` episodes (seeds ``seed, seed + 1, ...``) of ``policy`` and write
    them as the Minari dataset ``dataset`` under the datasets root ``folder``.

    Returns:
        The command's record (``dataset.json``), with the plans of a hindsight policy under
        ``"plans"`` (not in the record file).
    """
    minari = import_minari()
    env = make_env(env_id, disable_env_checker=True, **env_kwargs)
    buffers, plans, means = [], [], []
    try:
        bar = tqdm(
            range(seed, seed + episodes), desc="dataset", unit="episode", file=sys.stderr,
            disable=not progress, dynamic_ncols=True,
        )  # fmt: skip
        for episode_seed in bar:
            buffer, metrics = play_episode(env, policy, episode_seed)
            buffers.append(buffer)
            means.append(float(metrics["mean_response_time"]))
            record = getattr(policy, "episode_record", None)
            if record is not None:
                plans.append(record(metrics))  # checks the replay gave the plan's value
        with datasets_path(folder), warnings.catch_warnings():
            # Minari warns about metadata (author, code link, eval env) a local dataset lacks.
            warnings.simplefilter("ignore", UserWarning)
            data = minari.create_dataset_from_buffers(
                dataset_id=dataset,
                buffer=buffers,
                env=env,
                algorithm_name=policy.name,
                description=f"uav-dispatch: {policy.name} on {env_id}, seeds {seed}..."
                f"{seed + episodes - 1}",
                data_format="hdf5",
            )
    finally:
        env.close()
    return {
        "command": "dataset",
        "dataset_id": dataset,
        "minari_datasets_path": "this folder (MINARI_DATASETS_PATH)",
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs),
        "policy": policy.name,
        "episodes": episodes,
        "seeds": [seed, seed + episodes - 1],
        "total_steps": int(data.total_steps),
        "mean_response_time": float(np.mean(means)),
        "minari_version": str(minari.__version__),
        "plans": plans,
    }


# ---------------------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the dataset options to its subcommand parser."""
    parser.add_argument(
        "--config",
        required=True,
        help="a shipped Dispatch-v0 scenario (tiny, hotspots, ...) or a scenario YAML file",
    )
    parser.add_argument(
        "--policy", default="hindsight", help="the policy to record (default hindsight)"
    )
    parser.add_argument("--episodes", type=int, default=100, help="episodes (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0 (default 0)")
    parser.add_argument(
        "--out", required=True, help="output folder: the Minari datasets root of the dataset"
    )
    parser.add_argument(
        "--dataset-id",
        default=None,
        help="Minari dataset id (default uav_dispatch/<scenario>/<policy>-v0)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an --out folder this command did not write",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_hindsight_argument(parser)
    add_threads_argument(parser)


def _count(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return value


def run(args: argparse.Namespace) -> int:
    """Check every input, play the episodes and write the dataset folder."""
    config = resolve_scenario(args.config)
    episodes = check_count(args.episodes, "--episodes", 1, MAX_EPISODES)
    seed = _count(args.seed, "--seed", 0)
    env_id, env_kwargs = load_scenario(config)
    if env_id != "uav_dispatch/Dispatch-v0":
        raise ValueError(f"--config {args.config!r} is a {env_id} scenario; dataset records "
                         "uav_dispatch/Dispatch-v0 episodes")  # fmt: skip
    policy = make_policy(args.policy)
    bars = not args.no_progress and sys.stderr.isatty()
    apply_time_limit([policy], args.hindsight_time_limit, progress=bars)
    dataset = args.dataset_id or dataset_id(Path(config).stem, policy.name)
    import_minari()
    # Minari's own form of an id, checked before any episode runs (its parser lets an id
    # without a version through to an int(None)).
    from minari.dataset.minari_dataset import DATASET_ID_RE

    match = DATASET_ID_RE.fullmatch(dataset)
    if match is None or match.group("version") is None:
        raise ValueError(f"--dataset-id must look like [namespace/]name-v<N>, got {dataset!r}")
    out = check_output_folder(args.out, overwrite=args.overwrite)
    with output_lock(out):
        set_threads(args.threads)
        env_kwargs = {**registered_kwargs(env_id), **env_kwargs}
        with staged_folder(out, overwrite=args.overwrite) as staging:
            record = write_dataset(
                staging, env_id, env_kwargs, policy, episodes, seed, dataset, progress=bars
            )
            plans = record.pop("plans")
            if policy.name == "hindsight" or plans:
                record["hindsight_time_limit"] = args.hindsight_time_limit
            record["config_path"] = str(config)
            write_json(staging / RECORD_FILE, record)
            write_plans(staging, plans)
    print(
        f"wrote {record['episodes']} episodes ({record['total_steps']} steps) of {policy.name} "
        f"as Minari dataset {dataset!r} into {out}; mean response time "
        f"{record['mean_response_time']:.4f}"
    )
    print(f"load: MINARI_DATASETS_PATH={out} then minari.load_dataset({dataset!r})")
    return 0
