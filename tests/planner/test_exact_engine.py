"""The visibility_search engine: its sweep, run table and search against their slow twins,
its distances against Floyd-Warshall on random and adversarial fields, and its properties on
every shipped map."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.checks import check_path as shared_check_path
from tests.strategies import density_fields
from uav_dispatch import Field, Oracle
from uav_dispatch.planner.reference_visibility import cells_see_reference
from uav_dispatch.planner.visibility import _cells_see, _prefix_tables
from uav_dispatch.planner.visibility_search import (
    VisibilityTable,
    build_runs,
    build_runs_reference,
    choose_landmarks,
    search,
    search_reference,
)
from uav_dispatch.planner.visibility_sweep import visible_from, visible_from_reference
from uav_dispatch.world import make_field, map_names

RTOL = 1e-9
ENGINES = ("floyd_warshall", "dijkstra", "visibility_search")
BIG_MAPS = ("Berlin_1_256", "Paris_1_256", "den520d")

COUNTEREXAMPLE = """
..@.....
......@.
@@..@...
........
@..@@..@
...@....
@.@....@
........
"""


#: Densities up to 55 %: dense fields make many small shadows and unreachable pairs.
DENSITIES = (0.0, 0.1, 0.25, 0.4, 0.55)


def fields(max_side: int = 12) -> st.SearchStrategy[Field]:
    return density_fields(max_side=max_side, densities=DENSITIES)


def adversarial_fields() -> list[Field]:
    """Hand-made fields where an inexact visibility or pruning rule would show."""
    out = [Field.from_ascii(COUNTEREXAMPLE, name="counterexample")]
    for side in (3, 5, 9, 16):
        grid = np.zeros((side, side + 1), dtype=bool)
        grid[side // 2, side // 2] = True  # a single obstacle
        out.append(Field(grid, name=f"single-{side}"))
    for side in (6, 11, 20):
        grid = np.eye(side, dtype=bool)  # a diagonal wall: corners touch, nothing passes
        grid[side // 2, side // 2] = False  # ... except through one gap
        out.append(Field(grid, name=f"diagonal-{side}"))
        grid = np.zeros((side, side), dtype=bool)
        grid[::2, 1:] = True  # one-cell corridors, a serpentine
        grid[1::4, :] = False
        grid[::4, 0] = False
        grid[2::4, -1] = False
        grid[2::4, 0] = True
        out.append(Field(grid | np.zeros_like(grid), name=f"serpentine-{side}"))
        checker = (np.add.outer(np.arange(side), np.arange(side)) % 2).astype(bool)
        out.append(Field(checker, name=f"checkerboard-{side}"))
        sparse = np.zeros((side, side), dtype=bool)
        sparse[::2, ::2] = True  # posts on a lattice: many exact corner grazes
        sparse[0, 0] = False
        out.append(Field(sparse, name=f"posts-{side}"))
    out.append(Field(_spiral(15), name="spiral-15"))
    out.append(Field(_spiral(22), name="spiral-22"))
    for p, q in ((1, 2), (2, 3), (3, 5), (1, 3), (4, 7)):
        # Obstacles whose corners lie on or next to lines of rational slope p / q.
        grid = np.zeros((18, 25), dtype=bool)
        for x in range(0, 25, 3):
            y = (x * p) // q
            if y + 2 < 18:
                grid[y + 2, x] = True
        out.append(Field(grid, name=f"grazes-{p}-{q}"))
    return out


def _spiral(side: int) -> np.ndarray:
    grid = np.zeros((side, side), dtype=bool)
    lo, hi = 1, side - 2
    while lo < hi:
        grid[lo, lo : hi + 1] = True
        grid[lo : hi + 1, hi] = True
        grid[hi, lo + 1 : hi + 1] = True
        grid[lo + 2 : hi + 1, lo] = True
        grid[lo + 1, lo] = False
        lo, hi = lo + 2, hi - 2
    return grid


def sees_exact(field: Field):
    tables = _prefix_tables(field.obstacles)
    width = field.width
    flat = field.obstacles.ravel()

    def sees(a: int, b: int) -> bool:
        if flat[a] or flat[b]:
            return False
        return bool(_cells_see(*tables, *divmod(a, width), *divmod(b, width)))

    return sees


def check_engine_against_floyd_warshall(
    field: Field, rng: np.random.Generator, n_targets: int, k: int = 6
) -> tuple[int, float]:
    """Trees and K-goal searches of one field against float64 Floyd-Warshall.

    Returns the number of source-target pairs compared and the largest relative difference.
    """
    fw = Oracle(field, engine="floyd_warshall", dtype=np.float64)
    vs = Oracle(field, engine="visibility_search", dtype=np.float64)
    free = field.free_cells
    worst, pairs = 0.0, 0
    for target in rng.choice(free, size=min(n_targets, free.size), replace=False):
        target = int(target)
        expected = fw.free_distances_to(target).astype(np.float64)
        cells = rng.choice(free, size=k)
        got = vs.distances_from(cells, target)  # the A*, before any tree exists
        want = expected[vs.free_index[cells]]
        assert np.array_equal(np.isinf(got), np.isinf(want))
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=1e-12)
        for source in cells[:2]:
            check_path(field, vs, int(source), target, float(expected[vs.free_index[source]]))
        tree = vs.free_distances_to(target)
        assert np.array_equal(np.isinf(tree), np.isinf(expected))
        finite = np.isfinite(expected)
        np.testing.assert_allclose(tree[finite], expected[finite], rtol=RTOL, atol=1e-12)
        diff = np.abs(tree[finite] - expected[finite]) / np.maximum(expected[finite], 1.0)
        worst = max(worst, float(diff.max(initial=0.0)))
        pairs += free.size + k
    return pairs, worst


def check_path(field: Field, oracle: Oracle, source: int, target: int, expected: float) -> None:
    shared_check_path(field, oracle, source, target, expected, sees_exact(field), RTOL, 1e-12)


# ---------------------------------------------------------------------- kernels vs twins
@settings(max_examples=60, deadline=None)
@given(fields())
def test_sweep_equals_the_pairwise_test(field: Field) -> None:
    grid = field.obstacles.astype(np.uint8)
    out = np.empty(field.n_cells, dtype=np.int64)
    stamp = np.zeros(field.n_cells, dtype=np.int64)
    sees = sees_exact(field)
    for mark, cell in enumerate(field.free_cells, start=1):
        r0, c0 = divmod(int(cell), field.width)
        n = visible_from(grid, r0, c0, out, stamp, mark)
        got = out[:n].tolist()
        assert len(set(got)) == n
        assert set(got) == {int(b) for b in field.free_cells if sees(int(cell), int(b))}


@pytest.mark.parametrize("field", adversarial_fields(), ids=lambda f: f.name)
def test_sweep_and_runs_on_adversarial_fields(field: Field) -> None:
    free = [int(c) for c in field.free_cells]
    offsets, runs = build_runs(field.obstacles, field.free_cells)
    ref_offsets, ref_runs = build_runs_reference(sees_exact(field), field.height, field.width, free)
    np.testing.assert_array_equal(offsets, ref_offsets)
    np.testing.assert_array_equal(runs, ref_runs)


@settings(max_examples=25, deadline=None)
@given(fields(max_side=6))
def test_runs_search_and_landmarks_match_the_fraction_twin(field: Field) -> None:
    free = [int(c) for c in field.free_cells]

    def sees(a: int, b: int) -> bool:
        return a == b or cells_see_reference(field, a, b)

    grid = field.obstacles.astype(np.uint8)
    out = np.empty(field.n_cells, dtype=np.int64)
    stamp = np.zeros(field.n_cells, dtype=np.int64)
    for mark, cell in enumerate(free, start=1):
        n = visible_from(grid, *divmod(cell, field.width), out, stamp, mark)
        assert set(out[:n].tolist()) == visible_from_reference(field, cell)
    offsets, runs = build_runs(field.obstacles, field.free_cells)
    ref_offsets, ref_runs = build_runs_reference(sees, field.height, field.width, free)
    np.testing.assert_array_equal(offsets, ref_offsets)
    np.testing.assert_array_equal(runs, ref_runs)
    table = VisibilityTable(field.obstacles, offsets, runs)
    landmarks = choose_landmarks(table, 2, field.components[field.free_cells])
    for k in np.flatnonzero(np.isfinite(landmarks).any(axis=0)):  # each: some cell's tree
        root = int(np.argmin(landmarks[:, k]))
        expected, _ = search_reference(sees, free, field.width, root)
        np.testing.assert_allclose(landmarks[:, k], expected, rtol=RTOL)
    for root in range(0, len(free), max(1, len(free) // 4)):
        expected, _ = search_reference(sees, free, field.width, root)
        for prune in (True, False):
            dist, parent, _ = search(table, root, prune=prune)
            np.testing.assert_allclose(dist, expected, rtol=RTOL)
            assert parent[root] == root
            assert ((parent >= 0) == np.isfinite(dist)).all()


@pytest.mark.parametrize("n_landmarks", [0, 1, 6])
def test_goal_search_is_exact_and_settles_every_goal(n_landmarks: int) -> None:
    field = make_field("clustered", height=30, width=34, n_obstacles=160, seed=3)
    table = VisibilityTable(field.obstacles)
    labels = field.components[field.free_cells]
    table.landmarks = choose_landmarks(table, n_landmarks, labels)
    rng = np.random.default_rng(n_landmarks)
    for root in rng.choice(field.n_free, size=8, replace=False):
        full, _, n_all = search(table, int(root))
        same = np.flatnonzero(labels == labels[root])
        goals = rng.choice(same, size=5)
        dist, parent, expanded = search(table, int(root), goals)
        np.testing.assert_allclose(dist[goals], full[goals], rtol=RTOL)
        assert expanded <= n_all
        for g in goals:  # a settled goal's parent chain ends at the root
            node, hops = int(g), 0
            while node != root:
                node, hops = int(parent[node]), hops + 1
                assert node >= 0 and hops <= field.n_free


# ---------------------------------------------------------------------- against Floyd-Warshall
def test_counterexample_bends_away_from_obstacles() -> None:
    field = Field.from_ascii(COUNTEREXAMPLE)
    oracle = Oracle(field, engine="visibility_search")
    source, target = field.cell_index(5, 7), field.cell_index(6, 1)
    d = oracle.distance(source, target)
    assert d == pytest.approx(7.35917, abs=1e-5)
    fw = Oracle(field, engine="floyd_warshall", dtype=np.float64).distance(source, target)
    assert d == pytest.approx(fw, rel=RTOL)
    check_path(field, oracle, source, target, d)


@pytest.mark.parametrize("field", adversarial_fields(), ids=lambda f: f.name)
def test_adversarial_fields_match_floyd_warshall(field: Field) -> None:
    check_engine_against_floyd_warshall(field, np.random.default_rng(field.n_free), 6)


@settings(max_examples=30, deadline=None)
@given(fields(max_side=16))
def test_random_fields_match_floyd_warshall(field: Field) -> None:
    check_engine_against_floyd_warshall(field, np.random.default_rng(field.n_cells), 4)


@pytest.mark.slow
def test_large_sweep_against_floyd_warshall() -> None:
    """At least 10,000 pairs over at least 200 fields up to 40x40 (the figures in the doc)."""
    rng = np.random.default_rng(2024)
    pairs, worst, n_fields = 0, 0.0, 0
    candidates = adversarial_fields()
    kinds = ("uniform", "clustered", "city", "rooms")
    while n_fields < 200 or pairs < 10_000:
        if candidates:
            field = candidates.pop()
        else:
            side = int(rng.integers(8, 41))
            grid = rng.random((side, int(rng.integers(8, 41)))) < rng.choice([0.1, 0.2, 0.35])
            grid[0, 0] = False
            field = Field(grid)
            if n_fields % 5 == 4:
                kind = kinds[n_fields % 4]
                field = _generated(kind, side, int(rng.integers(1 << 30)))
        got_pairs, got_worst = check_engine_against_floyd_warshall(field, rng, 3)
        pairs, worst, n_fields = pairs + got_pairs, max(worst, got_worst), n_fields + 1
    assert worst <= RTOL
    print(f"{pairs} pairs over {n_fields} fields, largest relative difference {worst:.3g}")


def _generated(kind: str, side: int, seed: int) -> Field:
    side = max(side, 16)
    if kind in ("uniform", "clustered"):
        return make_field(kind, height=side, width=side, n_obstacles=side * side // 6, seed=seed)
    return make_field(kind, height=side, width=side, seed=seed)


# ---------------------------------------------------------------------- the oracle API
def test_engines_agree_on_dispatch_distances_and_paths() -> None:
    field = make_field("clustered", height=24, width=28, n_obstacles=110, seed=5)
    oracles = [Oracle(field, engine=e, dtype=np.float64) for e in ENGINES]
    rng = np.random.default_rng(1)
    free = field.free_cells
    for _ in range(12):
        cells = rng.choice(free, size=7)
        target = int(rng.choice(free))
        speeds = rng.uniform(0.5, 2.0, size=7)
        ready = rng.uniform(0.0, 3.0, size=7)
        decisions = [o.dispatch(cells, target, speeds, ready) for o in oracles]
        for d in decisions[1:]:
            assert d.uav == decisions[0].uav
            np.testing.assert_allclose(d.etas, decisions[0].etas, rtol=RTOL)
        for oracle, d in zip(oracles, decisions, strict=True):
            np.testing.assert_allclose(
                oracle.distances_from(cells, target),
                _dist(oracle, cells, target),
                rtol=RTOL,
            )
            if d.uav is not None:
                check_path(
                    field, oracle, int(cells[d.uav]), target, (d.eta - ready[d.uav]) * speeds[d.uav]
                )


def _dist(oracle: Oracle, cells: np.ndarray, target: int) -> np.ndarray:
    return np.array([oracle.distance(int(c), target) for c in cells])


def test_tie_rule_and_unreachable_uavs() -> None:
    field = Field.from_ascii(
        """
        .....@...
        .@@@.@.@.
        .@.@.@...
        .@@@.....
        .........
        """
    )
    oracle = Oracle(field, engine="visibility_search")
    target = field.cell_index(4, 4)
    walled = field.cell_index(2, 2)
    left, right = field.cell_index(4, 2), field.cell_index(4, 6)  # mirror images: a tie
    d = oracle.dispatch([walled, right, left], target)
    assert d.uav == 1 and math.isinf(d.etas[0]) and d.etas[1] == pytest.approx(d.etas[2])
    assert d.path == [right, target]
    assert oracle.dispatch([walled], target).uav is None
    assert math.isinf(oracle.distances_from([walled], target)[0])
    assert oracle.path(walled, target) is None and oracle.path(walled, walled) == [walled]
    assert oracle.distance(target, target) == 0.0
    assert oracle.dispatch([target, right], target).path == [target]


def test_next_hops_reproduce_paths_and_match_the_tree() -> None:
    field = Field.random(25, 25, 90, seed=2)
    oracle = Oracle(field, engine="visibility_search")
    fw = Oracle(field, engine="floyd_warshall", dtype=np.float64)
    target = int(field.free_cells[17])
    hops = oracle.next_hops(target)
    np.testing.assert_allclose(oracle.distances_to(target), fw.distances_to(target), rtol=RTOL)
    for source in field.free_cells[::37]:
        path = oracle.path(int(source), target)
        if path is None:
            assert hops[source] == -1
            continue
        walk = [int(source)]
        while walk[-1] != target:
            walk.append(int(hops[walk[-1]]))
        assert walk == path


def test_auto_picks_the_search_engine_on_city_maps() -> None:
    assert Oracle(Field.from_map("Berlin_1_256")).engine == "visibility_search"
    assert Oracle(Field.from_map("empty-32-32")).engine == "floyd_warshall"


def test_memory_cap_is_checked_before_allocation() -> None:
    field = Field.random(40, 40, 100, seed=0)
    with pytest.raises(ValueError, match=r"visibility_search engine.*estimated.*max_table_bytes"):
        Oracle(field, engine="visibility_search", max_table_bytes=10_000)
    # The estimate passes, the exact count of the runs does not: refused before allocating.
    oracle = Oracle(field, engine="visibility_search")
    estimate = oracle.table_bytes()
    oracle.max_table_bytes = estimate // 20
    with pytest.raises(ValueError, match=r"needs exactly .* MiB, above max_table_bytes"):
        oracle.prepare()
    assert not oracle.is_prepared and oracle._table is None
    oracle.max_table_bytes = 10 * estimate
    assert 0 < oracle.prepare().table_bytes() <= 10 * estimate


def test_bad_input_is_refused_before_any_kernel() -> None:
    field = Field.from_ascii("..@\n...\n@..")
    oracle = Oracle(field, engine="visibility_search")
    with pytest.raises(ValueError, match=r"cells\[1\]=2 .*obstacle"):
        oracle.distances_from([0, 2], 4)
    with pytest.raises(TypeError, match=r"cells must hold integer"):
        oracle.distances_from([0.5], 4)
    with pytest.raises(ValueError, match=r"cells must be a non-empty 1-D"):
        oracle.distances_from([], 4)
    with pytest.raises(ValueError, match=r"target=6 .*obstacle"):
        oracle.distances_from([0], 6)
    with pytest.raises(TypeError, match=r"max_table_bytes"):
        Oracle(field, max_table_bytes=1.5)
    assert not oracle.is_prepared


# ---------------------------------------------------------------------- shipped maps
def grid_distances(field: Field, source: int) -> np.ndarray:
    """8-connected grid distances without corner cutting (a diagonal step needs both
    orthogonal neighbours free): a subgraph of the visibility graph, so an upper bound."""
    height, width = field.shape
    free = ~field.obstacles
    dist = np.full(field.n_cells, np.inf)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        r, c = divmod(u, width)
        for dr, dc in itertools.product((-1, 0, 1), repeat=2):
            rr, cc = r + dr, c + dc
            if (dr, dc) == (0, 0) or not (0 <= rr < height and 0 <= cc < width):
                continue
            if not free[rr, cc] or (dr and dc and not (free[r, cc] and free[rr, c])):
                continue
            nd = d + (math.sqrt(2.0) if dr and dc else 1.0)
            if nd < dist[rr * width + cc]:
                dist[rr * width + cc] = nd
                heapq.heappush(heap, (nd, rr * width + cc))
    return dist


def _map_params() -> list:
    marks = {name: [pytest.mark.slow] if name in BIG_MAPS else [] for name in map_names()}
    return [pytest.param(name, marks=marks[name], id=name) for name in map_names()]


@pytest.mark.parametrize("name", _map_params())
def test_distances_lie_between_the_line_and_the_grid_path(name: str) -> None:
    field = Field.from_map(name)
    oracle = Oracle(field, engine="visibility_search")
    rng = np.random.default_rng(7)
    for target in rng.choice(field.free_cells, size=2, replace=False):
        target = int(target)
        upper = grid_distances(field, target)
        cells = rng.choice(field.free_cells, size=10)
        got = oracle.distances_from(cells, target)
        assert np.array_equal(np.isinf(got), np.isinf(upper[cells]))
        ok = np.isfinite(got)
        line = np.hypot(
            *(np.divmod(cells, field.width) - np.array(divmod(target, field.width))[:, None])
        )
        assert (got[ok] <= upper[cells][ok] * (1 + 1e-12)).all()
        assert (got[ok] >= line[ok] * (1 - 1e-12)).all()
        d = oracle.dispatch(cells, target)
        if d.uav is not None:
            check_path(field, oracle, int(cells[d.uav]), target, float(got[d.uav]))


@pytest.mark.slow
def test_landmark_astar_matches_the_trees_on_a_large_field() -> None:
    field = Field.random(100, 100, 1400, seed=11)  # above LANDMARKS_MIN_FREE free cells
    oracle = Oracle(field, engine="visibility_search").prepare()
    assert oracle._table is not None and oracle._table.landmarks.shape[1] == 16
    tree = Oracle(field, engine="visibility_search", cache_size=64)
    tree._table = oracle._table
    rng = np.random.default_rng(3)
    for _ in range(20):
        target = int(rng.choice(field.free_cells))
        cells = rng.choice(field.free_cells, size=10)
        expected = tree.free_distances_to(target)[tree.free_index[cells]]
        np.testing.assert_allclose(oracle.distances_from(cells, target), expected, rtol=RTOL)
        d = oracle.dispatch(cells, target)
        check_path(field, oracle, int(cells[d.uav]), target, float(expected[d.uav]))
    # The parallel landmark trees equal the serial search from the same roots.
    marks = oracle._table.landmarks
    for k in (0, 15):
        root = int(np.argmin(marks[:, k]))
        np.testing.assert_array_equal(marks[:, k], search(oracle._table, root, landmarks=False)[0])


def test_kernel_wrappers_refuse_bad_input() -> None:
    field = Field.from_ascii("..@\n...\n@..")
    table = VisibilityTable(field.obstacles)
    with pytest.raises(ValueError, match="root must be a free index"):
        search(table, 7)
    with pytest.raises(ValueError, match="goals must be free indices"):
        search(table, 0, np.array([0, 9]))
    with pytest.raises(TypeError, match="goals must be a 1-D integer"):
        search(table, 0, np.array([0.5]))
    with pytest.raises(TypeError, match="table must be"):
        search("table", 0)
    with pytest.raises(ValueError, match="cells must be free cells"):
        build_runs(field.obstacles, np.array([2]))
    with pytest.raises(TypeError, match="obstacles must be a 2-D bool"):
        build_runs(np.zeros((3, 3)), np.array([0]))


def test_path_and_distance_after_a_dispatch_reuse_its_search(monkeypatch) -> None:
    from uav_dispatch.planner import oracle as oracle_module

    field = make_field("city", height=40, width=40, seed=4)
    oracle = Oracle(field, engine="visibility_search").prepare()
    free = field.free_cells
    uavs, target = free[[0, 200, 400, 600]], int(free[-1])
    calls = []
    real_search = oracle_module.search
    monkeypatch.setattr(oracle_module, "search", lambda *a: calls.append(1) or real_search(*a))
    decision = oracle.dispatch(uavs, target)
    assert len(calls) == 1
    chosen = int(uavs[decision.uav])
    # What a simulator asks next (the flight's path and its length) needs no second search.
    assert oracle.path(chosen, target) == decision.path
    assert oracle.distance(chosen, target) == decision.eta
    assert len(calls) == 1
    fresh = Oracle(field, engine="visibility_search")
    assert fresh.distance(chosen, target) == pytest.approx(decision.eta, rel=1e-12)


def test_sources_with_cached_trees_answer_by_symmetry_with_valid_paths() -> None:
    field = make_field("rooms", height=36, width=36, seed=2)
    free = field.free_cells
    uavs, targets = free[[3, 150, 420, 700]], free[[50, 333, 901, -1]]
    warm = Oracle(field, engine="visibility_search").prepare()
    cold = Oracle(field, engine="visibility_search").prepare()
    for cell in uavs[:2].tolist():
        warm.free_distances_to(cell)  # the trees of two UAV cells (their bases, say)
    for target in targets.tolist():
        d = warm.dispatch(uavs, target)
        np.testing.assert_allclose(d.etas, cold.distances_from(uavs, target), rtol=1e-12)
        assert d.uav == cold.dispatch(uavs, target).uav
        for k, cell in enumerate(uavs.tolist()):  # every UAV's path, own tree or search
            path = warm.path(cell, target)
            assert path is not None and path[0] == cell and path[-1] == target
            assert all(warm.distance(a, b) == pytest.approx(math.dist(
                field.cell_center(a), field.cell_center(b)), rel=1e-12)
                for a, b in itertools.pairwise(path))  # fmt: skip
            assert field.path_length(path) == pytest.approx(d.etas[k], rel=1e-12)
