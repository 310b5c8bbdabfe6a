"""Generators of realistic obstacle fields: uniform, clustered, city blocks, rooms.

Every generator takes its randomness from a ``seed`` argument (an integer, a
``numpy.random.Generator`` such as an environment's ``np_random``, or ``None``) and never from
a global RNG. All arguments are checked before any random number is drawn.

Reproducibility: a given integer seed gives the same field on every run and machine. The
generators draw only with ``Generator.integers``, ``Generator.random`` and
``Generator.permutation`` (and :meth:`Field.random` with ``Generator.choice``), in a fixed
order, and the tests pin golden outputs so that a change of stream is noticed.

Guarantees (checked by the tests over many seeds):

* :func:`uniform_field` and :func:`clustered_field` have exactly ``n_obstacles`` obstacles;
  they may be disconnected, as the paper's fields are.
* :func:`city_field` and :func:`rooms_field` are connected (one component) by construction.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from numbers import Real
from typing import Literal

import numpy as np

from uav_dispatch.world.field import Field, as_generator, check_shape, check_size

#: Blob shapes accepted by :func:`clustered_field`.
CLUSTER_SHAPES = ("disc", "rect", "mixed")


def uniform_field(
    height: int,
    width: int,
    n_obstacles: int,
    seed: int | np.random.Generator | None = None,
) -> Field:
    """The paper's field: ``n_obstacles`` obstacle cells placed uniformly at random.

    Same as :meth:`Field.random`; it is here so that every kind sits in :data:`GENERATORS`.

    Args:
        height: Number of rows (>= 1).
        width: Number of columns (>= 1).
        n_obstacles: Exact number of obstacle cells, ``0 <= n_obstacles < height * width``.
        seed: Integer seed, ``numpy.random.Generator`` or ``None``.

    Returns:
        A field named ``random-{height}x{width}-{n_obstacles}``.
    """
    return Field.random(height, width, n_obstacles, seed=seed)


def clustered_field(
    height: int,
    width: int,
    n_obstacles: int,
    *,
    radius: int | tuple[int, int] | list[int] = (1, 3),
    shape: Literal["disc", "rect", "mixed"] = "mixed",
    seed: int | np.random.Generator | None = None,
) -> Field:
    """Exactly ``n_obstacles`` obstacle cells grouped in blobs (trees, buildings, rocks).

    Blobs are stamped one after another until the count is reached. Each blob is centred on
    a cell that is still free (so every blob adds at least one cell and the loop ends) and is
    a disc ``dr**2 + dc**2 <= r**2`` or a rectangle of half-sizes ``(a, b)``, with ``r``,
    ``a``, ``b`` drawn uniformly from ``radius``; blobs are clipped by the grid edge and may
    overlap. The last blob keeps only its new cells nearest its centre, so the count is exact.
    At the same ``n_obstacles`` this field is the clustered counterpart of
    :func:`uniform_field`.

    When the smallest radius is at least 1, every obstacle cell has an obstacle 4-neighbour
    except at most one (the last blob trimmed to its centre alone).

    Args:
        height: Number of rows (>= 1).
        width: Number of columns (>= 1).
        n_obstacles: Exact number of obstacle cells, ``0 <= n_obstacles < height * width``.
        radius: Blob radius ``r`` (or half-size) as an integer ``>= 0`` or an inclusive
            range ``(low, high)`` (tuple or list) with ``0 <= low <= high``.
        shape: ``"disc"``, ``"rect"``, or ``"mixed"`` (each blob picks one at random).
        seed: Integer seed, ``numpy.random.Generator`` or ``None``.

    Returns:
        A field named ``clustered-{height}x{width}-{n_obstacles}``.

    Raises:
        TypeError: If an argument has the wrong type.
        ValueError: If ``n_obstacles`` leaves no free cell, or ``radius`` or ``shape`` is bad.
    """
    height, width = check_shape(height, width)
    n_obstacles = _check_n_obstacles(n_obstacles, height, width)
    low, high = _check_radius(radius)
    if not isinstance(shape, str):
        raise TypeError(f"shape must be a str, got {type(shape).__name__} {shape!r}")
    if shape not in CLUSTER_SHAPES:
        raise ValueError(f"shape must be one of {CLUSTER_SHAPES}, got {shape!r}")
    rng = as_generator(seed)
    grid = np.zeros((height, width), dtype=np.bool_)
    placed = 0
    while placed < n_obstacles:
        free = np.flatnonzero(~grid.ravel())
        centre = divmod(int(free[rng.integers(free.size)]), width)
        is_disc = shape == "disc" or (shape == "mixed" and rng.random() < 0.5)
        half = rng.integers(low, high + 1, size=2)
        rows, cols = _blob_cells(grid, centre, half, is_disc)
        keep = n_obstacles - placed
        if rows.size > keep:
            # Keep the new cells nearest the centre: the blob stays compact and each kept cell
            # still has an obstacle 4-neighbour (a stable sort keeps ties in row-major order).
            order = np.argsort((rows - centre[0]) ** 2 + (cols - centre[1]) ** 2, kind="stable")
            rows, cols = rows[order[:keep]], cols[order[:keep]]
        grid[rows, cols] = True
        placed += rows.size
    return Field(grid, name=f"clustered-{height}x{width}-{n_obstacles}")


def city_field(
    height: int,
    width: int,
    block_size: int = 8,
    street_width: int = 2,
    *,
    lot_size: int = 4,
    park_fraction: float = 0.1,
    seed: int | np.random.Generator | None = None,
) -> Field:
    """City blocks separated by a grid of free streets, the blocks filled with buildings.

    Streets are ``street_width`` cells wide and repeat every ``block_size + street_width``
    cells in both directions; the pattern is centred, so blocks cut by the grid edge are split
    between the two sides. Each block is a park (left empty) with probability
    ``park_fraction``; otherwise it is cut into lots of ``lot_size`` x ``lot_size`` cells (the
    last ones smaller) and each lot holds one rectangular building covering at least half of
    the lot along each axis, at a random place. Free cells that the buildings cut off from the
    streets (closed courtyards) are filled in.

    Properties: streets are always free, obstacles lie only in blocks, and the field is
    connected (one component): the street cells form full rows and columns that cross, and
    every other free cell is kept only if it reaches them. ``lot_size=1`` and
    ``park_fraction=0`` fill every block completely; ``park_fraction=1`` gives an empty field.

    Args:
        height: Number of rows, at least ``street_width``.
        width: Number of columns, at least ``street_width``.
        block_size: Side of a block in cells (>= 1).
        street_width: Width of a street in cells (>= 1).
        lot_size: Side of a building lot in cells (>= 1).
        park_fraction: Probability that a block is a park, in ``[0, 1]``.
        seed: Integer seed, ``numpy.random.Generator`` or ``None``.

    Returns:
        A field named ``city-{height}x{width}-b{block_size}-s{street_width}``.

    Raises:
        TypeError: If an argument has the wrong type.
        ValueError: If a size is below 1, ``park_fraction`` is outside ``[0, 1]``, or the
            grid is narrower than one street.
    """
    height, width = check_shape(height, width)
    block_size = check_size(block_size, "block_size")
    street_width = check_size(street_width, "street_width")
    lot_size = check_size(lot_size, "lot_size")
    park_fraction = _check_fraction(park_fraction, "park_fraction")
    for name, size in (("height", height), ("width", width)):
        if size < street_width:
            raise ValueError(
                f"{name}={size} is smaller than street_width={street_width}: no street fits"
            )
    rng = as_generator(seed)
    grid = np.zeros((height, width), dtype=np.bool_)
    row_blocks = _block_spans(height, block_size, street_width)
    col_blocks = _block_spans(width, block_size, street_width)
    for r0, r1 in row_blocks:
        for c0, c1 in col_blocks:
            if rng.random() < park_fraction:
                continue
            _build_block(grid, (r0, r1), (c0, c1), lot_size, rng)
    # The first street row and column cross at this cell; every street cell reaches it.
    crossing = (
        _street_shift(height, block_size, street_width),
        _street_shift(width, block_size, street_width),
    )
    return Field(
        _fill_unreachable(grid, crossing),
        name=f"city-{height}x{width}-b{block_size}-s{street_width}",
    )


def rooms_field(
    height: int,
    width: int,
    room_size: int = 8,
    door_width: int = 2,
    *,
    extra_doors: float = 0.1,
    border: bool = True,
    seed: int | np.random.Generator | None = None,
) -> Field:
    """Rooms on a grid, separated by one-cell walls, joined by doors (an indoor map).

    Along each axis the space inside the border is split into as many rooms of at least
    ``room_size`` cells as fit (at least one room; sizes differ by at most one cell), with a
    wall between neighbours. Doors of ``door_width`` cells (fewer if the wall is shorter) are
    cut at random places: first along a random spanning tree of the rooms (randomised
    Kruskal), so all rooms are connected, then in each remaining wall with probability
    ``extra_doors``, which adds loops. ``extra_doors=0`` gives exactly ``n_rooms - 1`` doors
    (a maze of rooms); ``extra_doors=1`` puts a door in every wall.

    Properties: connected (one component) by construction; with ``border`` every edge cell
    is a wall; the walls are placed deterministically, only the doors are random.

    Args:
        height: Number of rows (>= 3 with a border, else >= 1).
        width: Number of columns (>= 3 with a border, else >= 1).
        room_size: Smallest room side in cells (>= 1) when more than one room fits.
        door_width: Door width in cells (>= 1).
        extra_doors: Probability of a door in a wall outside the spanning tree, in ``[0, 1]``.
        border: Whether the outer edge of the field is walled.
        seed: Integer seed, ``numpy.random.Generator`` or ``None``.

    Returns:
        A field named ``rooms-{height}x{width}-r{room_size}``.

    Raises:
        TypeError: If an argument has the wrong type.
        ValueError: If a size is below 1, ``extra_doors`` is outside ``[0, 1]``, or the
            border leaves no room inside.
    """
    height, width = check_shape(height, width)
    room_size = check_size(room_size, "room_size")
    door_width = check_size(door_width, "door_width")
    extra_doors = _check_fraction(extra_doors, "extra_doors")
    if not isinstance(border, (bool, np.bool_)):
        raise TypeError(f"border must be a bool, got {type(border).__name__} {border!r}")
    margin = int(bool(border))
    for name, size in (("height", height), ("width", width)):
        if size - 2 * margin < 1:
            raise ValueError(f"{name}={size} leaves no room inside the border (need >= 3)")
    rng = as_generator(seed)
    row_rooms = _room_spans(height, room_size, margin)
    col_rooms = _room_spans(width, room_size, margin)
    grid = np.ones((height, width), dtype=np.bool_)
    for r0, r1 in row_rooms:
        for c0, c1 in col_rooms:
            grid[r0:r1, c0:c1] = False
    for wall in _choose_doors(row_rooms, col_rooms, extra_doors, rng):
        _cut_door(grid, wall, door_width, rng)
    return Field(grid, name=f"rooms-{height}x{width}-r{room_size}")


#: Every generator by kind, for configs and :func:`make_field`.
GENERATORS: dict[str, Callable[..., Field]] = {
    "uniform": uniform_field,
    "clustered": clustered_field,
    "city": city_field,
    "rooms": rooms_field,
}


def make_field(kind: str, **kwargs: object) -> Field:
    """Make a field with the generator registered under ``kind`` in :data:`GENERATORS`.

    Args:
        kind: One of the keys of :data:`GENERATORS`.
        **kwargs: The generator's arguments, by name (a config's keys).

    Returns:
        The generated field.

    Raises:
        ValueError: If ``kind`` is unknown or a keyword is not an argument of the generator.
        TypeError: If a required argument is missing.

    Example:
        >>> make_field("rooms", height=9, width=9, room_size=3, seed=0).n_components
        1
    """
    if not isinstance(kind, str) or kind not in GENERATORS:
        raise ValueError(f"unknown field kind {kind!r}; known kinds: {sorted(GENERATORS)}")
    generator = GENERATORS[kind]
    signature = inspect.signature(generator)
    unknown = sorted(set(kwargs) - set(signature.parameters))
    if unknown:
        raise ValueError(
            f"unknown argument(s) {unknown} for field kind {kind!r}; "
            f"accepted: {list(signature.parameters)}"
        )
    try:
        signature.bind(**kwargs)
    except TypeError as error:
        raise TypeError(f"field kind {kind!r}: {error}") from None
    return generator(**kwargs)


# ---------------------------------------------------------------------- argument checks
def _check_n_obstacles(n_obstacles: object, height: int, width: int) -> int:
    n_obstacles = check_size(n_obstacles, "n_obstacles", minimum=0)
    if n_obstacles >= height * width:
        raise ValueError(
            f"n_obstacles={n_obstacles} leaves no free cell in a {height}x{width} field "
            f"({height * width} cells)"
        )
    return n_obstacles


def _check_fraction(value: object, name: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not 0.0 <= value <= 1.0:  # also rejects nan
        raise ValueError(f"{name} must be in [0, 1], got {value}")
    return value


def _check_radius(radius: object) -> tuple[int, int]:
    # A list is accepted as well as a tuple: that is what a YAML config gives.
    if isinstance(radius, (tuple, list)):
        if len(radius) != 2:
            raise ValueError(f"radius must be an integer or a (low, high) pair, got {radius!r}")
        low = check_size(radius[0], "radius[0]", minimum=0)
        high = check_size(radius[1], "radius[1]", minimum=0)
        if low > high:
            raise ValueError(f"radius range must have low <= high, got {radius!r}")
        return low, high
    value = check_size(radius, "radius", minimum=0)
    return value, value


# ---------------------------------------------------------------------- clustered
def _blob_cells(
    grid: np.ndarray, centre: tuple[int, int], half: np.ndarray, is_disc: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the still-free cells of one blob, clipped to the grid."""
    (row, col), (half_r, half_c) = centre, (int(half[0]), int(half[1]))
    if is_disc:
        half_c = half_r
    rows = np.arange(max(row - half_r, 0), min(row + half_r + 1, grid.shape[0]))
    cols = np.arange(max(col - half_c, 0), min(col + half_c + 1, grid.shape[1]))
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    inside = ~grid[rr, cc]
    if is_disc:
        inside &= (rr - row) ** 2 + (cc - col) ** 2 <= half_r**2
    return rr[inside], cc[inside]


