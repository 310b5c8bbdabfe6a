"""Continuous-flight kernels: exact blocking against its slow twin and the planner, patches,
the potential's entry distance and the next-hop columns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.strategies import obstacle_grids
from uav_dispatch import Field, Oracle
from uav_dispatch.planner import cells_see
from uav_dispatch.sim import flight
from uav_dispatch.sim.flight import LATTICE, segment_blocked, segment_blocked_reference

L = LATTICE
HALF = L // 2


def grids(max_side: int = 6) -> st.SearchStrategy[np.ndarray]:
    """Obstacle grids, possibly without a free cell (the flight kernels must cope)."""
    return obstacle_grids(max_side, with_free_cell=False)


def lattice_coordinate(side: int) -> st.SearchStrategy[int]:
    """Coordinates that hit the hard cases often: edges, centres, a few units off them."""
    cell = st.integers(-1, side + 1)
    return st.one_of(
        st.integers(-L, (side + 1) * L),
        cell.map(lambda c: c * L),
        cell.map(lambda c: c * L + HALF),
        st.tuples(cell, st.integers(-3, 3)).map(lambda t: t[0] * L + t[1]),
    )


@settings(max_examples=400, deadline=None)
@given(data=st.data())
def test_segment_kernel_equals_its_slow_twin(data: st.DataObject) -> None:
    grid = data.draw(grids())
    h, w = grid.shape
    x0, x1 = data.draw(lattice_coordinate(w)), data.draw(lattice_coordinate(w))
    y0, y1 = data.draw(lattice_coordinate(h)), data.draw(lattice_coordinate(h))
    fast = segment_blocked(grid.astype(np.uint8), x0, y0, x1, y1)
    assert fast == segment_blocked_reference(grid, x0, y0, x1, y1)
    assert fast == segment_blocked(grid.astype(np.uint8), x1, y1, x0, y0)  # symmetric


@pytest.mark.parametrize("seed", range(6))
def test_centre_to_centre_segments_follow_the_planner(seed: int) -> None:
    # Between cell centres the flight rule is the planner's visibility rule, exactly.
    field = Field.random(9, 9, 25, seed=seed)
    grid = field.obstacles.astype(np.uint8)
    free = field.free_cells
    for a in free[::2]:
        for b in free[1::3]:
            (ra, ca), (rb, cb) = field.cell_rc(int(a)), field.cell_rc(int(b))
            blocked = segment_blocked(
                grid, ca * L + HALF, ra * L + HALF, cb * L + HALF, rb * L + HALF
            )
            assert blocked == (not cells_see(field, int(a), int(b)))


def test_touching_corners_edges_and_the_border_blocks() -> None:
    grid = np.array([[0, 1], [0, 0]], dtype=np.uint8)  # obstacle at (row 0, col 1)
    # The diagonal from centre (0,0) to centre (1,1) passes through the corner (1, 1).
    assert segment_blocked(grid, HALF, HALF, L + HALF, L + HALF)
    # Moving right from the centre of (0,0) up to the obstacle's edge x = 1 touches it ...
    assert segment_blocked(grid, HALF, HALF, L, HALF)
    assert not segment_blocked(grid, HALF, HALF, L - 1, HALF)  # ... one unit short does not.
    # Down the left column to the bottom border y = 2 touches the outside.
    assert segment_blocked(grid, HALF, HALF, HALF, 2 * L)
    assert not segment_blocked(grid, HALF, HALF, HALF, 2 * L - 1)
    # A point (zero-length move) inside free space is clear.
    assert not segment_blocked(grid, HALF, HALF, HALF, HALF)


@settings(max_examples=60, deadline=None)
@given(grid=grids(max_side=8), data=st.data())
def test_patch_kernel_equals_padding(grid: np.ndarray, data: st.DataObject) -> None:
    size = data.draw(st.sampled_from([1, 3, 5, 7]))
    row = data.draw(st.integers(0, grid.shape[0] - 1))
    col = data.draw(st.integers(0, grid.shape[1] - 1))
    out = np.empty(size * size, dtype=np.float32)
    flight.fill_patch(grid.astype(np.uint8), row, col, size, out)
    np.testing.assert_array_equal(out, flight.patch_reference(grid, row, col, size))


def test_entry_distance_is_the_planner_distance_at_centres_and_matches_its_twin() -> None:
    field = Field.random(10, 10, 25, seed=3)
    oracle = Oracle(field)
    grid = field.obstacles.astype(np.uint8)
    rng = np.random.default_rng(0)
    for target in field.free_cells[::7].tolist():
        column = oracle.distances_to(target)
        for cell in field.free_cells[::5].tolist():
            row, col = field.cell_rc(cell)
            d, _ = flight.entry(grid, col * L + HALF, row * L + HALF, column)
            assert d == pytest.approx(column[cell], rel=1e-6) or d == column[cell] == math.inf
            # Off the centre, inside the same cell: the fast and slow entries agree.
            px = int(col * L + rng.integers(1, L))
            py = int(row * L + rng.integers(1, L))
            off, off_start = flight.entry(grid, px, py, column)
            assert off == pytest.approx(
                flight.entry_reference(field.obstacles, px, py, column), rel=1e-12
            )
            # The UAV's own cell always sees it, and so does the entry cell it picks.
            assert not flight.segment_blocked(grid, px, py, *_centre(field, cell))
            if off_start >= 0:
                assert not flight.segment_blocked(grid, px, py, *_centre(field, off_start))


def _centre(field: Field, cell: int) -> tuple[int, int]:
    row, col = field.cell_rc(cell)
    return col * L + HALF, row * L + HALF


@pytest.mark.parametrize("engine", ["floyd_warshall", "dijkstra"])
def test_next_hops_follow_the_oracles_paths(engine: str) -> None:
    field = Field.from_ascii(
        """
        ..@.....
        ..@.@@..
        ..@..@..
        .....@@@
        @@@@.@..
        """
    )
    oracle = Oracle(field, engine=engine)
    for target in (0, 7, 14, field.n_cells - 1):
        hops = oracle.next_hops(target)
        assert hops[target] == target
        for cell in field.free_cells.tolist():
            path = oracle.path(cell, target)
            if path is None:
                assert hops[cell] == -1
                continue
            walked = [cell]
            while walked[-1] != target:
                walked.append(int(hops[walked[-1]]))
            assert walked == path
        assert (hops[field.obstacles.ravel()] == -1).all()


def test_advance_moves_blocks_arrives_and_counts_conflicts() -> None:
    grid = np.zeros((3, 4), dtype=np.uint8)
    grid[0, 2] = 1
    pos = np.array([[HALF, HALF], [L + HALF, HALF], [3 * L + HALF, 2 * L + HALF]], np.int64)
    actions = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # the last: norm clipped to 1
    out, request, totals = np.zeros((3, 6)), np.zeros((3, 2), np.int64), np.zeros((3, 4))
    goal = pos.copy()
    goal[0] = (L + HALF, HALF)
    pairs = flight.advance(
        grid,
        pos,
        actions,
        np.full(3, 1.0),
        np.ones(3, bool),
        goal,
        np.array([True, False, False]),
        0.3,
        1.5,
        out,
        request,
        totals,
    )
    # UAV 0 moves one cell right and arrives; UAV 1 would touch the obstacle at x = 2: blocked;
    # UAV 2 would leave the field: blocked. UAVs 0 and 1 end 0 apart: in conflict.
    assert pos[0].tolist() == [L + HALF, HALF] and out[0, :3].tolist() == [1.0, 0.0, 1.0]
    assert pos[1].tolist() == [L + HALF, HALF] and out[1, 1] == 1.0
    assert out[2, 1] == 1.0 and request[2].tolist() == [
        3 * L + HALF + 741455,
        2 * L + HALF + 741455,
    ]
    assert pairs == 1 and out[:, 3].tolist() == [1.0, 1.0, 0.0]
    assert totals[:, 2].tolist() == [0.0, 1.0, 1.0] and out[0, 4:].tolist() == [1.0, 0.0]


def test_discrete_headings_are_unit_vectors_and_hover() -> None:
    headings = flight.HEADINGS
    assert headings.shape == (17, 2)
    np.testing.assert_allclose(np.hypot(*headings[:16].T), 1.0)
    assert headings[0].tolist() == [1.0, 0.0] and headings[4].tolist() == [0.0, 1.0]
    assert headings[16].tolist() == [0.0, 0.0]
    assert headings[2, 0] == headings[2, 1]  # exact diagonals: corner touches are exercised
