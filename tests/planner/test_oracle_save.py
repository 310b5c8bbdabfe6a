"""Oracle.save / Oracle.load: round trips for every engine, and refusals of files that do not
belong to the field, have another format version or are corrupt; writes are atomic."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from uav_dispatch import Field, Oracle
from uav_dispatch.planner import oracle as oracle_module

ENGINES = ("floyd_warshall", "dijkstra", "visibility_search")


@pytest.fixture(scope="module")
def field() -> Field:
    return Field.random(14, 17, 40, seed=3)


@pytest.mark.parametrize("engine", ENGINES)
def test_round_trip_answers_the_same(field: Field, engine: str, tmp_path: Path) -> None:
    original = Oracle(field, engine=engine, dtype=np.float64)
    path = tmp_path / "oracle.npz"
    original.save(path)
    loaded = Oracle.load(path, field)
    assert loaded.engine == engine and loaded.is_prepared and loaded.dtype == original.dtype
    assert loaded.field == field
    rng = np.random.default_rng(0)
    for _ in range(5):
        cells = rng.choice(field.free_cells, size=6)
        target = int(rng.choice(field.free_cells))
        a, b = original.dispatch(cells, target), loaded.dispatch(cells, target)
        assert a.uav == b.uav and a.path == b.path
        np.testing.assert_array_equal(a.etas, b.etas)
    # Without a field the stored grid is used.
    assert Oracle.load(path).field == field


def test_another_field_is_refused(field: Field, tmp_path: Path) -> None:
    path = tmp_path / "oracle.npz"
    Oracle(field, engine="visibility_search").save(path)
    other = Field.random(14, 17, 41, seed=3)
    with pytest.raises(ValueError, match="belongs to another field"):
        Oracle.load(path, other)


def test_corrupt_files_are_refused(field: Field, tmp_path: Path) -> None:
    path = tmp_path / "oracle.npz"
    Oracle(field, engine="visibility_search").save(path)
    raw = path.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="not a readable oracle file"):
        Oracle.load(truncated)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="not a readable oracle file"):
        Oracle.load(garbage)
    with pytest.raises(ValueError, match="not a readable oracle file"):
        Oracle.load(tmp_path / "missing.npz")
    # A well-formed file whose tables were altered after saving.
    with np.load(path) as data:
        content = {key: data[key] for key in data.files}
    content["runs"] = content["runs"].copy()
    content["runs"][0, 2] += 1
    tampered = tmp_path / "tampered.npz"
    np.savez(tampered, **content)
    with pytest.raises(ValueError, match="tables do not match their hash"):
        Oracle.load(tampered)
    content["runs"][0, 2] -= 1
    content["obstacles"] = ~content["obstacles"]
    content["obstacles"][0, 0] = False
    np.savez(tampered, **content)
    with pytest.raises(ValueError, match="grid does not match its field hash"):
        Oracle.load(tampered)


def test_other_format_versions_are_refused(field: Field, tmp_path: Path) -> None:
    path = tmp_path / "oracle.npz"
    Oracle(field, engine="floyd_warshall").save(path)
    with np.load(path) as data:
        content = {key: data[key] for key in data.files}
    content["format_version"] = np.int64(oracle_module.SAVE_FORMAT_VERSION + 1)
    np.savez(path, **content)
    with pytest.raises(ValueError, match="format version"):
        Oracle.load(path)


def test_save_is_atomic(field: Field, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "oracle.npz"
    oracle = Oracle(field, engine="visibility_search")
    oracle.save(path)
    before = path.read_bytes()

    def fail(*args: object, **kwargs: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(oracle_module.np, "savez", fail)
    with pytest.raises(OSError, match="disk full"):
        Oracle(field, engine="floyd_warshall").save(path)
    monkeypatch.undo()
    # The old file is untouched and no temporary file is left behind.
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["oracle.npz"]
    oracle.save(path)  # overwriting an existing file works
    assert Oracle.load(path, field).engine == "visibility_search"


def test_loaded_file_respects_the_memory_cap(field: Field, tmp_path: Path) -> None:
    path = tmp_path / "oracle.npz"
    Oracle(field, engine="visibility_search").save(path)
    with pytest.raises(ValueError, match="max_table_bytes"):
        Oracle.load(path, field, max_table_bytes=100)
