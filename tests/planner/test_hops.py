"""Next hops and paths recovered from distances (planner/hops.py) against a plain Python scan of
the dense visibility graph and against the successor table's paths; old and new saved files."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.checks import check_path
from tests.strategies import density_fields
from uav_dispatch import Field, Oracle
from uav_dispatch.planner import free_visibility_graph, reconstruct_path
from uav_dispatch.planner import hops as hops_module
from uav_dispatch.planner import oracle as oracle_module
from uav_dispatch.planner.floyd_warshall import floyd_warshall_inplace, initial_successors
from uav_dispatch.planner.hops import hops_toward, neighbour_lists, walk_toward
from uav_dispatch.planner.reference_visibility import cells_see_reference
from uav_dispatch.sim.routes import FIXED_FIELD_TABLE_MAX_FREE

RTOL32 = 2e-6
DTYPES = (np.float32, np.float64)
#: The real switch size, read before any fixture patches it.
SUCCESSOR_TABLE_MAX_FREE = oracle_module.SUCCESSOR_TABLE_MAX_FREE


@pytest.fixture(autouse=True)
def successor_free(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every Oracle here runs the successor-free mode (the default only above 4,096 free
    cells, too large for these tests)."""
    monkeypatch.setattr(oracle_module, "SUCCESSOR_TABLE_MAX_FREE", 0)


def hops_reference(field: Field, drow: np.ndarray, t: int) -> np.ndarray:
    """The hop rule of planner/hops.py, one vertex at a time over the dense float64 graph: of
    the neighbours closer to ``t`` whose ``w + D`` is within 4 epsilons of the least, the one
    closest to ``t``, lowest index on ties."""
    W = free_visibility_graph(field, dtype=np.float64)
    rows, cols = np.divmod(field.free_cells, field.width)
    tie = 4.0 * float(np.finfo(drow.dtype).eps)
    out = np.full(W.shape[0], -1, dtype=np.int64)
    for i in range(W.shape[0]):
        di = float(drow[i])
        if i == t or math.isinf(di):
            out[i] = t if i == t else -1
            continue
        sums = {}
        for j in range(W.shape[0]):
            if j != i and math.isfinite(W[i, j]) and float(drow[j]) < di:
                dr, dc = int(rows[j] - rows[i]), int(cols[j] - cols[i])
                sums[j] = math.sqrt(float(dr * dr + dc * dc)) + float(drow[j])
        least = min(sums.values())
        near = [j for j, c in sums.items() if c <= least + tie * di]
        out[i] = min(near, key=lambda j: (float(drow[j]), j))
    return out


def successor_tables(field: Field, dtype: type) -> tuple[np.ndarray, np.ndarray]:
    """The Oracle's tables with the successor kernel (the saved version-1 layout)."""
    dist = free_visibility_graph(field, dtype=dtype)
    nxt = initial_successors(dist)
    floyd_warshall_inplace(dist, nxt, symmetric=True)
    return dist, nxt


def sees_in(field: Field) -> Callable[[int, int], bool]:
    return lambda a, b: cells_see_reference(field, a, b)


@settings(max_examples=30, deadline=None)
@given(density_fields(max_side=8), st.sampled_from(DTYPES), st.integers(0, 2**16))
def test_recovered_hops_match_the_python_scan_and_give_shortest_paths(
    field: Field, dtype: type, seed: int
) -> None:
    oracle = Oracle(field, engine="floyd_warshall", dtype=dtype)
    dist, nxt = successor_tables(field, dtype)
    np.testing.assert_array_equal(oracle.free_distances_to(int(field.free_cells[0])), dist[0])
    free = field.free_cells
    rng = np.random.default_rng(seed)
    rtol = RTOL32 if dtype == np.float32 else 1e-12
    for t in rng.choice(free.size, size=min(3, free.size), replace=False):
        t = int(t)
        hops = oracle.next_hops(int(free[t]))
        expected = hops_reference(field, dist[t], t)
        want = np.full(field.n_cells, -1, dtype=np.int64)
        want[free[expected >= 0]] = free[expected[expected >= 0]]
        np.testing.assert_array_equal(hops, want)
        for s in range(free.size):
            # The successor table's path: the same length (up to rounding), maybe other cells.
            old = reconstruct_path(nxt, s, t)
            d = float(dist[t, s])
            check_path(field, oracle, int(free[s]), int(free[t]), d, sees_in(field), rtol, 1e-9)
            assert (old is None) == math.isinf(d)
            path = oracle.path(int(free[s]), int(free[t]))
            if old is not None and path is not None:
                ours, theirs = field.path_length(path), field.path_length(free[old])
                assert ours == pytest.approx(theirs, rel=rtol, abs=1e-9)
                # Following next_hops reproduces path().
                walked = [int(free[s])]
                while walked[-1] != free[t]:
                    walked.append(int(hops[walked[-1]]))
                assert walked == path


