"""The oracle: distances and paths against scipy over the slow visibility twin, both engines,
and the paper's dispatch rule with per-UAV speeds and ready times."""

from __future__ import annotations

import math
import pickle

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import floyd_warshall as scipy_floyd_warshall

from tests.checks import check_path as shared_check_path
from tests.strategies import density_fields
from uav_dispatch import Field, Oracle
from uav_dispatch.planner import dense_dijkstra, free_visibility_graph
from uav_dispatch.planner.reference_visibility import (
    cells_see_reference,
    dijkstra_reference,
    visibility_graph_reference,
)
from uav_dispatch.world import make_field

ENGINES = ("floyd_warshall", "dijkstra")
RTOL32 = 2e-6


def reference_distances(field: Field) -> np.ndarray:
    """All-pairs distances from scipy over the exact pure-Python visibility graph."""
    return scipy_floyd_warshall(visibility_graph_reference(field), directed=False)


def check_path(field: Field, oracle: Oracle, source: int, target: int, expected: float) -> None:
    def sees(a: int, b: int) -> bool:
        return cells_see_reference(field, a, b)

    shared_check_path(field, oracle, source, target, expected, sees, RTOL32, 1e-9)


@settings(max_examples=40, deadline=None)
@given(density_fields(), st.sampled_from(ENGINES))
def test_distances_and_paths_match_scipy_over_the_slow_twin(field: Field, engine: str) -> None:
    expected = reference_distances(field)
    oracle = Oracle(field, engine=engine)
    free = [int(c) for c in field.free_cells]
    for source in free:
        for target in free:
            got = oracle.distance(source, target)
            if math.isinf(expected[source, target]):
                assert math.isinf(got)
            else:
                assert got == pytest.approx(expected[source, target], rel=RTOL32)
    rng = np.random.default_rng(len(free))
    for source, target in rng.choice(free, size=(min(12, len(free) ** 2), 2)):
        check_path(field, oracle, int(source), int(target), expected[source, target])


@pytest.mark.parametrize("seed", range(3))
def test_engines_agree_on_larger_fields(seed: int) -> None:
    field = make_field("clustered", height=24, width=30, n_obstacles=120, seed=seed)
    fw = Oracle(field, engine="floyd_warshall", dtype=np.float64)
    dj = Oracle(field, engine="dijkstra", dtype=np.float64)
    rng = np.random.default_rng(seed)
    free = field.free_cells
    for target in rng.choice(free, size=5, replace=False):
        np.testing.assert_allclose(fw.distances_to(target), dj.distances_to(target), rtol=1e-12)
        for source in rng.choice(free, size=5, replace=False):
            d = fw.distance(source, target)
            for oracle in (fw, dj):
                check_path(field, oracle, int(source), int(target), d)


def test_path_properties_on_the_paper_field() -> None:
    field = Field.random(60, 60, 100, seed=0)
    oracle = Oracle(field, engine="floyd_warshall").prepare()
    assert oracle.engine == "floyd_warshall" and oracle.is_prepared
    rng = np.random.default_rng(1)
    cells = rng.choice(field.free_cells, size=(40, 3))
    for a, b, c in cells:
        ab, bc, ac = oracle.distance(a, b), oracle.distance(b, c), oracle.distance(a, c)
        assert ab == oracle.distance(b, a)  # symmetric
        assert ac <= ab + bc + 1e-4  # triangle inequality
        assert ab >= math.dist(field.cell_center(a), field.cell_center(b)) - 1e-4
        path = oracle.path(a, b)
        assert path is not None
        assert field.path_length(path) == pytest.approx(ab, rel=1e-5)


def test_dijkstra_kernel_matches_heap_twin() -> None:
    field = Field.random(15, 15, 40, seed=4)
    weights = free_visibility_graph(field, dtype=np.float64)
    for target in (0, 7, weights.shape[0] - 1):
        dist, parent = dense_dijkstra(weights, target)
        np.testing.assert_allclose(dist, dijkstra_reference(weights, target), rtol=1e-12)
        reachable = np.isfinite(dist)
        assert (parent[~reachable] == -1).all() and parent[target] == target


