"""Checkpoints that are complete or absent: atomic saves, and finding the last good one.

SB3's ``CheckpointCallback`` writes ``<algo>_<steps>_steps.zip`` in place, so a process killed
during a save leaves a truncated zip. :class:`AtomicCheckpointCallback` writes the same files
(the model, and the DQN replay buffer / VecNormalize statistics beside it, same names) each to
a temporary file renamed into place, the model last: a model zip exists only once everything
of its checkpoint does. :func:`last_checkpoint` picks the newest checkpoint of a run that
loads, deleting temporary files and skipping (and naming) any that do not.
"""

from __future__ import annotations

import io
import re
import zipfile
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from uav_dispatch.tools.io import atomic_open, atomic_path

__all__ = [
    "AtomicCheckpointCallback",
    "SaveBestCallback",
    "checkpoint_paths",
    "is_complete",
    "last_checkpoint",
    "remove_temporaries",
    "save_checkpoint",
    "save_model",
]

#: ``<algo>_<steps>_steps.zip``: the model file of a checkpoint.
CHECKPOINT = re.compile(r"^(?P<algo>[a-z_]+?)_(?P<steps>\d+)_steps\.zip$")


def save_model(model: Any, path: Path) -> Path:
    """``model.save`` atomically (into memory, then one atomic file write)."""
    buffer = io.BytesIO()
    model.save(buffer)
    with atomic_open(path, "wb") as handle:
        handle.write(buffer.getvalue())
    return path


def checkpoint_paths(folder: Path, prefix: str, steps: int) -> dict[str, Path]:
    """The files of one checkpoint, named as SB3's ``CheckpointCallback`` names them."""
    return {
        "model": folder / f"{prefix}_{steps}_steps.zip",
        "replay_buffer": folder / f"{prefix}_replay_buffer_{steps}_steps.pkl",
        "vecnormalize": folder / f"{prefix}_vecnormalize_{steps}_steps.pkl",
    }


def save_checkpoint(model: Any, folder: Path, prefix: str, replay_buffer: bool) -> Path:
    """Save a checkpoint of ``model`` at its step count into ``folder``, every file atomically,
    the model zip last; returns the zip's path."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = checkpoint_paths(folder, prefix, int(model.num_timesteps))
    if replay_buffer and getattr(model, "replay_buffer", None) is not None:
        with atomic_path(paths["replay_buffer"]) as temporary:
            model.save_replay_buffer(temporary)
    normalize = model.get_vec_normalize_env()
    if normalize is not None:
        with atomic_path(paths["vecnormalize"]) as temporary:
            normalize.save(temporary)
    return save_model(model, paths["model"])


class AtomicCheckpointCallback(CheckpointCallback):
    """``CheckpointCallback`` with the same files, each written atomically."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            save_checkpoint(
                self.model, Path(self.save_path), self.name_prefix, self.save_replay_buffer
            )
        return True


class SaveBestCallback(BaseCallback):
    """``callback_on_new_best`` of an ``EvalCallback``: ``best_model.zip``, atomically (in
    place of the callback's own non-atomic ``best_model_save_path``)."""

    def __init__(self, path: Path) -> None:
        super().__init__(verbose=0)
        self.path = path

    def _on_step(self) -> bool:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        save_model(self.model, self.path)
        return True


def is_complete(path: Path) -> bool:
    """A complete SB3 zip: a zip archive with its ``data`` entry, CRCs intact."""
    try:
        with zipfile.ZipFile(path) as archive:
            return "data" in archive.namelist() and archive.testzip() is None
    except (OSError, zipfile.BadZipFile, EOFError):
        return False


def remove_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary files (``.<name>.*tmp*``) that a killed save left in ``folder``
    (not below it); return them. A SIGKILL gives a writer no chance to remove its own."""
    stale = [path for path in folder.glob(".*.tmp*") if path.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def last_checkpoint(folder: Path) -> tuple[Path | None, list[Path]]:
    """The newest complete checkpoint zip in ``folder`` (``None``: none) and the checkpoint
    zips skipped as incomplete. Temporary files of interrupted saves are deleted."""
    if not folder.is_dir():
        return None, []
    remove_temporaries(folder)
    found = []
    for path in folder.iterdir():
        match = CHECKPOINT.match(path.name)
        if match and "replay_buffer" not in path.name and "vecnormalize" not in path.name:
            found.append((int(match["steps"]), path))
    skipped: list[Path] = []
    for _, path in sorted(found, reverse=True):
        if is_complete(path):
            return path, skipped
        skipped.append(path)
    return None, skipped
