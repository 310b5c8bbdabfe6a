"""Frames to an animation file: GIF through Pillow, MP4 through imageio-ffmpeg.

Files are written to a temporary file beside the target and renamed into place, so a reader
never sees a half-written animation and a failed write leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import math
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

#: Suffix -> format written by :func:`save_animation`.
FORMATS = {".gif": "gif", ".mp4": "mp4"}


#: The longest file name (bytes) the usual file systems allow (ext4, XFS, btrfs, APFS, NTFS).
NAME_LIMIT = 255
#: Room kept for the random part ``tempfile`` adds (8 characters) and a separator.
_RANDOM_ROOM = 10
#: The end of a temporary file's name after ``tempfile``'s random part.
_TMP = ".tmp"
#: The characters of ``tempfile``'s random part.
_RANDOM_CHARS = frozenset("abcdefghijklmnopqrstuvwxyz0123456789_")


def side_name(target: str | os.PathLike[str], tag: str, hidden: bool = True, room: int = 0) -> str:
    """The name of a file beside ``target`` that belongs to it: ``.<name>.<tag>`` (hidden) or
    ``<name>.<tag>``, with ``<name>`` shortened and a hash of it added when the whole would
    pass the file system's :data:`NAME_LIMIT` (255 bytes) once ``tempfile`` adds its random
    part (and ``room`` bytes more, for a suffix the caller adds), so a 250-character name still
    gets its temporary, lock and progress files."""
    name = Path(target).name
    prefix = "." if hidden else ""
    whole = f"{prefix}{name}.{tag}"
    if len(os.fsencode(whole)) + _RANDOM_ROOM + room <= NAME_LIMIT:
        return whole
    digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:16]
    keep = NAME_LIMIT - _RANDOM_ROOM - room - len(os.fsencode(f"{prefix}~{digest}.{tag}"))
    short = os.fsdecode(os.fsencode(name)[: max(keep, 0)])
    # A cut through a multi-byte character leaves surrogates: drop them.
    short = "".join(c for c in short if not 0xDC80 <= ord(c) <= 0xDCFF)
    return f"{prefix}{short}~{digest}.{tag}"


def stale_temporaries(path: str | os.PathLike[str]) -> list[Path]:
    """The temporary files :func:`atomic_path` leaves beside ``path`` when its process is
    killed (SIGKILL: no cleanup runs): ``.<name>.<8 random characters>.tmp<suffix>``."""
    target = Path(path)
    suffix = f"{_TMP}{target.suffix}"
    prefix = side_name(target, "", room=len(os.fsencode(suffix)))
    try:
        names = os.listdir(target.parent)
    except OSError:
        return []
    found = []
    for name in names:
        middle = name[len(prefix) : len(name) - len(suffix)]
        random = len(middle) == 8 and all(c in _RANDOM_CHARS for c in middle)
        if name.startswith(prefix) and name.endswith(suffix) and random:
            found.append(target.parent / name)
    return sorted(p for p in found if p.is_file() and not p.is_symlink())


def remove_stale_temporaries(path: str | os.PathLike[str]) -> int:
    """Delete :func:`stale_temporaries` of ``path`` (call it holding the target's lock, so
    that no live writer's file is taken); returns how many."""
    stale = stale_temporaries(path)
    for file in stale:
        file.unlink(missing_ok=True)
    return len(stale)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    The temporary name keeps the suffix so that writers choosing a format by extension work.
    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    target = Path(path)
    if not target.parent.is_dir():
        raise FileNotFoundError(f"folder {str(target.parent)!r} does not exist (for {target})")
    suffix = f"{_TMP}{target.suffix}"
    prefix = side_name(target, "", room=len(os.fsencode(suffix)))
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=prefix, suffix=suffix)
    os.close(handle)
    temporary = Path(name)
    try:
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.chmod(temporary, 0o666 & ~_umask())
        yield temporary
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def save_animation(
    frames: Iterable[np.ndarray],
    path: str | os.PathLike[str],
    fps: float = 10.0,
    *,
    loop: int = 0,
) -> Path:
    """Write RGB frames to ``path`` as a GIF (``.gif``) or an MP4 (``.mp4``), atomically.

    Args:
        frames: ``uint8`` arrays of one shape ``(H, W, 3)``, e.g. from ``env.render()``.
        path: Output file; its suffix picks the format.
        fps: Frames per second (positive). GIF stores delays in hundredths of a second.
        loop: GIF loop count (0 = forever).

    Returns:
        The path written.

    Raises:
        ValueError: An unknown suffix, no frames, frames of mixed or wrong shape, bad ``fps``.
        TypeError: Frames that are not ``uint8``.
        ModuleNotFoundError: ``.mp4`` without the ``imageio-ffmpeg`` package.

    Note:
        Pillow merges consecutive identical frames into one longer frame (the timing is kept).
    """
    target = Path(path)
    kind = FORMATS.get(target.suffix.lower())
    if kind is None:
        raise ValueError(f"animation path {str(target)!r} must end in one of {sorted(FORMATS)}")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps):
        raise ValueError(f"fps must be a positive finite number, got {fps!r}")
    if fps <= 0:
        raise ValueError(f"fps must be a positive finite number, got {fps!r}")
    if kind == "mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ModuleNotFoundError(
            "saving an MP4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
            "or save a .gif"
        )
    stack = _check_frames(frames)
    with atomic_path(target) as temporary:
        if kind == "gif":
            _write_gif(stack, temporary, fps, loop)
        else:
            _write_mp4(stack, temporary, fps)
    return target


def _check_frames(frames: Iterable[np.ndarray]) -> list[np.ndarray]:
    stack = [np.asarray(frame) for frame in frames]
    if not stack:
        raise ValueError("save_animation needs at least one frame")
    shape = stack[0].shape
    for i, frame in enumerate(stack):
        if frame.dtype != np.uint8:
            raise TypeError(f"frames[{i}] has dtype {frame.dtype}, expected uint8")
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.shape != shape:
            raise ValueError(f"frames[{i}] has shape {frame.shape}, expected {shape} (H, W, 3)")
    return stack


def _write_gif(stack: list[np.ndarray], path: Path, fps: float, loop: int) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in stack]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(10, round(1000.0 / fps)),
        loop=loop,
    )


def _write_mp4(stack: list[np.ndarray], path: Path, fps: float) -> None:
    import imageio.v2 as imageio

    # yuv420p needs even sizes; macro_block_size=1 keeps the frame size exact instead.
    with imageio.get_writer(path, format="FFMPEG", fps=fps, macro_block_size=1) as writer:
        for frame in stack:
            writer.append_data(frame)
