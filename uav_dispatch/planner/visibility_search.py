"""Exact search over the implicit visibility graph: the ``"visibility_search"`` engine.

No ``n_free x n_free`` array exists anywhere. Preparation stores, for every free cell, the
cells it sees as runs of consecutive columns per row (:func:`build_runs`, from the exact sweep
of :mod:`uav_dispatch.planner.visibility_sweep`): about 160 runs per cell, 6 bytes each, on
the 256x256 city maps. Queries are a best-first search from the target over that graph
(:func:`search`):

- with goals, A* toward one open goal at a time (the focus), keyed by ``g + h`` where ``h`` is
  the larger of the straight line and the landmark bound ``|d(L, w) - d(L, goal)|`` (both
  consistent; the keys are recomputed when the focus changes), stopping when every goal is
  settled: exact distances from K cells to one target and their paths;
- without goals, plain Dijkstra to the whole component: the single-target tree.

Expanding ``v`` reached from parent ``p`` relaxes only the cells ``v`` sees and ``p`` does not
(a per-row difference of the two run lists). Why that keeps every distance exact is written out
in ``docs/planner.md`` ("Why it is exact"): any cell ``w`` that ``p`` sees already has a
tentative distance of at most ``d(p) + |pw| <= d(p) + |pv| + |vw| = d(v) + |vw|``.

Every numba kernel has a plain-Python twin below (``*_reference``) that the tests compare with.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable

import numba as nb
import numpy as np

from uav_dispatch.planner.visibility_sweep import visible_from

#: Below this many free cells the run table is built serially (no thread start-up cost).
PARALLEL_MIN_FREE = 1024
#: Bytes per stored run: row, first and last column as int16.
RUN_BYTES = 6


# ---------------------------------------------------------------------- the run table
@nb.njit(cache=True)
def _cell_runs(
    obstacles: np.ndarray,
    cell: int,
    out: np.ndarray,
    stamp: np.ndarray,
    mark: int,
    row_min: np.ndarray,
    row_max: np.ndarray,
    dest: np.ndarray,
    start: int,
) -> int:  # pragma: no cover - compiled
    """Runs of the cells that ``cell`` sees, sorted by row then column; returns their number.

    When ``dest`` has rows, run ``k`` is written to ``dest[start + k] = (row, first, last)``;
    with an empty ``dest`` the runs are only counted. ``row_min`` / ``row_max`` arrive reset
    (``width`` / ``-1``) and are left reset.
    """
    height, width = obstacles.shape
    n = visible_from(obstacles, cell // width, cell % width, out, stamp, mark)
    for i in range(n):
        r = out[i] // width
        c = out[i] - r * width
        row_min[r] = min(row_min[r], c)
        row_max[r] = max(row_max[r], c)
    count = 0
    write = dest.shape[0] > 0
    for r in range(height):
        if row_max[r] < 0:
            continue
        c = row_min[r]
        last = row_max[r]
        base = r * width
        while c <= last:
            # ``stamp == mark`` is exactly the visible set of this call.
            if stamp[base + c] != mark:
                c += 1
                continue
            first = c
            while c <= last and stamp[base + c] == mark:
                c += 1
            if write:
                dest[start + count, 0] = r
                dest[start + count, 1] = first
                dest[start + count, 2] = c - 1
            count += 1
        row_min[r] = width
        row_max[r] = -1
    return count


@nb.njit(cache=True)
def _runs_chunk(
    obstacles: np.ndarray, cells: np.ndarray, lo: int, hi: int, counts: np.ndarray, dest, offsets
) -> None:  # pragma: no cover - compiled
    """Count (``offsets`` empty) or write the runs of ``cells[lo:hi]``."""
    height, width = obstacles.shape
    out = np.empty(height * width, dtype=np.int64)
    stamp = np.zeros(height * width, dtype=np.int64)
    row_min = np.full(height, width, dtype=np.int64)
    row_max = np.full(height, -1, dtype=np.int64)
    for k in range(lo, hi):
        start = offsets[k] if offsets.shape[0] > 0 else 0
        counts[k] = _cell_runs(
            obstacles, cells[k], out, stamp, k - lo + 1, row_min, row_max, dest, start
        )


@nb.njit(cache=True, parallel=True)
def _runs_parallel(
    obstacles: np.ndarray, cells: np.ndarray, counts: np.ndarray, dest, offsets, chunk: int
) -> None:  # pragma: no cover - compiled
    n_chunks = (cells.shape[0] + chunk - 1) // chunk
    for j in nb.prange(n_chunks):
        lo = j * chunk
        hi = min(lo + chunk, cells.shape[0])
        _runs_chunk(obstacles, cells, lo, hi, counts, dest, offsets)


def _check_grid_and_cells(obstacles: object, cells: object) -> tuple[np.ndarray, np.ndarray]:
    """The grid as uint8 and the cells as int64, or a clear error before any kernel runs."""
    grid = np.asarray(obstacles)
    if grid.ndim != 2 or grid.dtype != np.bool_:
        raise TypeError(f"obstacles must be a 2-D bool array, got {grid.dtype} {grid.shape}")
    if max(grid.shape) > 32767:
        raise ValueError(f"obstacles of shape {grid.shape}: sides up to 32,767 (int16 runs)")
    flat = np.asarray(cells)
    if flat.ndim != 1 or not np.issubdtype(flat.dtype, np.integer) or flat.dtype == np.bool_:
        raise TypeError(f"cells must be a 1-D integer array, got {flat.dtype} {flat.shape}")
    flat = flat.astype(np.int64)
    if flat.size and (flat.min() < 0 or flat.max() >= grid.size or grid.ravel()[flat].any()):
        raise ValueError("cells must be free cells of the grid (0 <= cell < height * width)")
    return np.ascontiguousarray(grid, dtype=np.uint8), flat


def _runs_pass(obstacles: np.ndarray, cells: np.ndarray, dest: np.ndarray, offsets: np.ndarray):
    counts = np.zeros(cells.shape[0], dtype=np.int64)
    if cells.shape[0] < PARALLEL_MIN_FREE:
        _runs_chunk(obstacles, cells, 0, cells.shape[0], counts, dest, offsets)
    else:
        _runs_parallel(obstacles, cells, counts, dest, offsets, 256)
    return counts


def count_runs(obstacles: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Number of visibility runs of every cell in ``cells`` (int64); allocates only O(n)."""
    grid, cells = _check_grid_and_cells(obstacles, cells)
    empty = np.empty((0, 3), dtype=np.int16)
    return _runs_pass(grid, cells, empty, np.empty(0, np.int64))


