"""The oracle's table guard: ``min(max_table_bytes, the machine's available memory)``, checked
before any table is allocated; ``max_table_bytes`` is type-checked."""

from __future__ import annotations

import numpy as np
import pytest

from uav_dispatch.planner import Oracle
from uav_dispatch.world import Field, memory
from uav_dispatch.world.memory import MemoryLimitError


def empty_field(side: int) -> Field:
    return Field(np.zeros((side, side), dtype=bool))


@pytest.mark.parametrize("value", ["big", 8.0e9, None, True, [1]])
def test_max_table_bytes_must_be_an_integer(value: object) -> None:
    with pytest.raises(TypeError, match=r"max_table_bytes must be an integer"):
        Oracle(empty_field(3), max_table_bytes=value)  # type: ignore[arg-type]


def test_max_table_bytes_must_be_positive(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"max_table_bytes must be >= 1, got 0"):
        Oracle(empty_field(3), max_table_bytes=0)
    with pytest.raises(TypeError, match=r"max_table_bytes"):
        Oracle.load(tmp_path / "none.npz", max_table_bytes="big")  # type: ignore[arg-type]


def test_the_estimate_is_what_floyd_warshall_allocates() -> None:
    oracle = Oracle(empty_field(6), engine="floyd_warshall").prepare()
    dist, nxt = oracle._all_pairs(), oracle._next
    assert nxt is not None  # a small field keeps its successor table
    assert oracle.table_bytes() == dist.nbytes + nxt.nbytes == 36 * 36 * (4 + 2)


def test_a_200x200_empty_field_is_checked_against_the_machine(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 40,000 free cells: all pairs need 40000^2 x (4 + 4) B = 11.9 GiB; with the cap raised out of
    # the way, the machine's 6 GiB is what refuses it, before anything is allocated.
    monkeypatch.setattr(memory, "available_bytes", lambda: 6 * 1024**3)
    field = empty_field(200)
    with pytest.raises(MemoryLimitError) as caught:
        Oracle(field, engine="floyd_warshall", max_table_bytes=2**62)
    message = str(caught.value)
    assert "field 200x200 has 40000 free cells" in message
    # 12.8e9 B of tables + 40,000 x 8 B of index = 11.9 GiB.
    assert "cache 11.9 GiB, more than 90% of the 6.0 GiB this machine has available" in message
    with pytest.raises(MemoryLimitError, match=r"dijkstra engine's n_free x n_free table"):
        Oracle(field, engine="dijkstra", max_table_bytes=2**62)  # 40000^2 x 4 B = 6.0 GiB
    monkeypatch.setattr(memory, "available_bytes", lambda: 16 * 1024**3)
    dense = Oracle(field, engine="dijkstra", max_table_bytes=2**62)
    assert dense.table_bytes() == 6.4e9
    assert dense.working_bytes() == 40_000 * 8 + 1024 * 40_000 * 16  # 0.66 GB of cache


def test_the_per_target_cache_counts_against_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    # visibility_search on 100x100: tiny runs, but 10^6 cached results of 160 kB would not fit.
    monkeypatch.setattr(memory, "available_bytes", lambda: 8 * 1024**3)
    field = empty_field(100)
    Oracle(field, engine="visibility_search", cache_size=1024)
    with pytest.raises(MemoryLimitError, match=r"a full per-target cache 149\.0 GiB"):
        Oracle(field, engine="visibility_search", cache_size=10**6)


def test_the_cap_still_wins_when_it_is_lower(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(memory, "available_bytes", lambda: 64 * 1024**3)
    with pytest.raises(ValueError, match=r"above max_table_bytes=1\.0 MiB"):
        Oracle(empty_field(40), engine="floyd_warshall", max_table_bytes=2**20)
    monkeypatch.setattr(memory, "available_bytes", lambda: None)  # unknown: the cap only
    assert Oracle(empty_field(20), engine="floyd_warshall").engine == "floyd_warshall"
