"""Shared test fixtures: the benchmark maps in ``../shared/maps`` (never copied into the repo)."""

from __future__ import annotations

from pathlib import Path

import pytest

#: The MovingAI benchmark maps live beside the repository, in ``../shared/maps``.
MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
MAPS_MISSING = f"benchmark maps folder {MAPS_DIR} not found"


def map_paths() -> list[Path]:
    """Every ``*.map`` file in :data:`MAPS_DIR`, sorted; empty when the folder is missing."""
    return sorted(MAPS_DIR.glob("*.map")) if MAPS_DIR.is_dir() else []


@pytest.fixture(scope="session")
def maps_dir() -> Path:
    """The maps folder; skips the test when it is missing."""
    if not MAPS_DIR.is_dir():
        pytest.skip(MAPS_MISSING)
    return MAPS_DIR


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    # A test that takes ``map_path`` runs once per benchmark map, or is skipped with a reason.
    if "map_path" in metafunc.fixturenames:
        paths = map_paths()
        params = [pytest.param(path, id=path.stem) for path in paths] or [
            pytest.param(None, id="no-maps", marks=pytest.mark.skip(reason=MAPS_MISSING))
        ]
        metafunc.parametrize("map_path", params)
