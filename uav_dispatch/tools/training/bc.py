"""``uav-dispatch bc``: behaviour cloning of a dispatcher from a Minari dataset.

The dataset is one written by ``uav-dispatch dataset`` (``docs/imitation.md``), typically the
``hindsight`` policy's clairvoyant plans. An SB3 policy network (PPO's ``MlpPolicy``, or
MaskablePPO's, which masks UAVs that cannot reach the incident) is fitted by supervised
cross-entropy on the dataset's (observation, action) pairs with Adam, mini-batches of the
shuffled steps, for a fixed number of epochs; the episodes of a held-out share
(``--validation``) measure the accuracy on unseen episodes. No environment steps are taken.
The model is saved as an ordinary SB3 ``model.zip``, so it evaluates like any trained model::

    uav-dispatch bc --dataset data/hotspots-hindsight --out runs/bc-hotspots
    uav-dispatch evaluate --config hotspots --policies oracle,sb3:runs/bc-hotspots/model.zip

The run folder holds ``model.zip`` and ``bc.json`` (dataset, settings, per-epoch loss and
accuracies, the dataset's agreement with the greedy oracle), written as a whole
(:func:`uav_dispatch.tools.io.staged_folder`). Needs the ``rl`` and ``dataset`` extras.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from uav_dispatch.planner.rule import soonest_rows
from uav_dispatch.policies.dispatch import DEFAULT_TIE_RTOL
from uav_dispatch.policies.learned import algo_class
from uav_dispatch.tools.dataset import RECORD_FILE, load_dataset
from uav_dispatch.tools.io import (
    atomic_path,
    check_output_folder,
    output_lock,
    staged_folder,
    write_json,
)
from uav_dispatch.tools.threads import add_threads_argument, set_threads

DESCRIPTION = "train a dispatcher by behaviour cloning on a Minari dataset (uav-dispatch dataset)"
#: Algorithms whose policy network is fitted (the ``sb3:`` loader reads both).
BC_ALGOS = ("ppo", "maskable_ppo")


@dataclasses.dataclass(frozen=True)
class Steps:
    """The (observation, action, mask) pairs of a dataset, with each step's episode index."""

    observations: np.ndarray
    actions: np.ndarray
    masks: np.ndarray
    episodes: np.ndarray
    #: Share of the actions equal to the greedy oracle's (the soonest UAV by the step's ETAs).
    greedy_agreement: float


