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

**Never delete what the command did not write.** Every folder a command writes carries a
mark, :data:`MARK_NAME` (``.uav-dispatch.json``: the command, the package version, the time
and the files it wrote). A command replaces only a folder that is missing, empty, or marked
by that same command and holding nothing its mark does not list (:func:`foreign_entry`);
anything else (a folder of notes, a training run, another command's results, results with a
file saved into them since) is refused in one line naming the folder and ``--overwrite``,
which forces the replacement and is never the default. The rule lives here, so a command
gets it by using these functions:

- :func:`check_output_folder` ``(path, option, overwrite=, command=)``: before any work;
  resolves a link once (the target is written, the link stays), refuses ``.`` and the folders
  above the current one, a file in the way, an unwritable place and a folder that is not the
  command's; returns the folder to write.
- :func:`output_lock` ``(target)``: one run per target at a time.
- :func:`staged_folder` ``(target, then=, overwrite=, command=)``: the folder to write into;
  at the end it is marked and replaces the target (the ownership is checked again).
- :func:`claim_folder` / :func:`mark_written`: for a command that adds files into its folder
  over several runs instead (the ``bench`` studies); nothing in it is deleted.
- :func:`running_command` names the command (the CLI sets the subcommand's name, so
  ``evaluate`` never replaces ``report``'s folder); the Python API's default is ``python``.

A command whose ``--out`` is one file (``render``, ``demo``, ``bench planner``, ``bench
city``) checks it with :func:`check_output_file` before any work: an existing file there may
be a user's, so it is refused in one line naming it and ``--overwrite`` (which replaces it,
atomically, as every write here does); a folder, a FIFO or device, a link to one or to
nothing, and an unwritable folder are refused too.

The names beside a target (``.<name>.tmp-*``, ``.old-*``, ``.lock``, probe files, the
progress file) come from :func:`side_name`, which shortens and hashes a long name so that
each stays within the file system's 255-byte limit.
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
import stat
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from uav_dispatch import __version__
from uav_dispatch.render.animation import NAME_LIMIT, atomic_path, side_name, stale_temporaries
from uav_dispatch.tools.context import current_command, running_command
from uav_dispatch.tools.signals import deferred

if sys.platform != "win32":
    import fcntl

