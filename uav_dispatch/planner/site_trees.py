"""Exact single-target trees of a fixed set of demand sites: every ETA and next hop a look-up.

With incidents at a finite set of S demand sites (calls geocoded to demand points, the usual
model of emergency-response planning), one exact tree per site answers every question a
dispatch or a flight asks about an incident at that site: ``d(cell, site)`` for any cell a UAV
becomes free at is one entry, and the shortest path from any cell is a walk of the tree's
successors. :class:`SiteTrees` holds them as two ``S x n_free`` arrays:

- ``dist``: float32 distances (``inf``: another component), rounded once from the float64
  Dijkstra tree of :func:`uav_dispatch.planner.visibility_search.search` (relative error at
  most ``2**-24``, about 6e-8: the same precision as the Floyd-Warshall engine's float32
  table, which the simulator's ETAs on small fields already come from);
- ``next``: the successor toward the site as a free index (uint16 below 65,535 free cells,
  int32 above; the site itself at the site, :attr:`SiteTrees.unreached` where unreachable).

The trees are computed in parallel over the sites (numba ``prange``, one Dijkstra per task,
a serial compile for few sites), saved as one ``.npz`` keyed by the grid's hash and the
site set (:func:`site_trees_for`), and checked against both hashes when read back.

Memory: ``S * n_free * (4 + 2)`` bytes on the city maps (2,000 sites on Berlin_1_256: 570 MB);
:func:`check_tree_memory` refuses a site set before anything is allocated.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from collections.abc import Callable
from pathlib import Path

import numba as nb
import numpy as np

from uav_dispatch.planner.oracle import DEFAULT_MAX_TABLE_BYTES, field_hash
from uav_dispatch.planner.threads import parallel_and_serial, run_serially
from uav_dispatch.planner.visibility_search import VisibilityTable, _search, search
from uav_dispatch.world import Field
from uav_dispatch.world.atomic import atomic_savez
from uav_dispatch.world.memory import check_memory

__all__ = [
    "SITE_FORMAT_VERSION",
    "SiteTrees",
    "check_tree_memory",
    "site_successor_dtype",
    "site_trees_for",
    "site_trees_path",
    "sites_hash",
    "tree_bytes",
]

#: Version of the saved site-tree files.
SITE_FORMAT_VERSION = 1
#: Below this many sites the trees are computed by the serial compile (no thread start-up).
PARALLEL_MIN_SITES = 4
#: Below this much work (sites x free cells) too: small fields' trees take microseconds each,
#: less than a parallel region costs on a busy 2-core machine (and the parallel compile is
#: then never needed).
PARALLEL_MIN_WORK = 100_000


def site_successor_dtype(n_free: int) -> np.dtype:
    """uint16 while every free index and the "unreached" mark fit (``n_free < 65,535``),
    else int32."""
    return np.dtype(np.uint16) if n_free < np.iinfo(np.uint16).max else np.dtype(np.int32)


def tree_bytes(n_sites: int, n_free: int) -> int:
    """Bytes of ``n_sites`` trees over ``n_free`` free cells (float32 distances, successors)."""
    return int(n_sites) * int(n_free) * (4 + site_successor_dtype(n_free).itemsize)


def check_tree_memory(n_sites: int, field: Field, what: str = "incidents.sites") -> None:
    """:class:`~uav_dispatch.world.memory.MemoryLimitError` (a ``ValueError``) naming the
    estimate when ``n_sites`` trees on ``field`` would not fit the machine's memory; called
    before any tree is allocated."""
    # Building needs one float64 tree and its parents per thread beside the tables: small.
    needed = tree_bytes(n_sites, field.n_free)
    check_memory(
        needed,
        f"{what}: {n_sites} site trees over the {field.n_free} free cells of {field!r} "
        f"(float32 distances and {site_successor_dtype(field.n_free).name} successors, "
        f"{4 + site_successor_dtype(field.n_free).itemsize} bytes per site and free cell)",
        cap=DEFAULT_MAX_TABLE_BYTES,
        hint="use fewer sites",
    )


def sites_hash(sites: np.ndarray) -> str:
    """SHA-256 of a site set (the int64 cells in their order): with the grid's hash, the key
    of a saved tree file."""
    return hashlib.sha256(np.ascontiguousarray(sites, dtype=np.int64).tobytes()).hexdigest()


def _trees_impl(
    width, compact, rows, cols, offsets, runs, roots, unreached, dist_out, next_out
):  # pragma: no cover - compiled
    """Row ``k`` of ``dist_out`` / ``next_out``: the exact tree of free index ``roots[k]``.

    One full Dijkstra per task (:func:`~uav_dispatch.planner.visibility_search._search`
    without goals, pruning exact), rounded to float32; cells it never settles get ``inf``
    and ``unreached``. Explicit loops only (a slice assignment in a parallel region was once
    fused wrongly; see the performance notes).
    """
    m = rows.shape[0]
    no_goals = np.empty(0, dtype=np.int64)
    no_marks = np.empty((m, 0))
    for k in nb.prange(roots.shape[0]):
        parent = np.full(m, -1, dtype=np.int32)
        dist = np.full(m, np.inf)
        _search(
            width, compact, rows, cols, offsets, runs, roots[k], no_goals, True, no_marks,
            dist, parent,
        )  # fmt: skip
        for i in range(m):
            d = dist[i]
            if d < np.inf:
                dist_out[k, i] = d
                next_out[k, i] = parent[i]
            else:
                dist_out[k, i] = np.inf
                next_out[k, i] = unreached


_trees_parallel, _trees_serial = parallel_and_serial(_trees_impl)


@nb.njit(cache=True)
def _walk(next_row: np.ndarray, start: int, root: int, unreached: int) -> np.ndarray:
    """Free indices from ``start`` to ``root`` along one tree's successors (empty when
    ``start`` cannot reach it)."""  # pragma: no cover - compiled
    m = next_row.shape[0]
    out = np.empty(m, dtype=np.int64)
    if next_row[start] == unreached:
        return out[:0]
    n, u = 0, start
    while True:
        out[n] = u
        n += 1
        if u == root or n >= m:
            break
        u = int(next_row[u])
    return out[:n]


@nb.njit(cache=True)
def gather_site_distances(
    dist: np.ndarray, compact: np.ndarray, row: int, cells: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """float64 ``dist[row, compact[cells]]``: the ETAs' distances of one decision."""
    out = np.empty(cells.shape[0], dtype=np.float64)
    for i in range(cells.shape[0]):
        out[i] = dist[row, compact[cells[i]]]
    return out