@numba.njit(cache=True)
def _full_scan_dijkstra(weights, target, dist, parent):  # pragma: no cover - compiled
    """The plain dense Dijkstra: select the first unsettled minimum over every vertex, then
    relax every vertex (the kernel before it visited only the unsettled ones)."""
    m = weights.shape[0]
    key = np.full(m, np.inf)
    dist[:] = np.inf
    parent[:] = -1
    key[target] = 0.0
    dist[target] = 0.0
    parent[target] = target
    for _ in range(m):
        u = np.argmin(key)
        best = key[u]
        if best == np.inf:
            break
        key[u] = np.inf
        for v in range(m):
            candidate = best + weights[u, v]
            if candidate < dist[v]:
                dist[v] = candidate
                key[v] = candidate
                parent[v] = u


@settings(max_examples=60, deadline=None)
@given(field=density_fields(max_side=9), dtype=st.sampled_from([np.float32, np.float64]))
def test_dijkstra_kernel_equals_the_full_scan_bit_for_bit(field: Field, dtype: type) -> None:
    # Sparse fields have many equal-length paths: the parents must break ties the same way.
    weights = free_visibility_graph(field, dtype=dtype)
    m = weights.shape[0]
    for target in sorted({0, m // 2, m - 1}):
        dist, parent = dense_dijkstra(weights, target)
        want_dist, want_parent = np.empty(m), np.empty(m, parent.dtype)
        _full_scan_dijkstra(weights, target, want_dist, want_parent)
        np.testing.assert_array_equal(dist, want_dist)
        np.testing.assert_array_equal(parent, want_parent)


def test_unreachable_is_inf_and_none_paper_figure_5a() -> None:
    # The source is walled in: no route to the destination.
    field = Field.from_ascii(
        """
        .....
        .@@@.
        .@.@.
        .@@@.
        .....
        """
    )
    source, target = field.cell_index(2, 2), field.cell_index(0, 0)
    for engine in ENGINES:
        oracle = Oracle(field, engine=engine)
        assert math.isinf(oracle.distance(source, target))
        assert oracle.path(source, target) is None
        assert oracle.path(source, source) == [source]
        assert oracle.distance(source, source) == 0.0
        d = oracle.dispatch([source], target)
        assert d.uav is None and math.isinf(d.eta) and d.path is None
        assert math.isinf(d.etas[0])


def test_distance_around_a_wall() -> None:
    field = Field.from_ascii(
        """
        .....
        .@@@.
        .....
        """
    )
    oracle = Oracle(field)
    a, b = field.cell_index(1, 0), field.cell_index(1, 4)
    # The diagonal (1,0) -> (0,1) grazes the corner of the obstacle (1,1), so it is blocked,
    # and so is every shortcut to the far side: (1,0) -> (0,0) -> (0,4) -> (1,4) = 1 + 4 + 1.
    assert oracle.distance(a, b) == pytest.approx(6.0)
    assert field.path_length(oracle.path(a, b)) == pytest.approx(6.0)


# ---------------------------------------------------------------------- dispatch
def etas_by_hand(oracle: Oracle, cells, target, speeds, ready) -> np.ndarray:
    return np.array(
        [r + oracle.distance(c, target) / s for c, s, r in zip(cells, speeds, ready, strict=True)]
    )


@pytest.mark.parametrize("engine", ENGINES)
def test_dispatch_picks_the_soonest_arrival(engine: str) -> None:
    field = Field.random(20, 20, 60, seed=2)
    oracle = Oracle(field, engine=engine)
    rng = np.random.default_rng(0)
    for _ in range(30):
        k = int(rng.integers(1, 12))
        cells = rng.choice(field.free_cells, size=k)
        target = int(rng.choice(field.free_cells))
        speeds = rng.uniform(0.5, 3.0, size=k)
        ready = rng.uniform(0.0, 10.0, size=k)
        d = oracle.dispatch(cells, target, speeds=speeds, ready_times=ready)
        expected = etas_by_hand(oracle, cells, target, speeds, ready)
        np.testing.assert_allclose(d.etas, expected, rtol=1e-12)
        assert d.uav == int(np.argmin(expected))
        assert d.eta == pytest.approx(expected.min())
        assert d.path[0] == cells[d.uav] and d.path[-1] == target
        assert field.path_length(d.path) == pytest.approx(oracle.distance(cells[d.uav], target))


def test_speed_and_ready_time_change_the_choice() -> None:
    field = Field(np.zeros((1, 11), dtype=bool))
    cells, target = [0, 8], 10  # distances 10 and 2
    oracle = Oracle(field)
    assert oracle.dispatch(cells, target).uav == 1
    assert oracle.dispatch(cells, target, speeds=[6.0, 1.0]).uav == 0  # 10/6 < 2
    assert oracle.dispatch(cells, target, ready_times=[0.0, 9.0]).uav == 0  # 10 < 11
    d = oracle.dispatch(cells, target, speeds=[2.0, 1.0], ready_times=[1.0, 5.0])
    np.testing.assert_allclose(d.etas, [6.0, 7.0])
    assert d.uav == 0 and d.eta == pytest.approx(6.0)


@pytest.mark.parametrize("engine", ENGINES)
def test_ties_go_to_the_lowest_index(engine: str) -> None:
    field = Field.random(31, 31, 0, seed=0)
    oracle = Oracle(field, engine=engine)
    centre = field.cell_index(15, 15)
    # Mirror images of each other around the centre: equal distances by symmetry, summed in
    # different orders (float32 rounding may differ in the last bit).
    ring = [field.cell_index(15 + dr, 15 + dc) for dr, dc in [(7, 3), (-7, -3), (3, -7), (-3, 7)]]
    for order in (ring, ring[::-1], ring[1:] + ring[:1]):
        d = oracle.dispatch(order, centre)
        assert d.uav == 0
    far = field.cell_index(0, 0)
    assert oracle.dispatch([far, *ring], centre).uav == 1


def test_dispatch_skips_unreachable_uavs() -> None:
    field = Field.from_ascii(
        """
        ..@....
        ..@....
        @@@....
        """
    )
    oracle = Oracle(field)
    walled, free_uav, target = 0, field.cell_index(0, 6), field.cell_index(2, 3)
    d = oracle.dispatch([walled, free_uav], target)
    assert d.uav == 1 and math.isinf(d.etas[0]) and math.isfinite(d.etas[1])


def test_thousand_uavs_gather() -> None:
    field = Field.random(30, 30, 40, seed=1)
    oracle = Oracle(field)
    rng = np.random.default_rng(5)
    cells = rng.choice(field.free_cells, size=1000)
    target = int(field.free_cells[17])
    d = oracle.dispatch(cells, target)
    column = oracle.distances_to(target)[cells]
    np.testing.assert_allclose(d.etas, column)
    assert d.uav == int(np.argmin(column))


def test_lazy_preparation_and_pickle() -> None:
    field = Field.random(10, 10, 20, seed=0)
    oracle = Oracle(field)
    assert not oracle.is_prepared
    value = oracle.distance(0, 99) if field.is_free(0) and field.is_free(99) else None
    assert oracle.is_prepared
    clone = pickle.loads(pickle.dumps(oracle))
    if value is not None:
        assert clone.distance(0, 99) == value


def test_auto_engine_choice() -> None:
    assert Oracle(Field.random(30, 30, 100, seed=0)).engine == "floyd_warshall"
    assert Oracle(Field.random(60, 60, 100, seed=0)).engine == "visibility_search"


# ---------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def small() -> tuple[Field, Oracle]:
    field = Field.from_ascii("..@\n...\n@..")
    return field, Oracle(field)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"uav_cells": [2], "target": 0}, ValueError, r"uav_cells\[0\]=2 .*obstacle"),
        ({"uav_cells": [0, 9], "target": 0}, ValueError, r"uav_cells\[1\]=9 is outside"),
        ({"uav_cells": [-1], "target": 0}, ValueError, r"outside"),
        ({"uav_cells": [0], "target": 6}, ValueError, r"target=6 .*obstacle"),
        ({"uav_cells": [0], "target": 42}, ValueError, r"target=42 is outside"),
        ({"uav_cells": [], "target": 0}, ValueError, r"non-empty"),
        ({"uav_cells": [[0]], "target": 0}, ValueError, r"1-D"),
        ({"uav_cells": [0.0], "target": 0}, TypeError, r"integer"),
        ({"uav_cells": [True], "target": 0}, TypeError, r"integer"),
        ({"uav_cells": [0], "target": 1.5}, TypeError, r"target must be an integer"),
        ({"uav_cells": [0, 1], "target": 4, "speeds": [1.0]}, ValueError, r"speeds has shape"),
        ({"uav_cells": [0], "target": 4, "speeds": [0.0]}, ValueError, r"speeds\[0\]"),
        ({"uav_cells": [0], "target": 4, "speeds": [-2.0]}, ValueError, r"positive"),
        ({"uav_cells": [0], "target": 4, "speeds": [math.inf]}, ValueError, r"finite"),
        ({"uav_cells": [0], "target": 4, "speeds": [math.nan]}, ValueError, r"speeds\[0\]"),
        ({"uav_cells": [0], "target": 4, "speeds": ["fast"]}, TypeError, r"speeds must be"),
        (
            {"uav_cells": [0, 1], "target": 4, "ready_times": [0.0]},
            ValueError,
            r"ready_times has shape",
        ),
        ({"uav_cells": [0], "target": 4, "ready_times": [math.nan]}, ValueError, r"finite"),
    ],
)
def test_dispatch_bad_input(small, kwargs, error, match) -> None:
    _, oracle = small
    with pytest.raises(error, match=match):
        oracle.dispatch(**kwargs)


