"""The oracle: exact distances, shortest paths and the paper's dispatch rule for one field.

``Oracle(field)`` answers ``distance``, ``path`` and ``dispatch`` exactly under the cost model of
:mod:`uav_dispatch.planner.visibility`. It picks one of three engines and computes lazily, on the
first query:

- ``"floyd_warshall"``: one all-pairs run over the free cells (the paper's planner, blocked,
  parallel and symmetric: the visibility graph is undirected); afterwards every distance is
  a table look-up (a dispatch to 1,000 UAVs is a gather of 1,000 entries). Up to
  :data:`SUCCESSOR_TABLE_MAX_FREE` free cells the run also keeps successors (next hops and
  paths are table reads); above, it computes distances only and next hops and paths are
  recovered from them and the visibility graph's neighbour lists
  (:mod:`uav_dispatch.planner.hops`), one O(edges) pass per target, LRU-cached.
- ``"dijkstra"``: one dense Dijkstra per distinct target over the stored visibility graph,
  with an LRU cache of the per-target results; no all-pairs table.
- ``"visibility_search"``: no ``n_free x n_free`` array at all. Preparation stores what every
  free cell sees as runs of columns per row (O(n_free) entries per row of the grid, about
  50 MB on a 256x256 city map); a dispatch is one A* from the target to the K UAV cells over
  the implicit visibility graph, and the per-target tree (``distances_to``, ``next_hops``) one
  Dijkstra, LRU-cached (see :mod:`uav_dispatch.planner.visibility_search` and
  ``docs/planner.md`` ("The exact visibility search")).

``"auto"`` takes Floyd-Warshall while the all-pairs table is small (at most
:data:`AUTO_FLOYD_WARSHALL_MAX_FREE` free cells) and ``"visibility_search"`` above that.

:meth:`Oracle.save` / :meth:`Oracle.load` keep the prepared state in an ``.npz`` file tied to
the field's grid and to :data:`SAVE_FORMAT_VERSION`.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from numbers import Integral
from typing import Literal

import numpy as np
from numpy.typing import DTypeLike

from uav_dispatch.planner.dijkstra import dense_dijkstra
from uav_dispatch.planner.floyd_warshall import (
    floyd_warshall_inplace,
    initial_successors,
    successor_dtype,
)
from uav_dispatch.planner.hops import hops_toward, neighbour_lists, walk_toward
from uav_dispatch.planner.rule import soonest
from uav_dispatch.planner.visibility import free_visibility_graph
from uav_dispatch.planner.visibility_search import (
    RUN_BYTES,
    VisibilityTable,
    build_runs,
    choose_landmarks,
    count_runs,
    search,
)
from uav_dispatch.world import Field, memory
from uav_dispatch.world.memory import AVAILABLE_SHARE, MemoryLimitError, format_bytes

Engine = Literal["auto", "floyd_warshall", "dijkstra", "visibility_search"]
ENGINES: tuple[str, ...] = ("auto", "floyd_warshall", "dijkstra", "visibility_search")
#: Version of the :meth:`Oracle.save` file layout. Version 2 stores the Floyd-Warshall
#: engine's successor table (``next``) or, in its successor-free mode, the neighbour lists
#: (``nbr_offsets``, ``nbrs``); version-1 files (always ``next``) still load and answer from
#: their table. Files of other versions are refused.
SAVE_FORMAT_VERSION = 2
READABLE_FORMAT_VERSIONS = (1, 2)
#: Grid sides the visibility-search engine can index (its runs are int16).
MAX_SEARCH_SIDE = 32767
#: Landmarks of the visibility-search engine (one exact tree each at preparation, 8 bytes
#: per free cell each): they tighten the A* bounds of a dispatch on large maps (2.6x faster
#: on Berlin_1_256) but not on small ones, which get none.
N_LANDMARKS = 16
LANDMARKS_MIN_FREE = 8192

#: The Floyd-Warshall engine keeps a successor table up to this many free cells: every field
#: the simulation gives Floyd-Warshall by default (``sim.routes.FIXED_FIELD_TABLE_MAX_FREE``)
#: and every field of the vector envs, which read the next hops toward every free cell (one
#: O(n^2) table read instead of n recoveries of ~30 ms). Above it the kernel runs on distances
#: only (measured at 100x100, 9,900 free cells, symmetric kernel with the block table: the
#: stage 16.6 s against 21.4 s with successors, AMD EPYC, load average 1.2-1.5; 17.8 s
#: against 30.2 s when it carried them; with the general kernel 25-29 s against
#: 38.6-39.5 s) and next hops and paths are recovered
#: from the distances and the neighbour lists (:mod:`uav_dispatch.planner.hops`); equal-length
#: paths may then differ from the successor table's (the longest hop wins a tie there).
SUCCESSOR_TABLE_MAX_FREE = 4096
#: ``"auto"`` uses Floyd-Warshall up to this many free cells, the single-target engine above.
AUTO_FLOYD_WARSHALL_MAX_FREE = 1024
#: Default cap on the engine's tables (``max_table_bytes``): an all-pairs table or a dense
#: weight matrix beyond this raises a clear error instead of exhausting memory.
DEFAULT_MAX_TABLE_BYTES = 8 * 1024**3
#: Relative tolerance under which two arrival times count as a tie (lowest index wins):
#: float32 distance tables carry a relative rounding error of about 1e-7 per added hop.
TIE_RTOL = {np.dtype(np.float32): 1e-5, np.dtype(np.float64): 1e-12}


@dataclass(frozen=True, eq=False)
class Dispatch:
    """The oracle's dispatch decision for one target.

    Attributes:
        uav: Index of the chosen UAV, or ``None`` when no UAV can reach the target.
        eta: Its arrival time (``inf`` when ``uav`` is ``None``).
        path: Its shortest path as cell indices from its cell to the target, or ``None``.
        etas: Arrival time of every UAV (``inf`` = unreachable), read-only float64 array.
    """

    uav: int | None
    eta: float
    path: list[int] | None
    etas: np.ndarray

    def __repr__(self) -> str:
        hops = "None" if self.path is None else f"{len(self.path) - 1} hops"
        return f"Dispatch(uav={self.uav}, eta={self.eta:.4g}, path={hops}, K={self.etas.size})"


class Oracle:
    """Exact shortest distances, paths and dispatch decisions on one field.

    Args:
        field: The obstacle field.
        engine: ``"auto"`` (default), ``"floyd_warshall"``, ``"dijkstra"`` or
            ``"visibility_search"`` (see the module docstring).
        dtype: ``float32`` (default) or ``float64`` for the stored weights and distances of the
            two table engines (``"visibility_search"`` always works in float64). It also sets
            :attr:`tie_rtol`, the same for every engine.
        cache_size: Number of per-target results the single-target engines keep.
        max_table_bytes: Refuse fields whose tables would exceed this many bytes: the
            all-pairs distances and the visibility graph's neighbour lists, the dense weight
            matrix, or the visibility runs. The two table engines store an ``n_free x n_free``
            table, so a 256x256 city map (about 48,000 free cells) needs up to 14 GB with
            Floyd-Warshall and 9 GB with the dense Dijkstra; ``"visibility_search"`` needs
            about 50 MB there. ``cache_size`` also bounds the Floyd-Warshall engine's cache
            of recovered next-hop rows.
        successors: Whether the Floyd-Warshall engine keeps a successor table: ``None``
            (default) up to :data:`SUCCESSOR_TABLE_MAX_FREE` free cells; ``True`` when every
            next-hop row will be read (as the vector envs do); ``False`` for distances and a
            few paths (the kernel runs about 2x faster and hops are recovered per target).
            Ignored by the other engines.

    Raises:
        ValueError: A bad argument, or a field too large for ``max_table_bytes``.

    Example:
        >>> from uav_dispatch import Field, Oracle
        >>> field = Field.from_ascii('''
        ...     ....
        ...     .@@.
        ...     ....''')
        >>> oracle = Oracle(field)
        >>> oracle.distance(4, 7)  # around the wall: up, across, down (corners block)
        5.0
        >>> d = oracle.dispatch([0, 11], target=7)
        >>> d.uav, round(d.eta, 4), d.path
        (1, 1.0, [11, 7])
    """

    def __init__(
        self,
        field: Field,
        engine: Engine | str = "auto",
        dtype: DTypeLike = np.float32,
        cache_size: int = 1024,
        max_table_bytes: int = DEFAULT_MAX_TABLE_BYTES,
        successors: bool | None = None,
    ) -> None:
        if not isinstance(field, Field):
            raise TypeError(f"field must be a uav_dispatch.Field, got {type(field).__name__}")
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        resolved = np.dtype(dtype)
        if resolved not in TIE_RTOL:
            raise ValueError(f"dtype must be float32 or float64, got {resolved}")
        if isinstance(cache_size, bool) or not isinstance(cache_size, Integral) or cache_size < 1:
            raise ValueError(f"cache_size must be a positive integer, got {cache_size!r}")
        _check_max_table_bytes(max_table_bytes)
        if successors is not None and not isinstance(successors, (bool, np.bool_)):
            raise TypeError(f"successors must be True, False or None, got {successors!r}")
        self.successors: bool | None = None if successors is None else bool(successors)
        self.field: Field = field
        self.dtype: np.dtype = resolved
        self.tie_rtol: float = TIE_RTOL[resolved]
        self.cache_size: int = int(cache_size)
        self.max_table_bytes: int = int(max_table_bytes)
        if engine == "auto":
            small = field.n_free <= AUTO_FLOYD_WARSHALL_MAX_FREE
            engine = "floyd_warshall" if small else "visibility_search"
        if engine == "visibility_search" and max(field.shape) > MAX_SEARCH_SIDE:
            raise ValueError(
                f"field {field.height}x{field.width}: the visibility_search engine indexes "
                f"sides up to {MAX_SEARCH_SIDE}"
            )
        self.engine: str = engine
        # The lazy state exists before the cap check, which reads it through table_bytes().
        self._weights: np.ndarray | None = None
        self._dist: np.ndarray | None = None
        self._next: np.ndarray | None = None  # successor table: only from old saved files
        # The visibility graph as neighbour lists (offsets, neighbours) and the free cells'
        # grid coordinates: what the Floyd-Warshall engine recovers hops from.
        self._adjacency: tuple[np.ndarray, np.ndarray] | None = None
        self._coords: tuple[np.ndarray, np.ndarray] | None = None
        self._hops_by_row: OrderedDict[int, np.ndarray] = OrderedDict()
        self._table: VisibilityTable | None = None
        self._labels: np.ndarray | None = None  # component of every free index, lazily
        # The last K-goal search of the visibility engine: (target, goal rows, parents,
        # distances): a path or distance asked right after a dispatch needs no second search.
        self._last_goals: tuple[int, frozenset[int], np.ndarray, np.ndarray] | None = None
        self._by_target: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._check_cap(self.table_bytes(), "an estimated")
        # Cell index -> row of the compact free-cell tables (-1 on obstacles).
        self._compact: np.ndarray = np.full(field.n_cells, -1, dtype=np.int64)
        self._compact[field.free_cells] = np.arange(field.n_free)
        self._compact.setflags(write=False)

    def __repr__(self) -> str:
        state = "ready" if self.is_prepared else "lazy"
        return f"Oracle({self.field!r}, engine={self.engine!r}, {state})"

    def _check_cap(self, needed: int, kind: str) -> None:
        """``ValueError`` if the tables need more than ``min(max_table_bytes, the memory the
        machine has available)`` (:mod:`uav_dispatch.world.memory`)."""
        available = memory.available_bytes()
        over_cap = needed > self.max_table_bytes
        total = needed + self.working_bytes()
        if not over_cap and (available is None or total <= AVAILABLE_SHARE * available):
            return
        field = self.field
        what = (
            "visibility runs (O(n_free) per grid row)"
            if self.engine == "visibility_search"
            else "n_free x n_free table"
        )
        head = (
            f"field {field.height}x{field.width} has {field.n_free} free cells: the "
            f"{self.engine} engine's {what} needs {kind} {needed / 1024**2:,.1f} MiB"
        )
        if over_cap:
            raise ValueError(
                f"{head}, above max_table_bytes={self.max_table_bytes / 1024**2:,.1f} MiB "
                "(use a smaller field, another engine or raise the cap)"
            )
        raise MemoryLimitError(
            f"{head}; with the cell index and a full per-target cache "
            f"{format_bytes(total)}, more than {AVAILABLE_SHARE:.0%} of the "
            f"{format_bytes(available or 0)} this machine has available (use a smaller field "
            "or another engine)"
        )

    def working_bytes(self) -> int:
        """Bytes the oracle holds beside its tables at most: the cell -> row index and, for the
        single-target engines, ``cache_size`` cached results (distances and parents, 16 bytes
        per free cell each). Counted with :meth:`table_bytes` against the machine's memory."""
        per_target = 16 * self.field.n_free if self.engine != "floyd_warshall" else 0
        return 8 * self.field.n_cells + self.cache_size * per_target

    def table_bytes(self) -> int:
        """Bytes of the engine's tables: distances and neighbour lists, the weight matrix, or
        the visibility runs.

        For ``"floyd_warshall"`` before preparation the neighbour lists are counted at their
        bound, one index per pair (the successor table's size); afterwards the figure is exact.

        For ``"visibility_search"`` before preparation this is an estimate: the O(n) indexing
        plus ``height + width`` runs of ``RUN_BYTES`` per free cell (city maps need fewer,
        sparse random fields up to a few times more). Preparation counts the runs exactly and
        checks that figure against the cap again before it allocates them; afterwards this
        is the exact size.
        """
        m = self.field.n_free
        if self.engine == "visibility_search":
            if self._table is not None:
                return self._table.nbytes
            height, width = self.field.shape
            return _index_bytes(self.field) + RUN_BYTES * m * (height + width)
        if self.engine == "floyd_warshall" and self._dist is not None:
            extra = self._next if self._next is not None else self._adjacency
            assert extra is not None  # set together with the distances
            parts = (self._dist, extra) if isinstance(extra, np.ndarray) else (self._dist, *extra)
            return sum(int(a.nbytes) for a in parts)
        per_entry = self.dtype.itemsize
        if self.engine == "floyd_warshall":
            per_entry += successor_dtype(m).itemsize
        return m * m * per_entry

    # ------------------------------------------------------------------ preparation
    @property
    def is_prepared(self) -> bool:
        """Whether the engine's tables (all pairs, weight matrix or runs) exist already."""
        if self.engine == "visibility_search":
            return self._table is not None
        table = self._dist if self.engine == "floyd_warshall" else self._weights
        return table is not None

    def prepare(self) -> Oracle:
        """Compute the engine's tables now instead of on the first query; returns ``self``."""
        if self.engine == "floyd_warshall":
            self._all_pairs()
        elif self.engine == "dijkstra":
            self._weight_matrix()
        else:
            self._visibility_table()
        return self

    def _visibility_table(self) -> VisibilityTable:
        if self._table is None:
            grid = self.field.obstacles
            free = self.field.free_cells
            counts = count_runs(grid, free)
            self._check_cap(_index_bytes(self.field) + RUN_BYTES * int(counts.sum()), "exactly")
            offsets, runs = build_runs(grid, free, counts)
            table = VisibilityTable(grid, offsets, runs)
            labels = self.field.components[free]
            count = N_LANDMARKS if free.size >= LANDMARKS_MIN_FREE else 0
            table.landmarks = choose_landmarks(table, count, labels)
            self._table = table
        return self._table

    def _weight_matrix(self) -> np.ndarray:
        if self._weights is None:
            self._weights = free_visibility_graph(self.field, dtype=self.dtype)
        return self._weights

    def _all_pairs(self) -> np.ndarray:
        if self._dist is None:
            # The compact free-cell matrix is valid by construction: run the kernel in place
            # on it (no second m x m copy; at 100x100 that is 400 MB saved). Above
            # SUCCESSOR_TABLE_MAX_FREE its edges are read off first and the kernel runs
            # without successors: hops are then recovered from the distances.
            dist = free_visibility_graph(self.field, dtype=self.dtype)
            keep = self.successors
            if keep is None:
                keep = dist.shape[0] <= SUCCESSOR_TABLE_MAX_FREE
            # The graph is undirected: the symmetric kernel does about half the work, and
            # its table is exactly symmetric, so row t is also "distances to t".
            if keep:
                self._next = initial_successors(dist)
                floyd_warshall_inplace(dist, self._next, symmetric=True)
            else:
                self._adjacency = neighbour_lists(dist)
                floyd_warshall_inplace(dist, symmetric=True)
            self._dist = dist
            self._dist.setflags(write=False)
        return self._dist

    def _free_coords(self) -> tuple[np.ndarray, np.ndarray]:
        if self._coords is None:
            rows, cols = np.divmod(
                np.asarray(self.field.free_cells, dtype=np.int64), self.field.width
            )
            self._coords = (np.ascontiguousarray(rows), np.ascontiguousarray(cols))
        return self._coords

    def _adjacency_lists(self) -> tuple[np.ndarray, np.ndarray]:
        """The neighbour lists (set with the distances, or read from a version-2 file)."""
        self._all_pairs()
        assert self._adjacency is not None, "no successor table and no neighbour lists"
        return self._adjacency

    def _fw_hops(self, row: int) -> np.ndarray:
        """Floyd-Warshall engine: compact next hops toward compact ``row``, LRU-cached."""
        dist = self._all_pairs()  # first: it decides whether a successor table exists
        if self._next is not None:
            return np.asarray(self._next[:, row], dtype=np.int64)
        hit = self._hops_by_row.get(row)
        if hit is not None:
            self._hops_by_row.move_to_end(row)
            return hit
        offsets, nbrs = self._adjacency_lists()
        rows, cols = self._free_coords()
        hops = hops_toward(offsets, nbrs, rows, cols, dist[row], row, self.tie_rtol)
        hops.setflags(write=False)
        self._hops_by_row[row] = hops
        if len(self._hops_by_row) > self.cache_size:
            self._hops_by_row.popitem(last=False)
        return hops

    def _fw_path(self, a: int, b: int) -> list[int] | None:
        """Floyd-Warshall engine: the compact path from ``a`` to ``b``, the walk of
        :meth:`_fw_hops` (the successor table's walk where there is one)."""
        dist = self._all_pairs()  # first: it decides whether a successor table exists
        if self._next is not None:
            nxt = self._next
            return _walk(lambda u: int(nxt[u, b]), a, b, nxt.shape[0])
        cached = self._hops_by_row.get(b)
        if cached is not None:
            hops = cached
            return _walk(lambda u: int(hops[u]), a, b, hops.shape[0])
        offsets, nbrs = self._adjacency_lists()
        rows, cols = self._free_coords()
        path = walk_toward(offsets, nbrs, rows, cols, dist[b], a, b, self.tie_rtol)
        if path is not None:
            # Each hop is checked against the table; the whole length is checked too, so a
            # path never disagrees with distance() beyond the dispatch tie tolerance.
            free = self.field.free_cells
            length = self.field.path_length(free[np.asarray(path, dtype=np.int64)])
            expected = float(dist[b, a])
            if abs(length - expected) > self.tie_rtol * expected:
                raise RuntimeError(
                    f"recovered path {a} -> {b} has length {length}, the table says "
                    f"{expected}; this is a bug"
                )
        return path

    def _to_target(self, target: int) -> tuple[np.ndarray, np.ndarray]:
        """Single-target engines: compact distances to ``target`` and next hops, LRU-cached."""
        hit = self._by_target.get(target)
        if hit is not None:
            self._by_target.move_to_end(target)
            return hit
        row = int(self._compact[target])
        if self.engine == "dijkstra":
            result = dense_dijkstra(self._weight_matrix(), row)
        else:
            dist, parent, _ = search(self._visibility_table(), row)
            result = (dist, parent)
        for array in result:
            array.setflags(write=False)
        self._by_target[target] = result
        if len(self._by_target) > self.cache_size:
            self._by_target.popitem(last=False)
        return result

    def _goal_search(self, rows: np.ndarray, target: int) -> np.ndarray:
        """Visibility engine: exact float64 distances from compact ``rows`` to ``target``.

        Rows in another component are ``inf`` without searching; the others are the goals of
        one A* from the target. Its parents are kept for :meth:`path` on the same target.
        """
        if self._labels is None:
            self._labels = np.ascontiguousarray(self.field.components[self.field.free_cells])
        labels = self._labels
        root = int(self._compact[target])
        reachable = labels[rows] == labels[root]
        out = np.full(rows.shape[0], np.inf)
        if reachable.any():
            goals = rows[reachable]
            dist, parent, _ = search(self._visibility_table(), root, goals)
            out[reachable] = dist[goals]
            self._last_goals = (target, frozenset(int(g) for g in goals), parent, dist)
        return out

    # ------------------------------------------------------------------ save / load
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the prepared state (preparing it first) to an ``.npz`` file, atomically.

        The file holds the engine's tables, the field's grid, a hash of the grid and
        :data:`SAVE_FORMAT_VERSION`; it is written to a temporary file in the same folder and
        moved into place with ``os.replace``, so a reader never sees half a file.
        """
        target = os.fspath(path)
        self.prepare()
        arrays = {name: np.ascontiguousarray(a) for name, a in self._state_arrays().items()}
        meta = {
            "format_version": np.int64(SAVE_FORMAT_VERSION),
            "engine": np.str_(self.engine),
            "dtype": np.str_(self.dtype.name),
            "field_hash": np.str_(field_hash(self.field)),
            "state_hash": np.str_(_arrays_hash(arrays)),
            "obstacles": np.asarray(self.field.obstacles),
            "name": np.str_(self.field.name),
        }
        folder = os.path.dirname(os.path.abspath(target))
        fd, tmp = tempfile.mkstemp(prefix=".oracle-", suffix=".npz.tmp", dir=folder)
        try:
            with os.fdopen(fd, "wb") as handle:
                # Explicit, so that no table key can be taken for the keyword; nothing saved
                # is an object array, and load() refuses pickles anyway.
                np.savez(handle, allow_pickle=False, **meta, **arrays)
            os.replace(tmp, target)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        field: Field | None = None,
        cache_size: int = 1024,
        max_table_bytes: int = DEFAULT_MAX_TABLE_BYTES,
    ) -> Oracle:
        """Read an oracle written by :meth:`save`; no preparation work is redone.

        Args:
            path: The ``.npz`` file.
            field: When given, the file must belong to this field (same grid).
            cache_size: As for :class:`Oracle`.
            max_table_bytes: As for :class:`Oracle`.

        Raises:
            ValueError: The file is not an oracle file, is corrupt, has another format
                version, or belongs to another field.
        """
        _check_max_table_bytes(max_table_bytes)
        name = os.fspath(path)
        try:
            with np.load(name, allow_pickle=False) as data:
                content = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
            raise ValueError(f"{name} is not a readable oracle file: {error}") from error
        version = content.get("format_version")
        if version is None or int(version) not in READABLE_FORMAT_VERSIONS:
            raise ValueError(
                f"{name} has oracle format version {version}, expected one of "
                f"{READABLE_FORMAT_VERSIONS}"
            )
        try:
            stored = Field(np.asarray(content["obstacles"], dtype=bool), str(content["name"]))
            engine, dtype = str(content["engine"]), str(content["dtype"])
            hashes = str(content["field_hash"]), str(content["state_hash"])
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{name} is a corrupt oracle file: {error}") from error
        if hashes[0] != field_hash(stored):
            raise ValueError(f"{name} is corrupt: its grid does not match its field hash")
        if field is not None and field_hash(field) != hashes[0]:
            raise ValueError(
                f"{name} belongs to another field (hash {hashes[0][:12]}), not to {field!r}"
            )
        layouts = _state_layouts(engine, int(version))
        arrays = {k: v for k, v in content.items() if any(k in keys for keys in layouts)}
        if not any(set(arrays) == set(keys) for keys in layouts):
            raise ValueError(f"{name} is corrupt: engine {engine!r} with arrays {sorted(arrays)}")
        if _arrays_hash(arrays) != hashes[1]:
            raise ValueError(f"{name} is corrupt: its tables do not match their hash")
        oracle = cls(
            field if field is not None else stored,
            engine=engine,
            dtype=dtype,
            cache_size=cache_size,
            max_table_bytes=max_table_bytes,
        )
        oracle._restore(arrays, name)
        return oracle

    def _state_arrays(self) -> dict[str, np.ndarray]:
        if self.engine == "floyd_warshall":
            dist = self._all_pairs()
            if self._next is not None:  # loaded from a file with a successor table
                return {"dist": dist, "next": self._next}
            offsets, nbrs = self._adjacency_lists()
            return {"dist": dist, "nbr_offsets": offsets, "nbrs": nbrs}
        if self.engine == "dijkstra":
            return {"weights": self._weight_matrix()}
        table = self._visibility_table()
        return {"offsets": table.offsets, "runs": table.runs, "landmarks": table.landmarks}

    def _restore(self, arrays: dict[str, np.ndarray], name: str) -> None:
        m = self.field.n_free
        if self.engine == "visibility_search":
            offsets, runs, marks = arrays["offsets"], arrays["runs"], arrays["landmarks"]
            ok = offsets.shape == (m + 1,) and runs.ndim == 2 and runs.shape[1] == 3
            ok = ok and marks.ndim == 2 and marks.shape[0] == m and marks.dtype == np.float64
            if not ok or runs.dtype != np.int16 or int(offsets[-1]) != runs.shape[0]:
                raise ValueError(f"{name} is corrupt: visibility runs of the wrong shape")
            self._check_cap(_index_bytes(self.field) + runs.nbytes, "exactly")
            self._table = VisibilityTable(self.field.obstacles, offsets, runs, marks)
            return
        key = "dist" if self.engine == "floyd_warshall" else "weights"
        if arrays[key].shape != (m, m) or arrays[key].dtype != self.dtype:
            raise ValueError(f"{name} is corrupt: a table of the wrong shape or dtype")
        if self.engine == "floyd_warshall":
            if "next" in arrays:
                if arrays["next"].shape != (m, m):
                    raise ValueError(f"{name} is corrupt: successors of the wrong shape")
                self._next = arrays["next"]
            else:
                self._adjacency = _checked_adjacency(arrays, m, name)
            self._dist = arrays["dist"]
            self._dist.setflags(write=False)
        else:
            self._weights = arrays["weights"]

    # ------------------------------------------------------------------ queries
    def distance(self, source: int, target: int) -> float:
        """Length of a shortest obstacle-free path between two free cells (``inf`` if none)."""
        source = self.field.check_free(source, "source")
        target = self.field.check_free(target, "target")
        return float(self._compact_distances(np.array([source]), target)[0])

    def distances_from(self, cells: object, target: int) -> np.ndarray:
        """Exact distances from each of K free cells to ``target``: float64 ``(K,)``.

        Every engine answers it without a full single-target tree where it can: a gather of
        the all-pairs table, the cached per-target row, or one A* toward the K cells.
        ``inf`` marks cells that cannot reach the target.

        Raises:
            TypeError: Non-integer cells.
            ValueError: Empty or non-1-D ``cells``, a cell outside the grid or on an obstacle.
        """
        rows = _check_cells(self.field, cells, "cells")
        target = self.field.check_free(target, "target")
        return self._compact_distances(rows, target)

    @property
    def free_index(self) -> np.ndarray:
        """Cell index -> position in ``field.free_cells`` (read-only int64, ``-1`` on obstacles).

        With :meth:`free_distances_to`: ``row[oracle.free_index[cells]]``.
        """
        return self._compact

    def free_distances_to(self, target: int) -> np.ndarray:
        """Distance from every free cell (in ``field.free_cells`` order) to ``target``.

        A read-only view of the engine's table, no copy (Floyd-Warshall: one row of the
        symmetric all-pairs table; single-target engines: the cached result), so it is the
        fastest way to many distances to one target. Values have the table's dtype (float64
        for the single-target engines).
        """
        target = self.field.check_free(target, "target")
        if self.engine == "floyd_warshall":
            return self._all_pairs()[self._compact[target]]
        return self._to_target(target)[0]

    def next_hops(self, target: int) -> np.ndarray:
        """The next cell on a shortest path from every cell to ``target``.

        Following it from ``c`` reproduces :meth:`path` ``(c, target)``; a flight controller
        needs only this one array per target.

        Returns:
            int64 ``(n_cells,)``: the next cell, ``target`` at the target itself, ``-1`` on
            obstacles and on cells that cannot reach the target.
        """
        target = self.field.check_free(target, "target")
        row = int(self._compact[target])
        if self.engine == "floyd_warshall":
            hop = np.asarray(self._fw_hops(row), dtype=np.int64)
        else:
            hop = np.asarray(self._to_target(target)[1], dtype=np.int64)
        out = np.full(self.field.n_cells, -1, dtype=np.int64)
        free = self.field.free_cells
        reachable = hop >= 0
        out[free[reachable]] = free[hop[reachable]]
        return out

    def distances_to(self, target: int) -> np.ndarray:
        """Distance from every cell to ``target``: float64 ``(n_cells,)``, ``inf`` on obstacles
        and on cells that cannot reach it."""
        target = self.field.check_free(target, "target")
        out = np.full(self.field.n_cells, np.inf)
        if self.engine == "visibility_search":
            out[self.field.free_cells] = self._to_target(target)[0]
        else:
            out[self.field.free_cells] = self._compact_distances(self.field.free_cells, target)
        return out

    def path(self, source: int, target: int) -> list[int] | None:
        """A shortest path as a list of cell indices from ``source`` to ``target``.

        Consecutive cells see each other and the summed centre distances equal
        :meth:`distance`. ``None`` when the target cannot be reached.
        """
        source = self.field.check_free(source, "source")
        target = self.field.check_free(target, "target")
        return self._path(source, target)

    def _path(self, source: int, target: int) -> list[int] | None:
        a, b = int(self._compact[source]), int(self._compact[target])
        if self.engine == "floyd_warshall":
            hops = self._fw_path(a, b)
        elif self._walks_back(a, source, target):
            # The source's own tree: walk from the target to the source, then turn around.
            parent = self._to_target(source)[1]
            back = _walk(lambda u: int(parent[u]), b, a, parent.shape[0])
            hops = None if back is None else back[::-1]
        else:
            parent = self._parents_for(a, target)
            hops = _walk(lambda u: int(parent[u]), a, b, parent.shape[0])
        if hops is None:
            return None
        free = self.field.free_cells
        return [int(free[h]) for h in hops]

    def _walks_back(self, row: int, source: int, target: int) -> bool:
        """Whether the visibility engine's path from ``source`` is read off the cached tree of
        ``source`` (no tree of ``target`` and no search toward it that reached ``row``)."""
        return (
            self.engine == "visibility_search"
            and target not in self._by_target
            and source in self._by_target
            and self._last_search_parents(row, target) is None
        )

    def _parents_for(self, row: int, target: int) -> np.ndarray:
        """Single-target engines: a parent array whose walk from ``row`` is a shortest path.

        The cached tree when there is one (so :meth:`next_hops` and :meth:`path` agree), else
        the visibility engine's last K-goal search when ``row`` was one of its goals (the path
        of a dispatch), else one A* toward ``row`` alone.
        """
        if self.engine == "dijkstra" or target in self._by_target:
            return self._to_target(target)[1]
        parents = self._last_search_parents(row, target)
        if parents is None:
            self._goal_search(np.array([row]), target)
            parents = self._last_search_parents(row, target)
            if parents is None:  # another component: no search
                return np.full(self.field.n_free, -1, dtype=np.int32)
        return parents

    def _last_search_parents(self, row: int, target: int) -> np.ndarray | None:
        """The parents of the last K-goal search when it was toward ``target`` and reached
        ``row`` as a goal, else ``None``."""
        last = self._last_goals
        if last is None or last[0] != target or row not in last[1]:
            return None
        return last[2]

    def _compact_distances(self, sources: np.ndarray, target: int) -> np.ndarray:
        """float64 distances from validated source cells to a validated target cell."""
        rows = self._compact[sources]
        if self.engine == "floyd_warshall":
            dist = self._all_pairs()
            # A row, not a column: contiguous, and equal by symmetry.
            return dist[self._compact[target], rows].astype(np.float64)
        if self.engine == "visibility_search" and target not in self._by_target:
            return self._search_distances(rows, target)
        dist, _ = self._to_target(target)
        return dist[rows]

    def _search_distances(self, rows: np.ndarray, target: int) -> np.ndarray:
        """Visibility engine, no tree of ``target`` cached: the last K-goal search's distances
        when it covers ``rows``; else the cached trees of the sources themselves (the graph is
        undirected: ``d(s, t)`` is entry ``t`` of the tree of ``s``), and one A* for the rest."""
        last = self._last_goals
        if last is not None and last[0] == target and last[1].issuperset(rows.tolist()):
            return last[3][rows]
        free = self.field.free_cells
        root = int(self._compact[target])
        out = np.empty(rows.shape[0])
        searched = np.ones(rows.shape[0], dtype=bool)
        for i, row in enumerate(rows.tolist()):
            tree = self._by_target.get(int(free[row]))
            if tree is not None:
                out[i] = tree[0][root]
                searched[i] = False
        if searched.any():
            out[searched] = self._goal_search(rows[searched], target)
        return out

    def dispatch(
        self,
        uav_cells: object,
        target: int,
        speeds: object = None,
        ready_times: object = None,
    ) -> Dispatch:
        """The paper's rule: send the UAV that arrives at ``target`` soonest.

        UAV ``k`` arrives at ``ready_times[k] + distance(uav_cells[k], target) / speeds[k]``;
        ties (within :attr:`tie_rtol`) go to the lowest index.

        Args:
            uav_cells: Free cell of each of the K UAVs (where each becomes available).
            target: Free cell of the incident.
            speeds: Positive finite speed of each UAV in cells per unit time (default 1).
            ready_times: Finite time at which each UAV becomes available (default 0).

        Returns:
            A :class:`Dispatch`; ``uav`` is ``None`` when no UAV can reach the target.
        """
        cells, speed, ready = check_fleet(self.field, uav_cells, speeds, ready_times)
        target = self.field.check_free(target, "target")
        etas = ready + self._compact_distances(cells, target) / speed
        etas.setflags(write=False)
        chosen = soonest(etas, self.tie_rtol)
        if chosen is None:
            return Dispatch(uav=None, eta=float("inf"), path=None, etas=etas)
        return Dispatch(
            uav=chosen,
            eta=float(etas[chosen]),
            path=self._path(int(cells[chosen]), target),
            etas=etas,
        )


def check_fleet(
    field: Field, uav_cells: object, speeds: object = None, ready_times: object = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate UAV cells, speeds and ready times; return them as int64/float64 arrays.

    Raises:
        TypeError: Non-integer cells or non-numeric speeds / ready times.
        ValueError: Empty or non-1-D input, a cell outside the grid or on an obstacle,
            mismatched lengths, a non-positive or non-finite speed, a non-finite ready time.
    """
    cells = _check_cells(field, uav_cells, "uav_cells")
    speed = _per_uav(speeds, 1.0, cells.size, "speeds")
    if not (np.isfinite(speed).all() and (speed > 0).all()):
        k = int(np.flatnonzero(~(np.isfinite(speed) & (speed > 0)))[0])
        raise ValueError(f"speeds[{k}]={speed[k]} must be positive and finite")
    ready = _per_uav(ready_times, 0.0, cells.size, "ready_times")
    if not np.isfinite(ready).all():
        k = int(np.flatnonzero(~np.isfinite(ready))[0])
        raise ValueError(f"ready_times[{k}]={ready[k]} must be finite")
    return cells, speed, ready


