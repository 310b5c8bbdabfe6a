"""Continuous-flight kernels of the fleet environment: exact blocking, potentials, observations.

UAVs fly in the plane of the field, in cell units (the centre of cell ``(row, col)`` is
``(col + 0.5, row + 0.5)``). Positions are kept on a fixed lattice of :data:`LATTICE` points
per cell side (int64), so every geometric test here is exact integer arithmetic, like the
planner's visibility kernel: no rounding can turn a segment that touches an obstacle corner
into one that misses it (a diagonal move along ``y = x`` through a corner is common).

The rule is the planner's (``docs/DESIGN.md``, "The cost model"): a closed segment is
*blocked* when it meets a closed obstacle square, touching an edge or a corner included;
squares outside the field count as obstacles, so touching the border blocks too. A UAV
therefore always lies strictly inside the free region, and the cell containing it is free and
sees it.

Kernels are plain numba functions on arrays. The geometric ones (blocking, entry distance,
patch) have slow pure-Python twins here (``*_reference``) that the tests compare them with.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numba as nb
import numpy as np

from uav_dispatch.planner.reference_visibility import segment_meets_square

#: Lattice points per cell side (positions are ``int64`` multiples of ``1 / LATTICE`` cells).
LATTICE = 1 << 20
#: Largest field side the int64 arithmetic of :func:`segment_blocked` supports exactly.
MAX_SIDE = 1024
#: Columns of the per-step ``motion`` array that :func:`advance` fills, one row per UAV:
#: length moved (cells), blocked (0/1), arrived (0/1), in conflict (0/1), and the move made
#: as a share of the maximum move, ``x`` then ``y``.
MOVED, BLOCKED, ARRIVED, CONFLICT, MOVE_X, MOVE_Y = range(6)
#: Columns of the running ``totals`` array: length flown, length flown on the current leg,
#: blocked moves, steps in conflict.
FLOWN, FLOWN_ON_LEG, BLOCKED_MOVES, CONFLICT_STEPS = range(4)
_OCTANT = [(1.0, 0.0), (math.cos(math.pi / 8), math.sin(math.pi / 8))]
_QUADRANT = [*_OCTANT, (math.sqrt(0.5), math.sqrt(0.5)), _OCTANT[1][::-1]]
#: Unit vectors ``(x, y)`` of the 16 discrete headings (``y`` points down, to higher rows), then
#: hover: heading ``i`` points at the angle ``2 pi i / 16`` from the +x axis. Built by exact
#: quarter turns ``(x, y) -> (-y, x)``, so that mirrored headings are exactly equal (``0.0 +``
#: turns the negative zeros into zeros).
HEADINGS = 0.0 + np.array(
    [(x, y) for x, y in _QUADRANT]
    + [(-y, x) for x, y in _QUADRANT]
    + [(-x, -y) for x, y in _QUADRANT]
    + [(y, -x) for x, y in _QUADRANT]
    + [(0.0, 0.0)]
)
HEADINGS.setflags(write=False)
_HALF = LATTICE // 2


def cell_centers_lattice(cells: np.ndarray, width: int) -> np.ndarray:
    """Lattice coordinates ``(K, 2)`` of the centres of ``cells``."""
    rows, cols = np.divmod(np.asarray(cells, dtype=np.int64), width)
    return np.stack([cols * LATTICE + _HALF, rows * LATTICE + _HALF], axis=1)


#: numba compile options for a kernel without reference counting: no atomic count on each
#: array view, no allocation (the option is private in numba, so it is named once, here).
NO_REFCOUNT: dict[str, Any] = {"_nrt": False}


# ---------------------------------------------------------------------- blocking test
# No reference counting: the fleet batch's kernels, compiled without it, call this too.
@nb.njit(cache=True, inline="always", **NO_REFCOUNT)
def _closed(grid: np.ndarray, row: int, col: int) -> bool:  # pragma: no cover - compiled
    """Obstacle, or outside the field."""
    if row < 0 or col < 0 or row >= grid.shape[0] or col >= grid.shape[1]:
        return True
    return grid[row, col] != 0


@nb.njit(cache=True)
def _sweep(
    grid: np.ndarray, a0: int, b0: int, a1: int, b1: int, transposed: bool
) -> bool:  # pragma: no cover - compiled
    """Blocked test along the major axis ``a`` (``|a1 - a0| >= |b1 - b0|``).

    Strip ``s`` (a column, or a row when ``transposed``) is the closed band
    ``[s L, (s + 1) L]``; the segment meets the bands ``ceil(a_min / L) - 1 .. floor(a_max / L)``.
    Inside a band it covers ``b`` from ``b(a_lo)`` to ``b(a_hi)``, the rationals
    ``(b0 da + (a - a0) db) / da``, and meets the closed squares ``ceil(b_lo / L) - 1 ..
    floor(b_hi / L)`` of that band: both of two squares when it passes through a corner.
    """
    if a1 < a0:
        a0, b0, a1, b1 = a1, b1, a0, b0
    da = a1 - a0
    db = b1 - b0
    for s in range((a0 - 1) // LATTICE, a1 // LATTICE + 1):
        if da == 0:
            lo = (min(b0, b1) - 1) // LATTICE
            hi = max(b0, b1) // LATTICE
        else:
            n0 = b0 * da + (max(a0, s * LATTICE) - a0) * db
            n1 = b0 * da + (min(a1, (s + 1) * LATTICE) - a0) * db
            m = da * LATTICE
            lo = (min(n0, n1) - 1) // m
            hi = max(n0, n1) // m
        for t in range(lo, hi + 1):
            if _closed(grid, s, t) if transposed else _closed(grid, t, s):
                return True
    return False


@nb.njit(cache=True)
def segment_blocked(
    grid: np.ndarray, x0: int, y0: int, x1: int, y1: int
) -> bool:  # pragma: no cover - compiled
    """Whether the closed lattice segment ``(x0, y0) - (x1, y1)`` meets a closed obstacle square.

    Args:
        grid: ``uint8`` or ``bool`` obstacle grid ``(H, W)`` (non-zero: obstacle).
        x0, y0, x1, y1: Lattice coordinates (``LATTICE`` per cell side).
    """
    if abs(x1 - x0) >= abs(y1 - y0):
        return _sweep(grid, x0, y0, x1, y1, False)
    return _sweep(grid, y0, x0, y1, x1, True)


def segment_blocked_reference(obstacles: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> bool:
    """Slow twin of :func:`segment_blocked`: every cell near the segment, exact fractions.

    Each square of the segment's bounding box grown by one cell (outside cells are obstacles)
    is clipped against the segment by the planner's reference Liang-Barsky test.
    """
    height, width = obstacles.shape
    p = (Fraction(int(x0), LATTICE), Fraction(int(y0), LATTICE))
    q = (Fraction(int(x1), LATTICE), Fraction(int(y1), LATTICE))
    cols = range(math.floor(min(p[0], q[0])) - 1, math.floor(max(p[0], q[0])) + 2)
    rows = range(math.floor(min(p[1], q[1])) - 1, math.floor(max(p[1], q[1])) + 2)
    for row in rows:
        for col in cols:
            inside = 0 <= row < height and 0 <= col < width
            if (not inside or obstacles[row, col]) and segment_meets_square(p, q, row, col):
                return True
    return False


# ---------------------------------------------------------------------- potential
@nb.njit(cache=True)
def entry(
    grid: np.ndarray, px: int, py: int, dist: np.ndarray
) -> tuple[float, int]:  # pragma: no cover - compiled
    """The planner's distance from a point: ``min |p - centre(c)| + dist[c]`` over the cells
    ``c`` of the 3 x 3 block around ``p``'s cell whose centre ``p`` sees.

    ``dist[c]`` is the planner distance from cell ``c`` to the target (``inf``: unreachable).
    At a cell centre this is exactly ``dist`` of that cell (the triangle inequality of the
    planner's graph). Returns ``(distance, cell)``; ``(inf, -1)`` when nothing reaches the
    target. Ties go to the first cell in row-major order.
    """
    width = grid.shape[1]
    r0 = py // LATTICE
    c0 = px // LATTICE
    best = np.inf
    best_cell = -1
    for r in range(r0 - 1, r0 + 2):
        for c in range(c0 - 1, c0 + 2):
            if _closed(grid, r, c):
                continue
            d = dist[r * width + c]
            if not d < np.inf:
                continue
            cx = c * LATTICE + _HALF
            cy = r * LATTICE + _HALF
            value = math.hypot(px - cx, py - cy) / LATTICE + d
            if value < best and not segment_blocked(grid, px, py, cx, cy):
                best = value
                best_cell = r * width + c
    return best, best_cell


def entry_reference(obstacles: np.ndarray, px: int, py: int, dist: np.ndarray) -> float:
    """Slow twin of :func:`entry` (the distance only), with :func:`segment_blocked_reference`."""
    height, width = obstacles.shape
    best = math.inf
    r0, c0 = py // LATTICE, px // LATTICE
    for r in range(max(r0 - 1, 0), min(r0 + 2, height)):
        for c in range(max(c0 - 1, 0), min(c0 + 2, width)):
            cx, cy = c * LATTICE + _HALF, r * LATTICE + _HALF
            if obstacles[r, c] or segment_blocked_reference(obstacles, px, py, cx, cy):
                continue
            best = min(best, math.hypot(px - cx, py - cy) / LATTICE + float(dist[r * width + c]))
    return best


@nb.njit(cache=True)
def entries(
    grid: np.ndarray, pos: np.ndarray, dist: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`entry` of every point of ``pos`` ``(K, 2)`` to one target (``dist`` 1-D)."""
    k_count = pos.shape[0]
    out = np.empty(k_count)
    cells = np.empty(k_count, dtype=np.int64)
    for k in range(k_count):
        out[k], cells[k] = entry(grid, pos[k, 0], pos[k, 1], dist)
    return out, cells


@nb.njit(cache=True)
def gather_column(row: np.ndarray, index: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``out[c] = row[index[c]]`` (float64), ``inf`` where ``index[c] < 0`` (obstacles)."""
    for c in range(out.shape[0]):
        i = index[c]
        out[c] = row[i] if i >= 0 else np.inf


# ---------------------------------------------------------------------- one step
@nb.njit(cache=True)
def advance(
    grid: np.ndarray, pos: np.ndarray, actions: np.ndarray, step: np.ndarray,
    active: np.ndarray, goal: np.ndarray, seeking: np.ndarray, radius: float,
    separation: float, out: np.ndarray, request: np.ndarray, totals: np.ndarray,
) -> int:  # pragma: no cover - compiled  # fmt: skip
    """Move every UAV one time step; returns the number of conflicting pairs.

    Args:
        grid: Obstacle grid ``(H, W)``.
        pos: Lattice positions ``(K, 2)`` int64, updated in place for the moves made.
        actions: Velocity commands ``(K, 2)`` in units of the maximum speed (norm clipped to 1).
        step: Maximum move per step in cells (``speed * dt``) of each UAV.
        active: UAVs that may move (not serving).
        goal: Lattice centre ``(K, 2)`` of each UAV's target.
        seeking: UAVs flying to an incident (arrival is checked for them).
        radius: Arrival radius (cells).
        separation: Minimum separation (cells; 0: not checked).
        out: ``(K, 6)`` float64 output, columns :data:`MOVED` .. :data:`MOVE_Y`.
        request: ``(K, 2)`` int64 output: the lattice point each UAV asked to move to.
        totals: ``(K, 4)`` float64 running sums, updated, columns :data:`FLOWN` ..
            :data:`CONFLICT_STEPS`.
    """
    r2 = (radius * LATTICE) ** 2
    for k in range(pos.shape[0]):
        _move_one(grid, pos, actions, step, active, k, out, request)
        dx = pos[k, 0] - goal[k, 0]
        dy = pos[k, 1] - goal[k, 1]
        near = float(dx * dx + dy * dy) <= r2
        out[k, ARRIVED] = 1.0 if seeking[k] and active[k] and near else 0.0
    pairs = conflicts(pos, separation, out[:, CONFLICT]) if separation > 0 else 0
    for k in range(pos.shape[0]):
        totals[k, FLOWN] += out[k, MOVED]
        totals[k, FLOWN_ON_LEG] += out[k, MOVED]
        totals[k, BLOCKED_MOVES] += out[k, BLOCKED]
        totals[k, CONFLICT_STEPS] += out[k, CONFLICT]
    return pairs


@nb.njit(cache=True)
def _move_one(
    grid: np.ndarray, pos: np.ndarray, actions: np.ndarray, step: np.ndarray,
    active: np.ndarray, k: int, out: np.ndarray, request: np.ndarray,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """UAV ``k``'s move of :func:`advance` (columns 0, 1, 4, 5 of ``out``; ``request``)."""
    ax = actions[k, 0]
    ay = actions[k, 1]
    scale = step[k] * LATTICE / max(math.hypot(ax, ay), 1.0)
    x0 = pos[k, 0]
    y0 = pos[k, 1]
    x1 = x0
    y1 = y0
    if active[k]:
        x1 = x0 + np.int64(math.floor(ax * scale + 0.5))
        y1 = y0 + np.int64(math.floor(ay * scale + 0.5))
    request[k, 0] = x1
    request[k, 1] = y1
    out[k, :] = 0.0
    if x1 == x0 and y1 == y0:
        return
    if segment_blocked(grid, x0, y0, x1, y1):
        out[k, BLOCKED] = 1.0
        return
    pos[k, 0] = x1
    pos[k, 1] = y1
    out[k, MOVED] = math.hypot(x1 - x0, y1 - y0) / LATTICE
    unit = step[k] * LATTICE
    out[k, MOVE_X] = min(max((x1 - x0) / unit, -1.0), 1.0)
    out[k, MOVE_Y] = min(max((y1 - y0) / unit, -1.0), 1.0)


# No reference counting: the fleet batch's kernels, compiled without it, call this too.
@nb.njit(cache=True, **NO_REFCOUNT)
def conflicts(pos: np.ndarray, separation: float, flags: np.ndarray) -> int:  # pragma: no cover
    """Pairs of lattice points closer than ``separation`` cells; sets ``flags`` of both to 1."""
    s2 = (separation * LATTICE) ** 2
    pairs = 0
    for i in range(pos.shape[0]):
        for j in range(i + 1, pos.shape[0]):
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            if float(dx * dx + dy * dy) < s2:
                flags[i] = 1.0
                flags[j] = 1.0
                pairs += 1
    return pairs


# ---------------------------------------------------------------------- observation
#: Fixed features at the start of every observation (see the fleet env's docstring).
BASE_FEATURES = (
    "x", "y", "cell_dx", "cell_dy", "vx", "vy", "speed",
    "target_dx", "target_dy", "target_distance", "seeking", "serving",
)  # fmt: skip
#: Features of each observed neighbour.
NEIGHBOR_FEATURES = ("dx", "dy", "present")


@nb.njit(cache=True)
def track_waypoint(
    grid: np.ndarray, px: int, py: int, w: int, replan: bool, start: int, target: int,
    hops: np.ndarray, reach: float,
) -> int:  # pragma: no cover - compiled  # fmt: skip
    """The oracle's next waypoint for a UAV at ``(px, py)`` that was heading for cell ``w``.

    Restarts at ``start`` (the :func:`entry` cell) after a new target or when ``w`` went out
    of sight; within ``reach`` cells of ``w`` it moves on to ``hops[w]`` once that is in sight.
    """
    width = grid.shape[1]
    if (
        replan
        or w < 0
        or segment_blocked(
            grid, px, py, (w % width) * LATTICE + _HALF, (w // width) * LATTICE + _HALF
        )
    ):
        w = start
    if w < 0 or w == target:
        return w
    cx = (w % width) * LATTICE + _HALF
    cy = (w // width) * LATTICE + _HALF
    if math.hypot(px - cx, py - cy) <= reach * LATTICE:
        nxt = hops[w]
        nx = (nxt % width) * LATTICE + _HALF
        ny = (nxt // width) * LATTICE + _HALF
        if nxt >= 0 and not segment_blocked(grid, px, py, nx, ny):
            w = nxt
    return w


@nb.njit(cache=True)
def fill_patch(
    grid: np.ndarray, row: int, col: int, size: int, out: np.ndarray
) -> None:  # pragma: no cover
    """``out[i * size + j]`` = 1 where cell ``(row - size // 2 + i, col - size // 2 + j)`` is an
    obstacle or outside the field, else 0."""
    half = size // 2
    for i in range(size):
        for j in range(size):
            out[i * size + j] = 1.0 if _closed(grid, row - half + i, col - half + j) else 0.0


def patch_reference(obstacles: np.ndarray, row: int, col: int, size: int) -> np.ndarray:
    """Slow twin of :func:`fill_patch` by padding the grid (outside = obstacle)."""
    half = size // 2
    pad = size + 1
    padded = np.pad(obstacles.astype(bool), pad, constant_values=True)
    window = padded[
        row - half + pad : row - half + pad + size, col - half + pad : col - half + pad + size
    ]
    return window.astype(np.float32).ravel()


@nb.njit(cache=True)
def fill_neighbors(
    pos: np.ndarray, k: int, count: int, scale: float, out: np.ndarray
) -> None:  # pragma: no cover
    """The ``count`` UAVs nearest to UAV ``k`` (ties: lower index): ``dx, dy`` (divided by
    ``scale`` lattice units) and 1, nearest first, zero-padded."""
    k_count = pos.shape[0]
    used = np.zeros(k_count, dtype=np.bool_)
    used[k] = True
    for n in range(count):
        best = -1
        best_d = 0.0
        for j in range(k_count):
            if used[j]:
                continue
            dx = float(pos[j, 0] - pos[k, 0])
            dy = float(pos[j, 1] - pos[k, 1])
            d = dx * dx + dy * dy
            if best < 0 or d < best_d:
                best = j
                best_d = d
        if best < 0:
            out[3 * n] = out[3 * n + 1] = out[3 * n + 2] = 0.0
            continue
        used[best] = True
        out[3 * n] = (pos[best, 0] - pos[k, 0]) / scale
        out[3 * n + 1] = (pos[best, 1] - pos[k, 1]) / scale
        out[3 * n + 2] = 1.0


@nb.njit(cache=True)
def observe(
    grid: np.ndarray, pos: np.ndarray, motion: np.ndarray, speed: np.ndarray,
    targets: np.ndarray, seeking: np.ndarray, serving: np.ndarray, dist: np.ndarray,
    hops: np.ndarray, waypoint: np.ndarray, replan: np.ndarray, patch: int, n_neighbors: int,
    reach: float, obs: np.ndarray, phi: np.ndarray,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """Every UAV's observation row (``obs``, float32 ``(K, F)``) and potential distance ``phi``.

    ``hops`` is ``(K, n_cells)`` for the waypoint feature, or ``(K, 0)`` without it;
    ``waypoint`` and ``replan`` are the waypoint tracker's state (updated in place). The
    layout is :data:`BASE_FEATURES`, the waypoint ``dx, dy`` (if any), the patch, then
    :data:`NEIGHBOR_FEATURES` per neighbour.
    """
    height, width = grid.shape
    side = float(max(height, width)) * LATTICE
    with_wp = hops.shape[1] > 0
    for k in range(pos.shape[0]):
        px = pos[k, 0]
        py = pos[k, 1]
        d, start = entry(grid, px, py, dist[k])
        phi[k] = d
        o = obs[k]
        _fill_base(grid, pos, motion, speed, targets, seeking, serving, k, d, o)
        j = len(BASE_FEATURES)
        if with_wp:
            w = track_waypoint(
                grid, px, py, waypoint[k], replan[k], start, targets[k], hops[k], reach
            )
            waypoint[k] = w
            o[j] = o[j + 1] = 0.0
            if w >= 0:
                dx = ((w % width) * LATTICE + _HALF - px) / LATTICE
                dy = ((w // width) * LATTICE + _HALF - py) / LATTICE
                shrink = max(math.hypot(dx, dy), 1.0)
                o[j] = dx / shrink
                o[j + 1] = dy / shrink
            j += 2
        replan[k] = False
        fill_patch(grid, py // LATTICE, px // LATTICE, patch, o[j : j + patch * patch])
        j += patch * patch
        fill_neighbors(pos, k, n_neighbors, side, o[j : j + 3 * n_neighbors])


# No reference counting: the fleet batch's kernels, compiled without it, call this too.
@nb.njit(cache=True, **NO_REFCOUNT)
def _fill_base(
    grid: np.ndarray, pos: np.ndarray, motion: np.ndarray, speed: np.ndarray,
    targets: np.ndarray, seeking: np.ndarray, serving: np.ndarray, k: int, d: float,
    o: np.ndarray,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """The :data:`BASE_FEATURES` of UAV ``k`` (``d``: its potential distance) into ``o``."""
    height, width = grid.shape
    side = float(max(height, width)) * LATTICE
    px = pos[k, 0]
    py = pos[k, 1]
    o[0] = px / (width * LATTICE)
    o[1] = py / (height * LATTICE)
    o[2] = (px % LATTICE) / LATTICE
    o[3] = (py % LATTICE) / LATTICE
    o[4] = motion[k, MOVE_X]
    o[5] = motion[k, MOVE_Y]
    o[6] = speed[k]
    t = targets[k]
    o[7] = ((t % width) * LATTICE + _HALF - px) / side
    o[8] = ((t // width) * LATTICE + _HALF - py) / side
    o[9] = d / (d + max(height, width)) if d < np.inf else 1.0
    o[10] = 1.0 if seeking[k] else 0.0
    o[11] = 1.0 if serving[k] else 0.0
