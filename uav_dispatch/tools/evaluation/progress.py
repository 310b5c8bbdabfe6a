"""The progress file of an evaluation: every finished episode, kept as it goes, to resume from.

``uav-dispatch evaluate --out results`` appends one JSON line per finished episode (policy
and episode index, every metric) to ``results.progress.jsonl`` beside the folder, flushed and
synced to disk before the next episode starts. Its first line is the run's fingerprint (env
id, resolved kwargs and config, policies, seed). The file is deleted once the output folder
is complete; after an interruption (a signal, an error, a crash, SIGKILL) it stays, and
``--resume`` skips the episodes it holds, after checking that the fingerprint is the same.
Only a last line cut short (the mark of a crash) is dropped when the file is read back; any
other damage (a line that is not JSON, a value outside its domain or inconsistent with the
others, a second, different record of one episode: :func:`check_record`) is an error naming
the file and the line, and a file over :data:`MAX_PROGRESS_BYTES` is not read.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any, TypeGuard

import numpy as np

from uav_dispatch.tools.io import jsonable, side_name

__all__ = ["MAX_PROGRESS_BYTES", "EpisodeLog", "check_record", "normal", "progress_path"]

#: The largest progress file read back (1 GiB: about a million episode lines).
MAX_PROGRESS_BYTES = 1 << 30
#: Counts: integers >= 0.
_COUNTS = ("n_incidents", "served", "dropped", "unfinished", "steps", "blocked_moves",
           "conflicts")  # fmt: skip
#: Times and lengths: finite and >= 0 (the times may be NaN over no served incident).
_TIMES = ("mean_response_time", "p50_response_time", "p90_response_time")
_LENGTHS = ("flown_length", "leg_flown", "leg_planner")
#: Returns: finite.
_RETURNS = ("episode_return", "agent_return")


def _damaged(where: str, problem: str) -> str:
    return (
        f"{where}: {problem}: the progress file is damaged or was edited (only a cut-short "
        "last line, the mark of a crash, is dropped); delete it to start over"
    )


def _is_int(value: object) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> TypeGuard[float]:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_record(record: object, fingerprint: Mapping[str, Any] | None = None) -> str | None:
    """What is wrong with an episode record read back from a progress file, or ``None``.

    Every value must lie in its domain (counts are integers >= 0, times and lengths finite
    and >= 0, a mean NaN only over no served incident, returns finite), agree with the others
    where that can be checked (served and dropped within the incidents, one response time per
    served incident, their mean), and with ``fingerprint`` (a listed policy, the seed of its
    episode). Keys this module does not know are left alone.
    """
    if not isinstance(record, dict):
        return "not a JSON object"
    policy, episode, seed = record.get("policy"), record.get("episode"), record.get("seed")
    if not isinstance(policy, str) or not policy:
        return "'policy' must be a policy name"
    if not _is_int(episode) or episode < 0:
        return f"'episode' must be an integer >= 0, got {episode!r}"
    if not _is_int(seed) or seed < 0:
        return f"'seed' must be an integer >= 0, got {seed!r}"
    fingerprint = fingerprint or {}
    names = fingerprint.get("policies")
    if isinstance(names, list) and policy not in names:
        return f"policy {policy!r} is not one of this run's {names}"
    first = fingerprint.get("seed")
    if _is_int(first) and seed != first + episode:
        return f"episode {episode} has seed {seed}, this run's is {first + episode}"
    for key in _COUNTS:
        if key in record and (not _is_int(record[key]) or record[key] < 0):
            return f"{key!r} must be an integer >= 0, got {record[key]!r}"
    n = record.get("n_incidents")
    ended = sum(record.get(key, 0) for key in ("served", "dropped", "unfinished"))
    if n is not None and ended > n:
        return f"served, dropped and unfinished ({ended}) exceed n_incidents ({n})"
    served = record.get("served")
    for key in (*_TIMES, *_LENGTHS):
        if key not in record:
            continue
        value = record[key]
        if not _is_number(value):
            return f"{key!r} must be a number, got {value!r}"
        if math.isnan(value) and key in _TIMES and served == 0:
            continue  # a mean over no served incident
        if not math.isfinite(value) or value < 0:
            return f"{key!r} must be finite and >= 0, got {value!r}"
    for key in _RETURNS:
        if key in record and not (_is_number(record[key]) and math.isfinite(record[key])):
            return f"{key!r} must be a finite number, got {record[key]!r}"
    times = record.get("response_times")
    if times is not None:
        if not isinstance(times, list) or not all(
            _is_number(t) and math.isfinite(t) and t >= 0 for t in times
        ):
            return "'response_times' must be a list of finite times >= 0"
        if _is_int(served) and len(times) != served:
            return f"{len(times)} response times for {served} served incidents"
        mean = record.get("mean_response_time")
        if (
            times
            and _is_number(mean)
            and not math.isclose(math.fsum(times) / len(times), mean, rel_tol=1e-9, abs_tol=1e-9)
        ):
            return f"'mean_response_time' {mean!r} is not the mean of 'response_times'"
    return None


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
        size = self.path.stat().st_size
        if size > MAX_PROGRESS_BYTES:
            raise ValueError(
                f"{self.path} is {size} bytes, over the {MAX_PROGRESS_BYTES} a progress file "
                "may hold: not a progress file of this package? delete it to start over"
            )
        good = 0
        header = None
        with open(self.path, "rb") as handle:
            for number, line in enumerate(iter(handle.readline, b""), start=1):
                if not line.endswith(b"\n"):
                    break  # the last line, cut short by a crash: dropped (and cut off below)
                where = f"{self.path}:{number}"
                try:
                    record = json.loads(line)
                except ValueError:
                    raise ValueError(_damaged(where, "not a JSON line")) from None
                good += len(line)
                if header is None:
                    header = record
                    if header != {"fingerprint": self.fingerprint}:
                        raise ValueError(
                            f"{self.path} belongs to another run (different scenario, "
                            "overrides, policies or seed): --resume continues only the same "
                            "command; delete the file to start over"
                        )
                    continue
                problem = check_record(record, self.fingerprint)
                if problem is not None:
                    raise ValueError(_damaged(where, problem))
                key = (record["policy"], int(record["episode"]))
                kept = self.rows.get(key)
                if kept is not None and kept != record:
                    raise ValueError(
                        _damaged(where, f"a second, different record of {key[0]} episode {key[1]}")
                    )
                self.rows[key] = record
        if header is None:
            # Not even the fingerprint line was complete: nothing to resume, start afresh.
            self.path.unlink()
        elif good < size:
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