def _check_cells(field: Field, values: object, name: str) -> np.ndarray:
    """Validated free cells as int64 (the errors name ``name`` and the offending entry)."""
    cells = np.asarray(values)
    if cells.ndim != 1 or cells.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {cells.shape}")
    if cells.dtype == np.bool_ or not np.issubdtype(cells.dtype, np.integer):
        raise TypeError(f"{name} must hold integer cell indices, got dtype {cells.dtype}")
    cells = cells.astype(np.int64, copy=False)
    outside = (cells < 0) | (cells >= field.n_cells)
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        field.check_in_grid(int(cells[k]), f"{name}[{k}]")
    blocked = field.obstacles.ravel()[cells]
    if blocked.any():
        k = int(np.flatnonzero(blocked)[0])
        field.check_free(int(cells[k]), f"{name}[{k}]")
    return cells


def field_hash(field: Field) -> str:
    """SHA-256 of a field's grid (shape and obstacle bytes): the key of saved oracle files."""
    digest = hashlib.sha256()
    digest.update(np.asarray(field.shape, dtype=np.int64).tobytes())
    digest.update(np.ascontiguousarray(field.obstacles, dtype=np.uint8).tobytes())
    return digest.hexdigest()


def _arrays_hash(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for key in sorted(arrays):
        array = np.ascontiguousarray(arrays[key])
        digest.update(f"{key}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.data)
    return digest.hexdigest()


def _index_bytes(field: Field) -> int:
    """The visibility engine's O(n) arrays: free-cell indexing, run offsets, landmark
    distances and one query's work arrays."""
    return 4 * field.n_cells + (8 + 8 + 8 * N_LANDMARKS + 40) * field.n_free


_STATE_KEYS: dict[str, tuple[str, ...]] = {
    "floyd_warshall": ("dist", "nbr_offsets", "nbrs"),
    "dijkstra": ("weights",),
    "visibility_search": ("offsets", "runs", "landmarks"),
}
#: The Floyd-Warshall engine's arrays in version-1 files (also accepted in version 2).
_FW_SUCCESSOR_KEYS = ("dist", "next")


def _state_layouts(engine: str, version: int) -> tuple[tuple[str, ...], ...]:
    """The array key sets an oracle file of ``version`` may hold for ``engine``."""
    if engine not in _STATE_KEYS:
        return ()
    if engine != "floyd_warshall":
        return (_STATE_KEYS[engine],)
    if version == 1:
        return (_FW_SUCCESSOR_KEYS,)
    return (_STATE_KEYS[engine], _FW_SUCCESSOR_KEYS)


def _checked_adjacency(
    arrays: dict[str, np.ndarray], m: int, name: str
) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour lists read from a file, checked so that the hop kernels stay in bounds."""
    offsets, nbrs = arrays["nbr_offsets"], arrays["nbrs"]
    ok = offsets.shape == (m + 1,) and offsets.dtype == np.int64 and nbrs.ndim == 1
    ok = ok and nbrs.dtype in (np.dtype(np.int16), np.dtype(np.int32))
    ok = ok and int(offsets[0]) == 0 and int(offsets[-1]) == nbrs.size
    ok = ok and bool((np.diff(offsets) >= 0).all())
    ok = ok and (nbrs.size == 0 or (int(nbrs.min()) >= 0 and int(nbrs.max()) < m))
    if not ok:
        raise ValueError(f"{name} is corrupt: neighbour lists of the wrong shape or range")
    return offsets, nbrs


def _per_uav(values: object, default: float, k: int, name: str) -> np.ndarray:
    if values is None:
        return np.full(k, default)
    array = np.asarray(values)
    if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.number):
        raise TypeError(f"{name} must be numeric, got dtype {array.dtype}")
    if array.shape != (k,):
        raise ValueError(f"{name} has shape {array.shape}, expected ({k},) like uav_cells")
    return array.astype(np.float64, copy=False)


def _walk(step: Callable[[int], int], a: int, b: int, n: int) -> list[int] | None:
    """Follow next-hop pointers from ``a`` to ``b``; ``None`` when ``b`` is unreachable."""
    path = [a]
    node = a
    for _ in range(n):
        if node == b:
            return path
        node = step(node)
        if node < 0:
            return None
        path.append(node)
    raise RuntimeError("next-hop table has a cycle; this is a bug in the planner")


def _check_max_table_bytes(value: object) -> None:
    """``TypeError`` unless ``value`` is an integer (not a bool), ``ValueError`` below 1."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(
            f"max_table_bytes must be an integer (bytes), got {type(value).__name__} {value!r}"
        )
    if value < 1:
        raise ValueError(f"max_table_bytes must be >= 1, got {value}")
