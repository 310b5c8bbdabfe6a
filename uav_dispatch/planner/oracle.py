"""The oracle: exact distances, shortest paths and the paper's dispatch rule for one field.

``Oracle(field)`` answers ``distance``, ``path`` and ``dispatch`` exactly under the cost model of
DESIGN section 1. It picks one of two engines and computes lazily, on the first query:

- ``"floyd_warshall"``: one all-pairs run over the free cells (the paper's planner, blocked
  and parallel); afterwards every query is a table look-up (a dispatch to 1,000 UAVs is a
  gather of 1,000 entries).
- ``"dijkstra"``: one dense Dijkstra per distinct target over the stored visibility graph,
  with an LRU cache of the per-target results; no all-pairs table.

``"auto"`` takes Floyd-Warshall while the all-pairs table is small (at most
:data:`AUTO_FLOYD_WARSHALL_MAX_FREE` free cells: 4,096 cells = 64 MB of float32) and the
single-target engine above that.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from numbers import Integral
from typing import Literal

import numpy as np

from uav_dispatch.planner.dijkstra import dense_dijkstra
from uav_dispatch.planner.floyd_warshall import floyd_warshall_inplace, initial_successors
from uav_dispatch.planner.symmetry import symmetrize_min
from uav_dispatch.planner.visibility import free_visibility_graph
from uav_dispatch.world import Field

Engine = Literal["auto", "floyd_warshall", "dijkstra"]
ENGINES: tuple[str, ...] = ("auto", "floyd_warshall", "dijkstra")

#: ``"auto"`` uses Floyd-Warshall up to this many free cells, the single-target engine above.
AUTO_FLOYD_WARSHALL_MAX_FREE = 4096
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
        engine: ``"auto"`` (default), ``"floyd_warshall"`` or ``"dijkstra"`` (see the module
            docstring).
        dtype: ``float32`` (default) or ``float64`` for the stored weights and distances.
        cache_size: Number of per-target results the single-target engine keeps.
        max_table_bytes: Refuse fields whose tables would exceed this many bytes (the
            all-pairs distances and successors, or the dense weight matrix): both engines
            store an ``n_free x n_free`` table, so a 256x256 city map (about 48,000 free
            cells) needs about 14 GB with Floyd-Warshall and 9 GB with the single-target
            engine.

    Raises:
        ValueError: A bad argument, or a field too large for ``max_table_bytes``.

    Example:
        >>> from uav_dispatch import Field, Oracle
        >>> field = Field.from_ascii('''
        ...     ....
        ...     .@@.
        ...     ....''')
        >>> oracle = Oracle(field)
        >>> round(oracle.distance(4, 7), 4)  # around the wall: up, across, down
        4.8284
        >>> d = oracle.dispatch([0, 11], target=7)
        >>> d.uav, round(d.eta, 4), d.path
        (1, 1.0, [11, 7])
    """

    def __init__(
        self,
        field: Field,
        engine: Engine = "auto",
        dtype: object = np.float32,
        cache_size: int = 1024,
        max_table_bytes: int = DEFAULT_MAX_TABLE_BYTES,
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
        self.field = field
        self.dtype = resolved
        self.tie_rtol = TIE_RTOL[resolved]
        self.cache_size = int(cache_size)
        if engine == "auto":
            small = field.n_free <= AUTO_FLOYD_WARSHALL_MAX_FREE
            engine = "floyd_warshall" if small else "dijkstra"
        self.engine: str = engine
        needed = self.table_bytes()
        if needed > max_table_bytes:
            raise ValueError(
                f"field {field.height}x{field.width} has {field.n_free} free cells: the "
                f"{engine} engine's tables need {needed / 1024**3:.1f} GiB, above "
                f"max_table_bytes={max_table_bytes / 1024**3:.1f} GiB (both exact engines "
                "store an n_free x n_free table; use a smaller field or raise the cap)"
            )
        # Cell index -> row of the compact free-cell tables (-1 on obstacles).
        self._compact = np.full(field.n_cells, -1, dtype=np.int64)
        self._compact[field.free_cells] = np.arange(field.n_free)
        self._compact.setflags(write=False)
        self._weights: np.ndarray | None = None
        self._dist: np.ndarray | None = None
        self._next: np.ndarray | None = None
        self._by_target: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    def __repr__(self) -> str:
        state = "ready" if self.is_prepared else "lazy"
        return f"Oracle({self.field!r}, engine={self.engine!r}, {state})"

    def table_bytes(self) -> int:
        """Bytes of the engine's tables: distances (+ successors) or the weight matrix."""
        m = self.field.n_free
        per_entry = self.dtype.itemsize
        if self.engine == "floyd_warshall":
            per_entry += 2 if m <= 32767 else 4
        return m * m * per_entry

    # ------------------------------------------------------------------ preparation
    @property
    def is_prepared(self) -> bool:
        """Whether the engine's tables (all pairs, or the weight matrix) exist already."""
        table = self._dist if self.engine == "floyd_warshall" else self._weights
        return table is not None

    def prepare(self) -> Oracle:
        """Compute the engine's tables now instead of on the first query; returns ``self``."""
        if self.engine == "floyd_warshall":
            self._all_pairs()
        else:
            self._weight_matrix()
        return self

    def _weight_matrix(self) -> np.ndarray:
        if self._weights is None:
            self._weights = free_visibility_graph(self.field, dtype=self.dtype)
        return self._weights

    def _all_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        if self._dist is None:
            # The compact free-cell matrix is valid by construction: run the kernel in place
            # on it (no second m x m copy; at 100x100 that is 400 MB saved).
            dist = free_visibility_graph(self.field, dtype=self.dtype)
            self._next = initial_successors(dist)
            floyd_warshall_inplace(dist, self._next)
            # Row t is then also "distances to t" (see planner/symmetry.py).
            self._dist = symmetrize_min(dist)
            self._dist.setflags(write=False)
        return self._dist, self._next  # type: ignore[return-value]

    def _to_target(self, target: int) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra engine: compact distances to ``target`` and next hops, LRU-cached."""
        hit = self._by_target.get(target)
        if hit is not None:
            self._by_target.move_to_end(target)
            return hit
        result = dense_dijkstra(self._weight_matrix(), int(self._compact[target]))
        for array in result:
            array.setflags(write=False)
        self._by_target[target] = result
        if len(self._by_target) > self.cache_size:
            self._by_target.popitem(last=False)
        return result

    # ------------------------------------------------------------------ queries
    def distance(self, source: int, target: int) -> float:
        """Length of a shortest obstacle-free path between two free cells (``inf`` if none)."""
        source = self.field.check_free(source, "source")
        target = self.field.check_free(target, "target")
        return float(self._compact_distances(np.array([source]), target)[0])

    @property
    def free_index(self) -> np.ndarray:
        """Cell index -> position in ``field.free_cells`` (read-only int64, ``-1`` on obstacles).

        With :meth:`free_distances_to`: ``row[oracle.free_index[cells]]``.
        """
        return self._compact

    def free_distances_to(self, target: int) -> np.ndarray:
        """Distance from every free cell (in ``field.free_cells`` order) to ``target``.

        A read-only view of the engine's table, no copy (Floyd-Warshall: one row of the
        symmetric all-pairs table; single-target engine: the cached result), so it is the
        fastest way to many distances to one target. Values have the table's dtype.
        """
        target = self.field.check_free(target, "target")
        if self.engine == "floyd_warshall":
            dist, _ = self._all_pairs()
            return dist[self._compact[target]]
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
            _, nxt = self._all_pairs()
            hop = np.asarray(nxt[:, row], dtype=np.int64)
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
            _, nxt = self._all_pairs()
            hops = _walk(lambda u: int(nxt[u, b]), a, b, nxt.shape[0])
        else:
            _, parent = self._to_target(target)
            hops = _walk(lambda u: int(parent[u]), a, b, parent.shape[0])
        if hops is None:
            return None
        free = self.field.free_cells
        return [int(free[h]) for h in hops]

    def _compact_distances(self, sources: np.ndarray, target: int) -> np.ndarray:
        """float64 distances from validated source cells to a validated target cell."""
        rows = self._compact[sources]
        if self.engine == "floyd_warshall":
            dist, _ = self._all_pairs()
            # A row, not a column: contiguous, and equal by symmetry.
            return dist[self._compact[target], rows].astype(np.float64)
        dist, _ = self._to_target(target)
        return dist[rows]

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
        best = int(np.argmin(etas))
        if not np.isfinite(etas[best]):
            return Dispatch(uav=None, eta=float("inf"), path=None, etas=etas)
        # First index within rounding of the minimum: the paper's lowest-index tie rule.
        limit = etas[best] + self.tie_rtol * max(1.0, abs(float(etas[best])))
        chosen = int(np.flatnonzero(etas <= limit)[0])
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
    cells = np.asarray(uav_cells)
    if cells.ndim != 1 or cells.size == 0:
        raise ValueError(f"uav_cells must be a non-empty 1-D sequence, got shape {cells.shape}")
    if cells.dtype == np.bool_ or not np.issubdtype(cells.dtype, np.integer):
        raise TypeError(f"uav_cells must hold integer cell indices, got dtype {cells.dtype}")
    cells = cells.astype(np.int64, copy=False)
    outside = (cells < 0) | (cells >= field.n_cells)
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        field.check_in_grid(int(cells[k]), f"uav_cells[{k}]")
    blocked = field.obstacles.ravel()[cells]
    if blocked.any():
        k = int(np.flatnonzero(blocked)[0])
        field.check_free(int(cells[k]), f"uav_cells[{k}]")
    speed = _per_uav(speeds, 1.0, cells.size, "speeds")
    if not (np.isfinite(speed).all() and (speed > 0).all()):
        k = int(np.flatnonzero(~(np.isfinite(speed) & (speed > 0)))[0])
        raise ValueError(f"speeds[{k}]={speed[k]} must be positive and finite")
    ready = _per_uav(ready_times, 0.0, cells.size, "ready_times")
    if not np.isfinite(ready).all():
        k = int(np.flatnonzero(~np.isfinite(ready))[0])
        raise ValueError(f"ready_times[{k}]={ready[k]} must be finite")
    return cells, speed, ready


def _per_uav(values: object, default: float, k: int, name: str) -> np.ndarray:
    if values is None:
        return np.full(k, default)
    array = np.asarray(values)
    if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.number):
        raise TypeError(f"{name} must be numeric, got dtype {array.dtype}")
    if array.shape != (k,):
        raise ValueError(f"{name} has shape {array.shape}, expected ({k},) like uav_cells")
    return array.astype(np.float64, copy=False)


def _walk(step: object, a: int, b: int, n: int) -> list[int] | None:
    """Follow next-hop pointers from ``a`` to ``b``; ``None`` when ``b`` is unreachable."""
    path = [a]
    node = a
    for _ in range(n):
        if node == b:
            return path
        node = step(node)  # type: ignore[operator]
        if node < 0:
            return None
        path.append(node)
    raise RuntimeError("next-hop table has a cycle; this is a bug in the planner")
