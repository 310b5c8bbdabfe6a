"""Input files read by the package: regular files of a bounded size, checked before opening.

A path that must be a file (a map, a scenario, a training config, a model) is checked with
``os.stat`` before it is opened: a folder is ``IsADirectoryError``; a FIFO, a device or a
socket is refused (opening a FIFO for reading blocks until a writer comes; ``/dev/zero`` never
ends), and so is a file over the caller's size cap, so bad input costs no time and no memory.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["MAX_INPUT_BYTES", "check_input_file", "read_input_file"]

#: The default cap on an input file: 256 MiB (a 8192 x 8192 MovingAI map is 64 MiB).
MAX_INPUT_BYTES = 256 * 1024 * 1024


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_input_file(
    path: str | os.PathLike[str], what: str = "file", max_bytes: int = MAX_INPUT_BYTES
) -> Path:
    """``path`` as a :class:`~pathlib.Path` once it is known to be a regular file (links
    followed) of at most ``max_bytes``.

    Raises:
        FileNotFoundError, PermissionError: As ``os.stat``.
        IsADirectoryError: A folder.
        ValueError: A FIFO, device or socket, or a file over ``max_bytes`` (``what`` names it).
    """
    file = Path(path)
    info = os.stat(file)
    if stat.S_ISDIR(info.st_mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(file))
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f"{what} {str(file)!r} is {_kind(info.st_mode)}, not a regular file")
    if info.st_size > max_bytes:
        raise ValueError(
            f"{what} {str(file)!r} is {info.st_size} bytes, over the {max_bytes} bytes read at most"
        )
    return file


def read_input_file(
    path: str | os.PathLike[str], what: str = "file", max_bytes: int = MAX_INPUT_BYTES
) -> bytes:
    """The bytes of ``path`` after :func:`check_input_file`; at most ``max_bytes`` are read
    even when the file grows meanwhile."""
    file = check_input_file(path, what, max_bytes)
    with open(file, "rb") as handle:
        data = handle.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ValueError(f"{what} {str(file)!r} is over the {max_bytes} bytes read at most")
    return data