def test_oracle_bad_arguments(small) -> None:
    field, oracle = small
    with pytest.raises(TypeError, match="Field"):
        Oracle("map")
    with pytest.raises(ValueError, match="engine"):
        Oracle(field, engine="astar")
    with pytest.raises(ValueError, match="dtype"):
        Oracle(field, dtype=np.float16)
    with pytest.raises(ValueError, match="cache_size"):
        Oracle(field, cache_size=0)
    with pytest.raises(ValueError, match="obstacle"):
        oracle.distance(2, 0)
    with pytest.raises(ValueError, match="obstacle"):
        oracle.path(0, 6)


def test_table_is_exactly_symmetric_and_rows_serve_as_distances_to() -> None:
    field = Field.random(30, 30, 80, seed=6)
    oracle = Oracle(field).prepare()
    free = field.free_cells
    rng = np.random.default_rng(0)
    for target in rng.choice(free, size=6, replace=False):
        row = oracle.free_distances_to(target)
        assert not row.flags.writeable
        np.testing.assert_array_equal(
            row[oracle.free_index[free]], oracle.distances_to(target)[free]
        )
        for source in rng.choice(free, size=6):
            assert oracle.distance(source, target) == oracle.distance(target, source)
    dj = Oracle(field, engine="dijkstra")
    target = int(free[3])
    np.testing.assert_allclose(
        dj.free_distances_to(target), oracle.free_distances_to(target), rtol=1e-5
    )


def test_symmetrize_kernel_matches_twin() -> None:
    from uav_dispatch.planner.symmetry import symmetrize_min, symmetrize_min_reference

    rng = np.random.default_rng(2)
    for n in (1, 2, 63, 64, 65, 200):
        for dtype in (np.float32, np.float64):
            D = rng.random((n, n)).astype(dtype)
            D[rng.random((n, n)) < 0.2] = np.inf
            expected = symmetrize_min_reference(D)
            np.testing.assert_array_equal(symmetrize_min(D), expected)


def test_too_large_a_field_is_refused_before_any_work() -> None:
    field = Field.random(100, 100, 0, seed=0)
    assert Oracle(field, engine="floyd_warshall").table_bytes() == 10_000**2 * 6
    with pytest.raises(ValueError, match=r"10000 free cells.*max_table_bytes"):
        Oracle(field, engine="floyd_warshall", max_table_bytes=10**8)