class SiteTrees:
    """One exact single-target tree per demand site of one field.

    Args:
        field: The field.
        sites: The site cells (distinct free cells), int64 ``(S,)``.
        dist: float32 ``(S, n_free)`` distances to each site (``inf``: unreachable).
        next: ``(S, n_free)`` successors toward each site (free indices, see the module doc).

    Attributes:
        row_of: Cell index -> row of its site (int64 ``(n_cells,)``, ``-1`` for other cells).
        compact: Cell index -> free index (int64, ``-1`` on obstacles).
        unreached: The successor value of a cell that cannot reach the site.
    """

    def __init__(self, field: Field, sites: np.ndarray, dist: np.ndarray, next: np.ndarray):
        self.field = field
        self.sites = np.asarray(sites, dtype=np.int64)
        m = field.n_free
        s = self.sites.size
        dtype = site_successor_dtype(m)
        if dist.shape != (s, m) or dist.dtype != np.float32:
            raise ValueError(f"site tree distances must be float32 ({s}, {m}), got {dist.shape}")
        if next.shape != (s, m) or next.dtype != dtype:
            raise ValueError(f"site tree successors must be {dtype} ({s}, {m}), got {next.shape}")
        self.dist = dist
        self.next = next
        self.unreached = int(np.iinfo(dtype).max)
        self.compact = np.full(field.n_cells, -1, dtype=np.int64)
        self.compact[field.free_cells] = np.arange(m)
        self.row_of = np.full(field.n_cells, -1, dtype=np.int64)
        self.row_of[self.sites] = np.arange(s)
        for array in (self.sites, self.dist, self.next, self.compact, self.row_of):
            array.setflags(write=False)

    def __repr__(self) -> str:
        return f"SiteTrees({self.field!r}, {self.sites.size} sites, {self.nbytes / 1e6:.1f} MB)"

    @property
    def nbytes(self) -> int:
        """Bytes of the two tables."""
        return int(self.dist.nbytes + self.next.nbytes)

    def __contains__(self, cell: object) -> bool:
        if not isinstance(cell, (int, np.integer)) or not 0 <= cell < self.row_of.size:
            return False
        return bool(self.row_of[cell] >= 0)

    # ------------------------------------------------------------------ build
    @classmethod
    def build(
        cls, field: Field, sites: np.ndarray, table: VisibilityTable | None = None
    ) -> SiteTrees:
        """Compute the trees of ``sites`` (in parallel above a few sites).

        Args:
            field: The field.
            sites: Distinct free cells.
            table: The field's visibility run table (the oracle's, when it has one); built
                here otherwise.

        Raises:
            ValueError: A site outside the grid, on an obstacle, repeated; trees that would
                not fit in memory (before anything is allocated).
        """
        sites = check_sites(field, sites)
        check_tree_memory(sites.size, field)
        if table is None:
            table = VisibilityTable(field.obstacles)
        m = field.n_free
        dtype = site_successor_dtype(m)
        dist = np.empty((sites.size, m), dtype=np.float32)
        nxt = np.empty((sites.size, m), dtype=dtype)
        roots = table.compact[sites].astype(np.int64)
        serial = sites.size * m < PARALLEL_MIN_WORK or run_serially(sites.size, PARALLEL_MIN_SITES)
        kernel = _trees_serial if serial else _trees_parallel
        unreached = int(np.iinfo(dtype).max)
        kernel(
            table.width, table.compact, table.rows, table.cols, table.offsets, table.runs,
            roots, unreached, dist, nxt,
        )  # fmt: skip
        return cls(field, sites, dist, nxt)

    @classmethod
    def build_reference(cls, field: Field, sites: np.ndarray) -> SiteTrees:
        """Twin of :meth:`build`: one :func:`search` per site from Python, rounded the same
        way (the tests compare the compiled trees with it)."""
        sites = check_sites(field, sites)
        table = VisibilityTable(field.obstacles)
        m = field.n_free
        dtype = site_successor_dtype(m)
        unreached = int(np.iinfo(dtype).max)
        dist = np.full((sites.size, m), np.inf, dtype=np.float32)
        nxt = np.full((sites.size, m), unreached, dtype=dtype)
        for k, cell in enumerate(sites.tolist()):
            d, parent, _ = search(table, int(table.compact[cell]), landmarks=False)
            ok = np.isfinite(d)
            dist[k, ok] = d[ok].astype(np.float32)
            nxt[k, ok] = parent[ok].astype(dtype)
        return cls(field, sites, dist, nxt)

    # ------------------------------------------------------------------ queries
    def distances(self, cells: np.ndarray, site: int) -> np.ndarray:
        """float64 distances from free ``cells`` (int64) to the site at cell ``site``
        (a look-up per cell; no validation: the hot path)."""
        return gather_site_distances(self.dist, self.compact, int(self.row_of[site]), cells)

    def free_distances(self, site: int) -> np.ndarray:
        """The float32 row of the site's tree (free-cell order), read-only."""
        return self.dist[self.row_of[site]]

    def distances_to(self, site: int) -> np.ndarray:
        """float64 ``(n_cells,)`` distances to the site, ``inf`` on obstacles and unreachable
        cells (the layout of :meth:`Oracle.distances_to`)."""
        out = np.full(self.field.n_cells, np.inf)
        out[self.field.free_cells] = self.free_distances(site)
        return out

    def next_hops(self, site: int) -> np.ndarray:
        """int64 ``(n_cells,)`` next cell toward the site (the site at itself, ``-1`` on
        obstacles and unreachable cells): the layout of :meth:`Oracle.next_hops`."""
        row = self.next[self.row_of[site]].astype(np.int64)
        out = np.full(self.field.n_cells, -1, dtype=np.int64)
        free = self.field.free_cells
        ok = row != self.unreached
        out[free[ok]] = free[row[ok]]
        return out

    def path(self, source: int, site: int) -> np.ndarray | None:
        """The tree's shortest path from free cell ``source`` to the site (int64 cells), or
        ``None`` when unreachable."""
        row = int(self.row_of[site])
        steps = _walk(self.next[row], int(self.compact[source]), int(self.compact[site]),
                      self.unreached)  # fmt: skip
        if steps.size == 0:
            return None
        return self.field.free_cells[steps]

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the trees, the grid hash and the site set's hash, atomically."""
        return atomic_savez(
            path,
            {
                "format_version": np.int64(SITE_FORMAT_VERSION),
                "field_hash": np.str_(field_hash(self.field)),
                "sites_hash": np.str_(sites_hash(self.sites)),
                "sites": self.sites,
                "dist": self.dist,
                "next": self.next,
            },
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str], field: Field, sites: np.ndarray) -> SiteTrees:
        """Read trees written by :meth:`save`, for ``field`` and exactly ``sites``.

        Raises:
            ValueError: Not a readable file, another version, another field or site set, or
                arrays of the wrong shape.
        """
        name = os.fspath(path)
        sites = np.asarray(sites, dtype=np.int64)
        check_tree_memory(sites.size, field)
        try:
            with np.load(name, allow_pickle=False) as data:
                content = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{name} is not a readable site-tree file: {error}") from error
        version = content.get("format_version")
        if version is None or int(version) != SITE_FORMAT_VERSION:
            raise ValueError(
                f"{name} has site-tree format version {version}, expected {SITE_FORMAT_VERSION}"
            )
        try:
            stored_field, stored_sites = str(content["field_hash"]), str(content["sites_hash"])
            saved = content["sites"]
            dist, nxt = content["dist"], content["next"]
        except KeyError as error:
            raise ValueError(f"{name} is a corrupt site-tree file: no {error}") from None
        if stored_field != field_hash(field):
            raise ValueError(f"{name} belongs to another field, not to {field!r}")
        if stored_sites != sites_hash(sites) or not np.array_equal(saved, sites):
            raise ValueError(f"{name} holds the trees of another site set")
        try:
            return cls(field, sites, dist, nxt)
        except ValueError as error:
            raise ValueError(f"{name} is corrupt: {error}") from None