def build_runs(
    obstacles: np.ndarray, cells: np.ndarray, counts: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The compressed visibility of every cell in ``cells``: ``(offsets, runs)``.

    Args:
        obstacles: ``(height, width)`` bool grid, both sides at most 32,767.
        cells: Free cells (flat row-major indices) in the order the table is indexed by.
        counts: The result of :func:`count_runs` when already known (saves the first pass).

    Returns:
        ``offsets`` int64 ``(len(cells) + 1,)`` and ``runs`` int16 ``(offsets[-1], 3)``: cell
        ``cells[k]`` sees exactly the cells ``(row, first..last)`` of the rows
        ``runs[offsets[k]:offsets[k + 1]]``, itself included, sorted by row then column.
    """
    grid, cells = _check_grid_and_cells(obstacles, cells)
    if counts is None:
        counts = _runs_pass(grid, cells, np.empty((0, 3), np.int16), np.empty(0, np.int64))
    counts = np.asarray(counts, dtype=np.int64)
    if counts.shape != cells.shape or (counts < 0).any():
        raise ValueError(f"counts must be count_runs(obstacles, cells), got shape {counts.shape}")
    offsets = np.zeros(cells.shape[0] + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    runs = np.empty((int(offsets[-1]), 3), dtype=np.int16)
    _runs_pass(grid, cells, runs, offsets)
    return offsets, runs


def build_runs_reference(
    sees: Callable[[int, int], bool], height: int, width: int, cells: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """Twin of :func:`build_runs` from a pairwise predicate ``sees(a, b)`` (cell indices)."""
    offsets = [0]
    runs: list[tuple[int, int, int]] = []
    for a in cells:
        for r in range(height):
            seen = [c for c in range(width) if sees(a, r * width + c)]
            for c in seen:
                if runs and len(runs) > offsets[-1] and runs[-1][0] == r and runs[-1][2] == c - 1:
                    runs[-1] = (r, runs[-1][1], c)
                else:
                    runs.append((r, c, c))
        offsets.append(len(runs))
    return np.array(offsets, dtype=np.int64), np.array(runs, dtype=np.int16).reshape(-1, 3)


# ---------------------------------------------------------------------- the search
@nb.njit(cache=True)
def _sift_up(
    key: np.ndarray, node: np.ndarray, pos: np.ndarray, i: int
) -> None:  # pragma: no cover
    k, v = key[i], node[i]
    while i > 0:
        up = (i - 1) >> 1
        if key[up] <= k:
            break
        key[i], node[i] = key[up], node[up]
        pos[node[i]] = i
        i = up
    key[i], node[i] = k, v
    pos[v] = i


@nb.njit(cache=True)
def _sift_down(
    key: np.ndarray, node: np.ndarray, pos: np.ndarray, i: int, size: int
) -> None:  # pragma: no cover
    k, v = key[i], node[i]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and key[child + 1] < key[child]:
            child += 1
        if key[child] >= k:
            break
        key[i], node[i] = key[child], node[child]
        pos[node[i]] = i
        i = child
    key[i], node[i] = k, v
    pos[v] = i


@nb.njit(cache=True)
def _focus(
    root_r: int, root_c: int, goal_r: np.ndarray, goal_c: np.ndarray, open_goal
) -> int:  # pragma: no cover
    """The open goal nearest to the root in a straight line (``-1`` when none is open)."""
    best, chosen = np.inf, -1
    for j in range(goal_r.shape[0]):
        if open_goal[j]:
            d = float((root_r - goal_r[j]) ** 2 + (root_c - goal_c[j]) ** 2)
            if d < best:
                best, chosen = d, j
    return chosen


@nb.njit(cache=True)
def _estimate(
    r: int, c: int, w: int, hr: int, hc: int, goal: int, landmarks: np.ndarray
) -> float:  # pragma: no cover - compiled
    """Lower bound on the distance from free index ``w`` (cell ``(r, c)``) to ``goal``.

    The straight line, or the landmark bound ``|d(L, w) - d(L, goal)|`` where larger (the
    triangle inequality in the visibility graph's metric); a landmark in another component
    (``inf``) says nothing. Shrunk by a relative 1e-12 so rounding never overestimates.
    """
    h = math.sqrt(float((r - hr) ** 2 + (c - hc) ** 2))
    for k in range(landmarks.shape[1]):
        a = landmarks[goal, k]
        b = landmarks[w, k]
        if a != np.inf and b != np.inf:
            h = max(h, abs(a - b) * (1.0 - 1e-12))
    return h


@nb.njit(cache=True)
def _pop(key: np.ndarray, node: np.ndarray, pos: np.ndarray, size: int) -> int:  # pragma: no cover
    """Remove the heap's minimum (the caller reads ``node[0]`` first); returns the new size."""
    v = node[0]
    size -= 1
    pos[v] = -2
    if size > 0:
        key[0], node[0] = key[size], node[size]
        pos[node[0]] = 0
        _sift_down(key, node, pos, 0, size)
    return size


@nb.njit(cache=True)
def _queue(
    key: np.ndarray, node: np.ndarray, pos: np.ndarray, size: int, w: int, k: float
) -> int:  # pragma: no cover - compiled
    """Insert ``w`` with key ``k`` or lower its key; returns the new size."""
    if pos[w] < 0:
        key[size], node[size] = k, w
        pos[w] = size
        size += 1
        _sift_up(key, node, pos, size - 1)
    else:
        key[pos[w]] = k
        _sift_up(key, node, pos, pos[w])
    return size


@nb.njit(cache=True)
def _search(
    width: int,
    compact: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    offsets: np.ndarray,
    runs: np.ndarray,
    root: int,
    goals: np.ndarray,
    prune: bool,
    landmarks: np.ndarray,
    dist: np.ndarray,
    parent: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """Best-first search from ``root`` (free indices throughout); returns the expansions.

    ``dist`` (inf) and ``parent`` (-1) arrive reset and leave with the exact distance of every
    settled vertex and its parent (``root`` at the root). With ``goals`` the search is A*
    toward one open goal at a time (the focus: the open goal nearest to the root in a straight
    line) and stops when all goals are settled; without, it settles the whole component.
    ``prune`` relaxes only the cells the parent does not see.

    One loop, no helper calls inside it: this is the hot path. ``tent`` holds tentative
    distances and turns negative when a cell is settled, so one comparison rejects both
    settled cells and non-improvements; the free cells of a run have consecutive free
    indices, so only a run's first cell is looked up.
    """
    m = rows.shape[0]
    key = np.empty(m, dtype=np.float64)
    node = np.empty(m, dtype=np.int32)
    pos = np.full(m, -1, dtype=np.int32)  # -1 never queued, -2 settled
    tent = np.full(m, np.inf)
    n_goals = goals.shape[0]
    goal_r, goal_c = rows[goals], cols[goals]
    open_goal, is_goal = _goal_flags(goals, root, m)
    # The heuristic of a cell toward the focus, computed once per focus (``h_focus``).
    h_value = np.zeros(m)
    h_focus = np.full(m, -1, dtype=np.int32)
    dist[root] = 0.0
    parent[root] = root
    if n_goals > 0 and open_goal.sum() == 0:
        return 0
    focus = _focus(rows[root], cols[root], goal_r, goal_c, open_goal)
    gr = goal_r[focus] if focus >= 0 else 0
    gc = goal_c[focus] if focus >= 0 else 0
    goal = goals[focus] if focus >= 0 else 0
    tent[root] = 0.0
    key[0], node[0], pos[root] = 0.0, root, 0
    size, expanded = 1, 0
    while size > 0:
        v = node[0]
        size = _pop(key, node, pos, size)
        expanded += 1
        dv = tent[v]
        dist[v] = dv
        tent[v] = -1.0
        j = is_goal[v]
        if j >= 0 and open_goal[j]:
            open_goal[j] = False
            if open_goal.sum() == 0:
                break
            focus = _focus(rows[root], cols[root], goal_r, goal_c, open_goal)
            gr, gc, goal = goal_r[focus], goal_c[focus], goals[focus]
            _rekey(key, node, pos, size, tent, rows, cols, goal, focus, landmarks, h_value, h_focus)
        rv, cv = rows[v], cols[v]
        p = parent[v] if prune and parent[v] != v else -1
        p_at = offsets[p] if p >= 0 else 0
        p_end = offsets[p + 1] if p >= 0 else 0
        for i in range(offsets[v], offsets[v + 1]):
            r, a, b = runs[i, 0], runs[i, 1], runs[i, 2]
            w_a = compact[r * width + a] - a
            dr2 = float((r - rv) ** 2)
            # Skip the parent's runs that end before this one starts.
            while p_at < p_end and (
                runs[p_at, 0] < r or (runs[p_at, 0] == r and runs[p_at, 2] < a)
            ):
                p_at += 1
            c = a
            while c <= b:
                stop = b
                if p_at < p_end and runs[p_at, 0] == r and runs[p_at, 1] <= b:
                    stop = runs[p_at, 1] - 1
                for cc in range(c, stop + 1):
                    w = w_a + cc
                    nd = dv + math.sqrt(dr2 + float((cc - cv) ** 2))
                    if nd < tent[w]:
                        tent[w] = nd
                        parent[w] = v
                        if focus >= 0 and h_focus[w] != focus:
                            h_value[w] = _estimate(r, cc, w, gr, gc, goal, landmarks)
                            h_focus[w] = focus
                        size = _queue(key, node, pos, size, w, nd + h_value[w])
                if stop == b:
                    break
                # Jump over the parent's run; keep it if it reaches into the next run of v.
                c = runs[p_at, 2] + 1
                if runs[p_at, 2] <= b:
                    p_at += 1
    return expanded


@nb.njit(cache=True)
def _goal_flags(goals: np.ndarray, root: int, m: int):  # pragma: no cover - compiled
    """``open_goal`` per goal entry (duplicates and the root are closed from the start) and
    ``is_goal`` per free index (the entry of its first copy, or -1)."""
    open_goal = np.ones(goals.shape[0], dtype=np.bool_)
    is_goal = np.full(m, -1, dtype=np.int32)
    for j in range(goals.shape[0]):
        if is_goal[goals[j]] >= 0 or goals[j] == root:
            open_goal[j] = False
        else:
            is_goal[goals[j]] = j
    return open_goal, is_goal


@nb.njit(cache=True)
def _rekey(
    key, node, pos, size, tent, rows, cols, goal, focus, landmarks, h_value, h_focus
) -> None:  # pragma: no cover - compiled
    """New keys ``g + h`` for every queued cell after the focus changed, and a re-heapify."""
    gr, gc = rows[goal], cols[goal]
    for i in range(size):
        u = node[i]
        h_value[u] = _estimate(rows[u], cols[u], u, gr, gc, goal, landmarks)
        h_focus[u] = focus
        key[i] = tent[u] + h_value[u]
    for i in range(size // 2 - 1, -1, -1):
        _sift_down(key, node, pos, i, size)


def search(
    table: VisibilityTable,
    root: int,
    goals: np.ndarray | None = None,
    prune: bool = True,
    landmarks: bool = True,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Exact distances from ``root`` (a free index) over the table's visibility graph.

    Args:
        table: The prepared run table.
        root: Free index of the search's root (the target of a dispatch).
        goals: Free indices to reach (A*); ``None`` settles the whole component (Dijkstra).
            Goals must lie in the root's component, or the search settles all of it first.
        prune: Relax only the cells the parent does not see (exact; see the module docstring).
        landmarks: Tighten the A* heuristic with the table's landmark distances (they also
            give the first upper bounds of the goals' distances).

    Returns:
        ``(dist, parent, expanded)``: float64 distances (``inf`` where not settled or not
        reached), int32 parents (the next vertex towards ``root``; ``root`` at the root, ``-1``
        where not reached) and the number of settled vertices.
    """
    if not isinstance(table, VisibilityTable):
        raise TypeError(f"table must be a VisibilityTable, got {type(table).__name__}")
    m = table.rows.shape[0]
    if isinstance(root, bool) or not isinstance(root, (int, np.integer)) or not 0 <= root < m:
        raise ValueError(f"root must be a free index in 0..{m - 1}, got {root!r}")
    goal_array = np.empty(0, np.int64) if goals is None else np.asarray(goals)
    if goal_array.ndim != 1 or (
        goal_array.size and not np.issubdtype(goal_array.dtype, np.integer)
    ):
        raise TypeError(f"goals must be a 1-D integer array, got {goal_array.dtype}")
    goal_array = goal_array.astype(np.int64)
    if goal_array.size and (goal_array.min() < 0 or goal_array.max() >= m):
        raise ValueError(f"goals must be free indices in 0..{m - 1}")
    dist = np.full(m, np.inf)
    parent = np.full(m, -1, dtype=np.int32)
    expanded = _search(
        table.width,
        table.compact,
        table.rows,
        table.cols,
        table.offsets,
        table.runs,
        int(root),
        goal_array,
        bool(prune),
        table.landmarks if landmarks else np.empty((m, 0)),
        dist,
        parent,
    )
    parent[np.isinf(dist)] = -1  # reached but not settled: not a shortest-path parent
    return dist, parent, int(expanded)


def search_reference(
    sees: Callable[[int, int], bool], cells: list[int], width: int, root: int
) -> tuple[list[float], list[int]]:
    """Twin of :func:`search`: textbook heap Dijkstra over the pairs ``sees(a, b)`` accepts.

    ``cells`` are the free cells (flat indices) and ``root`` an index into them; returns the
    distance and parent of every entry (``inf`` / ``-1`` when unreachable).
    """
    m = len(cells)
    dist = [math.inf] * m
    parent = [-1] * m
    dist[root], parent[root] = 0.0, root
    heap = [(0.0, root)]
    done = [False] * m
    while heap:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        ru, cu = divmod(cells[u], width)
        for w in range(m):
            if done[w] or not sees(cells[u], cells[w]):
                continue
            rw, cw = divmod(cells[w], width)
            candidate = d + math.hypot(ru - rw, cu - cw)
            if candidate < dist[w]:
                dist[w], parent[w] = candidate, u
                heapq.heappush(heap, (candidate, w))
    return dist, parent


class VisibilityTable:
    """The prepared state of the engine: per-cell visibility runs and the free-cell indexing.

    Args:
        obstacles: ``(height, width)`` bool grid (sides at most 32,767).
        offsets: From :func:`build_runs`, or ``None`` to build them now.
        runs: From :func:`build_runs` (together with ``offsets``).
        landmarks: From :func:`choose_landmarks`; ``None`` for none (straight-line bounds).
    """

    def __init__(
        self,
        obstacles: np.ndarray,
        offsets: np.ndarray | None = None,
        runs: np.ndarray | None = None,
        landmarks: np.ndarray | None = None,
    ) -> None:
        grid = np.asarray(obstacles, dtype=bool)
        self.height, self.width = grid.shape
        free = np.flatnonzero(~grid.ravel())
        self.rows = (free // self.width).astype(np.int32)
        self.cols = (free % self.width).astype(np.int32)
        self.compact = np.full(grid.size, -1, dtype=np.int32)
        self.compact[free] = np.arange(free.size, dtype=np.int32)
        if offsets is None or runs is None:
            offsets, runs = build_runs(grid, free)
        self.offsets = offsets
        self.runs = runs
        if landmarks is None:
            landmarks = np.empty((free.size, 0))
        self.landmarks = np.ascontiguousarray(landmarks, dtype=np.float64)

    @property
    def nbytes(self) -> int:
        """Bytes held by the table."""
        arrays = (self.rows, self.cols, self.compact, self.offsets, self.runs, self.landmarks)
        return int(sum(a.nbytes for a in arrays))


@nb.njit(cache=True, parallel=True)
def _trees(
    width, compact, rows, cols, offsets, runs, roots: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Row ``k`` of ``out``: exact distances from free index ``roots[k]`` (one tree per task)."""
    no_goals = np.empty(0, dtype=np.int64)
    no_marks = np.empty((rows.shape[0], 0))
    for k in nb.prange(roots.shape[0]):
        parent = np.full(rows.shape[0], -1, dtype=np.int32)
        dist = np.full(rows.shape[0], np.inf)
        _search(
            width,
            compact,
            rows,
            cols,
            offsets,
            runs,
            roots[k],
            no_goals,
            True,
            no_marks,
            dist,
            parent,
        )
        out[k] = dist


def choose_landmarks(table: VisibilityTable, count: int, labels: np.ndarray) -> np.ndarray:
    """Exact distances from ``count`` landmarks to every free cell: float64 ``(m, count)``.

    The landmarks are spread over the largest component (``labels``: the component of every
    free index) by farthest-point selection in straight-line distance, which needs no search;
    their trees then run in parallel. Cells in other components get ``inf``, which
    :func:`search` reads as "no bound".
    """
    m = table.rows.shape[0]
    if count == 0 or m == 0:
        return np.full((m, count), np.inf)
    values, sizes = np.unique(labels, return_counts=True)
    members = np.flatnonzero(labels == values[np.argmax(sizes)])
    points = np.stack([table.rows[members], table.cols[members]], axis=1).astype(np.float64)
    chosen = [int(np.argmax(((points - points.mean(axis=0)) ** 2).sum(axis=1)))]
    nearest = ((points - points[chosen[0]]) ** 2).sum(axis=1)
    for _ in range(1, min(count, members.size)):
        chosen.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, ((points - points[chosen[-1]]) ** 2).sum(axis=1))
    roots = members[np.array(chosen)].astype(np.int64)
    out = np.empty((roots.size, m))
    if m < PARALLEL_MIN_FREE:
        for k, root in enumerate(roots):
            out[k] = search(table, int(root), landmarks=False)[0]
    else:
        _trees(
            table.width,
            table.compact,
            table.rows,
            table.cols,
            table.offsets,
            table.runs,
            roots,
            out,
        )
    marks = np.full((m, count), np.inf)
    marks[:, : roots.size] = out.T
    return marks
