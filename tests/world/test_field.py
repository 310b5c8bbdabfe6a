"""Tests of the world layer: Field, its loaders and connectivity, and the field generators."""

from __future__ import annotations

import copy
import hashlib
import itertools
import pickle
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from tests.strategies import obstacle_grids
from uav_dispatch.world import (
    GENERATORS,
    Field,
    as_generator,
    city_field,
    clustered_field,
    make_field,
    rooms_field,
    uniform_field,
)

SETTINGS = settings(max_examples=50, deadline=None)
SEEDS = range(30)


# ---------------------------------------------------------------------- helpers
def small_grids(max_side: int = 8) -> st.SearchStrategy[np.ndarray]:
    """A boolean obstacle grid with at least one free cell."""
    return obstacle_grids(max_side)


def canonical(labels: np.ndarray) -> np.ndarray:
    """Relabel a flat labelling so labels count from 0 in order of first appearance; -1 stays."""
    out = np.full(labels.shape, -1, dtype=np.int64)
    seen: dict[int, int] = {}
    for index, label in enumerate(labels.tolist()):
        if label >= 0:
            out[index] = seen.setdefault(label, len(seen))
    return out


def bfs_components(obstacles: np.ndarray) -> np.ndarray:
    """The slow twin of ``Field.components``: breadth-first search over 4-neighbours, components
    numbered in row-major order of their first cell (the package's former implementation)."""
    height, width = obstacles.shape
    free = ~obstacles.ravel()
    labels = np.full(height * width, -1, dtype=np.int32)
    next_label = 0
    for start in np.flatnonzero(free):
        if labels[start] >= 0:
            continue
        labels[start] = next_label
        queue = deque([int(start)])
        while queue:
            cell = queue.popleft()
            row, col = divmod(cell, width)
            for nb, ok in (
                (cell - width, row > 0),
                (cell + width, row < height - 1),
                (cell - 1, col > 0),
                (cell + 1, col < width - 1),
            ):
                if ok and free[nb] and labels[nb] < 0:
                    labels[nb] = next_label
                    queue.append(nb)
        next_label += 1
    return labels


def visibility_components(grid: np.ndarray) -> np.ndarray:
    """Components of the closed-square visibility graph, by brute force (the cost model of
    ``docs/DESIGN.md``).

    Coordinates are doubled so that centres and square corners are integers and every test
    is exact: the centre of cell (r, c) is (2c + 1, 2r + 1), its square [2c, 2c + 2] x
    [2r, 2r + 2]. A segment misses a closed square iff they are strictly separated along x,
    along y, or by the segment's own line (all four corners strictly on one side).
    """
    height, width = grid.shape
    rows, cols = np.divmod(np.arange(height * width), width)
    centres = np.stack([2 * cols + 1, 2 * rows + 1], axis=1)
    free = np.flatnonzero(~grid.ravel())
    i, j = (a.ravel() for a in np.meshgrid(free, free, indexing="ij"))
    i, j = i[i < j], j[i < j]
    p, q = centres[i][:, None, :], centres[j][:, None, :]
    obstacle = np.flatnonzero(grid.ravel())
    lo = np.stack([2 * cols[obstacle], 2 * rows[obstacle]], axis=1)[None, :, :]
    separated = ((np.maximum(p, q) < lo) | (np.minimum(p, q) > lo + 2)).any(axis=2)
    corners = [lo + np.array(offset) for offset in ((0, 0), (0, 2), (2, 0), (2, 2))]
    d = q - p
    sides = np.stack(
        [d[..., 0] * (k[..., 1] - p[..., 1]) - d[..., 1] * (k[..., 0] - p[..., 0]) for k in corners]
    )
    separated |= (sides > 0).all(axis=0) | (sides < 0).all(axis=0)
    sees = separated.all(axis=1)
    n = height * width
    adjacency = csr_matrix((np.ones(sees.sum()), (i[sees], j[sees])), shape=(n, n))
    _, labels = connected_components(adjacency, directed=False)
    labels[grid.ravel()] = -1
    return canonical(labels)


def digest(field: Field) -> str:
    """A short hash of a field's shape and obstacles, for golden tests of larger fields."""
    payload = f"{field.height}x{field.width}:".encode() + np.packbits(field.obstacles).tobytes()
    return hashlib.sha256(payload).hexdigest()[:16]