__all__ = [
    "MARK_NAME",
    "NAME_LIMIT",
    "atomic_open",
    "atomic_path",
    "check_output_file",
    "check_output_folder",
    "claim_folder",
    "current_command",
    "foreign_entry",
    "jsonable",
    "output_lock",
    "read_mark",
    "replace_folder",
    "running_command",
    "save_figure",
    "side_name",
    "staged_folder",
    "write_csv",
    "write_json",
    "write_mark",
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


# ---------------------------------------------------------------------------- ownership
#: The mark a command leaves in every folder it writes (see the module docstring).
MARK_NAME = ".uav-dispatch.json"
#: A folder with more entries than this is not walked: it is refused as not this command's.
MAX_MARKED_ENTRIES = 100_000


def read_mark(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The mark of ``folder`` (``command``, ``version``, ``time``, ``files``), or ``None``
    when it has none or an unreadable one."""
    path = Path(folder) / MARK_NAME
    try:
        if not path.is_file() or path.stat().st_size > 16 * 1024 * 1024:
            return None
        mark = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(mark, dict) or not isinstance(mark.get("command"), str):
        return None
    files = mark.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return mark


def folder_entries(folder: str | os.PathLike[str]) -> list[str] | None:
    """Every file and folder under ``folder`` as a relative POSIX path, sorted (the mark
    left out); ``None`` beyond :data:`MAX_MARKED_ENTRIES`. Links are entries, not followed."""
    root = Path(folder)
    entries: list[str] = []
    for parent, dirs, files in os.walk(root):
        base = Path(parent).relative_to(root)
        for name in (*dirs, *files):
            relative = (base / name).as_posix()
            if relative != MARK_NAME:
                entries.append(relative)
                if len(entries) > MAX_MARKED_ENTRIES:
                    return None
    return sorted(entries)


def write_mark(
    folder: str | os.PathLike[str], command: str | None = None, files: Sequence[str] | None = None
) -> Path:
    """Mark ``folder`` as written by ``command`` (default :func:`current_command`): the file
    :data:`MARK_NAME` naming the command, the package version, the time and the ``files`` it
    wrote (default: everything in the folder now)."""
    listed = folder_entries(folder) if files is None else sorted(files)
    mark = {
        "command": command or current_command(),
        "version": __version__,
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "files": listed or [],
    }
    return write_text(Path(folder) / MARK_NAME, json.dumps(mark, indent=1) + "\n")


def foreign_entry(folder: str | os.PathLike[str], command: str | None = None) -> str | None:
    """Why ``command`` (default :func:`current_command`) may not replace ``folder``, or
    ``None`` when it may: the folder is missing or empty, or it carries the mark of
    ``command`` and holds only the files that mark lists."""
    command = command or current_command()
    target = Path(folder)
    if not target.is_dir():
        return None
    entries = folder_entries(target)
    if entries is None:
        return f"it holds more than {MAX_MARKED_ENTRIES} files"
    mark = read_mark(target)
    if mark is None:
        if not entries and not (target / MARK_NAME).exists():
            return None
        return "it was not written by uav-dispatch"
    if mark["command"] != command:
        return f"it was written by uav-dispatch {mark['command']}, not {command}"
    listed = set(mark["files"])
    for entry in entries:
        if entry not in listed:
            return f"it holds {entry!r}, which uav-dispatch {command} did not write"
    return None


def _refusal(label: str, why: str, option: str) -> ValueError:
    return ValueError(
        f"{label} exists and {why}: refusing to replace it; choose another {option}, or add "
        f"--overwrite to replace it and everything in it"
    )


# ---------------------------------------------------------------------------- folders
def check_output_folder(
    path: str | os.PathLike[str],
    option: str = "--out",
    *,
    overwrite: bool = False,
    command: str | None = None,
) -> Path:
    """Check that a folder of outputs can be written at ``path``, before any work starts;
    returns the folder to write (a link is resolved once: its target is written, the link
    stays).

    Refuses a folder that this command may not replace (:func:`foreign_entry`) unless
    ``overwrite``, the current folder or one above it, and a file in the way. Writes (and
    removes) a probe file in the nearest existing folder on the way, so an unwritable place
    fails now rather than after the work; creates nothing.

    Raises:
        ValueError: ``path`` is a file, a parent of it is, or the folder is not this
            command's (without ``overwrite``).
        PermissionError: The folder (or its parent) cannot be written.
    """
    given = Path(path)
    label = f"{option} {str(given)!r}"
    if not str(path).strip():
        raise ValueError(f"{option} is empty: give a folder")
    target = Path(os.path.realpath(given))
    if target.exists() and not target.is_dir():
        raise ValueError(f"{label} exists and is not a folder")
    if not target.name or Path.cwd().resolve().is_relative_to(target):
        raise ValueError(
            f"{label} is the current folder or one above it: the outputs replace the folder "
            f"as a whole, so name a folder of their own (e.g. {option} results)"
        )
    resolved = given.absolute() != target
    if resolved:  # a link on the way: name both
        label = f"{option} {str(given)!r} (-> {str(target)!r})"
    ancestor = target.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{label}: {str(ancestor)!r} is a file, not a folder")
    if target.is_dir() and not os.access(target, os.W_OK | os.X_OK):
        raise PermissionError(f"{label}: the folder is not writable")
    if not overwrite:
        why = foreign_entry(target, command)
        if why is not None:
            raise _refusal(label, why, option)
    # The probe goes into the nearest folder that exists: bad input found after this check
    # leaves no new folder behind (output_lock and staged_folder make the missing ones).
    _probe_writable(ancestor, target, label)
    return target if resolved else given


def _probe_writable(folder: Path, target: Path, label: str) -> None:
    """Create and remove a probe file in ``folder`` (the nearest existing folder of
    ``target``): an unwritable place fails before any work, and nothing is left behind.

    Raises:
        PermissionError: ``folder`` takes no new file, naming ``label`` and the reason.
    """
    try:
        handle, probe = tempfile.mkstemp(dir=folder, prefix=side_name(target, "probe-"))
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        raise PermissionError(
            f"{label}: cannot write in {str(folder)!r} ({error.strerror})"
        ) from None


_FILE_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def check_output_file(
    path: str | os.PathLike[str],
    option: str = "--out",
    *,
    overwrite: bool = False,
    suffixes: Sequence[str] = (),
) -> Path:
    """Check that one output file can be written at ``path``, before any work starts;
    returns the file to write (a link to a file is resolved once: its target is replaced,
    the link stays). Creates nothing; the write itself stays atomic (:func:`atomic_path`).

    Args:
        path: The file.
        option: The option that named it, for the messages.
        overwrite: Replace a file that exists there (without it: refused, since it may be
            a user's file).
        suffixes: Allowed suffixes (lower case, with the dot); empty: any.

    Raises:
        ValueError: A suffix not in ``suffixes``; ``path`` is empty, a folder, not a regular
            file (a FIFO, a device, a socket), a link to nothing, under a file, or an existing
            file (without ``overwrite``).
        PermissionError: Its folder cannot be written.
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise ValueError(f"{option} is empty: give a file name")
    given = Path(path)
    label = f"{option} {str(given)!r}"
    if suffixes and given.suffix.lower() not in suffixes:
        raise ValueError(f"{option} must end in {' or '.join(suffixes)}, got {str(given)!r}")
    target = given
    if given.is_symlink():
        target = Path(os.path.realpath(given))
        label = f"{option} {str(given)!r} (-> {str(target)!r})"
        if not target.exists():
            raise ValueError(f"{label} is a link to nothing: choose another {option}")
    try:
        mode: int | None = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    except NotADirectoryError:
        mode = None  # a file on the way: named below
    if mode is not None:
        if stat.S_ISDIR(mode):
            raise ValueError(f"{label} is a folder; give a file name")
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a plain file")
            raise ValueError(f"{label} is {kind}, not a file: choose another {option}")
        if not overwrite:
            raise ValueError(
                f"{label} exists: refusing to replace it; choose another {option}, or add "
                f"--overwrite to replace it"
            )
    ancestor = target.absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{label}: {str(ancestor)!r} is a file, not a folder")
    # A probe in the nearest folder that exists: an unwritable place fails now, not after
    # the episode or the benchmark (and nothing is created by bad input).
    _probe_writable(ancestor, target, label)
    return target


def claim_folder(
    path: str | os.PathLike[str],
    option: str = "--out",
    *,
    overwrite: bool = False,
    command: str | None = None,
) -> Path:
    """For a command that adds files into a folder over several runs (``bench`` studies)
    instead of replacing it: check ``path`` as :func:`check_output_folder` does (the same
    refusal of a folder that is not ``command``'s, unless ``overwrite``), create it and mark
    it; returns the folder. Nothing in it is deleted; after writing, list the new files in
    the mark with :func:`mark_written`."""
    command = command or current_command()
    folder = check_output_folder(path, option, overwrite=overwrite, command=command)
    folder.mkdir(exist_ok=True)
    mark_written(folder, [], command)
    return folder


def mark_written(
    folder: str | os.PathLike[str],
    written: Iterable[str | os.PathLike[str]],
    command: str | None = None,
) -> Path:
    """Add the paths ``written`` (inside ``folder``) to the files its mark lists as
    ``command``'s, keeping those listed before (a mark of another command is replaced)."""
    command = command or current_command()
    root = Path(folder)
    mark = read_mark(root)
    listed = set(mark["files"]) if mark is not None and mark["command"] == command else set()
    for item in written:
        relative = Path(item)
        if relative.is_absolute():
            relative = relative.relative_to(root.absolute())
        parts = relative.parts
        listed.update(Path(*parts[: i + 1]).as_posix() for i in range(len(parts)))
    return write_mark(root, command, sorted(listed))


def lock_path(target: str | os.PathLike[str]) -> Path:
    """The lock file of output ``target``: ``.<name>.lock`` beside it."""
    target = Path(target)
    return target.absolute().parent / side_name(target, "lock")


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
    path.parent.mkdir(parents=True, exist_ok=True)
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
    path: str | os.PathLike[str],
    then: Callable[[], object] | None = None,
    *,
    overwrite: bool = False,
    command: str | None = None,
    option: str = "--out",
) -> Iterator[Path]:
    """Yield a new empty folder beside ``path``; when the block succeeds it is marked as
    ``command``'s (:func:`write_mark`, listing what the block wrote) and replaces ``path`` as
    a whole (:func:`replace_folder`). On an exception it is deleted and ``path`` is untouched.

    ``path`` is replaced only when ``command`` may replace it (:func:`foreign_entry`: missing,
    empty, or marked by ``command`` and holding only what it wrote), checked again after the
    block, or when ``overwrite``. The swap and the cleanup hold SIGINT / SIGTERM back
    (:func:`uav_dispatch.tools.signals.deferred`), and so does ``then()``, called right after
    the swap (to delete what the finished folder makes obsolete, such as a progress file).

    Raises:
        ValueError: ``path`` is not ``command``'s to replace (and not ``overwrite``).
    """
    target = Path(os.path.realpath(path))
    command = command or current_command()
    if not overwrite and (why := foreign_entry(target, command)) is not None:
        raise _refusal(f"{option} {str(path)!r}", why, option)
    target.parent.mkdir(parents=True, exist_ok=True)
    recover_folder(target)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=side_name(target, "tmp-")))
    try:
        # mkdtemp makes the folder private (0700); give it the mode a plain mkdir() would.
        os.chmod(staging, 0o777 & ~_umask())
        # Marked at once, so that recover_folder knows a stale one as this package's.
        write_mark(staging, command, files=[])
        yield staging
        # The folder may have changed while the work ran (a file saved into it).
        if not overwrite and (why := foreign_entry(target, command)) is not None:
            raise _refusal(f"{option} {str(path)!r}", why, option)
        with deferred():
            write_mark(staging, command)
            replace_folder(staging, target)
            if then is not None:
                then()
    finally:
        with deferred():
            shutil.rmtree(staging, ignore_errors=True)


