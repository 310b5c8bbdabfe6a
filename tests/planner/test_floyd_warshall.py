"""Floyd-Warshall kernel against its twins (textbook numpy, the paper's Figure 4, scipy)."""

from __future__ import annotations

import doctest
import importlib

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import floyd_warshall as scipy_floyd_warshall

from tests.paper import PAPER_W
from tests.strategies import graphs, make_graph
from uav_dispatch.planner.floyd_warshall import (
    TILE,
    _fw_blocked,
    _fw_blocked_impl,
    _fw_blocked_serial,
    _fw_symmetric,
    _fw_symmetric_impl,
    _fw_symmetric_serial,
    floyd_warshall,
    floyd_warshall_inplace,
    initial_successors,
    successor_dtype,
)
from uav_dispatch.planner.reference import (
    floyd_warshall_python,
    floyd_warshall_reference,
    path_from_intermediates,
)

_fw = importlib.import_module("uav_dispatch.planner.floyd_warshall")

#: The same kernel source compiled without parallel=True (and without a cache), lazily: the
#: first call compiles, and only the slow tier calls them.
SERIAL_KERNEL = numba.njit(_fw_blocked_impl)
SYMMETRIC_SERIAL_KERNEL = numba.njit(_fw_symmetric_impl)


SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- checks
def walk_lengths(W: np.ndarray, nxt: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Follow every successor path at once; check each hop is an edge; return path lengths."""
    n = W.shape[0]
    reach = np.isfinite(dist)
    rows, cols = np.nonzero(reach)
    cur = rows.copy()
    length = np.zeros(rows.size)
    for _ in range(n):
        moving = cur != cols
        if not moving.any():
            break
        nxt_v = nxt[cur[moving], cols[moving]].astype(np.int64)
        assert (nxt_v >= 0).all(), "a successor path runs into -1"
        hop = W[cur[moving], nxt_v]
        assert np.isfinite(hop).all(), "a successor path uses a missing edge"
        length[moving] += hop
        cur[moving] = nxt_v
    assert (cur == cols).all(), "a successor path does not arrive within n hops"
    out = np.full((n, n), np.inf)
    out[rows, cols] = length
    return out


def rtol_for(dtype) -> float:
    return 1e-5 if np.dtype(dtype) == np.float32 else 1e-12


def assert_close(actual: np.ndarray, expected: np.ndarray, dtype) -> None:
    np.testing.assert_array_equal(np.isinf(actual), np.isinf(expected))
    fin = np.isfinite(expected)
    np.testing.assert_allclose(actual[fin], expected[fin], rtol=rtol_for(dtype), atol=1e-9)


def assert_exact_and_well_formed(W, dist, nxt, ref) -> None:
    """Exact on small integer weights (they add up exactly in both dtypes), a zero diagonal,
    and an int16 successor table with -1 exactly where no path is and ``nxt[i, i] = i``."""
    if np.array_equal(W[np.isfinite(W)], np.round(W[np.isfinite(W)])):
        np.testing.assert_array_equal(dist, ref)
    assert (np.diagonal(dist) == 0).all()
    assert nxt.dtype == np.int16
    np.testing.assert_array_equal(nxt == -1, np.isinf(dist))
    np.testing.assert_array_equal(np.diagonal(nxt), np.arange(W.shape[0]))


# --------------------------------------------------------------------------- properties
@SETTINGS
@given(W=graphs(), dtype=st.sampled_from([np.float32, np.float64]))
def test_matches_reference_and_scipy(W, dtype):
    ref, _ = floyd_warshall_reference(W)
    dist, nxt = floyd_warshall(W, dtype=dtype)
    assert dist.dtype == dtype and dist.shape == W.shape
    assert_close(dist, ref, dtype)
    assert_close(dist, scipy_floyd_warshall(W), dtype)
    # Same kernel, same operations on D: distances-only gives the very same numbers.
    np.testing.assert_array_equal(floyd_warshall(W, successors=False, dtype=dtype), dist)
    assert_exact_and_well_formed(W, dist, nxt, ref)


@SETTINGS
@given(W=graphs(), dtype=st.sampled_from([np.float32, np.float64]))
def test_successor_paths_are_valid_and_shortest(W, dtype):
    dist, nxt = floyd_warshall(W, dtype=dtype)
    lengths = walk_lengths(W, nxt, dist)
    assert_close(lengths, dist.astype(np.float64), dtype)


@SETTINGS
@given(W=graphs(max_n=40, zero_weights=True, integer=True))
def test_zero_weight_edges_give_exact_paths(W):
    dist, nxt = floyd_warshall(W, dtype=np.float64)
    np.testing.assert_array_equal(dist, floyd_warshall_reference(W)[0])
    np.testing.assert_array_equal(walk_lengths(W, nxt, dist), dist)


@SETTINGS
@given(W=graphs(max_n=60, symmetric=True), dtype=st.sampled_from([np.float32, np.float64]))
def test_symmetric_input_gives_symmetric_output_and_triangle_inequality(W, dtype):
    dist = floyd_warshall(W, successors=False, dtype=dtype).astype(np.float64)
    assert_close(dist, dist.T, dtype)
    assert (dist <= W * (1 + rtol_for(dtype))).all()
    tol = rtol_for(dtype) * np.where(np.isfinite(dist), dist, 0).max()
    for k in range(W.shape[0]):
        assert (dist <= dist[:, k, None] + dist[None, k, :] + tol).all()


@SETTINGS
@given(W=graphs(symmetric=True), dtype=st.sampled_from([np.float32, np.float64]))
def test_symmetric_kernel_matches_reference_and_is_exactly_symmetric(W, dtype):
    dist, nxt = floyd_warshall(W, dtype=dtype, symmetric=True)
    assert dist.dtype == dtype and dist.shape == W.shape
    np.testing.assert_array_equal(dist, dist.T)
    ref = floyd_warshall_reference(W)[0]
    assert_close(dist, ref, dtype)
    assert_close(dist, floyd_warshall(W, successors=False, dtype=dtype), dtype)
    # Distances only: the very same numbers, as for the general kernel.
    np.testing.assert_array_equal(
        floyd_warshall(W, successors=False, dtype=dtype, symmetric=True), dist
    )
    assert_exact_and_well_formed(W, dist, nxt, ref)
    assert_close(walk_lengths(W, nxt, dist), dist.astype(np.float64), dtype)


@SETTINGS
@given(W=graphs(max_n=40, integer=True))
def test_paper_figure4_twin_matches(W):
    D, P = floyd_warshall_python(W)
    np.testing.assert_array_equal(np.array(D), floyd_warshall_reference(W)[0])
    n = W.shape[0]
    for i in range(n):
        for j in range(n):
            path = path_from_intermediates(P, D, i, j)
            if path is None:
                assert D[i][j] == np.inf
                continue
            assert path[0] == i and path[-1] == j
            assert W[path[:-1], path[1:]].sum() == D[i][j]


# --------------------------------------------------------------------------- kernel details
#: The kernels by name: the parallel compile, the module's own serial compile (used below
#: SERIAL_BELOW vertices), an uncached serial twin, and the arguments after ``tile, chunk``.
KERNELS = {
    "general": (_fw_blocked, _fw_blocked_serial, SERIAL_KERNEL, ()),
    "symmetric, block table": (
        _fw_symmetric,
        _fw_symmetric_serial,
        SYMMETRIC_SERIAL_KERNEL,
        (True,),
    ),
    "symmetric, carried": (_fw_symmetric, _fw_symmetric_serial, SYMMETRIC_SERIAL_KERNEL, (False,)),
}


def assert_compiles_agree(seed: int, successors: bool, kind: str, twin: bool, dtype) -> None:
    # A small tile and chunk give many blocks and chunk edges on a small matrix.
    symmetric = kind != "general"
    W = make_graph(seed, 83 + seed, density=0.2, isolated=0.1, symmetric=symmetric)
    W = W.astype(dtype)
    parallel, serial, uncached, extra = KERNELS[kind]
    runs = []
    for kernel in (parallel, serial, uncached) if twin else (parallel, serial):
        D = W.copy()
        N = initial_successors(D) if successors else np.empty((0, 0), np.int16)
        unresolved = kernel(D, N, 16, 40, *extra)
        assert unresolved == (0 if symmetric else None)
        runs.append((D, N))
    for other in runs[1:]:
        np.testing.assert_array_equal(runs[0][0], other[0])
        np.testing.assert_array_equal(runs[0][1], other[1])
    assert_close(runs[0][0], floyd_warshall_reference(W)[0], dtype)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("successors", [False, True])
@pytest.mark.parametrize("kind", sorted(KERNELS))
def test_parallel_kernel_equals_serial_exactly(seed, successors, kind):
    # float32, the planner's dtype: float64 adds two parallel compiles (20 s from a cold
    # cache), which the slow tier's test below makes.
    assert_compiles_agree(seed, successors, kind, twin=False, dtype=np.float32)


@pytest.mark.slow  # full compiles of each kernel (10-17 s each from a cold cache)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("successors", [False, True])
@pytest.mark.parametrize("kind", sorted(KERNELS))
def test_an_uncached_serial_twin_equals_the_cached_compiles(successors, kind, dtype):
    # The same source compiled anew, without parallel=True or a disk cache: a cache entry
    # that served another compile's machine code would differ from it.
    assert_compiles_agree(0, successors, kind, twin=True, dtype=dtype)


# Tiles of 1, 5 and 16 give 8-row groups that straddle the block and short last groups; n is
# odd and not a multiple of 8 or of the tiles.
@pytest.mark.parametrize(("tile", "chunk"), [(1, 1), (5, 7), (16, 40), (200, 2048)])
@pytest.mark.parametrize("n", [1, 2, 9, 61])
def test_symmetric_kernel_tile_and_chunk_sizes_are_exact(tile, chunk, n):
    # float32 (exact on these integers): the parallel compile the planner uses.
    W = make_graph(n + tile, n, density=0.15, integer=True, symmetric=True).astype(np.float32)
    expected = floyd_warshall_reference(W)[0]
    for kernel in (_fw_symmetric, _fw_symmetric_serial):
        D = W.copy()
        assert kernel(D, np.empty((0, 0), np.int16), tile, chunk, True) == 0
        np.testing.assert_array_equal(D, expected)
        for blocks in (True, False):
            D = W.copy()
            N = initial_successors(D)
            assert kernel(D, N, tile, chunk, blocks) == 0
            np.testing.assert_array_equal(D, expected)
            np.testing.assert_array_equal(walk_lengths(W, N, D), D)


@SETTINGS
@given(
    W=graphs(symmetric=True),
    dtype=st.sampled_from([np.float32, np.float64]),
    tile=st.sampled_from([3, 16, TILE]),
)
def test_block_table_and_carried_successors_give_shortest_paths(W, dtype, tile):
    # Both ways of keeping successors, on the same graph: the same distances as without
    # successors, bit for bit, and every successor path as long as its distance.
    D0 = W.astype(dtype)
    _fw_symmetric_serial(D0, np.empty((0, 0), np.int16), tile, 40, True)
    for blocks in (True, False):
        D = W.astype(dtype)
        N = initial_successors(D)
        assert _fw_symmetric_serial(D, N, tile, 40, blocks) == 0
        np.testing.assert_array_equal(D, D0)
        assert_exact_and_well_formed(W, D, N, floyd_warshall_reference(W)[0])
        assert_close(walk_lengths(W, N, D), D.astype(np.float64), dtype)


@pytest.mark.parametrize("zero_weights", [False, True])
def test_symmetric_kernel_reads_only_the_lower_triangle_of_d(zero_weights, monkeypatch):
    # Zero weights make the kernel carry the successors; positive ones keep the block table
    # (from BLOCK_TABLE_FROM vertices, here from any size).
    monkeypatch.setattr(_fw, "BLOCK_TABLE_FROM", 0)
    W = make_graph(4, 70, density=0.2, integer=True, symmetric=True, zero_weights=zero_weights)
    assert _fw._block_table_resolves(*_fw._weight_range(W), 70, W.dtype) != zero_weights
    expected = floyd_warshall_reference(W)[0]
    for successors in (False, True):
        D = W.copy()
        nxt = initial_successors(W) if successors else None
        D[np.triu_indices(70, 1)] = 0.0  # the upper triangle would make every pair 0 apart
        floyd_warshall_inplace(D, nxt, symmetric=True)
        np.testing.assert_array_equal(D, expected)
        if nxt is not None:
            np.testing.assert_array_equal(walk_lengths(W, nxt, D), D)


@pytest.mark.parametrize(
    ("least", "greatest", "n", "dtype", "expected"),
    [
        (1.0, 85.0, 3500, np.float32, True),  # the paper's 60x60 field
        (1.0, 141.0, 10_000, np.float32, True),  # 100x100
        (0.0, 5.0, 10, np.float64, False),  # a zero weight: chains could stall
        (1e-3, 1e4, 10_000, np.float32, False),  # lost in float32's rounding of 1e8
        (1e-3, 1e4, 10_000, np.float64, True),
        (1.0, 1e38, 10, np.float32, False),  # n * greatest overflows
        (np.inf, 0.0, 5, np.float32, True),  # no edges
    ],
)
def test_block_table_needs_weights_that_survive_rounding(least, greatest, n, dtype, expected):
    assert _fw._block_table_resolves(least, greatest, n, dtype) is expected


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_weight_range_reads_the_lower_triangle(dtype):
    W = np.array([[0, 9, 0.5], [2.5, 0, np.inf], [3, 7, 0]], dtype)
    assert _fw._weight_range(W) == (2.5, 7.0)
    assert _fw._weight_range(np.zeros((1, 1), dtype)) == (np.inf, 0.0)
    assert _fw._weight_range(np.array([[0, 1], [np.inf, 0]], dtype)) == (np.inf, 0.0)
    W = make_graph(2, 50, symmetric=True).astype(dtype)
    lower = W[np.tril_indices(50, -1)]
    assert _fw._weight_range(W) == (lower.min(), lower[np.isfinite(lower)].max())


def test_block_pivot_is_the_first_pivot_on_a_shortest_path():
    W = make_graph(11, 90, density=0.1, integer=True, symmetric=True)
    D = floyd_warshall_reference(W)[0]
    rng = np.random.default_rng(0)
    for _ in range(300):
        i, j = rng.integers(0, 90, 2)
        k0 = int(rng.integers(0, 80))
        b = int(rng.integers(1, 11))
        expected = next(
            (k for k in range(k0, k0 + b) if k not in (i, j) and D[i, k] + D[k, j] <= D[i, j]),
            -1,
        )
        assert _fw._block_pivot(D[i], D[j], i, j, k0, b) == expected


def test_resolve_row_follows_pivots_and_reports_what_does_not_resolve():
    # Row 0 of a path 0 - 1 - 2 - 3 - 4: direct to 1, pivots 1 (for 2), 2 (for 3), 3 (for 4).
    state, stack = np.empty(6, np.uint8), np.empty(6, np.int64)
    row = np.array([0, 1, 1, 2, 3, -1], np.int16)
    assert _fw._resolve_row(row, state, stack)
    np.testing.assert_array_equal(row, [0, 1, 1, 1, 1, -1])
    for bad in ([0, 1, 3, 2, 1, -1], [0, 1, 5, 1, 1, -1], [0, 1, -4, 1, 1, -1]):
        # a cycle of pivots, a pivot without a path, a block code left
        assert not _fw._resolve_row(np.array(bad, np.int16), state, stack)


@pytest.mark.parametrize(
    ("block_table_from", "zero_weights", "expected"),
    [(0, False, True), (0, True, False), (41, False, False), (40, False, True)],
)
def test_the_block_table_is_chosen_for_large_tables_of_positive_weights(
    monkeypatch, block_table_from, zero_weights, expected
):
    calls = []
    kernel = _fw._fw_symmetric_serial

    def spy(D, N, tile, chunk, blocks):
        calls.append(blocks)
        return kernel(D, N, tile, chunk, blocks)

    monkeypatch.setattr(_fw, "_fw_symmetric_serial", spy)
    monkeypatch.setattr(_fw, "BLOCK_TABLE_FROM", block_table_from)
    W = make_graph(5, 40, density=0.2, integer=True, symmetric=True, zero_weights=zero_weights)
    dist, nxt = floyd_warshall(W, symmetric=True)
    assert calls == [expected]
    np.testing.assert_array_equal(dist, floyd_warshall_reference(W)[0])
    np.testing.assert_array_equal(walk_lengths(W, nxt, dist), dist)
    floyd_warshall(W, successors=False, symmetric=True)
    assert calls == [expected, False]


def test_an_unresolved_block_table_is_an_error_not_a_wrong_table(monkeypatch):
    monkeypatch.setattr(_fw, "BLOCK_TABLE_FROM", 0)
    monkeypatch.setattr(_fw, "_fw_symmetric_serial", lambda *args: 3)
    W = make_graph(1, 12, symmetric=True)
    with pytest.raises(RuntimeError, match="3 rows of the block table did not resolve"):
        floyd_warshall(W, symmetric=True)


@pytest.mark.parametrize(("tile", "chunk"), [(1, 1), (5, 7), (16, 40), (200, 2048)])
def test_kernel_tile_and_chunk_sizes_agree(tile, chunk):
    W = make_graph(7, 61, density=0.15, integer=True).astype(np.float32)  # as above
    D = W.copy()
    N = initial_successors(D)
    _fw_blocked(D, N, tile, chunk)
    np.testing.assert_array_equal(D, floyd_warshall_reference(W)[0])
    np.testing.assert_array_equal(walk_lengths(W, N, D), D)


@pytest.mark.slow  # int32 successors are a compile of their own (10 s from a cold cache)
def test_inplace_entry_with_int32_successors_matches_public_api():
    W = make_graph(3, TILE + 9, density=0.1)
    D = W.astype(np.float32)
    nxt = initial_successors(D).astype(np.int32)
    floyd_warshall_inplace(D, nxt)
    dist, nxt16 = floyd_warshall(W)
    np.testing.assert_array_equal(D, dist)
    np.testing.assert_array_equal(nxt, nxt16)
    D2 = W.astype(np.float32)
    floyd_warshall_inplace(D2)
    np.testing.assert_array_equal(D2, dist)


def test_isolated_vertices_are_dropped_and_restored():
    W = make_graph(5, 50, density=0.3, isolated=0.5)
    W[[0, 49], :] = W[:, [0, 49]] = np.inf  # the in-place scatter's first and last rows
    np.fill_diagonal(W, 0.0)
    isolated = ~(np.isfinite(W) & ~np.eye(50, dtype=bool)).any(0)
    isolated &= ~(np.isfinite(W) & ~np.eye(50, dtype=bool)).any(1)
    assert 5 < isolated.sum() < 45
    dist, nxt = floyd_warshall(W, dtype=np.float64)
    D = W.copy()
    N = initial_successors(D)
    floyd_warshall_inplace(D, N)  # the same problem without dropping anything
    np.testing.assert_array_equal(dist, D)
    np.testing.assert_array_equal(nxt, N)
    off = ~np.eye(50, dtype=bool)
    assert np.isinf(dist[isolated][off[isolated]]).all()
    assert (nxt[:, isolated][off[:, isolated]] == -1).all()


@pytest.mark.parametrize("n", [1, 3])
def test_graphs_without_edges(n):
    W = np.full((n, n), np.inf)
    np.fill_diagonal(W, 0.0)
    dist, nxt = floyd_warshall(W)
    np.testing.assert_array_equal(dist, W)
    np.testing.assert_array_equal(nxt, np.where(np.eye(n, dtype=bool), np.arange(n), -1))


def test_paper_example():
    dist, nxt = floyd_warshall(PAPER_W, dtype=np.float64)
    D, _ = floyd_warshall_python(PAPER_W)
    np.testing.assert_array_equal(dist, np.array(D))
    assert dist[0, 15] == 6.0  # grid 1 to grid 16 through grid 13 (two equal routes)
    assert np.isinf(dist[0, 2]) and nxt[0, 2] == -1  # grids 3-4 are cut off
    assert (nxt[1] == np.where(np.arange(16) == 1, 1, -1)).all()  # grid 2 is an obstacle
    np.testing.assert_array_equal(walk_lengths(PAPER_W, nxt, dist), dist)


def test_inputs_of_other_types_and_no_mutation():
    W = make_graph(11, 20, integer=True)
    before = W.copy()
    expected = floyd_warshall(W)[0]
    np.testing.assert_array_equal(W, before)
    np.testing.assert_array_equal(floyd_warshall(W.tolist())[0], expected)
    np.testing.assert_array_equal(floyd_warshall(W.astype(np.float32))[0], expected)
    W_int = np.where(np.isfinite(W), W, 0).astype(np.int64)  # no inf in an int matrix
    np.testing.assert_array_equal(floyd_warshall(W_int)[0], floyd_warshall_reference(W_int)[0])
    np.testing.assert_array_equal(floyd_warshall(np.asfortranarray(W))[0], expected)


def test_successor_dtype_is_as_narrow_as_n_allows():
    assert successor_dtype(1) == np.int16
    assert successor_dtype(32767) == np.int16
    assert successor_dtype(32768) == np.int32


# --------------------------------------------------------------------------- bad input
def _w(**changes):
    W = np.array([[0.0, 1.0, np.inf], [1.0, 0.0, 2.0], [np.inf, 2.0, 0.0]])
    for (i, j), v in changes.get("set", {}).items():
        W[i, j] = v
    return W


@pytest.mark.parametrize(
    ("W", "kwargs", "error", "match"),
    [
        (np.zeros(3), {}, ValueError, r"2-D .*shape \(3,\)"),
        (np.zeros((2, 2, 2)), {}, ValueError, r"2-D .*shape \(2, 2, 2\)"),
        (np.zeros((2, 3)), {}, ValueError, r"square .*shape \(2, 3\)"),
        (np.zeros((0, 0)), {}, ValueError, "empty"),
        (_w(set={(0, 2): np.nan}), {}, ValueError, r"W\[0, 2\] is NaN"),
        (_w(set={(2, 1): -1.5}), {}, ValueError, r"W\[2, 1\] is negative"),
        (_w(set={(1, 0): -np.inf}), {}, ValueError, r"W\[1, 0\] is -inf"),
        (_w(set={(1, 1): 3.0}), {}, ValueError, r"zero diagonal.*W\[1, 1\] = 3"),
        (_w(set={(2, 2): np.inf}), {}, ValueError, r"zero diagonal.*W\[2, 2\] = inf"),
        (np.array([["0", "1"], ["1", "0"]]), {}, TypeError, "numeric dtype.*<U1"),
        (np.eye(2, dtype=bool), {}, TypeError, "numeric dtype.*bool"),
        (np.zeros((2, 2), complex), {}, TypeError, "numeric dtype.*complex"),
        (np.array([[0, None], [1, 0]], dtype=object), {}, TypeError, "numeric dtype.*object"),
        ([[0, 1], [1]], {}, ValueError, "square 2-D"),
        (_w(), {"dtype": np.int32}, ValueError, "dtype must be float32 or float64.*int32"),
        (_w(), {"dtype": np.float16}, ValueError, "dtype must be float32 or float64.*float16"),
        (_w(), {"dtype": "no-such-type"}, TypeError, "dtype must be float32 or float64"),
        (_w(), {"successors": "yes"}, TypeError, "successors must be a bool"),
        (_w(), {"successors": False, "symmetric": 1}, TypeError, "symmetric must be a bool"),
        (
            _w(set={(2, 0): 4.0}),
            {"successors": False, "symmetric": True},
            ValueError,
            r"W == W.T, but W\[0, 2\] = inf and W\[2, 0\] = 4",
        ),
    ],
)
def test_bad_input_is_rejected_before_the_kernel(W, kwargs, error, match):
    with pytest.raises(error, match=match):
        floyd_warshall(W, **kwargs)


def test_an_asymmetric_entry_in_a_far_tile_is_named():
    W = make_graph(9, 300, density=0.5, symmetric=True)
    floyd_warshall(W, successors=False, symmetric=True)  # symmetric: accepted
    W[290, 10] = W[10, 290] + 1.0 if np.isfinite(W[10, 290]) else 1.0
    with pytest.raises(ValueError, match=r"W\[10, 290\] = .* and W\[290, 10\] = "):
        floyd_warshall(W, successors=False, symmetric=True)


def test_docstring_examples():
    module = importlib.import_module("uav_dispatch.planner.floyd_warshall")
    assert doctest.testmod(module, raise_on_error=True).attempted >= 1


# --------------------------------------------------------------------------- micro-kernels
def _sweep_inputs(seed: int, rows: int, b: int, n: int, dtype):
    # Small integers with inf: many exact ties, which decide the successors.
    rng = np.random.default_rng(seed)
    X = rng.integers(0, 12, (rows, n)).astype(dtype)
    X[rng.random((rows, n)) < 0.2] = np.inf
    R = rng.integers(0, 6, (b, n)).astype(dtype)
    R[rng.random((b, n)) < 0.2] = np.inf
    A = rng.integers(0, 6, (rows, b)).astype(dtype)
    A[rng.random((rows, b)) < 0.2] = np.inf
    M = rng.integers(0, 30000, (rows, n)).astype(np.int16)
    S = rng.integers(0, 30000, (rows, b)).astype(np.int16)
    return X, R, A, M, S


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(("b", "c0", "c1"), [(64, 0, 50), (7, 3, 41), (1, 0, 9), (10, 5, 5)])
def test_micro_kernels_equal_the_two_row_sweeps(dtype, b, c0, c1):
    X, R, A, M, S = _sweep_inputs(b + c0, 8, b, 50, dtype)
    # The twins: the two-row sweeps, which test each pivot in order with a strict comparison.
    Xd, Xs, Ms = X.copy(), X.copy(), M.copy()
    for r in range(0, 8, 2):
        _fw._sweep_distances(Xd[r], Xd[r + 1], R, A[r], A[r + 1], b, c0, c1)
    for r in range(0, 4, 2):
        _fw._sweep_successors(
            Xs[r], Xs[r + 1], Ms[r], Ms[r + 1], R, A[r], A[r + 1], S[r], S[r + 1], b, c0, c1
        )
    X8 = X.copy()
    _fw._sweep8_distances(*X8, R, *A, b, c0, c1)
    np.testing.assert_array_equal(X8, Xd)
    X4, M4 = X.copy(), M.copy()
    _fw._sweep4_successors(*X4[:4], *M4[:4], R, *A[:4], *S[:4], b, c0, c1, c0)
    np.testing.assert_array_equal(X4[:4], Xs[:4])
    np.testing.assert_array_equal(M4[:4], Ms[:4])
    # The symmetric kernel's micro-kernel (winners, then successors written from them)
    # against its two-row twin; the third stream is checked against the textbook below.
    Q = np.random.default_rng(b).integers(0, 30000, (8, 50)).astype(np.int16)
    RS = np.random.default_rng(b + 1).integers(0, 30000, (b, 50)).astype(np.int16)
    Xt, Mt, Qt = X.copy(), M.copy(), Q.copy()
    for r in range(0, 8, 2):
        rows = (Xt[r], Xt[r + 1], Mt[r], Mt[r + 1], Qt[r], Qt[r + 1])
        _fw._sweep_successors_lower(*rows, R, RS, A[r], A[r + 1], S[r], S[r + 1], b, c0, c1)
    Xm, Mm, Qm = X.copy(), M.copy(), Q.copy()
    win = np.full((8, max(c1 - c0, 1)), -1, dtype)
    ids = np.arange(b, dtype=dtype)
    for r in range(0, 8, 4):
        rows = (*Xm[r : r + 4], *win[r : r + 4], R, *A[r : r + 4], *[ids] * 4)
        _fw._sweep4_successors(*rows, b, c0, c1, 0)
    for r in range(8):
        _fw._apply_winners(Mm[r], Qm[r], win[r], S[r], RS, c0, c1, np.empty(50, np.int64))
    assert (win == -1).all()  # left ready for the next chunk
    np.testing.assert_array_equal(Xm, Xt)
    np.testing.assert_array_equal(Mm, Mt)
    np.testing.assert_array_equal(Qm, Qt)
    np.testing.assert_array_equal(Xm[:4], Xs[:4])
    # And the textbook statement of the same update, entry by entry.
    for r in range(8):
        for j in range(c0, c1):
            x, s, q = X[r, j], M[r, j], Q[r, j]
            for k in range(b):
                if A[r, k] + R[k, j] < x:
                    x, s, q = A[r, k] + R[k, j], S[r, k], RS[k, j]
            assert Xm[r, j] == x and Mm[r, j] == s and Qm[r, j] == q
    for r in range(4):
        for j in range(c0, c1):
            x, s = X[r, j], M[r, j]
            for k in range(b):
                if A[r, k] + R[k, j] < x:
                    x, s = A[r, k] + R[k, j], S[r, k]
            assert X4[r, j] == x and M4[r, j] == s
