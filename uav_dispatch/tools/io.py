"""Atomic file writes: results, summaries, plots and models are never seen half-written.

Everything is written to a temporary file in the target's folder and renamed over the target
(``os.replace``, atomic on POSIX and Windows within one file system). A failure removes the
temporary file and leaves any previous version of the target in place.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from uav_dispatch.render.animation import atomic_path

__all__ = [
    "atomic_open",
    "atomic_path",
    "jsonable",
    "save_figure",
    "write_csv",
    "write_json",
    "write_text",
]


@contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """``open`` for writing, atomically: the file appears at ``path`` only when the block ends.

    Args:
        path: Target file; its folder must exist.
        mode: ``"w"`` or ``"wb"`` (text or binary).
        **kwargs: Passed to :func:`open` (``encoding``, ``newline``).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode must be 'w' or 'wb', got {mode!r}")
    if mode == "w":
        kwargs.setdefault("encoding", "utf-8")
    with atomic_path(path) as temporary, open(temporary, mode, **kwargs) as handle:
        yield handle
        handle.flush()
        # Make the bytes durable before the rename publishes them.
        os.fsync(handle.fileno())


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write a text file atomically; returns its path."""
    with atomic_open(path) as handle:
        handle.write(text)
    return Path(path)


def write_json(path: str | os.PathLike[str], data: object) -> Path:
    """Write ``data`` as indented JSON atomically (see :func:`jsonable` for conversions)."""
    text = json.dumps(jsonable(data), indent=2, allow_nan=False)
    return write_text(path, text + "\n")


def write_csv(
    path: str | os.PathLike[str],
    rows: Iterable[Mapping[str, object]],
    fieldnames: Sequence[str],
) -> Path:
    """Write dict rows as a CSV with a header line, atomically.

    Floats are written with ``repr`` (shortest round-trip form), so equal results give
    byte-identical files; non-finite values are written as ``nan`` / ``inf``.
    """
    with atomic_open(path, newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(fieldnames), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({key: _csv_value(row.get(key, "")) for key in fieldnames})
    return Path(path)


def _csv_value(value: object) -> object:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.integer):
        return int(value)
    return "" if value is None else value


def save_figure(figure: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """``figure.savefig`` atomically; the format comes from the suffix of ``path``."""
    target = Path(path)
    kwargs.setdefault("format", target.suffix.lstrip(".").lower() or "png")
    with atomic_path(target) as temporary:
        figure.savefig(temporary, **kwargs)
    return target


def jsonable(value: object) -> object:
    """``value`` as JSON data: dataclasses and mappings to objects, sequences and arrays to
    lists, numpy scalars to numbers, paths to strings, and non-finite floats to ``None``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(key): jsonable(item) for key, item in value.items()}
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (list, tuple, set, frozenset)):
        items = sorted(value, key=repr) if isinstance(value, (set, frozenset)) else value
        return [jsonable(item) for item in items]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if value is None or isinstance(value, str):
        return value
    # Anything else (an enum, a Field): its repr is informative and JSON-safe.
    return repr(value)