def replace_folder(new: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Put folder ``new`` at ``target`` (same file system), replacing a folder there in one
    step where the OS can (Linux: exchange the two, then delete the old one, now at ``new``).
    It does not check whose ``target`` is: :func:`staged_folder` does."""
    new, target = Path(new), Path(target)
    if not target.exists():
        os.rename(new, target)
    elif _exchange(new, target):
        shutil.rmtree(new, ignore_errors=True)
    else:
        old = Path(tempfile.mkdtemp(dir=target.absolute().parent, prefix=side_name(target, "old-")))
        os.replace(target, old)  # onto the empty folder mkdtemp made
        os.rename(new, target)
        shutil.rmtree(old, ignore_errors=True)
    _sync_folder(target.absolute().parent)


def _beside(target: Path, tag: str) -> list[Path]:
    """The folders beside ``target`` named by :func:`side_name` with ``tag`` (no glob: a name
    may hold ``[`` or ``*``)."""
    prefix = side_name(target, tag)
    parent = target.absolute().parent
    try:
        names = [n for n in os.listdir(parent) if n.startswith(prefix)]
    except OSError:
        return []
    return [parent / n for n in names if (parent / n).is_dir() and not (parent / n).is_symlink()]


def recover_folder(target: str | os.PathLike[str]) -> None:
    """Clean up after a process killed while replacing ``target``: put an old folder set
    aside back when ``target`` is missing, and delete stale temporary folders (only those
    that carry this package's mark or are empty: nothing else is ever deleted)."""
    target = Path(target)
    if not target.absolute().parent.is_dir():
        return
    olds = sorted(_beside(target, "old-"), key=lambda p: p.stat().st_mtime)
    if olds and not target.exists():
        os.rename(olds.pop(), target)
    stale = [*olds, *_beside(target, "tmp-")]
    for folder in stale:
        if folder in olds or read_mark(folder) is not None or _unmarked_stage(folder):
            shutil.rmtree(folder, ignore_errors=True)


def _unmarked_stage(folder: Path) -> bool:
    """Whether a staging folder without a mark is this package's all the same: empty, or
    holding only the temporary file of its first mark (a kill while :func:`staged_folder`
    wrote it, before the rename that publishes it)."""
    try:
        names = set(os.listdir(folder))
    except OSError:
        return False
    return names == {p.name for p in stale_temporaries(folder / MARK_NAME)}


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
