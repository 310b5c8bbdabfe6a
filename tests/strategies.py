"""Hypothesis strategies shared by the test modules: obstacle grids and fields."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from uav_dispatch import Field
from uav_dispatch.planner.floyd_warshall import TILE

#: Matrix sizes around the Floyd-Warshall kernel's tile edges, where blocked kernels go wrong.
EDGE_SIZES = (1, 2, 3, TILE - 1, TILE, TILE + 1, 2 * TILE + 3)


@st.composite
def obstacle_grids(
    draw: st.DrawFn, max_side: int = 7, min_width: int = 1, with_free_cell: bool = True
) -> np.ndarray:
    """A boolean obstacle grid of up to ``max_side`` cells a side, every cell drawn alone (so
    corner-touching diagonals and walls come up often); ``with_free_cell`` frees one cell."""
    height = draw(st.integers(1, max_side))
    width = draw(st.integers(min_width, max_side))
    n = height * width
    cells = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    grid = np.array(cells, dtype=np.bool_).reshape(height, width)
    if with_free_cell:
        grid.flat[draw(st.integers(0, n - 1))] = False
    return grid


def fields(max_side: int = 7) -> st.SearchStrategy[Field]:
    """Fields of :func:`obstacle_grids`."""
    return obstacle_grids(max_side).map(Field)


@st.composite
def density_fields(
    draw: st.DrawFn,
    max_side: int = 7,
    min_width: int = 2,
    densities: tuple[float, ...] = (0.0, 0.1, 0.25, 0.4),
) -> Field:
    """Fields with one of the obstacle ``densities``: sparse fields have long visibility lines
    and many ties, dense ones many unreachable pairs."""
    height = draw(st.integers(1, max_side))
    width = draw(st.integers(min_width, max_side))
    density = draw(st.sampled_from(densities))
    seed = draw(st.integers(0, 2**16))
    grid = np.random.default_rng(seed).random((height, width)) < density
    grid.flat[draw(st.integers(0, height * width - 1))] = False
    return Field(grid)


def make_graph(
    seed: int,
    n: int,
    *,
    density: float = 0.3,
    integer: bool = False,
    symmetric: bool = False,
    isolated: float = 0.0,
    parts: int = 1,
    zero_weights: bool = False,
) -> np.ndarray:
    """A random weight matrix: inf pattern, optional ties, directedness, isolated vertices and
    disconnected parts (vertices are dealt into ``parts`` groups with no edges between)."""
    rng = np.random.default_rng(seed)
    low = 0 if zero_weights else 1
    W = rng.integers(low, 4, (n, n)).astype(float) if integer else rng.uniform(0.5, 10, (n, n))
    W[rng.random((n, n)) >= density] = np.inf
    group = rng.integers(0, parts, n)
    W[group[:, None] != group[None, :]] = np.inf
    if symmetric:
        W = np.minimum(W, W.T)
    drop = rng.random(n) < isolated
    W[drop, :] = np.inf
    W[:, drop] = np.inf
    np.fill_diagonal(W, 0.0)
    return W


@st.composite
def graphs(draw: st.DrawFn, max_n: int = 2 * TILE + 3, **fixed: object) -> np.ndarray:
    """Weight matrices of :func:`make_graph` with sizes near the tile edges."""
    n = draw(st.one_of(st.sampled_from(EDGE_SIZES), st.integers(1, 40)))
    n = min(n, max_n)
    kw = {
        "density": draw(st.sampled_from([0.02, 0.1, 0.3, 1.0])),
        "integer": draw(st.booleans()),
        "symmetric": draw(st.booleans()),
        "isolated": draw(st.sampled_from([0.0, 0.0, 0.2, 0.6])),
        "parts": draw(st.sampled_from([1, 1, 2, 3])),
    }
    kw.update(fixed)
    return make_graph(draw(st.integers(0, 2**32 - 1)), n, **kw)
