"""Shared test fixtures: the MovingAI benchmark maps shipped with the package."""

from __future__ import annotations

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
    import os

    from uav_dispatch.world.atomic import CACHE_ENV

    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("uav-dispatch-cache"))
