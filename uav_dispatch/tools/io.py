"""Atomic file writes: results, summaries, plots and models are never seen half-written.

Everything is written to a temporary file in the target's folder and renamed over the target
(``os.replace``, atomic on POSIX and Windows within one file system). A failure removes the
temporary file and leaves any previous version of the target in place.

A folder of outputs is replaced as a whole (:func:`staged_folder`): the files are written
into a temporary folder ``.<name>.tmp-*`` beside the target, which then takes the target's
place in one step (Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere the old folder is renamed
aside to ``.<name>.old-*``, the new one renamed in, the old one deleted). A reader sees the
old folder, then the new one, never a mix; a process killed between the two renames leaves no
folder and the old one aside, which the next :func:`staged_folder` for that target puts back.
:func:`check_output_folder` checks a target before any work starts, and :func:`output_lock`
keeps a second run from writing the same target at the same time (it would append to the same
progress file and delete the first run's temporary folder as stale).
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import dataclasses
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from uav_dispatch.render.animation import atomic_path
from uav_dispatch.tools.signals import deferred

if sys.platform != "win32":
    import fcntl

__all__ = [
    "atomic_open",
    "atomic_path",
    "check_output_folder",
    "jsonable",
    "output_lock",
    "replace_folder",
    "save_figure",
    "staged_folder",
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


# ---------------------------------------------------------------------------- folders
def check_output_folder(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """Check that a folder of outputs can be written at ``path``, before any work starts.

    Creates the missing parent folders and writes (and removes) a probe file beside the
    target, so an unwritable place fails now rather than after the work.

    Raises:
        ValueError: ``path`` is a file, or a parent of it is.
        PermissionError: The folder (or its parent) cannot be written.
    """
    target = Path(path)
    label = f"{option} {str(target)!r}"
    if target.exists() and not target.is_dir():
        raise ValueError(f"{label} exists and is not a folder")
    parent = target.absolute().parent
    ancestor = parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{label}: {str(ancestor)!r} is a file, not a folder")
    if target.is_dir() and not os.access(target, os.W_OK | os.X_OK):
        raise PermissionError(f"{label}: the folder is not writable")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        handle, probe = tempfile.mkstemp(dir=parent, prefix=f".{target.name}.probe-")
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        raise PermissionError(
            f"{label}: cannot write in {str(parent)!r} ({error.strerror})"
        ) from None
    return target


def lock_path(target: str | os.PathLike[str]) -> Path:
    """The lock file of output ``target``: ``.<name>.lock`` beside it."""
    target = Path(target)
    return target.absolute().parent / f".{target.name}.lock"


@contextmanager
def output_lock(target: str | os.PathLike[str], option: str = "--out") -> Iterator[None]:
    """Hold ``target`` for this run: a second run asking for it meanwhile is refused.

    An exclusive ``flock`` on :func:`lock_path` (released by the OS when the process dies, so
    a killed run never leaves ``target`` locked), holding the owner's pid for the message; the
    lock file is removed on the way out. Where ``fcntl`` does not exist (Windows) it does
    nothing.

    Raises:
        ValueError: Another live process holds ``target``.
    """
    if sys.platform == "win32":  # pragma: no cover - no flock there
        yield
        return
    path = lock_path(target)
    while True:
        handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(handle, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(handle)
            raise ValueError(
                f"{option} {str(target)!r} is being written by another run (pid {owner}); "
                f"wait for it to finish or choose another {option}"
            ) from None
        # The previous holder may have removed the file between our open and our lock: then
        # this lock is on a name no one else sees, so try again on the current file.
        try:
            same = os.path.samestat(os.fstat(handle), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(handle)
    try:
        os.ftruncate(handle, 0)
        os.pwrite(handle, str(os.getpid()).encode(), 0)
        yield
    finally:
        with deferred():
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
            os.close(handle)


@contextmanager
def staged_folder(
    path: str | os.PathLike[str], then: Callable[[], object] | None = None
) -> Iterator[Path]:
    """Yield a new empty folder beside ``path``; when the block succeeds it replaces
    ``path`` as a whole (:func:`replace_folder`). On an exception it is deleted and
    ``path`` is untouched. The swap and the cleanup hold SIGINT / SIGTERM back
    (:func:`uav_dispatch.tools.signals.deferred`), and so does ``then()``, called right after
    the swap (to delete what the finished folder makes obsolete, such as a progress file)."""
    target = Path(path)
    recover_folder(target)
    staging = Path(tempfile.mkdtemp(dir=target.absolute().parent, prefix=f".{target.name}.tmp-"))
    try:
        # mkdtemp makes the folder private (0700); give it the mode a plain mkdir() would.
        os.chmod(staging, 0o777 & ~_umask())
        yield staging
        with deferred():
            replace_folder(staging, target)
            if then is not None:
                then()
    finally:
        with deferred():
            shutil.rmtree(staging, ignore_errors=True)


def replace_folder(new: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Put folder ``new`` at ``target`` (same file system), replacing a folder there in one
    step where the OS can (Linux: exchange the two, then delete the old one, now at ``new``)."""
    new, target = Path(new), Path(target)
    if not target.exists():
        os.rename(new, target)
    elif _exchange(new, target):
        shutil.rmtree(new, ignore_errors=True)
    else:
        old = Path(tempfile.mkdtemp(dir=target.absolute().parent, prefix=f".{target.name}.old-"))
        os.replace(target, old)  # onto the empty folder mkdtemp made
        os.rename(new, target)
        shutil.rmtree(old, ignore_errors=True)
    _sync_folder(target.absolute().parent)


def recover_folder(target: str | os.PathLike[str]) -> None:
    """Clean up after a process killed while replacing ``target``: put an old folder set
    aside back when ``target`` is missing, and delete stale temporary folders."""
    target = Path(target)
    parent = target.absolute().parent
    if not parent.is_dir():
        return
    olds = sorted(parent.glob(f".{target.name}.old-*"), key=lambda p: p.stat().st_mtime)
    if olds and not target.exists():
        os.rename(olds.pop(), target)
    for stale in [*olds, *parent.glob(f".{target.name}.tmp-*")]:
        shutil.rmtree(stale, ignore_errors=True)


#: Linux ``renameat2`` flag that swaps two paths atomically.
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); ``False`` where that is unavailable."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    code = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if code == 0:
        return True
    errno = ctypes.get_errno()
    if errno in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: no exchange on this file system
        return False
    raise OSError(errno, os.strerror(errno), str(b))


def _sync_folder(folder: Path) -> None:
    """Make a rename durable (POSIX: fsync the folder); a no-op where folders cannot be opened."""
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
