"""Routes: the oracle's distances and paths in the form the simulator consumes, cached per field.

:func:`routes_for` keeps one :class:`Routes` (and so one :class:`~uav_dispatch.planner.Oracle`)
per distinct field and engine in a small process-wide LRU cache: a fixed map computes its
all-pairs table once, however many resets and environment instances use it, and a pickled
environment re-attaches to the cached tables instead of carrying them.

Demand sites (``incidents.sites``): :meth:`Routes.use_sites` attaches one exact tree per site
(:class:`~uav_dispatch.planner.site_trees.SiteTrees`, loaded from or saved to the oracle's
cache folder). From then on every distance to a site is a look-up of its tree, whatever cell
the UAV starts from, and every path with a site at one end is a walk of that tree (turned
around for a path that starts at the site, such as the way home after a service). Other
queries still go to the oracle. The trees are per field, never per episode: a Routes holds no
episode state.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from pathlib import Path

import numpy as np

from uav_dispatch.planner import Oracle
from uav_dispatch.planner.oracle import Engine, field_hash
from uav_dispatch.planner.site_trees import SiteTrees, site_trees_for, sites_hash
from uav_dispatch.planner.visibility_search import VisibilityTable
from uav_dispatch.sim import checks, kernels
from uav_dispatch.sim.config import FieldConfig, UavConfig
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
        # Site trees attached by use_sites, and cell -> which of them holds its tree (-1).
        self.site_trees: list[SiteTrees] = []
        # The routes of scenarios with demand sites on this field (use_demand_sites).
        self._demand: dict[tuple[str, tuple[int, ...]], Routes] = {}
        self._tree_of = np.full(self.field.n_cells, -1, dtype=np.int64)
        width = self.field.width
        cells = np.arange(self.field.n_cells)
        self.centers = np.stack([cells % width + 0.5, cells // width + 0.5], axis=1)
        self.centers.setflags(write=False)

    def prepare(self) -> Routes:
        """Compute the oracle's tables now (part of the one-off distance work); returns self."""
        self.oracle.prepare()
        return self

    def use_sites(self, sites: np.ndarray, cache_dir: str | None = None) -> SiteTrees:
        """Attach the exact trees of ``sites`` (loaded from ``cache_dir`` when saved there,
        else computed, in parallel, and saved there); returns them.

        Idempotent per site set. Sites already covered by attached trees keep those.
        """
        for trees in self.site_trees:
            if trees.sites.size == np.asarray(sites).size and np.array_equal(trees.sites, sites):
                return trees
        oracle = self.oracle

        def table() -> VisibilityTable | None:
            # The oracle's run table (loaded or prepared) saves rebuilding it for the trees;
            # asked for only when the trees are not in the cache.
            if oracle.engine != "visibility_search":
                return None
            return oracle.prepare()._table

        trees = site_trees_for(self.field, sites, table, cache_dir)
        index = len(self.site_trees)
        self.site_trees.append(trees)
        fresh = trees.sites[self._tree_of[trees.sites] < 0]
        self._tree_of[fresh] = index
        return trees

    def tree(self, cell: int) -> SiteTrees | None:
        """The attached site trees that hold ``cell``'s tree, or ``None``."""
        index = int(self._tree_of[cell])
        return self.site_trees[index] if index >= 0 else None

    def distances(self, sources: np.ndarray, target: int) -> np.ndarray:
        """Float64 distances from free cells ``sources`` to free cell ``target`` (``inf``:
        unreachable): the values of :meth:`Oracle.distance`.

        To a demand site: a look-up in its tree (float32 values, within ``2**-24`` relative
        of the exact distance). With an all-pairs table this is a gather from one read-only
        row (no validation: the hot path); otherwise one K-goal query, which never builds a
        full single-target tree.
        """
        index = self._tree_of[target]
        if index >= 0:
            return self.site_trees[index].distances(sources, target)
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
        elif self._tree_of[target] >= 0 or self._tree_of[source] >= 0:
            result = self._tree_route(source, target)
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

    def _tree_route(self, source: int, target: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A path with a site at one end: the walk of the site's tree (from the other end,
        turned around when the site is the source), its length the tree's distance."""
        reverse = self._tree_of[target] < 0
        site, start = (source, target) if reverse else (target, source)
        trees = self.site_trees[int(self._tree_of[site])]
        cells = trees.path(start, site)
        if cells is None:
            return None
        if reverse:
            cells = np.ascontiguousarray(cells[::-1])
        total = float(trees.distances(np.array([start], dtype=np.int64), site)[0])
        return cells, kernels.path_lengths(cells, self.field.width, total)

    def _with_lengths(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # The end is pinned to the oracle's distance: flight times agree with the ETAs exactly.
        total = float(self.distances(cells[:1], int(cells[-1]))[0])
        return cells, kernels.path_lengths(cells, self.field.width, total)


def use_demand_sites(
    routes: Routes, sites: np.ndarray, uavs: UavConfig, cache_dir: str | None
) -> Routes:
    """The routes of a scenario with demand ``sites``: a :class:`Routes` over the same oracle
    with the trees of the sites and of the fixed bases attached (a way home is then the
    walk of its base's tree, as the batched simulators read it; with random bases it is a site
    tree's walk, turned around).

    One such Routes per field, site set and base set, kept by ``routes`` (the field's shared
    one, which itself stays without trees: a scenario without sites on the same field keeps
    the oracle's exact values).
    """
    homes: tuple[int, ...] = ()
    if isinstance(uavs.bases, tuple):
        shape = routes.field.shape
        cells = [checks.resolve_cell(b, shape, f"bases[{i}]") for i, b in enumerate(uavs.bases)]
        homes = tuple(sorted(set(cells)))
    key = (sites_hash(sites), homes)
    demand = routes._demand.get(key)
    if demand is None:
        demand = Routes(routes.oracle)
        # One tree set, the sites and the bases together (sorted): the batched kernels read
        # it as one table, with no copy.
        roots = np.union1d(np.asarray(sites, dtype=np.int64), np.array(homes, dtype=np.int64))
        demand.use_sites(roots, cache_dir)
        routes._demand[key] = demand
    return demand


def routes_for_config(config: FieldConfig, field: Field) -> Routes:
    """:func:`routes_for` with the engine and the oracle cache folder of a field config
    (``"default"`` resolved to the user cache folder)."""
    return routes_for(field, engine_for(config, field), config.cache_folder)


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