def obstacle_run_lengths(free: np.ndarray) -> list[tuple[bool, int]]:
    """Run-length encoding of a 1-D boolean array as ``(value, length)`` pairs."""
    change = np.flatnonzero(np.diff(free.astype(np.int8))) + 1
    bounds = np.concatenate(([0], change, [free.size]))
    return [(bool(free[a]), int(b - a)) for a, b in itertools.pairwise(bounds)]


# ---------------------------------------------------------------------- Field.random
GOLDEN_RANDOM_10x10_20_SEED0 = """
.@.@..@...
.....@....
..@...@...
..........
..@...@...
..@@.@.@.@
.@......@.
@..@......
...@......
..@@......
"""


def test_random_golden_ascii() -> None:
    # Guards the stability of numpy's Generator.choice stream: the paper's 10x10 field.
    field = Field.random(10, 10, 20, seed=0)
    assert field.to_ascii() == GOLDEN_RANDOM_10x10_20_SEED0.strip("\n")
    assert field.name == "random-10x10-20"


@pytest.mark.parametrize(
    ("height", "width", "n_obstacles"), [(10, 10, 20), (60, 60, 100), (1, 7, 6), (5, 3, 0)]
)
def test_random_exact_count(height: int, width: int, n_obstacles: int) -> None:
    for seed in range(5):
        field = Field.random(height, width, n_obstacles, seed=seed)
        assert field.shape == (height, width)
        assert field.n_obstacles == n_obstacles == int(field.obstacles.sum())
        assert field.n_free == height * width - n_obstacles == field.free_cells.size


def test_random_reproducible_and_seed_sensitive() -> None:
    fields = [Field.random(10, 10, 20, seed=seed) for seed in range(10)]
    assert all(Field.random(10, 10, 20, seed=s) == f for s, f in enumerate(fields))
    assert len({f.obstacles.tobytes() for f in fields}) == 10


def test_random_generator_input() -> None:
    rng = np.random.default_rng(3)
    first = Field.random(10, 10, 20, seed=rng)
    second = Field.random(10, 10, 20, seed=rng)
    assert first == Field.random(10, 10, 20, seed=3)  # an int seed is default_rng(seed)
    assert second != first  # the generator was advanced, not reseeded
    assert isinstance(Field.random(4, 4, 3, seed=None), Field)


def test_as_generator() -> None:
    rng = np.random.default_rng(1)
    assert as_generator(rng) is rng
    assert isinstance(as_generator(None), np.random.Generator)
    assert as_generator(np.int64(5)).integers(1 << 30) == np.random.default_rng(5).integers(1 << 30)
    with pytest.raises(ValueError, match="seed must be >= 0"):
        as_generator(-1)
    with pytest.raises(TypeError, match="seed must be an integer"):
        as_generator(1.5)
    with pytest.raises(TypeError, match="seed must be an integer"):
        as_generator(True)


# ---------------------------------------------------------------------- from_ascii
def test_from_ascii_characters() -> None:
    field = Field.from_ascii(".@#\n#..", name="tiny")
    expected = np.array([[False, True, True], [True, False, False]])
    np.testing.assert_array_equal(field.obstacles, expected)
    assert field.name == "tiny"
    assert field.to_ascii() == ".@@\n@.."