class _SpacesEnv(gym.Env):
    """The dataset's spaces as an env, for the SB3 constructor; it is never reset or stepped."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        raise RuntimeError("behaviour cloning takes no environment steps")

    def step(self, action: Any) -> Any:
        raise RuntimeError("behaviour cloning takes no environment steps")


def dataset_steps(data: Any) -> Steps:
    """Every decision of a Minari dataset written by ``uav-dispatch dataset``: the
    observation before it (the last observation of an episode has no action), the action,
    the action mask of ``infos``."""
    observations, actions, masks, episodes, greedy = [], [], [], [], []
    for index, episode in enumerate(data.iterate_episodes()):
        n = len(episode.actions)
        observations.append(np.asarray(episode.observations[:n], dtype=np.float32))
        actions.append(np.asarray(episode.actions, dtype=np.int64).reshape(n))
        masks.append(np.asarray(episode.infos["action_mask"][:n], dtype=bool))
        etas = np.asarray(episode.infos["etas"][:n], dtype=np.float64)
        greedy.append(soonest_rows(etas, DEFAULT_TIE_RTOL))
        episodes.append(np.full(n, index, dtype=np.int64))
    if not actions:
        raise ValueError("the dataset holds no episode")
    all_actions = np.concatenate(actions)
    return Steps(
        observations=np.concatenate(observations),
        actions=all_actions,
        masks=np.concatenate(masks),
        episodes=np.concatenate(episodes),
        greedy_agreement=float(np.mean(np.concatenate(greedy) == all_actions)),
    )


def _check(value: object, name: str, kind: type, low: float, strict: bool = False) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float) if kind is float else int):
        raise TypeError(f"{name} must be {'a number' if kind is float else 'an integer'}, "
                        f"got {value!r}")  # fmt: skip
    if not (value > low if strict else value >= low) or not np.isfinite(value):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low}, got {value}")
    return kind(value)


def behaviour_cloning(
    dataset: str | Path,
    model_path: str | Path,
    *,
    algo: str = "ppo",
    epochs: int = 30,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    net_arch: Sequence[int] = (64, 64),
    validation: float = 0.1,
    seed: int = 0,
    on_epoch: Callable[[dict[str, Any]], object] | None = None,
) -> dict[str, Any]:
    """Fit an SB3 policy network to a dataset's actions and save it as ``model_path``.

    Args:
        dataset: A folder written by ``uav-dispatch dataset``.
        model_path: The ``.zip`` to write (atomically).
        algo: ``"ppo"`` or ``"maskable_ppo"`` (the loss then masks the unreachable UAVs).
        epochs: Passes over the training steps (>= 1).
        batch_size: Steps per gradient step (>= 1).
        learning_rate: Adam's step size (> 0).
        net_arch: Hidden layer widths (tanh), as the PPO configs in ``configs/train``.
        validation: Share of the episodes held out for the accuracy on unseen episodes
            ([0, 0.5]; at least one episode stays for training).
        seed: Seed of the network's initialisation, the split and the batch order.
        on_epoch: Called with each epoch's history entry as it ends (the CLI prints it).

    Returns:
        The run record (``bc.json``): settings, per-epoch loss and accuracies, sizes.
    """
    if algo not in BC_ALGOS:
        raise ValueError(f"algo must be one of {', '.join(BC_ALGOS)}, got {algo!r}")
    epochs = _check(epochs, "epochs", int, 1)
    batch_size = _check(batch_size, "batch_size", int, 1)
    learning_rate = _check(learning_rate, "learning_rate", float, 0.0, strict=True)
    validation = _check(validation, "validation", float, 0.0)
    if validation > 0.5:
        raise ValueError(f"validation must be in [0, 0.5], got {validation}")
    net_arch = [_check(width, "net_arch", int, 1) for width in net_arch]
    seed = _check(seed, "seed", int, 0)

    import torch

    data = load_dataset(dataset)
    steps = dataset_steps(data)
    rng = np.random.default_rng(seed)
    n_episodes = int(steps.episodes.max()) + 1
    held = min(round(validation * n_episodes), n_episodes - 1)
    held_out = rng.permutation(n_episodes)[:held]
    is_val = np.isin(steps.episodes, held_out)
    train_idx, val_idx = np.flatnonzero(~is_val), np.flatnonzero(is_val)

    # The model needs only the spaces: an env that has them, never stepped (building the
    # scenario's env would plan its whole field first).
    algorithm: Any = algo_class(algo)  # PPO or MaskablePPO: learning_rate has a default
    model = algorithm(
        "MlpPolicy", _SpacesEnv(data.observation_space, data.action_space), seed=seed,
        device="cpu", verbose=0,
        policy_kwargs={"net_arch": list(net_arch), "activation_fn": torch.nn.Tanh},
    )  # fmt: skip
    policy: Any = model.policy  # ActorCriticPolicy or MaskableActorCriticPolicy
    masked = algo == "maskable_ppo"
    obs = torch.as_tensor(steps.observations)
    actions = torch.as_tensor(steps.actions)
    masks = torch.as_tensor(steps.masks)

    def log_probs(index: np.ndarray) -> torch.Tensor:
        chosen = torch.as_tensor(index)
        extra = {"action_masks": masks[chosen].numpy()} if masked else {}
        _, log_prob, _ = policy.evaluate_actions(obs[chosen], actions[chosen], **extra)
        return log_prob

    def accuracy(index: np.ndarray) -> float:
        if index.size == 0:
            return float("nan")
        with torch.no_grad():
            chosen = torch.as_tensor(index)
            extra = {"action_masks": masks[chosen].numpy()} if masked else {}
            dist = policy.get_distribution(obs[chosen], **extra)
            best = dist.distribution.probs.argmax(dim=1)
        return float((best == actions[chosen]).float().mean())

    # Batches of a 64x64 MLP are too small for intra-op threads: on a shared 2-core machine
    # they only spin; one thread, restored afterwards.
    saved_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        history, seconds = _fit(policy, log_probs, accuracy, train_idx, val_idx, rng, epochs,
                                batch_size, learning_rate, seed, on_epoch)  # fmt: skip
    finally:
        torch.set_num_threads(saved_threads)
    with atomic_path(model_path) as temporary:
        # SB3 appends ".zip" to a path without it; the temporary name ends in the target's.
        model.save(temporary)
    return {
        "command": "bc",
        "dataset": str(dataset),
        "dataset_id": data.spec.dataset_id,
        "algorithm_name": data.storage.metadata.get("algorithm_name"),
        "algo": algo,
        "epochs": epochs,
        "batch_size": batch_size,
        "learning_rate": learning_rate,
        "net_arch": list(net_arch),
        "validation": validation,
        "seed": seed,
        "episodes": n_episodes,
        "validation_episodes": held,
        "train_steps": int(train_idx.size),
        "validation_steps": int(val_idx.size),
        "dataset_greedy_agreement": steps.greedy_agreement,
        "history": history,
        "seconds": seconds,
    }


def _fit(policy, log_probs, accuracy, train_idx, val_idx, rng, epochs, batch_size,
         learning_rate, seed, on_epoch) -> tuple[list[dict[str, Any]], float]:  # fmt: skip
    """Adam on the mean negative log-likelihood of the actions; the per-epoch history."""
    import torch

    torch.manual_seed(seed)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    history = []
    start = time.perf_counter()
    policy.set_training_mode(True)
    for epoch in range(epochs):
        order = rng.permutation(train_idx)
        total = 0.0
        for first in range(0, order.size, batch_size):
            batch = order[first : first + batch_size]
            loss = -log_probs(batch).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * batch.size
        history.append({
            "epoch": epoch + 1,
            "loss": total / max(order.size, 1),
            "train_accuracy": accuracy(train_idx),
            "validation_accuracy": accuracy(val_idx),
        })  # fmt: skip
        if on_epoch is not None:
            on_epoch(history[-1])
    policy.set_training_mode(False)
    return history, time.perf_counter() - start


# ---------------------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the bc options to its subcommand parser."""
    parser.add_argument("--dataset", required=True, help="a folder written by uav-dispatch dataset")
    parser.add_argument("--out", required=True, help="run folder: model.zip and bc.json")
    parser.add_argument("--algo", choices=BC_ALGOS, default="ppo", help="policy network (ppo)")
    parser.add_argument("--epochs", type=int, default=30, help="passes over the data (30)")
    parser.add_argument("--batch-size", type=int, default=256, help="steps per update (256)")
    parser.add_argument("--learning-rate", type=float, default=1e-3, help="Adam step (1e-3)")
    parser.add_argument(
        "--net-arch", default="64,64", help="hidden layer widths, comma-separated (64,64)"
    )
    parser.add_argument(
        "--validation", type=float, default=0.1, help="share of episodes held out (0.1)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an --out folder this command did not write",
    )
    add_threads_argument(parser)


