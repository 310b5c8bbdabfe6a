"""The obstacle field: an immutable H x W grid of free and obstacle cells.

Cells are numbered row-major from 0 (``i = row * width + col``); the centre of cell
``(row, col)`` is the point ``(x, y) = (col + 0.5, row + 0.5)``. This module is the bottom layer
of the package and depends on numpy only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from numbers import Integral
from pathlib import Path
from typing import cast

import numpy as np

from uav_dispatch.world.files import read_input_file
from uav_dispatch.world.memory import check_memory

#: Characters read as obstacles by :meth:`Field.from_ascii`.
ASCII_OBSTACLE_CHARS = frozenset("@#")
#: Characters read as free cells by :meth:`Field.from_ascii`.
ASCII_FREE_CHARS = frozenset(".")
#: MovingAI terrain characters that aircraft cannot cross (out of bounds and trees).
MOVINGAI_OBSTACLE_CHARS = frozenset("@OT")
#: MovingAI terrain characters that are passable ground, swamp or water: free for aircraft.
MOVINGAI_FREE_CHARS = frozenset(".GSW")
#: The MovingAI map types :meth:`Field.from_movingai` reads (the benchmark maps are octile).
MOVINGAI_TYPES = frozenset({"octile"})
#: Header keys of a MovingAI map, in file order; each appears exactly once.
MOVINGAI_HEADER = ("type", "height", "width")
#: Bytes per cell of a field and the per-cell arrays built with it (the grid and its copy,
#: free-cell indices, component labels, the oracle's compact index): the estimate checked
#: against the machine's memory before a field is allocated.
FIELD_BYTES_PER_CELL = 2 + 8 + 4 + 8
#: The MovingAI benchmark maps shipped with the package (see ``maps/README.md`` there).
MAPS_DIR = Path(__file__).resolve().parent / "maps"


def map_names() -> tuple[str, ...]:
    """Names of the shipped benchmark maps (for :meth:`Field.from_map`), sorted."""
    return tuple(sorted(path.stem for path in MAPS_DIR.glob("*.map")))


def map_path(name: str) -> Path:
    """The file of the shipped map ``name`` (for example ``"Berlin_1_256"``)."""
    if not isinstance(name, str):
        raise TypeError(f"map name must be a str, got {type(name).__name__}")
    names = map_names()
    if name not in names:
        raise ValueError(f"unknown map {name!r}; shipped maps: {', '.join(names)}")
    return MAPS_DIR / f"{name}.map"


def check_size(value: object, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an ``int`` after checking it is an integer of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_shape(height: object, width: object) -> tuple[int, int]:
    """``(height, width)`` as ints after checking both are positive integers and that a field
    of that size (:data:`FIELD_BYTES_PER_CELL` per cell) fits the machine's memory.

    Raises:
        TypeError: A side is not an integer.
        ValueError: A side is < 1, or the field needs more memory than is available
            (:class:`~uav_dispatch.world.memory.MemoryLimitError`).
    """
    rows, cols = check_size(height, "height"), check_size(width, "width")
    check_memory(
        rows * cols * FIELD_BYTES_PER_CELL,
        f"field {rows}x{cols} (its grid and per-cell arrays)",
        hint="use a smaller field",
    )
    return rows, cols


@dataclass(frozen=True, eq=False)
class Field:
    """An immutable grid of free and obstacle cells.

    Args:
        obstacles: Boolean array of shape ``(height, width)``; ``True`` marks an obstacle.
            The array is copied and made read-only.
        name: Optional label used in plots and reports.

    Raises:
        TypeError: If ``obstacles`` is not a boolean array.
        ValueError: If it is not two-dimensional, is empty, or has no free cell.
    """

    obstacles: np.ndarray
    name: str = field(default="")

    def __post_init__(self) -> None:
        grid = self.obstacles
        if not isinstance(grid, np.ndarray):
            raise TypeError(f"obstacles must be a numpy bool array, got {type(grid).__name__}")
        if grid.dtype != np.bool_:
            raise TypeError(f"obstacles must have dtype bool, got {grid.dtype}")
        if grid.ndim != 2:
            raise ValueError(f"obstacles must be 2-D (height, width), got shape {grid.shape}")
        if grid.shape[0] < 1 or grid.shape[1] < 1:
            raise ValueError(f"field must have at least one row and column, got {grid.shape}")
        if grid.all():
            raise ValueError(f"field {grid.shape[0]}x{grid.shape[1]} has no free cell")
        frozen = np.array(grid, dtype=np.bool_, copy=True, order="C")
        frozen.setflags(write=False)
        object.__setattr__(self, "obstacles", frozen)
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def random(
        cls,
        height: int,
        width: int,
        n_obstacles: int,
        seed: int | np.random.Generator | None = None,
    ) -> Field:
        """The paper's field: exactly ``n_obstacles`` obstacle cells placed uniformly at random.

        Args:
            height: Number of rows (>= 1).
            width: Number of columns (>= 1).
            n_obstacles: Number of obstacle cells, ``0 <= n_obstacles < height * width``.
            seed: An integer seed (reproducible across runs and machines) or a
                ``numpy.random.Generator`` to draw from (an environment's ``np_random``).
        """
        height, width = check_shape(height, width)
        n_obstacles = check_size(n_obstacles, "n_obstacles", minimum=0)
        n_cells = height * width
        if n_obstacles >= n_cells:
            raise ValueError(
                f"n_obstacles={n_obstacles} leaves no free cell in a {height}x{width} field "
                f"({n_cells} cells)"
            )
        rng = as_generator(seed)
        grid = np.zeros(n_cells, dtype=np.bool_)
        grid[rng.choice(n_cells, size=n_obstacles, replace=False)] = True
        return cls(grid.reshape(height, width), name=f"random-{height}x{width}-{n_obstacles}")

    @classmethod
    def from_ascii(cls, text: str, name: str = "") -> Field:
        """Parse a map drawn with ``.`` for free cells and ``@`` or ``#`` for obstacles.

        Leading and trailing blank lines are ignored and each line is stripped of surrounding
        white space, so an indented triple-quoted string works.
        """
        if not isinstance(text, str):
            raise TypeError(f"text must be a str, got {type(text).__name__}")
        rows = [line.strip() for line in text.strip().splitlines()]
        if not rows or not rows[0]:
            raise ValueError("ASCII map is empty")
        return cls(
            _parse_rows(rows, ASCII_OBSTACLE_CHARS, ASCII_FREE_CHARS, "ASCII map"), name=name
        )

    @classmethod
    def from_movingai(cls, path: str | os.PathLike[str]) -> Field:
        """Load a MovingAI ``.map`` file (``@``, ``O`` and ``T`` are obstacles).

        The file is ASCII: a header of ``type octile``, ``height H`` and ``width W`` (each
        exactly once), a ``map`` line, then H rows of W characters. A leading UTF-8
        byte-order mark (left by some Windows editors) is skipped; any other byte outside
        ASCII is an error naming the file and line, and so are a ``type`` other than those of
        :data:`MOVINGAI_TYPES`, a repeated or missing header line and rows that do not match
        the header.

        Raises:
            OSError: The file cannot be read (missing, a folder, ...).
            ValueError: The file is not a valid MovingAI map (file and line named).
        """
        path = Path(path)
        # A regular file of bounded size, checked before opening (a FIFO would block).
        lines = _ascii_lines(read_input_file(path, "map"), path)
        header, start = _movingai_header(lines, path)
        height, width = check_shape(header["height"], header["width"])
        rows = lines[start:]
        while rows and not rows[-1].strip():
            rows.pop()
        if len(rows) != height:
            raise ValueError(f"{path}: header says height {height}, found {len(rows)} map rows")
        grid = _parse_rows(rows, MOVINGAI_OBSTACLE_CHARS, MOVINGAI_FREE_CHARS, str(path))
        if grid.shape[1] != width:
            raise ValueError(
                f"{path}: line {start + 1}: header says width {width}, rows have {grid.shape[1]}"
            )
        return cls(grid, name=path.stem)

    @classmethod
    def from_map(cls, name: str) -> Field:
        """Load a shipped MovingAI benchmark map by name (see :func:`map_names`).

        Example:
            >>> Field.from_map("Berlin_1_256").shape
            (256, 256)
        """
        return cls.from_movingai(map_path(name))

    # ------------------------------------------------------------------ sizes
    @property
    def height(self) -> int:
        """Number of rows."""
        return int(self.obstacles.shape[0])

    @property
    def width(self) -> int:
        """Number of columns."""
        return int(self.obstacles.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``."""
        return (self.height, self.width)

    @property
    def n_cells(self) -> int:
        """Number of cells, free or not."""
        return self.height * self.width

    @cached_property
    def n_obstacles(self) -> int:
        """Number of obstacle cells."""
        return int(self.obstacles.sum())

    @property
    def n_free(self) -> int:
        """Number of free cells."""
        return self.n_cells - self.n_obstacles

    @cached_property
    def free_cells(self) -> np.ndarray:
        """Sorted indices of the free cells (read-only ``int64`` array)."""
        cells = np.flatnonzero(~self.obstacles.ravel()).astype(np.int64)
        cells.setflags(write=False)
        return cells

    # ------------------------------------------------------------------ cells
    def cell_index(self, row: int, col: int) -> int:
        """Index of cell ``(row, col)``; raises ``ValueError`` outside the grid."""
        row = _check_int(row, "row")
        col = _check_int(col, "col")
        if not (0 <= row < self.height and 0 <= col < self.width):
            raise ValueError(f"cell ({row}, {col}) is outside the {self.height}x{self.width} field")
        return row * self.width + col

    def cell_rc(self, cell: int) -> tuple[int, int]:
        """``(row, col)`` of a cell index."""
        cell = self.check_in_grid(cell)
        return divmod(cell, self.width)

    def cell_center(self, cell: int) -> tuple[float, float]:
        """``(x, y)`` of a cell's centre, in cell units."""
        row, col = self.cell_rc(cell)
        return (col + 0.5, row + 0.5)

    def is_free(self, cell: int) -> bool:
        """Whether a cell index inside the grid is free."""
        cell = self.check_in_grid(cell)
        return not bool(self.obstacles.flat[cell])

    def check_in_grid(self, cell: object, name: str = "cell") -> int:
        """Return ``cell`` as ``int`` after checking it is an index inside the grid."""
        # The simulation checks cells on every step: the common types skip the ABC check
        # (about 7 % of a Dispatch-v0 step under the oracle policy).
        index = int(cast(int, cell)) if type(cell) in _PLAIN_INTS else _check_int(cell, name)
        if not 0 <= index < self.height * self.width:
            raise ValueError(
                f"{name}={index} is outside the {self.height}x{self.width} field "
                f"(valid indices 0..{self.n_cells - 1})"
            )
        return index

    def check_free(self, cell: object, name: str = "cell") -> int:
        """Return ``cell`` as ``int`` after checking it is a free cell inside the grid."""
        index = self.check_in_grid(cell, name)
        if self.obstacles.flat[index]:
            row, col = divmod(index, self.width)
            raise ValueError(f"{name}={index} (row {row}, col {col}) is an obstacle")
        return index

    def path_length(self, path: list[int] | np.ndarray) -> float:
        """Sum of the centre-to-centre distances along a list of cell indices."""
        cells = np.asarray(path, dtype=np.int64)
        if cells.ndim != 1 or cells.size == 0:
            raise ValueError(f"path must be a non-empty 1-D sequence of cells, got {path!r}")
        rows, cols = np.divmod(cells, self.width)
        return float(np.hypot(np.diff(rows), np.diff(cols)).sum())

    # ------------------------------------------------------------------ connectivity
    @cached_property
    def components(self) -> np.ndarray:
        """Component label of every cell, indexed by cell number: read-only ``int32`` array of
        shape ``(n_cells,)``, ``-1`` on obstacles.

        Two free cells are connected when some obstacle-free path joins them. Under the
        closed-square visibility rule every visible segment crosses a 4-connected chain of free
        cells, and 4-neighbours always see each other, so these are the 4-connected components
        of the free cells. Labels are numbered from 0 in row-major order of their first cell.
        """
        labels = _label_4_connected(self.obstacles)
        labels.setflags(write=False)
        return labels

    @cached_property
    def n_components(self) -> int:
        """Number of connected components of free cells."""
        return int(self.components.max()) + 1

    def connected(self, a: int, b: int) -> bool:
        """Whether free cells ``a`` and ``b`` are joined by some obstacle-free path."""
        a = self.check_free(a, "a")
        b = self.check_free(b, "b")
        return bool(self.components[a] == self.components[b])

    # ------------------------------------------------------------------ conversions
    def to_ascii(self) -> str:
        """The field drawn with ``.`` (free) and ``@`` (obstacle), one line per row."""
        return "\n".join("".join("@" if v else "." for v in row) for row in self.obstacles)

    def __reduce__(self) -> tuple[type[Field], tuple[np.ndarray, str]]:
        # Rebuild through the constructor so a pickled or deep-copied field is read-only too.
        return (Field, (np.array(self.obstacles), self.name))

    def __eq__(self, other: object) -> bool:
        # Two fields are equal when their grids are; the name is only a label.
        if not isinstance(other, Field):
            return NotImplemented
        return self.shape == other.shape and bool(np.array_equal(self.obstacles, other.obstacles))

    def __hash__(self) -> int:
        return hash((self.shape, self.obstacles.tobytes()))

    def __repr__(self) -> str:
        # No component count: a repr must stay cheap on any field (labelling is not free).
        label = f" {self.name!r}" if self.name else ""
        return f"Field{label}({self.height}x{self.width}, {self.n_obstacles} obstacles)"


def as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A numpy ``Generator`` from an integer seed, a generator (used as is) or ``None``."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None:
        seed = check_size(seed, "seed", minimum=0)
    return np.random.default_rng(seed)


#: Integer types accepted without the slower ``numbers.Integral`` test (``bool`` is not one).
_PLAIN_INTS = frozenset({int, np.int64, np.int32, np.intp})


def _check_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    return int(value)


def _ascii_lines(data: bytes, path: Path) -> list[str]:
    """The lines of an ASCII file (``\\n`` or ``\\r\\n``), a leading UTF-8 BOM skipped; a
    ``ValueError`` naming the file, line and column of the first byte outside ASCII."""
    data = data.removeprefix(b"\xef\xbb\xbf")
    pieces = data.split(b"\n")
    if pieces[-1] == b"":  # the newline that ends the last line
        pieces.pop()
    lines = []
    for number, raw in enumerate(pieces, 1):
        try:
            lines.append(raw.decode("ascii").removesuffix("\r"))
        except UnicodeDecodeError as error:
            raise ValueError(
                f"{path}: line {number}, column {error.start + 1}: byte "
                f"0x{raw[error.start]:02x} is not ASCII (a MovingAI map is ASCII text)"
            ) from None
    return lines


def _movingai_header(lines: list[str], path: Path) -> tuple[dict[str, int], int]:
    """The header of a MovingAI map (``type``, ``height``, ``width``) and the index of the
    first map row."""
    header: dict[str, str] = {}
    for number, line in enumerate(lines):
        where = f"{path}: line {number + 1}"
        stripped = line.strip()
        if stripped == "map":
            break
        key, _, value = stripped.partition(" ")
        value = value.strip()
        if key not in MOVINGAI_HEADER or not value:
            raise ValueError(f"{where}: unexpected header line {line!r}")
        if key in header:
            raise ValueError(f"{where}: a second {key!r} line (the header gives each once)")
        if key == "type" and value not in MOVINGAI_TYPES:
            raise ValueError(
                f"{where}: map type {value!r} is not supported (supported: "
                f"{', '.join(sorted(MOVINGAI_TYPES))})"
            )
        if key != "type" and not (value.isascii() and value.isdigit() and int(value) >= 1):
            raise ValueError(f"{where}: {key} must be a positive integer, got {value!r}")
        header[key] = value
    else:
        raise ValueError(f"{path}: no 'map' line (the header ends with a line 'map')")
    missing = [key for key in MOVINGAI_HEADER if key not in header]
    if missing:
        raise ValueError(f"{path}: the header has no {' or '.join(map(repr, missing))} line")
    return {key: int(header[key]) for key in ("height", "width")}, number + 1


def _parse_rows(
    rows: list[str], obstacle_chars: frozenset[str], free_chars: frozenset[str], source: str
) -> np.ndarray:
    width = len(rows[0])
    grid = np.zeros((len(rows), width), dtype=np.bool_)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise ValueError(
                f"{source}: row {r} has {len(row)} characters, row 0 has {width} (ragged rows)"
            )
        for c, char in enumerate(row):
            if char in obstacle_chars:
                grid[r, c] = True
            elif char not in free_chars:
                allowed = "".join(sorted(obstacle_chars | free_chars))
                raise ValueError(
                    f"{source}: unknown character {char!r} at row {r}, col {c} "
                    f"(allowed: {allowed!r})"
                )
    return grid


def _label_4_connected(obstacles: np.ndarray) -> np.ndarray:
    """4-connected labels of the free cells (``-1`` on obstacles), numbered from 0 in row-major
    order of each component's first cell; vectorised (the world layer has no numba).

    The free cells are first cut into runs along the rows (or the columns, when those give far
    fewer runs); touching runs of
    neighbouring lines are then merged by hooking the larger root onto the smaller and pointer
    jumping, which at least halves the number of components of each connected piece per round.
    A breadth-first twin in ``tests/world/test_field.py`` checks it.
    """
    # Renumbering after a transposed labelling costs about a third of the labelling, so the
    # columns are used only when they make far fewer runs (a field of vertical corridors).
    transposed = 2 * _count_runs(obstacles.T) < _count_runs(obstacles)
    grid = np.ascontiguousarray(obstacles.T) if transposed else obstacles
    labels = _label_runs(grid)
    if transposed:
        labels = np.ascontiguousarray(labels.reshape(grid.shape).T).ravel()
        labels = _number_by_first_cell(labels)
    return labels


def _count_runs(obstacles: np.ndarray) -> int:
    starts = int((~obstacles[:, :1]).sum())
    return starts + int((obstacles[:, :-1] & ~obstacles[:, 1:]).sum())


def _label_runs(obstacles: np.ndarray) -> np.ndarray:
    """``_label_4_connected`` through horizontal runs (labels ordered by first run)."""
    width = obstacles.shape[1]
    free = ~obstacles
    starts = free.copy()
    starts[:, 1:] &= obstacles[:, :-1]
    run = np.cumsum(starts.ravel(), dtype=np.int32) - 1
    n_runs = int(run[-1]) + 1
    flat = free.ravel()
    labels = np.full(flat.size, -1, dtype=np.int32)
    if n_runs == 0:
        return labels
    # One edge per segment where two runs of adjacent rows touch (its first column).
    both = free[:-1] & free[1:]
    first = both.copy()
    first[:, 1:] &= ~both[:, :-1]
    cells = np.flatnonzero(first)
    root = _merge_roots(n_runs, run[cells], run[cells + width])
    # Each root is its component's smallest run, so roots in order are components in order.
    rank = np.cumsum(root == np.arange(n_runs, dtype=np.int32), dtype=np.int32) - 1
    labels[flat] = rank[root][run[flat]]
    return labels


def _merge_roots(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Root (smallest vertex) of every vertex's component in the undirected graph ``a``-``b``."""
    root = np.arange(n, dtype=np.int32)
    while a.size:
        ra, rb = root[a], root[b]
        cross = ra != rb
        a, b, ra, rb = a[cross], b[cross], ra[cross], rb[cross]
        if not a.size:
            break
        # root[x] <= x always holds, so the pointers form a forest and jumping ends at roots.
        np.minimum.at(root, np.maximum(ra, rb), np.minimum(ra, rb))
        active = np.flatnonzero(root[root] != root)
        while active.size:
            root[active] = root[root[active]]
            active = active[root[root[active]] != root[active]]
    return root


def _number_by_first_cell(labels: np.ndarray) -> np.ndarray:
    """Renumber labels (``-1`` kept) from 0 in row-major order of each label's first cell."""
    cells = np.flatnonzero(labels >= 0)
    if not cells.size:
        return labels
    count = int(labels.max()) + 1
    first = np.full(count, labels.size, dtype=np.int64)
    np.minimum.at(first, labels[cells], cells)
    order = np.empty(count, dtype=np.int32)
    order[np.argsort(first)] = np.arange(count, dtype=np.int32)
    out = np.full(labels.size, -1, dtype=np.int32)
    out[cells] = order[labels[cells]]
    return out
