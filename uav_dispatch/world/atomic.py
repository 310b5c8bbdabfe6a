"""Atomic file writes for the lower layers: a temporary file in the target's folder, then
``os.replace``, so a reader (another worker, a later run) never sees half a file.

``uav_dispatch.tools.io`` does the same for the tools; the planner cannot import the tools
(layers import only downwards), so its caches write through this module.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["CACHE_ENV", "atomic_savez", "user_cache_dir"]


def atomic_savez(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` as an uncompressed ``.npz`` at ``path``, atomically; returns the path.

    The folder is created if needed. No object arrays (``allow_pickle=False``); on any error
    the temporary file is removed and nothing is left at ``path``.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}-", suffix=".npz.tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, allow_pickle=False, **arrays)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


#: Environment variable naming the cache folder (it wins over the platform default).
CACHE_ENV = "UAV_DISPATCH_CACHE"


def user_cache_dir() -> Path:
    """The folder of the prepared-oracle and site-tree caches: ``$UAV_DISPATCH_CACHE``, else
    ``$XDG_CACHE_HOME/uav-dispatch``, else ``~/.cache/uav-dispatch`` (not created here)."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "uav-dispatch"
