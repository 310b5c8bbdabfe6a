"""Routes: the oracle's distances and paths in the form the simulator consumes, cached per field.

:func:`routes_for` keeps one :class:`Routes` (and so one :class:`~uav_dispatch.planner.Oracle`)
per distinct field and engine in a small process-wide LRU cache: a fixed map computes its
all-pairs table once, however many resets and environment instances use it, and a pickled
environment re-attaches to the cached tables instead of carrying them.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from pathlib import Path

import numpy as np

from uav_dispatch.planner import Oracle
from uav_dispatch.planner.oracle import Engine, field_hash
from uav_dispatch.sim import kernels
from uav_dispatch.sim.config import FieldConfig
from uav_dispatch.world import Field

#: How many fields keep their oracle alive (an all-pairs table at 60x60 is about 100 MB).
ORACLE_CACHE_SIZE = 4
#: A fixed field with at most this many free cells gets Floyd-Warshall under ``engine="auto"``
#: (64 MB of float32 distances): an episode stream asks for tens of thousands of dispatches
#: on one field, and a table look-up (microseconds) beats a search (milliseconds) long before
#: its preparation (seconds) is paid off. Fields drawn anew every episode, and larger ones,
#: get the oracle's own choice (the exact search above 1,024 free cells).
FIXED_FIELD_TABLE_MAX_FREE = 4096
#: Paths (with their cumulative lengths) kept per field.
PATH_CACHE_SIZE = 32768


class Routes:
    """Distances to targets and shortest paths with cumulative lengths, cached.

    The hot path needs K distances to one target per decision (:meth:`distances`): a gather
    from the all-pairs table, or the oracle's K-goal query, so the ETAs equal
    ``oracle.distance`` exactly.

    Args:
        oracle: The field's oracle.

    Attributes:
        field: The field.
        oracle: The oracle.
        centers: ``(n_cells, 2)`` cell centres ``(x, y)``.
    """

    def __init__(self, oracle: Oracle) -> None:
        self.oracle = oracle
        self.field = oracle.field
        self._paths: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray] | None] = (
            OrderedDict()
        )
        width = self.field.width
        cells = np.arange(self.field.n_cells)
        self.centers = np.stack([cells % width + 0.5, cells // width + 0.5], axis=1)
        self.centers.setflags(write=False)

    def prepare(self) -> Routes:
        """Compute the oracle's tables now (part of the one-off distance work); returns self."""
        self.oracle.prepare()
        return self

    def distances(self, sources: np.ndarray, target: int) -> np.ndarray:
        """Float64 distances from free cells ``sources`` to free cell ``target`` (``inf``:
        unreachable): the values of :meth:`Oracle.distance`.

        With an all-pairs table this is a gather from one read-only row (no validation: the
        hot path); otherwise one K-goal query, which never builds a full single-target tree.
        """
        if self.oracle.engine == "floyd_warshall":
            row, index = self.oracle.free_distances_to(target), self.oracle.free_index
            return kernels.gather_distances(row, index, sources)
        return self.oracle.distances_from(sources, target)

    def route(self, source: int, target: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A shortest path and its cumulative lengths, or ``None`` when unreachable.

        Returns:
            ``(cells, cumulative)``: int64 cell indices from ``source`` to ``target`` and the
            float64 path length up to each of them (``cumulative[0] == 0``, the last entry is
            the distance). Both read-only.
        """
        key = (source, target)
        if key in self._paths:
            return self._paths[key]
        result: tuple[np.ndarray, np.ndarray] | None
        if source == target:
            result = (np.array([source], dtype=np.int64), np.zeros(1))
        else:
            path = self.oracle.path(source, target)
            result = None if path is None else self._with_lengths(np.asarray(path, np.int64))
        if result is not None:
            for array in result:
                array.setflags(write=False)
        self._paths[key] = result
        if len(self._paths) > PATH_CACHE_SIZE:
            self._paths.popitem(last=False)
        return result

    def _with_lengths(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # The end is pinned to the oracle's distance: flight times agree with the ETAs exactly.
        total = float(self.distances(cells[:1], int(cells[-1]))[0])
        return cells, kernels.path_lengths(cells, self.field.width, total)


def routes_for_config(config: FieldConfig, field: Field) -> Routes:
    """:func:`routes_for` with the engine and the oracle cache folder of a field config."""
    return routes_for(field, engine_for(config, field), config.oracle_cache)


def engine_for(config: FieldConfig, field: Field) -> Engine:
    """The oracle engine a simulation of ``field`` uses: ``config.engine``, where ``"auto"``
    picks Floyd-Warshall for fixed fields of up to :data:`FIXED_FIELD_TABLE_MAX_FREE` free
    cells and leaves the choice to :class:`~uav_dispatch.planner.Oracle` otherwise."""
    if config.engine != "auto":
        return config.engine
    if not config.regenerate and field.n_free <= FIXED_FIELD_TABLE_MAX_FREE:
        return "floyd_warshall"
    return "auto"


@functools.lru_cache(maxsize=ORACLE_CACHE_SIZE)
def routes_for(field: Field, engine: Engine = "auto", cache_dir: str | None = None) -> Routes:
    """The shared :class:`Routes` of a field (fields compare and hash by their grid).

    With ``cache_dir`` the prepared oracle is loaded from that folder when a worker or an
    earlier run saved it there, and prepared and saved otherwise (one file per field and
    engine, named by a hash of the grid, written atomically): parallel env workers and
    repeated runs prepare each field once.
    """
    oracle = Oracle(field, engine=engine)
    if cache_dir is None:
        return Routes(oracle)
    folder = Path(cache_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{field_hash(field)[:20]}-{oracle.engine}.npz"
    if path.is_file():
        return Routes(Oracle.load(path, field=field))
    oracle.prepare().save(path)
    return Routes(oracle)