def _print_epoch(entry: dict[str, Any]) -> None:
    print(
        f"epoch {entry['epoch']}: loss {entry['loss']:.4f}, accuracy {entry['train_accuracy']:.3f}"
        f" (held-out {entry['validation_accuracy']:.3f})",
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    """Check the inputs, fit the network, write the run folder."""
    try:
        net_arch = [int(part) for part in str(args.net_arch).split(",")]
    except ValueError:
        raise ValueError(
            f"--net-arch must be comma-separated integers, got {args.net_arch!r}"
        ) from None
    dataset = Path(args.dataset)
    if not (dataset / RECORD_FILE).is_file():
        raise ValueError(f"--dataset {str(dataset)!r} is not a folder written by uav-dispatch "
                         "dataset")  # fmt: skip
    out = check_output_folder(args.out, overwrite=args.overwrite)
    with output_lock(out):
        set_threads(args.threads)
        with staged_folder(out, overwrite=args.overwrite) as staging:
            record = behaviour_cloning(
                dataset, staging / "model.zip", algo=args.algo, epochs=args.epochs,
                batch_size=args.batch_size, learning_rate=args.learning_rate,
                net_arch=net_arch, validation=args.validation, seed=args.seed,
                on_epoch=_print_epoch,
            )  # fmt: skip
            write_json(staging / "bc.json", record)
    last = record["history"][-1]
    print(
        f"bc: {record['train_steps']} steps of {record['episodes'] - record['validation_episodes']}"
        f" episodes, {record['epochs']} epochs in {record['seconds']:.1f} s: train accuracy "
        f"{last['train_accuracy']:.3f}, held-out {last['validation_accuracy']:.3f} (the dataset "
        f"agrees with the greedy oracle on {record['dataset_greedy_agreement']:.3f})"
    )
    print(f"wrote {out / 'model.zip'}; evaluate with --policies oracle,sb3:{out / 'model.zip'}")
    return 0