@pytest.mark.parametrize("dtype", DTYPES)
def test_serial_and_parallel_kernels_agree_with_the_twin(dtype: type) -> None:
    field = Field.random(14, 15, 50, seed=2)
    W = free_visibility_graph(field, dtype=dtype)
    offsets, nbrs = neighbour_lists(W)
    dense = [
        np.flatnonzero(np.isfinite(W[i]) & (np.arange(W.shape[0]) != i)) for i in range(len(W))
    ]
    np.testing.assert_array_equal(nbrs, np.concatenate(dense))
    np.testing.assert_array_equal(np.diff(offsets), [len(d) for d in dense])
    for kernel in (hops_module._count_kernel, hops_module._count_serial):
        counts = np.empty(W.shape[0], np.int64)
        kernel(W, counts)
        np.testing.assert_array_equal(counts, np.diff(offsets))
    dist, _ = successor_tables(field, dtype)
    rows, cols = np.divmod(field.free_cells.astype(np.int64), field.width)
    for t in (0, 17, W.shape[0] - 1):
        want = hops_reference(field, dist[t], t)
        for kernel in (hops_module._hops_kernel, hops_module._hops_serial):
            out = np.empty(W.shape[0], np.int32)
            kernel(offsets, nbrs, rows, cols, dist[t], t, 1e-5, hops_module._tie(dist[t]), out)
            np.testing.assert_array_equal(out, want)
        for a in (3, 40):
            path = walk_toward(offsets, nbrs, rows, cols, dist[t], a, t, 1e-5)
            walked = [a]
            while walked[-1] != t:
                walked.append(int(want[walked[-1]]))
            assert path == walked


def test_a_table_that_does_not_match_the_graph_is_reported() -> None:
    field = Field.random(10, 10, 20, seed=5)
    W = free_visibility_graph(field)
    offsets, nbrs = neighbour_lists(W)
    dist, _ = successor_tables(field, np.float32)
    rows, cols = np.divmod(field.free_cells.astype(np.int64), field.width)
    drow = dist[0].copy()
    far = int(np.argmax(np.where(np.isfinite(drow), drow, -1)))
    drow[far] *= 0.5  # shorter than any route through its neighbours
    # The halved entry fails, and so do the vertices whose route runs through it.
    with pytest.raises(RuntimeError, match=r"to vertex 0 do not match the graph at vertex \d+"):
        hops_toward(offsets, nbrs, rows, cols, drow, 0, 1e-5)
    with pytest.raises(RuntimeError, match="do not match the graph"):
        walk_toward(offsets, nbrs, rows, cols, drow, far, 0, 1e-5)


def test_the_paper_field_paths_are_shortest_and_no_successor_table_is_held() -> None:
    field = Field.random(30, 30, 100, seed=0)
    oracle = Oracle(field, engine="floyd_warshall").prepare()
    assert oracle._next is None and oracle._adjacency is not None
    m = field.n_free
    offsets, nbrs = oracle._adjacency
    # Fewer bytes than the int16 successor table it replaces, and counted exactly.
    assert nbrs.dtype == np.int16 and nbrs.nbytes + offsets.nbytes < 2 * m * m
    assert oracle.table_bytes() == 4 * m * m + nbrs.nbytes + offsets.nbytes
    rng = np.random.default_rng(3)
    for a, b in rng.choice(field.free_cells, size=(30, 2)):
        d = oracle.distance(int(a), int(b))
        check_path(field, oracle, int(a), int(b), d, sees_in(field), RTOL32, 1e-9)


def _save_v1(field: Field, path: Path) -> None:
    """Write a version-1 file as the successor-table Oracle did."""
    dist, nxt = successor_tables(field, np.float32)
    arrays = {"dist": dist, "next": nxt}
    meta = {
        "format_version": np.int64(1),
        "engine": np.str_("floyd_warshall"),
        "dtype": np.str_("float32"),
        "field_hash": np.str_(oracle_module.field_hash(field)),
        "state_hash": np.str_(oracle_module._arrays_hash(arrays)),
        "obstacles": np.asarray(field.obstacles),
        "name": np.str_(field.name),
    }
    np.savez(path, **meta, **arrays)