# ---------------------------------------------------------------------- city
def _street_shift(size: int, block_size: int, street_width: int) -> int:
    """First cell of the first street along an axis; streets start every period from it.

    The pattern is shifted so that the blocks cut by the two edges share the leftover; the
    shift is at most ``size - street_width``, so at least one whole street fits.
    """
    return ((size - street_width) % (block_size + street_width)) // 2


def _block_spans(size: int, block_size: int, street_width: int) -> list[tuple[int, int]]:
    """Half-open ``(start, stop)`` ranges of the blocks along one axis of ``size`` cells."""
    shift = _street_shift(size, block_size, street_width)
    is_street = (np.arange(size) - shift) % (block_size + street_width) < street_width
    # Block runs start where a street ends and stop where the next begins (or at the edge).
    padded = np.concatenate(([True], is_street, [True])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _build_block(
    grid: np.ndarray,
    rows: tuple[int, int],
    cols: tuple[int, int],
    lot_size: int,
    rng: np.random.Generator,
) -> None:
    """Put one random rectangular building in each lot of a block."""
    for r0 in range(rows[0], rows[1], lot_size):
        lot_h = min(lot_size, rows[1] - r0)
        for c0 in range(cols[0], cols[1], lot_size):
            lot_w = min(lot_size, cols[1] - c0)
            h = int(rng.integers(math.ceil(lot_h / 2), lot_h + 1))
            w = int(rng.integers(math.ceil(lot_w / 2), lot_w + 1))
            top = r0 + int(rng.integers(lot_h - h + 1))
            left = c0 + int(rng.integers(lot_w - w + 1))
            grid[top : top + h, left : left + w] = True


def _fill_unreachable(grid: np.ndarray, street: tuple[int, int]) -> np.ndarray:
    """Obstacles plus every free cell not 4-connected to the street cell ``street``."""
    labels = Field(grid).components.reshape(grid.shape)
    return labels != labels[street]  # obstacles are labelled -1, never a street label


# ---------------------------------------------------------------------- rooms
def _room_spans(size: int, room_size: int, margin: int) -> list[tuple[int, int]]:
    """Half-open ranges of the rooms along one axis, one-cell walls between them."""
    inner = size - 2 * margin
    n_rooms = max(1, (inner + 1) // (room_size + 1))
    # Spread the cells left after the walls as evenly as possible over the rooms.
    sizes = np.full(n_rooms, (inner - (n_rooms - 1)) // n_rooms)
    sizes[: (inner - (n_rooms - 1)) % n_rooms] += 1
    starts = margin + np.concatenate(([0], np.cumsum(sizes[:-1] + 1)))
    return [(int(s), int(s + n)) for s, n in zip(starts, sizes, strict=True)]


def _choose_doors(
    row_rooms: list[tuple[int, int]],
    col_rooms: list[tuple[int, int]],
    extra_doors: float,
    rng: np.random.Generator,
) -> list[tuple[int, int, int, int]]:
    """Walls that get a door: a random spanning tree of the rooms plus random extra walls.

    A wall is ``(axis, position, start, stop)``: ``axis`` 0 is a horizontal wall on row
    ``position``, 1 a vertical wall on column ``position``; ``start:stop`` is the run of wall
    cells that the two rooms share.
    """
    n_cols = len(col_rooms)
    walls = []  # (room a, room b, wall), rooms numbered row-major
    for i, (r0, r1) in enumerate(row_rooms):
        for j, (c0, c1) in enumerate(col_rooms):
            room = i * n_cols + j
            if j + 1 < n_cols:
                walls.append((room, room + 1, (1, c1, r0, r1)))
            if i + 1 < len(row_rooms):
                walls.append((room, room + n_cols, (0, r1, c0, c1)))
    parent = list(range(len(row_rooms) * n_cols))

    def root(room: int) -> int:
        while parent[room] != room:
            parent[room] = parent[parent[room]]
            room = parent[room]
        return room

    doors = []
    for index in rng.permutation(len(walls)):
        a, b, wall = walls[index]
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[ra] = rb
            doors.append(wall)
        elif rng.random() < extra_doors:
            doors.append(wall)
    return doors


def _cut_door(
    grid: np.ndarray, wall: tuple[int, int, int, int], door_width: int, rng: np.random.Generator
) -> None:
    """Open ``door_width`` cells (at most the wall's length) at a random place in a wall."""
    axis, position, start, stop = wall
    width = min(door_width, stop - start)
    first = start + int(rng.integers(stop - start - width + 1))
    if axis == 0:
        grid[position, first : first + width] = False
    else:
        grid[first : first + width, position] = False
