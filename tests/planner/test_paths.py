"""Paths from successor matrices and from distances."""

from __future__ import annotations

import doctest
import importlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.paper import PAPER_W
from tests.strategies import graphs, make_graph
from uav_dispatch.planner.floyd_warshall import floyd_warshall
from uav_dispatch.planner.paths import path_from_distances, reconstruct_path
from uav_dispatch.planner.reference import floyd_warshall_reference

SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def path_length(W: np.ndarray, path: list[int]) -> float:
    hops = W[path[:-1], path[1:]]
    assert np.isfinite(hops).all(), f"path {path} uses a missing edge"
    return float(hops.sum())


def check_pairs(W, dist, nxt, pairs, rtol):
    for i, j in pairs:
        p = reconstruct_path(nxt, i, j)
        q = path_from_distances(W, dist, i, j)
        if not np.isfinite(dist[i, j]):
            assert p is None and q is None
            continue
        assert p[0] == q[0] == i and p[-1] == q[-1] == j
        assert len(set(q)) == len(q), "path_from_distances revisits a vertex"
        lp, lq = path_length(W, p), path_length(W, q)
        np.testing.assert_allclose([lp, lq], [dist[i, j]] * 2, rtol=rtol, atol=1e-9)


@SETTINGS
@given(
    W=graphs(max_n=140),
    dtype=st.sampled_from([np.float32, np.float64]),
    data=st.data(),
)
def test_both_reconstructions_agree_with_dist(W, dtype, data):
    dist, nxt = floyd_warshall(W, dtype=dtype)
    n = W.shape[0]
    pairs = data.draw(
        st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=25)
    )
    check_pairs(W, dist, nxt, pairs, 1e-5 if dtype == np.float32 else 1e-12)


@SETTINGS
@given(W=graphs(max_n=30, zero_weights=True, integer=True))
def test_zero_weight_edges(W):
    # Zero-weight edges make plateaus of equal distance: the descent must still find an exact path.
    dist, nxt = floyd_warshall(W, dtype=np.float64)
    n = W.shape[0]
    check_pairs(W, dist, nxt, [(i, j) for i in range(n) for j in range(n)], 0)


def test_all_pairs_on_a_tied_directed_graph():
    W = make_graph(4, 70, density=0.08, integer=True, isolated=0.1)
    dist, nxt = floyd_warshall(W)
    check_pairs(W, dist, nxt, [(i, j) for i in range(70) for j in range(70)], 1e-6)


def test_paper_example_paths():
    dist, nxt = floyd_warshall(PAPER_W)
    assert reconstruct_path(nxt, 0, 0) == [0] == path_from_distances(PAPER_W, dist, 0, 0)
    assert reconstruct_path(nxt, 0, 2) is None
    assert path_from_distances(PAPER_W, dist, 0, 2) is None
    assert reconstruct_path(nxt, 2, 3) == [2, 3]
    for path in (reconstruct_path(nxt, 0, 15), path_from_distances(PAPER_W, dist, 0, 15)):
        assert path_length(PAPER_W, path) == 6.0


def test_directed_paths_follow_edge_directions():
    inf = np.inf
    W = np.array([[0, 1, inf, inf], [inf, 0, 1, inf], [inf, inf, 0, 1], [1, inf, inf, 0]])
    dist, nxt = floyd_warshall(W)
    assert reconstruct_path(nxt, 0, 3) == [0, 1, 2, 3] == path_from_distances(W, dist, 0, 3)
    assert reconstruct_path(nxt, 3, 2) == [3, 0, 1, 2] == path_from_distances(W, dist, 3, 2)
    assert dist[1, 0] == 3.0


def test_matches_reference_successors_on_unique_shortest_paths():
    W = make_graph(9, 90, density=0.1)  # random real weights: ties have probability zero
    _, ref_nxt = floyd_warshall_reference(W)
    _, nxt = floyd_warshall(W, dtype=np.float64)
    np.testing.assert_array_equal(nxt, ref_nxt)


# --------------------------------------------------------------------------- bad input
NXT = np.array([[0, 1, 1], [0, 1, 2], [1, 1, 2]], dtype=np.int16)


@pytest.mark.parametrize(
    ("nxt", "i", "j", "error", "match"),
    [
        (NXT.tolist(), 0, 1, TypeError, "numpy integer array.*list"),
        (NXT.astype(float), 0, 1, TypeError, "integer dtype.*float64"),
        (NXT[:2], 0, 1, ValueError, r"square 2-D.*\(2, 3\)"),
        (NXT[0], 0, 1, ValueError, r"square 2-D.*\(3,\)"),
        (NXT, 3, 1, ValueError, "i = 3 is out of range for 3 vertices"),
        (NXT, 0, -1, ValueError, "j = -1 is out of range"),
        (NXT, 0.0, 1, TypeError, "i must be an integer"),
        (NXT, True, 1, TypeError, "i must be an integer"),
        (np.array([[0, 1], [0, 1]]), 0, 1, None, None),
    ],
)
def test_reconstruct_path_validates(nxt, i, j, error, match):
    if error is None:
        assert reconstruct_path(nxt, np.int64(i), np.int32(j)) == [0, 1]
        return
    with pytest.raises(error, match=match):
        reconstruct_path(nxt, i, j)


@pytest.mark.parametrize(
    ("nxt", "match"),
    [
        (np.array([[0, 1, 1], [0, 1, 0], [2, 2, 2]]), "no arrival at 2 from 0 after 3 hops"),
        (np.array([[0, 1, 1], [0, 1, -1], [2, 2, 2]]), r"nxt\[1, 2\] = -1 on a path from 0"),
        (np.array([[0, 1, 7], [0, 1, 2], [2, 2, 2]]), r"nxt\[0, 2\] = 7 is out of range"),
    ],
)
def test_reconstruct_path_detects_corrupted_matrices(nxt, match):
    with pytest.raises(ValueError, match=match):
        reconstruct_path(nxt, 0, 2)


def test_path_from_distances_validates():
    W = PAPER_W
    dist = floyd_warshall(W, successors=False)
    with pytest.raises(ValueError, match=r"dist has shape \(15, 15\) but W has shape \(16, 16\)"):
        path_from_distances(W, dist[:15, :15], 0, 1)
    with pytest.raises(ValueError, match=r"W must be square .*\(16, 15\)"):
        path_from_distances(W[:, :15], dist, 0, 1)
    with pytest.raises(TypeError, match="dist must have a real numeric dtype"):
        path_from_distances(W, dist.astype(complex), 0, 1)
    with pytest.raises(ValueError, match="j = 16 is out of range for 16 vertices"):
        path_from_distances(W, dist, 0, 16)
    with pytest.raises(TypeError, match="i must be an integer"):
        path_from_distances(W, dist, "0", 1)
    # Distances that W cannot produce: the walk finds no way on.
    with pytest.raises(ValueError, match="dist does not match W"):
        path_from_distances(np.array([[0, np.inf], [np.inf, 0]]), np.array([[0, 1], [1, 0]]), 0, 1)


def test_path_from_distances_on_a_sparse_symmetric_graph():
    W = make_graph(2, 300, density=0.05, symmetric=True)
    dist = floyd_warshall(W, successors=False)
    for j in range(0, 300, 30):
        path = path_from_distances(W, dist, 0, j)
        if path is not None:
            np.testing.assert_allclose(path_length(W, path), dist[0, j], rtol=1e-5)


def test_docstring_examples():
    module = importlib.import_module("uav_dispatch.planner.paths")
    assert doctest.testmod(module, raise_on_error=True).attempted >= 1