def test_old_files_with_successors_and_new_files_without_both_load(tmp_path: Path) -> None:
    field = Field.random(14, 17, 40, seed=3)
    old, new = tmp_path / "v1.npz", tmp_path / "v2.npz"
    _save_v1(field, old)
    fresh = Oracle(field, engine="floyd_warshall")
    fresh.save(new)
    with np.load(new) as data:
        assert int(data["format_version"]) == oracle_module.SAVE_FORMAT_VERSION == 2
        assert "next" not in data.files and {"nbr_offsets", "nbrs"} <= set(data.files)
    v1, v2 = Oracle.load(old, field), Oracle.load(new, field)
    assert v1._next is not None and v2._next is None and v2._adjacency is not None
    _, nxt = successor_tables(field, np.float32)
    free = field.free_cells
    rng = np.random.default_rng(0)
    for target in rng.choice(free.size, size=4, replace=False):
        t = int(free[target])
        np.testing.assert_array_equal(v1.free_distances_to(t), v2.free_distances_to(t))
        np.testing.assert_array_equal(v2.next_hops(t), fresh.next_hops(t))
        # The old file answers from its successor table, as before.
        column = nxt[:, target].astype(np.int64)
        assert v1.next_hops(t)[free[column >= 0]].tolist() == free[column[column >= 0]].tolist()
        for s in rng.choice(free, size=5):
            d = v2.distance(int(s), t)
            for oracle in (v1, v2):
                check_path(field, oracle, int(s), t, d, sees_in(field), RTOL32, 1e-9)
    # An oracle read from an old file saves in the new version, keeping its successor table.
    resaved = tmp_path / "resaved.npz"
    v1.save(resaved)
    with np.load(resaved) as data:
        assert int(data["format_version"]) == 2 and "next" in data.files
    assert Oracle.load(resaved, field).distance(int(free[0]), int(free[-1])) == v1.distance(
        int(free[0]), int(free[-1])
    )


def test_corrupt_neighbour_lists_and_mixed_layouts_are_refused(tmp_path: Path) -> None:
    field = Field.random(10, 12, 25, seed=1)
    path = tmp_path / "oracle.npz"
    Oracle(field, engine="floyd_warshall").save(path)
    with np.load(path) as data:
        content = {key: data[key] for key in data.files}
    state = ("dist", "nbr_offsets", "nbrs")

    def write(**changes: np.ndarray) -> Path:
        arrays = {k: changes.get(k, content[k]) for k in state}
        out = dict(content, **arrays)
        out["state_hash"] = np.str_(oracle_module._arrays_hash(arrays))
        np.savez(tmp_path / "bad.npz", **out)
        return tmp_path / "bad.npz"

    nbrs = content["nbrs"].copy()
    nbrs[0] = field.n_free  # out of range
    with pytest.raises(ValueError, match="neighbour lists"):
        Oracle.load(write(nbrs=nbrs))
    with pytest.raises(ValueError, match="neighbour lists"):
        Oracle.load(write(nbr_offsets=content["nbr_offsets"][:-1]))
    # Version 1 never had neighbour lists.
    content["format_version"] = np.int64(1)
    with pytest.raises(ValueError, match="engine 'floyd_warshall' with arrays"):
        Oracle.load(write())


def test_small_fields_keep_the_successor_table(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(oracle_module, "SUCCESSOR_TABLE_MAX_FREE", SUCCESSOR_TABLE_MAX_FREE)
    field = Field.random(20, 20, 60, seed=5)
    oracle = Oracle(field, engine="floyd_warshall").prepare()
    assert oracle._next is not None and oracle._adjacency is None
    _, nxt = successor_tables(field, np.float32)
    np.testing.assert_array_equal(oracle._next, nxt)
    free = field.free_cells
    for a, b in np.random.default_rng(1).choice(free.size, size=(20, 2)):
        expected = reconstruct_path(nxt, int(a), int(b))
        path = oracle.path(int(free[a]), int(free[b]))
        assert path == (None if expected is None else free[expected].tolist())


def test_every_field_the_simulation_tables_keeps_successors() -> None:
    # The fixed fields the routes layer gives Floyd-Warshall are also the vector envs' fields,
    # which read the next hops toward every free cell: those need the successor table.
    assert FIXED_FIELD_TABLE_MAX_FREE <= SUCCESSOR_TABLE_MAX_FREE


def test_the_successors_option_overrides_the_size_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(oracle_module, "SUCCESSOR_TABLE_MAX_FREE", SUCCESSOR_TABLE_MAX_FREE)
    field = Field.random(12, 12, 20, seed=2)
    lean = Oracle(field, engine="floyd_warshall", successors=False).prepare()
    table = Oracle(field, engine="floyd_warshall", successors=True).prepare()
    assert lean._next is None and lean._adjacency is not None
    assert table._next is not None and table._adjacency is None
    free = field.free_cells
    for t in free[::7].tolist():
        np.testing.assert_array_equal(lean.free_distances_to(t), table.free_distances_to(t))
    for bad in ("yes", 1, 0.0):
        with pytest.raises(TypeError, match="successors must be True, False or None"):
            Oracle(field, successors=bad)  # type: ignore[arg-type]
