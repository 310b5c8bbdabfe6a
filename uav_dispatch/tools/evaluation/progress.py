"""The progress file of an evaluation: every finished episode, kept as it goes, to resume from.

``uav-dispatch evaluate --out results`` appends one JSON line per finished episode (policy
and episode index, every metric) to ``results.progress.jsonl`` beside the folder, flushed and
synced to disk before the next episode starts. Its first line is the run's fingerprint (env
id, resolved kwargs and config, policies, seed). The file is deleted once the output folder
is complete; after an interruption (a signal, an error, a crash, SIGKILL) it stays, and
``--resume`` skips the episodes it holds, after checking that the fingerprint is the same. A
line cut short by a crash is dropped when the file is read back.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from uav_dispatch.tools.io import jsonable, side_name

__all__ = ["EpisodeLog", "normal", "progress_path"]


def progress_path(out: str | os.PathLike[str]) -> Path:
    """The progress file of output folder ``out``: ``<out>.progress.jsonl`` beside it."""
    out = Path(out)
    # side_name: a long folder name is shortened and hashed to stay within 255 bytes.
    return out.parent / side_name(out, "progress.jsonl", hidden=False)


def normal(data: object) -> Any:
    """``data`` as it reads back from JSON (tuples as lists, numpy scalars as numbers, NaN
    kept: a mean over no served incident is nan)."""
    return json.loads(json.dumps(data, default=_plain))


def _plain(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return jsonable(value)


class EpisodeLog:
    """Finished episodes of one run, in memory and in an append-only JSON-lines file.

    Args:
        path: The progress file.
        fingerprint: What makes two runs the same (compared as JSON data).
        resume: Continue the episodes of an existing file (with the same fingerprint);
            without it an existing file is an error, so its episodes are never lost.

    Raises:
        ValueError: A file exists without ``resume``, or its fingerprint differs.
    """

    def __init__(self, path: str | os.PathLike[str], fingerprint: Mapping[str, Any], resume: bool):
        self.path = Path(path)
        self.fingerprint = normal(fingerprint)
        self.rows: dict[tuple[str, int], dict[str, Any]] = {}
        self.resumed = 0
        self._handle: IO[str] | None = None
        if self.path.exists():
            if not resume:
                raise ValueError(
                    f"{self.path} holds the episodes of an interrupted run: continue it with "
                    "--resume, or delete the file to start over"
                )
            self._read()
            self.resumed = len(self.rows)

    def _read(self) -> None:
        with open(self.path, "rb") as handle:
            data = handle.read()
        good = 0
        header = None
        for line in data.splitlines(keepends=True):
            if not line.endswith(b"\n"):
                break  # cut short by a crash
            try:
                record = json.loads(line)
            except ValueError:
                break
            good += len(line)
            if header is None:
                header = record
            else:
                self.rows[(record["policy"], int(record["episode"]))] = record
        if header != {"fingerprint": self.fingerprint}:
            raise ValueError(
                f"{self.path} belongs to another run (different scenario, overrides, "
                "policies or seed): --resume continues only the same command; delete the "
                "file to start over"
            )
        if good < len(data):
            with open(self.path, "r+b") as handle:
                handle.truncate(good)

    def __enter__(self) -> EpisodeLog:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Open the file for appending (writing the fingerprint line to a new one)."""
        new = not self.path.exists()
        self._handle = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (closed by close())
        if new:
            self._write({"fingerprint": self.fingerprint})

    def close(self) -> None:
        """Close the file (it stays on disk)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def get(self, policy: str, episode: int) -> dict[str, Any] | None:
        """The row of a finished episode, or ``None``."""
        return self.rows.get((policy, episode))

    def append(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """Record a finished episode (on disk before this returns); the row as stored."""
        stored = normal(row)
        self._write(stored)
        self.rows[(stored["policy"], int(stored["episode"]))] = stored
        return stored

    def _write(self, record: object) -> None:
        if self._handle is None:
            raise RuntimeError("EpisodeLog.append() before open()")
        self._handle.write(json.dumps(record) + "\n")
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def discard(self) -> None:
        """Close and delete the file (its run is complete)."""
        self.close()
        self.path.unlink(missing_ok=True)