def test_from_ascii_indented_triple_quoted() -> None:
    field = Field.from_ascii("""
        ..@.
        ....
        #...
    """)
    assert field.shape == (3, 4)
    assert np.flatnonzero(field.obstacles.ravel()).tolist() == [2, 8]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("..\n...", "ragged rows"),
        ("..\n\n..", "row 1 has 0 characters"),
        ("..\n.x", r"unknown character 'x' at row 1, col 1"),
        ("...\n. .", "unknown character ' ' at row 1, col 1"),
        ("", "ASCII map is empty"),
        ("  \n \n", "ASCII map is empty"),
        ("@#\n##", "no free cell"),
    ],
)
def test_from_ascii_bad(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Field.from_ascii(text)


def test_from_ascii_not_str() -> None:
    with pytest.raises(TypeError, match="text must be a str"):
        Field.from_ascii(b"..")  # type: ignore[arg-type]


@SETTINGS
@given(small_grids())
def test_ascii_round_trip(grid: np.ndarray) -> None:
    field = Field(grid)
    assert Field.from_ascii(field.to_ascii()) == field


# ---------------------------------------------------------------------- from_movingai
def read_movingai_directly(path: Path) -> tuple[int, int, np.ndarray, int, int]:
    """Height, width, obstacle grid and character counts, read without the loader."""
    lines = path.read_text().splitlines()
    assert lines[0].startswith("type ") and lines[3] == "map"
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    rows = lines[4 : 4 + height]
    grid = np.array([[char in "@OT" for char in row] for row in rows], dtype=np.bool_)
    n_obstacle = sum(row.count(char) for row in rows for char in "@OT")
    n_free = sum(row.count(char) for row in rows for char in ".GSW")
    return height, width, grid, n_obstacle, n_free


def test_movingai_map(map_path: Path) -> None:
    field = Field.from_movingai(map_path)
    height, width, grid, n_obstacle, n_free = read_movingai_directly(map_path)
    assert field.shape == (height, width)
    assert n_obstacle + n_free == height * width  # no other character in the file
    assert field.n_obstacles == n_obstacle and field.n_free == n_free
    np.testing.assert_array_equal(field.obstacles, grid)
    assert field.name == map_path.stem
    # Real maps are a good components cross-check too.
    labels, count = ndimage.label(~grid)
    assert field.n_components == count
    np.testing.assert_array_equal(field.components, canonical(labels.ravel() - 1))


def test_movingai_known_maps(maps_dir: Path) -> None:
    expected = {"empty-32-32": (32, 32, 0), "den520d": (257, 256, 37614)}
    for stem, (height, width, n_obstacles) in expected.items():
        field = Field.from_movingai(maps_dir / f"{stem}.map")
        assert (field.height, field.width, field.n_obstacles) == (height, width, n_obstacles)
    # Trees ('T') are obstacles: arena.map has only '.' and 'T'.
    assert Field.from_movingai(maps_dir / "arena.map").n_obstacles == 347


HEADER = "type octile\nheight 2\nwidth 3\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("type octile\nheight 2\nwidth 3\n", "no 'map' line"),
        (HEADER + "...\n...\n", "unexpected header line '...'"),  # map line left out
        (HEADER + "map\n...\n", "header says height 2, found 1 map rows"),
        (HEADER + "map\n...\n...\n...\n", "header says height 2, found 3 map rows"),
        (HEADER + "map\n..\n..\n", "header says width 3, rows have 2"),
        (HEADER + "map\n...\n..\n", "ragged rows"),
        (HEADER + "map\n...\n.x.\n", "unknown character 'x' at row 1, col 1"),
        (HEADER + "map\n@@@\nTTO\n", "no free cell"),
        ("type octile\nheight two\nwidth 3\nmap\n...\n...\n", "height must be a positive"),
        ("type octile\nheight 0\nwidth 3\nmap\n", "height must be a positive"),
        ("type octile\nwidth 3\nmap\n...\n", "header has no 'height' line"),
        ("type octile\nheight 2\ncolour 3\nmap\n", "unexpected header line 'colour 3'"),
        ("\n" + HEADER + "map\n...\n...\n", "line 1: unexpected header line ''"),
    ],
)
def test_movingai_malformed(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        Field.from_movingai(path)


def test_movingai_tolerated_variants(tmp_path: Path) -> None:
    path = tmp_path / "ok.map"
    path.write_bytes(b"type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n.GS\r\nW@T\r\n\r\n")
    field = Field.from_movingai(str(path))
    assert field.to_ascii() == "...\n.@@"
    assert field.name == "ok"


def test_movingai_non_ascii(tmp_path: Path) -> None:
    path = tmp_path / "bad.map"
    path.write_bytes(HEADER.encode() + b"map\n..\xe9\n...\n")
    with pytest.raises(ValueError):  # UnicodeDecodeError is a ValueError
        Field.from_movingai(path)


# ---------------------------------------------------------------------- components
@SETTINGS
@given(small_grids())
def test_components_match_scipy(grid: np.ndarray) -> None:
    field = Field(grid)
    labels, count = ndimage.label(~grid)  # default structure: 4-connectivity
    assert field.n_components == count
    # Documented numbering: from 0 in row-major order of each component's first cell.
    np.testing.assert_array_equal(field.components, canonical(labels.ravel() - 1))
    assert field.components.dtype == np.int32 and not field.components.flags.writeable


@settings(max_examples=150, deadline=None)
@given(
    shape=st.tuples(st.integers(1, 40), st.integers(1, 40)),
    density=st.floats(0.0, 0.9),
    seed=st.integers(0, 2**16),
    stripes=st.sampled_from([None, 0, 1]),
)
def test_components_match_breadth_first_twin(shape, density, seed, stripes) -> None:
    # Random fields of any density, and striped ones (many runs along one axis) so that both
    # run orientations of the vectorised labeller are used.
    grid = np.random.default_rng(seed).random(shape) < density
    if stripes is not None:
        lines = grid[:, 1::2] if stripes else grid[1::2]
        lines |= np.random.default_rng(seed + 1).random(lines.shape) < 0.9
    grid.flat[seed % grid.size] = False  # a field needs a free cell
    np.testing.assert_array_equal(Field(grid).components, bfs_components(grid))


@pytest.mark.parametrize("transpose", [False, True])
def test_components_of_long_snakes(transpose) -> None:
    # One corridor winding through the whole grid: the worst case for label merging rounds.
    grid = np.zeros((61, 60), dtype=bool)
    grid[1::2, :] = True
    grid[1::4, -1] = False
    grid[3::4, 0] = False
    grid = grid.T.copy() if transpose else grid
    field = Field(grid)
    np.testing.assert_array_equal(field.components, bfs_components(grid))
    assert field.n_components == 1


def test_repr_is_cheap_and_names_the_field() -> None:
    field = Field(np.eye(3, dtype=bool), name="diag")
    assert repr(field) == "Field 'diag'(3x3, 3 obstacles)"
    assert "components" not in field.__dict__  # repr did not label the field


@SETTINGS
@given(small_grids(max_side=5))
def test_components_match_visibility(grid: np.ndarray) -> None:
    # The docstring's claim: closed-square visibility connects exactly the 4-components.
    np.testing.assert_array_equal(Field(grid).components, visibility_components(grid))


FIGURE_5A = """
    ..@.......
    .@...@....
    @.....@...
    .......@..
    ...@....@.
    ..@.@....@
    ....@.....
    .@...@@...
    .....@..@.
    @...@....@
"""


def test_figure_5a_no_route() -> None:
    # The paper's Figure 5a: 10x10, 20 obstacles, the source walled off from the destination.
    field = Field.from_ascii(FIGURE_5A)
    assert field.n_obstacles == 20
    source, destination = field.cell_index(0, 0), field.cell_index(9, 5)
    assert not field.connected(source, destination)
    assert field.connected(destination, field.cell_index(6, 6))
    # The walls are diagonal chains: 8-connectivity would wrongly join the two cells.
    labels8, _ = ndimage.label(~field.obstacles, structure=np.ones((3, 3)))
    assert labels8.flat[source] == labels8.flat[destination]


def test_diagonal_contact_is_not_connected() -> None:
    field = Field.from_ascii(".@\n@.")
    assert field.n_components == 2
    assert not field.connected(0, 3)
    assert field.components.tolist() == [0, -1, -1, 1]
    corner = Field.from_ascii(".@\n..")  # one obstacle leaves a way round
    assert corner.n_components == 1 and corner.connected(0, 3)


def test_connected_checks_cells() -> None:
    field = Field.from_ascii(".@\n..")
    with pytest.raises(ValueError, match=r"b=1 .* is an obstacle"):
        field.connected(0, 1)
    with pytest.raises(ValueError, match="a=4 is outside"):
        field.connected(4, 0)


# ---------------------------------------------------------------------- Field: bad input
@pytest.mark.parametrize(
    ("obstacles", "error", "match"),
    [
        (np.zeros((2, 2), dtype=np.int64), TypeError, "dtype bool"),
        ([[False, True]], TypeError, "numpy bool array"),
        (np.zeros(4, dtype=np.bool_), ValueError, "must be 2-D"),
        (np.zeros((2, 2, 2), dtype=np.bool_), ValueError, "must be 2-D"),
        (np.zeros((0, 3), dtype=np.bool_), ValueError, "at least one row and column"),
        (np.ones((3, 4), dtype=np.bool_), ValueError, "3x4 has no free cell"),
    ],
)
def test_field_bad_obstacles(obstacles: object, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        Field(obstacles)  # type: ignore[arg-type]


def test_field_bad_name() -> None:
    with pytest.raises(TypeError, match="name must be a str"):
        Field(np.zeros((2, 2), dtype=np.bool_), name=3)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("args", "error", "match"),
    [
        ((3, 3, 9), ValueError, "n_obstacles=9 leaves no free cell"),
        ((3, 3, 10), ValueError, "leaves no free cell"),
        ((3, 3, -1), ValueError, "n_obstacles must be >= 0"),
        ((0, 3, 1), ValueError, "height must be >= 1"),
        ((3, -2, 1), ValueError, "width must be >= 1"),
        ((3.0, 3, 1), TypeError, "height must be an integer"),
        ((3, 3, 1.0), TypeError, "n_obstacles must be an integer"),
        ((True, 3, 1), TypeError, "height must be an integer"),
        ((3, 3, False), TypeError, "n_obstacles must be an integer"),
    ],
)
def test_random_bad_arguments(args: tuple, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        Field.random(*args, seed=0)


def test_field_is_immutable_copy() -> None:
    source = np.zeros((2, 3), dtype=np.bool_)
    field = Field(source)
    source[0, 0] = True
    assert field.n_obstacles == 0  # the constructor copied the array
    with pytest.raises(ValueError, match="read-only"):
        field.obstacles[0, 0] = True
    assert Field(source, name="a") == Field(source.copy(), name="b")
    assert hash(Field(source, name="a")) == hash(Field(source.copy()))


def test_field_stays_read_only_after_pickle() -> None:
    field = Field.random(5, 5, 3, seed=0)
    _ = field.components
    for clone in (pickle.loads(pickle.dumps(field)), copy.deepcopy(field)):
        assert clone == field and clone.name == field.name
        assert not clone.obstacles.flags.writeable
        assert not clone.components.flags.writeable


def test_cells_and_checks() -> None:
    field = Field.from_ascii("..@\n...")
    assert field.cell_index(1, 2) == 5 and field.cell_rc(5) == (1, 2)
    assert field.cell_center(5) == (2.5, 1.5)
    assert field.free_cells.tolist() == [0, 1, 3, 4, 5]
    assert field.check_free(np.int64(4)) == 4
    with pytest.raises(ValueError, match=r"incident=2 \(row 0, col 2\) is an obstacle"):
        field.check_free(2, "incident")
    for outside in (6, -1):
        with pytest.raises(ValueError, match="outside the 2x3 field"):
            field.check_free(outside)
    with pytest.raises(ValueError, match="outside the 2x3 field"):
        field.cell_index(2, 0)
    with pytest.raises(TypeError, match="cell must be an integer"):
        field.check_in_grid(True)
    with pytest.raises(TypeError, match="cell must be an integer"):
        field.is_free(1.0)  # type: ignore[arg-type]


# ---------------------------------------------------------------------- generators
SMALL_KWARGS = {
    "uniform": {"height": 12, "width": 16, "n_obstacles": 40},
    "clustered": {"height": 12, "width": 16, "n_obstacles": 40},
    "city": {"height": 16, "width": 20, "block_size": 5, "street_width": 1, "lot_size": 3},
    "rooms": {"height": 13, "width": 17, "room_size": 3, "door_width": 1},
}

GOLDEN_ASCII = {
    "clustered": """
......@@@.......
.......@........
................
................
................
....@@@@@.......
....@@@@@.......
....@@@@@.......
...@@@@@@.......
..@@@@@@@.......
.@@@@@..........
..@@@...........
""",
    "city": """
.@@@@.........@@@@.@
....................
.@@@@@.@@@@@.....@.@
.@@@@@.@@@@@.@@@.@.@
.@@@@@.......@@@.@.@
.......@@.@..@@.@@.@
.@@@.@.@@....@@.@@.@
....................
.@@@@@.......@@.@..@
.@@@@@..@@@@.@@.@..@
.@@@....@@@@.@@.@...
.@@@@@.......@@@.@.@
.@@@@@.@@@.@.@@@...@
....................
.......@@@@@..@@@@.@
.......@@@....@@...@
""",
    "rooms": """
@@@@@@@@@@@@@@@@@
@.......@.......@
@...@.......@...@
@...@...@...@...@
@@@@@@.@@@@.@@@@@
@.......@.......@
@...@...@...@...@
@...@...@...@...@
@@@@@@.@@@.@@.@@@
@...@...@...@...@
@.......@.......@
@...@...@...@...@
@@@@@@@@@@@@@@@@@
""",
}

GOLDEN_DIGEST = {  # 64x64 fields, seed 7
    "uniform": "7c0b453b65283dfb",
    "clustered": "6926b51a7ba9ac3b",
    "city": "93ef984ec233277a",
    "rooms": "76cebaabb1d6517e",
}
DIGEST_KWARGS = {
    "uniform": {"n_obstacles": 800},
    "clustered": {"n_obstacles": 800},
    "city": {},
    "rooms": {},
}


NAMES = {
    "uniform": "random-12x16-40",
    "clustered": "clustered-12x16-40",
    "city": "city-16x20-b5-s1",
    "rooms": "rooms-13x17-r3",
}


def test_generator_table() -> None:
    assert set(GENERATORS) == {"uniform", "clustered", "city", "rooms"}
    assert GENERATORS["city"] is city_field and GENERATORS["rooms"] is rooms_field
    assert GENERATORS["uniform"] is uniform_field and GENERATORS["clustered"] is clustered_field


@pytest.mark.parametrize("kind", sorted(GOLDEN_ASCII))
def test_generator_golden_ascii(kind: str) -> None:
    field = make_field(kind, seed=0, **SMALL_KWARGS[kind])
    assert field.to_ascii() == GOLDEN_ASCII[kind].strip("\n")


@pytest.mark.parametrize("kind", sorted(GOLDEN_DIGEST))
def test_generator_golden_digest(kind: str) -> None:
    field = make_field(kind, height=64, width=64, seed=7, **DIGEST_KWARGS[kind])
    assert digest(field) == GOLDEN_DIGEST[kind]


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_generator_reproducible(kind: str) -> None:
    kwargs = SMALL_KWARGS[kind]
    fields = [make_field(kind, seed=seed, **kwargs) for seed in range(5)]
    assert all(make_field(kind, seed=s, **kwargs) == f for s, f in enumerate(fields))
    assert len({f.obstacles.tobytes() for f in fields}) == 5
    rng = np.random.default_rng(2)
    assert make_field(kind, seed=rng, **kwargs) == fields[2]
    assert make_field(kind, seed=rng, **kwargs) != fields[2]  # the generator moved on
    assert fields[0].name == NAMES[kind]


def test_uniform_is_field_random() -> None:
    assert uniform_field(20, 30, 100, seed=4) == Field.random(20, 30, 100, seed=4)


@pytest.mark.parametrize(
    ("height", "width", "n_obstacles", "radius", "shape"),
    [
        (12, 16, 40, (1, 3), "mixed"),
        (30, 30, 300, 2, "disc"),
        (20, 10, 150, (1, 4), "rect"),
        (9, 9, 80, (1, 2), "mixed"),  # all but one cell
        (1, 25, 10, 3, "disc"),
    ],
)
def test_clustered_count_and_clumping(
    height: int, width: int, n_obstacles: int, radius: int | tuple[int, int], shape: str
) -> None:
    for seed in SEEDS:
        field = clustered_field(height, width, n_obstacles, radius=radius, shape=shape, seed=seed)
        assert field.n_obstacles == n_obstacles
        grid = np.pad(field.obstacles, 1)
        neighbour = grid[:-2, 1:-1] | grid[2:, 1:-1] | grid[1:-1, :-2] | grid[1:-1, 2:]
        # Documented: with radius >= 1 at most one obstacle cell has no obstacle 4-neighbour.
        assert (field.obstacles & ~neighbour).sum() <= 1


@SETTINGS
@given(
    st.integers(1, 30),
    st.integers(1, 30),
    st.floats(0.0, 0.99),
    st.integers(0, 4),
    st.integers(0, 3),
    st.sampled_from(["disc", "rect", "mixed"]),
    st.integers(0, 2**32),
)
def test_clustered_exact_count_property(
    height: int, width: int, density: float, low: int, extra: int, shape: str, seed: int
) -> None:
    n_obstacles = min(int(density * height * width), height * width - 1)
    radius = [low, low + extra]  # a list, as a YAML config gives
    field = clustered_field(height, width, n_obstacles, radius=radius, shape=shape, seed=seed)
    assert field.n_obstacles == n_obstacles


def test_clustered_radius_zero_and_empty() -> None:
    assert clustered_field(8, 8, 0, seed=0).n_obstacles == 0
    for seed in range(5):
        assert clustered_field(8, 8, 30, radius=0, seed=seed).n_obstacles == 30


CITY_CASES = [
    {"height": 40, "width": 40},
    {"height": 33, "width": 47, "block_size": 6, "street_width": 1, "lot_size": 2},
    {"height": 25, "width": 19, "block_size": 9, "street_width": 3, "lot_size": 9},
    {"height": 20, "width": 30, "block_size": 4, "street_width": 1, "park_fraction": 0.0},
]


@pytest.mark.parametrize("kwargs", CITY_CASES)
def test_city_connected_and_streets_free(kwargs: dict) -> None:
    full = city_field(**{**kwargs, "lot_size": 1, "park_fraction": 0.0}, seed=0)
    for seed in SEEDS:
        field = city_field(**kwargs, seed=seed)
        assert field.n_components == 1
        assert not (field.obstacles & ~full.obstacles).any()  # obstacles only in blocks
    assert city_field(**{**kwargs, "park_fraction": 1.0}, seed=0).n_obstacles == 0


@pytest.mark.parametrize("kwargs", CITY_CASES)
def test_city_street_grid(kwargs: dict) -> None:
    # Filled blocks leave exactly the streets free: whole rows and columns, periodic.
    block, street = kwargs.get("block_size", 8), kwargs.get("street_width", 2)
    field = city_field(**{**kwargs, "lot_size": 1, "park_fraction": 0.0}, seed=0)
    free_rows, free_cols = ~field.obstacles.any(axis=1), ~field.obstacles.any(axis=0)
    np.testing.assert_array_equal(~field.obstacles, free_rows[:, None] | free_cols[None, :])
    for line in (free_rows, free_cols):
        runs = obstacle_run_lengths(line)
        assert all(n == street for is_free, n in runs if is_free)
        inner = [n for is_free, n in runs[1:-1] if not is_free]
        assert all(n == block for n in inner)
        edges = [n for is_free, n in (runs[0], runs[-1]) if not is_free]
        assert all(n <= block for n in edges)  # blocks cut by the edge


@SETTINGS
@given(
    st.integers(1, 40),
    st.integers(1, 40),
    st.integers(1, 10),
    st.integers(1, 4),
    st.integers(1, 6),
    st.floats(0.0, 1.0),
    st.integers(0, 2**32),
)
def test_city_connected_property(
    height: int, width: int, block: int, street: int, lot: int, park: float, seed: int
) -> None:
    street = min(street, height, width)
    field = city_field(height, width, block, street, lot_size=lot, park_fraction=park, seed=seed)
    assert field.n_components == 1


def test_city_all_street() -> None:
    field = city_field(2, 10, block_size=3, street_width=2, seed=0)
    assert field.n_obstacles == 0


@pytest.mark.parametrize(
    ("height", "width", "room_size", "door_width", "border"),
    [(13, 17, 3, 1, True), (40, 40, 8, 2, True), (31, 22, 4, 3, False), (7, 30, 5, 2, True)],
)
def test_rooms_connected_and_door_counts(
    height: int, width: int, room_size: int, door_width: int, border: bool
) -> None:
    margin = int(border)
    inner_r, inner_c = height - 2 * margin, width - 2 * margin
    n_r = max(1, (inner_r + 1) // (room_size + 1))
    n_c = max(1, (inner_c + 1) // (room_size + 1))
    room_cells = (inner_r - (n_r - 1)) * (inner_c - (n_c - 1))
    all_walls = n_r * (n_c - 1) + (n_r - 1) * n_c
    for seed in SEEDS:
        tree = rooms_field(
            height, width, room_size, door_width, extra_doors=0.0, border=border, seed=seed
        )
        assert tree.n_components == 1
        assert tree.n_free == room_cells + (n_r * n_c - 1) * door_width  # spanning tree
        loops = rooms_field(height, width, room_size, door_width, border=border, seed=seed)
        assert loops.n_components == 1
        full = rooms_field(
            height, width, room_size, door_width, extra_doors=1.0, border=border, seed=seed
        )
        assert full.n_free == room_cells + all_walls * door_width
        edge = np.concatenate([full.obstacles[[0, -1]].ravel(), full.obstacles[:, [0, -1]].ravel()])
        assert edge.all() if border else not edge.all()


@SETTINGS
@given(
    st.integers(3, 40),
    st.integers(3, 40),
    st.integers(1, 9),
    st.integers(1, 5),
    st.floats(0.0, 1.0),
    st.booleans(),
    st.integers(0, 2**32),
)
def test_rooms_connected_property(
    height: int, width: int, room: int, door: int, extra: float, border: bool, seed: int
) -> None:
    field = rooms_field(height, width, room, door, extra_doors=extra, border=border, seed=seed)
    assert field.n_components == 1
    # Walls never touch the cells just inside the border corner: the first room starts there.
    assert not field.obstacles[int(border), int(border)]


def test_rooms_wide_doors_and_single_room() -> None:
    for seed in SEEDS:
        assert rooms_field(20, 20, room_size=2, door_width=50, seed=seed).n_components == 1
    single = rooms_field(3, 5, room_size=10, seed=0)
    assert single.to_ascii() == "@@@@@\n@...@\n@@@@@"
    assert rooms_field(1, 1, border=False, seed=0).n_free == 1


CLUSTER = {"height": 4, "width": 4, "n_obstacles": 2}
CITY = {"height": 10, "width": 10}
BAD_GENERATOR_ARGS = [
    ("clustered", {**CLUSTER, "n_obstacles": 16}, ValueError, "n_obstacles=16 leaves no free"),
    ("clustered", {**CLUSTER, "n_obstacles": 2.0}, TypeError, "n_obstacles must be an integer"),
    ("clustered", {**CLUSTER, "radius": -1}, ValueError, "radius must be >= 0"),
    ("clustered", {**CLUSTER, "radius": (3, 1)}, ValueError, "low <= high"),
    ("clustered", {**CLUSTER, "radius": (1, 2, 3)}, ValueError, r"\(low, high\) pair"),
    ("clustered", {**CLUSTER, "radius": 1.5}, TypeError, "radius must be an integer"),
    ("clustered", {**CLUSTER, "radius": [2, "3"]}, TypeError, r"radius\[1\] must be an integer"),
    ("clustered", {**CLUSTER, "shape": "star"}, ValueError, "shape must be one of"),
    ("clustered", {**CLUSTER, "shape": 1}, TypeError, "shape must be a str"),
    ("city", {**CITY, "block_size": 0}, ValueError, "block_size must be >= 1"),
    ("city", {**CITY, "street_width": 0}, ValueError, "street_width must be >= 1"),
    ("city", {**CITY, "lot_size": True}, TypeError, "lot_size must be an integer"),
    ("city", {**CITY, "park_fraction": 1.5}, ValueError, r"park_fraction must be in \[0, 1\]"),
    ("city", {**CITY, "park_fraction": float("nan")}, ValueError, "park_fraction must be in"),
    ("city", {**CITY, "park_fraction": "0.1"}, TypeError, "park_fraction must be a real"),
    ("city", {**CITY, "height": 1, "street_width": 2}, ValueError, "height=1 is smaller"),
    ("city", {**CITY, "height": 10.0}, TypeError, "height must be an integer"),
    ("rooms", {**CITY, "height": 2}, ValueError, "height=2 leaves no room"),
    ("rooms", {**CITY, "room_size": 0}, ValueError, "room_size must be >= 1"),
    ("rooms", {**CITY, "door_width": -1}, ValueError, "door_width must be >= 1"),
    ("rooms", {**CITY, "extra_doors": -0.1}, ValueError, "extra_doors must be in"),
    ("rooms", {**CITY, "border": 1}, TypeError, "border must be a bool"),
    ("uniform", {**CLUSTER, "n_obstacles": 16}, ValueError, "leaves no free cell"),
    ("uniform", {**CLUSTER, "seed": -3}, ValueError, "seed must be >= 0"),
]


@pytest.mark.parametrize(("kind", "kwargs", "error", "match"), BAD_GENERATOR_ARGS)
def test_generator_bad_arguments(
    kind: str, kwargs: dict, error: type[Exception], match: str
) -> None:
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    with pytest.raises(error, match=match):
        make_field(kind, **{"seed": rng, **kwargs})
    assert rng.bit_generator.state == state  # checked before drawing anything


def test_make_field_errors() -> None:
    with pytest.raises(ValueError, match=r"unknown field kind 'maze'.*'city'.*'rooms'"):
        make_field("maze", height=5, width=5)
    with pytest.raises(ValueError, match=r"unknown argument\(s\) \['colour'\].*'rooms'"):
        make_field("rooms", height=5, width=5, colour="red")
    with pytest.raises(TypeError, match=r"'uniform'.*n_obstacles"):
        make_field("uniform", height=5, width=5)
    assert make_field("uniform", height=5, width=5, n_obstacles=3, seed=1) == Field.random(
        5, 5, 3, seed=1
    )


def test_shipped_maps_load_by_name() -> None:
    from uav_dispatch.world import map_names

    assert "Berlin_1_256" in map_names() and "den520d" in map_names()
    assert Field.from_map("den520d").shape == (257, 256)
    with pytest.raises(ValueError, match="unknown map 'nope'"):
        Field.from_map("nope")
    with pytest.raises(TypeError, match="map name must be a str"):
        Field.from_map(3)  # type: ignore[arg-type]
