"""Shared test fixtures: the MovingAI benchmark maps shipped with the package."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from uav_dispatch.world import MAPS_DIR, map_names


@pytest.fixture(scope="session")
def maps_dir() -> Path:
    """The folder of the shipped maps."""
    return MAPS_DIR


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    # A test that takes ``map_path`` runs once per shipped benchmark map.
    if "map_path" in metafunc.fixturenames:
        params = [pytest.param(MAPS_DIR / f"{name}.map", id=name) for name in map_names()]
        metafunc.parametrize("map_path", params)


@pytest.fixture(autouse=True, scope="session")
def _cache_in_tmp(tmp_path_factory: pytest.TempPathFactory) -> None:
    # Scenarios with ``field.oracle_cache: default`` (the city ids with demand sites) write
    # to the user cache folder: never the real one from the tests.
    from uav_dispatch.world.atomic import CACHE_ENV

    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("uav-dispatch-cache"))


def _serialise_numba_cache_saves() -> None:
    """Make numba's cache saves one at a time across processes (the default tier runs in two
    pytest-xdist workers that share the numba cache).

    numba writes each cache file atomically, but ``IndexDataCacheFile.save`` reads the index,
    picks the first unused data-file number and writes the index back: two processes saving
    two signatures of one kernel at the same moment (float32 in one worker, float64 in the
    other) can pick the same number, and the index would then point one signature at the
    other's machine code. An exclusive ``flock`` around the read-modify-write closes that
    window; loads need no lock, because a save never overwrites another key's data file.
    """
    try:
        import fcntl

        from numba.core.caching import IndexDataCacheFile
    except ImportError:  # not POSIX, or a numba without this class: nothing to serialise
        return
    save = IndexDataCacheFile.save
    if getattr(save, "serialised", False):
        return

    def serialised_save(self: IndexDataCacheFile, key: object, data: object) -> None:
        lock_path = os.path.join(self._cache_path, "numba-cache-save.lock")
        with open(lock_path, "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                save(self, key, data)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    serialised_save.serialised = True  # type: ignore[attr-defined]
    IndexDataCacheFile.save = serialised_save  # type: ignore[method-assign]


_serialise_numba_cache_saves()
