"""Visibility and the weight matrix W: the paper's Figures 1-3 and an exact slow twin."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from tests.paper import INF, PAPER_FIELD, R5, paper_matrix
from tests.strategies import fields
from uav_dispatch.planner import cells_see, free_visibility_graph, visibility_graph
from uav_dispatch.planner.reference_visibility import (
    cells_see_reference,
    visibility_graph_reference,
)
from uav_dispatch.world import Field, make_field


def test_paper_figure_3_all_256_entries() -> None:
    field = Field.from_ascii(PAPER_FIELD)
    assert sorted(int(c) + 1 for c in np.flatnonzero(field.obstacles)) == [2, 7, 8, 10]
    expected = paper_matrix()
    np.testing.assert_array_equal(np.isinf(visibility_graph(field)), np.isinf(expected))
    np.testing.assert_allclose(visibility_graph(field), expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(expected, expected.T)


@pytest.mark.parametrize(
    ("grid_a", "grid_b", "distance"),
    [
        (1, 5, 1.0),  # "grid 1 and grid 5 are visible to each other, the distance is 1"
        (1, 9, 2.0),
        (1, 13, 3.0),
        (1, 3, INF),  # the obstacle in grid 2 is between them
        (1, 4, INF),
        (6, 11, INF),  # grids 7 and 10 touch at a corner: the diagonal is blocked
        (5, 14, INF),  # the obstacle in grid 10 blocks
        (12, 14, R5),
    ],
)
def test_paper_text_examples(grid_a: int, grid_b: int, distance: float) -> None:
    W = visibility_graph(Field.from_ascii(PAPER_FIELD))
    assert W[grid_a - 1, grid_b - 1] == pytest.approx(distance)
    assert W[grid_b - 1, grid_a - 1] == W[grid_a - 1, grid_b - 1]


def test_touching_a_corner_blocks() -> None:
    # The diagonal step (0,0) -> (1,1) is blocked when (0,1) or (1,0) is an obstacle.
    for text in (".@\n..", "..\n@."):
        field = Field.from_ascii(text)
        assert not cells_see(field, 0, 3)
        assert not cells_see_reference(field, 0, 3)
    assert cells_see(Field.from_ascii("..\n.."), 0, 3)


def test_segment_grazing_a_corner_is_blocked() -> None:
    # (0,0) -> (2,2) passes through the point (x, y) = (2, 2), a corner of the obstacle (1, 2).
    field = Field.from_ascii("...\n..@\n...")
    assert not cells_see(field, 0, 8)
    # (0,0) -> (1,3) has slope 1/3 and passes through (x, y) = (2, 1), a corner of (1, 2)...
    field = Field.from_ascii("....\n..@.")
    assert not cells_see(field, field.cell_index(0, 0), field.cell_index(1, 3))
    assert not cells_see_reference(field, field.cell_index(0, 0), field.cell_index(1, 3))
    # ... and an obstacle one cell further off misses it.
    field = Field.from_ascii("....\n....\n..@.")
    assert cells_see(field, field.cell_index(0, 0), field.cell_index(1, 3))


@settings(max_examples=60, deadline=None)
@given(fields())
def test_visibility_matches_exact_twin(field: Field) -> None:
    np.testing.assert_array_equal(visibility_graph(field), visibility_graph_reference(field))


@pytest.mark.parametrize("seed", range(4))
def test_visibility_matches_twin_on_random_and_clustered_fields(seed: int) -> None:
    for field in (
        Field.random(9, 12, 20 + seed * 5, seed=seed),
        make_field("clustered", height=10, width=11, n_obstacles=25, seed=seed),
    ):
        np.testing.assert_array_equal(visibility_graph(field), visibility_graph_reference(field))


def test_free_graph_is_the_free_block_of_w() -> None:
    field = Field.random(12, 9, 30, seed=3)
    W = visibility_graph(field)
    free = field.free_cells
    compact = free_visibility_graph(field, dtype=np.float64)
    np.testing.assert_array_equal(compact, W[np.ix_(free, free)])
    compact32 = free_visibility_graph(field)
    assert compact32.dtype == np.float32
    np.testing.assert_allclose(compact32, compact, rtol=1e-7)


def test_obstacle_rows_have_no_edges_and_different_components_never_see() -> None:
    field = Field.from_ascii("..@..\n..@..\n..@..")
    W = visibility_graph(field)
    for cell in np.flatnonzero(field.obstacles):
        assert np.isinf(np.delete(W[cell], cell)).all() and W[cell, cell] == 0
    left = [c for c in field.free_cells if field.cell_rc(c)[1] < 2]
    right = [c for c in field.free_cells if field.cell_rc(c)[1] > 2]
    assert np.isinf(W[np.ix_(left, right)]).all()


def test_open_field_everyone_sees_everyone() -> None:
    field = Field(np.zeros((5, 7), dtype=bool))
    W = visibility_graph(field)
    rows, cols = np.divmod(np.arange(35), 7)
    expected = np.hypot(rows[:, None] - rows[None, :], cols[:, None] - cols[None, :])
    np.testing.assert_allclose(W, expected)


def test_bad_input() -> None:
    with pytest.raises(TypeError, match="Field"):
        visibility_graph(np.zeros((3, 3), dtype=bool))
    field = Field.from_ascii(".@\n..")
    with pytest.raises(ValueError, match="dtype"):
        free_visibility_graph(field, dtype=np.int32)
    with pytest.raises(ValueError, match="obstacle"):
        cells_see(field, 0, 1)
    with pytest.raises(ValueError, match="outside"):
        cells_see(field, 0, 4)