def check_sites(field: Field, sites: object, name: str = "incidents.sites") -> np.ndarray:
    """The site cells as int64, checked: a 1-D non-empty integer array of distinct free cells
    of ``field`` (the error names the first bad site)."""
    array = np.asarray(sites)
    if array.ndim != 1 or array.size == 0 or not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"{name} must be a non-empty 1-D list of cell indices")
    array = array.astype(np.int64)
    for i, cell in enumerate(array.tolist()):
        if not 0 <= cell < field.n_cells:
            raise ValueError(
                f"{name}[{i}] = cell {cell} is outside the {field.height}x{field.width} grid"
            )
        if field.obstacles.flat[cell]:
            row, col = divmod(cell, field.width)
            raise ValueError(f"{name}[{i}] = cell {cell} (row {row}, col {col}) is an obstacle")
    if np.unique(array).size != array.size:
        raise ValueError(f"{name} lists a cell twice")
    return array


def site_trees_path(cache_dir: str | os.PathLike[str], field: Field, sites: np.ndarray) -> Path:
    """The cache file of the trees of ``sites`` on ``field``:
    ``<cache_dir>/<grid hash>-sites-<site set hash>.npz`` (prefixes of the two hashes)."""
    return Path(cache_dir) / f"{field_hash(field)[:20]}-sites-{sites_hash(sites)[:16]}.npz"


def site_trees_for(
    field: Field,
    sites: np.ndarray,
    table: VisibilityTable | Callable[[], VisibilityTable | None] | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
) -> SiteTrees:
    """The trees of ``sites``, loaded from ``cache_dir`` when saved there, else built (and
    saved there, atomically, when ``cache_dir`` is given).

    ``table`` is the field's run table, or a function that gives it (called only when the
    trees must be built: a loaded file needs no table, so no oracle preparation either).

    The file is ``<grid hash>-sites-<site set hash>.npz``: any change of the grid or of the
    sites (their cells or order) gives another file. A file that cannot be read back is
    rebuilt and replaced (it is the cache's own file, never a user's).
    """
    sites = check_sites(field, sites)
    check_tree_memory(sites.size, field)
    if callable(table):
        factory = table
    else:
        given = table

        def factory() -> VisibilityTable | None:
            return given

    if cache_dir is None:
        return SiteTrees.build(field, sites, factory())
    path = site_trees_path(cache_dir, field, sites)
    if path.is_file():
        try:
            return SiteTrees.load(path, field, sites)
        except ValueError:
            pass  # a stale or damaged cache entry: rebuilt below and replaced atomically
    trees = SiteTrees.build(field, sites, factory())
    trees.save(path)
    return trees
