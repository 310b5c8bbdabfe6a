"""Demand-site trees: the compiled trees against a Python twin and the float64 engines,
paths that are valid shortest paths, save/load and the cache, and the refusals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uav_dispatch import Field, Oracle
from uav_dispatch.planner import site_trees as st
from uav_dispatch.planner.site_trees import SiteTrees, site_trees_for, site_trees_path
from uav_dispatch.planner.visibility import cells_see
from uav_dispatch.planner.visibility_search import VisibilityTable
from uav_dispatch.world.memory import MemoryLimitError

#: float32 rounding of a float64 distance: at most 2**-24 relative.
F32_RTOL = 2.0**-24 * 1.0001


@pytest.fixture(scope="module")
def field() -> Field:
    # Two components: the wall of column 9 splits the grid, so some sites are unreachable.
    rows = [
        "........@.........",
        ".@@.....@...@@....",
        ".@......@....@....",
        "....@@..@.........",
        "........@...@.....",
        "..@.....@...@@@...",
        "........@.........",
        ".@@@....@....@....",
        "........@.........",
        "....@...@....@@...",
    ]
    return Field.from_ascii("\n".join(rows))


@pytest.fixture(scope="module")
def sites(field: Field) -> np.ndarray:
    rng = np.random.default_rng(5)
    return np.sort(rng.choice(field.free_cells, size=7, replace=False))


def _check_against_float64(field: Field, trees: SiteTrees) -> None:
    reference = Oracle(field, engine="floyd_warshall", dtype=np.float64)
    for k, site in enumerate(trees.sites.tolist()):
        exact = reference.free_distances_to(site)
        got = trees.dist[k].astype(np.float64)
        np.testing.assert_array_equal(np.isinf(got), np.isinf(exact))
        finite = np.isfinite(exact)
        assert np.all(np.abs(got[finite] - exact[finite]) <= F32_RTOL * exact[finite])


def test_compiled_trees_equal_the_twin_and_float64(field: Field, sites: np.ndarray) -> None:
    trees = SiteTrees.build(field, sites)
    twin = SiteTrees.build_reference(field, sites)
    np.testing.assert_array_equal(trees.dist, twin.dist)
    np.testing.assert_array_equal(trees.next, twin.next)
    assert trees.next.dtype == np.uint16
    assert np.isinf(trees.dist).any()  # the wall: another component
    _check_against_float64(field, trees)


@pytest.mark.slow  # the parallel compile (small fields' trees run the serial one)
def test_parallel_and_serial_kernels_agree(field: Field, sites: np.ndarray) -> None:
    table = VisibilityTable(field.obstacles)
    out = []
    for kernel in (st._trees_parallel, st._trees_serial):
        dist = np.empty((sites.size, field.n_free), dtype=np.float32)
        nxt = np.empty((sites.size, field.n_free), dtype=np.uint16)
        kernel(
            table.width, table.compact, table.rows, table.cols, table.offsets, table.runs,
            table.compact[sites].astype(np.int64), 65535, dist, nxt,
        )  # fmt: skip
        out.append((dist, nxt))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_paths_are_shortest_and_next_hops_follow_them(field: Field, sites: np.ndarray) -> None:
    trees = SiteTrees.build(field, sites)
    width = field.width
    for site in trees.sites.tolist():
        hops = trees.next_hops(site)
        column = trees.distances_to(site)
        assert hops[site] == site and column[site] == 0.0
        for source in field.free_cells.tolist():
            path = trees.path(source, site)
            if path is None:
                assert np.isinf(column[source]) and hops[source] == -1
                continue
            assert path[0] == source and path[-1] == site
            length = 0.0
            for a, b in zip(path[:-1].tolist(), path[1:].tolist(), strict=True):
                assert cells_see(field, a, b)
                length += math.hypot(a // width - b // width, a % width - b % width)
            assert abs(length - column[source]) <= 1e-6 * max(length, 1.0)
            if source != site:
                assert hops[source] == path[1]
    distances = trees.distances(field.free_cells[:5].astype(np.int64), int(trees.sites[0]))
    assert distances.dtype == np.float64
    np.testing.assert_array_equal(distances, trees.distances_to(int(trees.sites[0]))[
        field.free_cells[:5]])  # fmt: skip


def test_save_load_and_cache(field: Field, sites: np.ndarray, tmp_path: Path) -> None:
    trees = site_trees_for(field, sites, cache_dir=tmp_path)
    files = list(tmp_path.glob("*-sites-*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob(".*tmp"))
    assert files == [site_trees_path(tmp_path, field, sites)]  # what the city bench reads
    assert site_trees_path(tmp_path, field, sites[:-1]) != files[0]
    again = site_trees_for(field, sites, table=lambda: pytest.fail("no build"), cache_dir=tmp_path)
    np.testing.assert_array_equal(again.dist, trees.dist)
    np.testing.assert_array_equal(again.next, trees.next)
    with pytest.raises(ValueError, match="another site set"):
        SiteTrees.load(files[0], field, sites[:-1])
    with pytest.raises(ValueError, match="another field"):
        SiteTrees.load(files[0], Field.random(10, 18, 10, seed=1), sites)
    files[0].write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable site-tree file"):
        SiteTrees.load(files[0], field, sites)
    # A damaged cache entry is rebuilt and replaced.
    rebuilt = site_trees_for(field, sites, cache_dir=tmp_path)
    np.testing.assert_array_equal(rebuilt.dist, trees.dist)
    SiteTrees.load(files[0], field, sites)


def test_bad_sites_are_named(field: Field) -> None:
    wall = 8  # row 0, col 8
    with pytest.raises(ValueError, match=r"incidents.sites\[1\] = cell 8 \(row 0, col 8\)"):
        SiteTrees.build(field, np.array([0, wall]))
    with pytest.raises(ValueError, match=r"incidents.sites\[0\] = cell 999 is outside"):
        SiteTrees.build(field, np.array([999]))
    with pytest.raises(ValueError, match="twice"):
        SiteTrees.build(field, np.array([0, 0]))
    with pytest.raises(MemoryLimitError, match=r"10000000000 site trees .* needs"):
        st.check_tree_memory(10**10, field)
    assert st.tree_bytes(2000, 47540) == 2000 * 47540 * 6
    assert st.site_successor_dtype(70000) == np.int32


@pytest.mark.slow  # prepares each 256x256 map's oracle and builds a few trees (about a minute)
@pytest.mark.parametrize("name", ["Berlin_1_256", "Paris_1_256", "den520d"])
def test_city_map_site_trees_against_the_float64_engine(name: str) -> None:
    field = Field.from_map(name)
    oracle = Oracle(field, engine="visibility_search").prepare()
    labels = field.components[field.free_cells]
    values, counts = np.unique(labels, return_counts=True)
    main = field.free_cells[labels == values[counts.argmax()]]
    rng = np.random.default_rng(7)
    sites = np.sort(rng.choice(main, size=4, replace=False))
    trees = SiteTrees.build(field, sites, oracle._table)
    pairs = 0
    width = field.width
    for k, site in enumerate(sites.tolist()):
        # Every free cell against the engine's own float64 tree (the Python-side search) ...
        exact = oracle.free_distances_to(site)
        got = trees.dist[k].astype(np.float64)
        np.testing.assert_array_equal(np.isinf(got), np.isinf(exact))
        finite = np.isfinite(exact)
        assert np.all(np.abs(got[finite] - exact[finite]) <= F32_RTOL * exact[finite])
        pairs += int(finite.sum())
        # ... 2,000 of them against the landmark A* (another algorithm), and valid paths.
        sample = rng.choice(main, size=2000, replace=False)
        reference = oracle.distances_from(sample, site)
        ours = trees.distances(sample.astype(np.int64), site)
        assert np.all(np.abs(ours - reference) <= 1e-6 * reference)
        for source in sample[:40].tolist():
            path = trees.path(source, site)
            assert path is not None and path[0] == source and path[-1] == site
            hops = list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
            assert all(cells_see(field, a, b) for a, b in hops)
            length = sum(
                math.hypot(a // width - b // width, a % width - b % width) for a, b in hops
            )
            assert abs(length - exact[oracle.free_index[source]]) <= 1e-9 * length
    assert pairs >= 100_000  # over four sites; the issue asks for 100,000 sampled pairs
