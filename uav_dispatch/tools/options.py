"""What every subcommand does the same way: ``--out`` paths and progress bars.

- :func:`out_folder` / :func:`out_file`: a missing folder is created (parents too) once the
  rest of the input is checked; a path in the way (a file where a folder must be, a folder
  where a file must be) is refused in one ``ValueError`` before any work, and bad input
  leaves nothing behind; an existing file is refused unless ``--overwrite``
  (:func:`uav_dispatch.tools.io.check_output_file`).
- :func:`show_progress`: a progress bar only when stderr is a terminal (a redirected log gets
  no bar) and ``--no-progress`` is not given.
- :func:`check_count`: a count option within its documented range (``--episodes`` at most
  :data:`MAX_EPISODES`): a clear error instead of a run that grows without bound.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from uav_dispatch.tools.io import check_output_file

#: The most episodes per policy one command plays: every episode is a line of the progress
#: file and a row of ``results.csv``, kept in memory until the end.
MAX_EPISODES = 1_000_000
#: The most steps of a soak run (``bench soak --steps``, ``--fleet-steps``).
MAX_STEPS = 10**10


def check_count(value: object, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an int within ``minimum..maximum`` (``TypeError`` / ``ValueError`` naming
    ``name`` and the range otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        span = f">= {minimum}" if maximum is None else f"within {minimum}..{maximum}"
        raise ValueError(f"{name} must be {span}, got {value}")
    return int(value)


def _check_folder(folder: Path, name: str, create: bool) -> None:
    """Refuse a file where a folder belongs, or a folder that cannot be made; make it."""
    for part in (folder, *folder.parents):
        if part.exists():
            if not part.is_dir():
                raise ValueError(f"{name}: {str(part)!r} is a file, not a folder")
            if part != folder and not os.access(part, os.W_OK | os.X_OK):
                raise PermissionError(f"{name}: cannot create a folder in {str(part)!r}")
            break
    if create:
        folder.mkdir(parents=True, exist_ok=True)


def out_folder(path: str | os.PathLike[str], name: str = "--out", create: bool = True) -> Path:
    """An output folder, created with its parents if missing (``create=False``: only checked,
    for a command that validates more input before it writes anything).

    Raises:
        ValueError: ``path`` (or a parent of it) exists and is not a folder.
        PermissionError: The folder is missing and cannot be created.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{name} {str(folder)!r} exists and is not a folder")
    _check_folder(folder, name, create)
    return folder


def out_file(
    path: str | os.PathLike[str],
    suffixes: Sequence[str] = (),
    name: str = "--out",
    create: bool = True,
    *,
    overwrite: bool = False,
) -> Path:
    """An output file, checked by :func:`uav_dispatch.tools.io.check_output_file` (an
    existing file there is refused unless ``overwrite``), whose folder is created with its
    parents if missing; returns the file to write (a link to a file: its target).

    Args:
        path: The file.
        suffixes: Allowed suffixes (lower case, with the dot); empty: any.
        name: The option, for the messages.
        create: Create the folder now (``False``: only check that it can be).
        overwrite: Replace an existing file (``--overwrite``).

    Raises:
        ValueError: A suffix not in ``suffixes``, ``path`` is a folder, not a regular file,
            an existing file (without ``overwrite``), or a parent is a file.
        PermissionError: The folder is missing and cannot be created.
    """
    file = check_output_file(path, name, overwrite=overwrite, suffixes=suffixes)
    _check_folder(file.parent, name, create)
    return file


def show_progress(no_progress: bool = False) -> bool:
    """Whether to draw a progress bar: stderr is a terminal and ``--no-progress`` is off."""
    return not no_progress and sys.stderr.isatty()
