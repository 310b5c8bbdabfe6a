"""Batched flight kernels: one compiled call steps N fleets (the fleet vector env's hot path).

The simulation of :class:`~uav_dispatch.sim.flight_state.FlightState` (flight, arrivals, ends
of service, the oracle rule's dispatch, observation) written as numba loops over ``(env, uav)``
arrays, so that nothing of a step runs in Python. It reuses the geometric kernels of
:mod:`uav_dispatch.sim.flight` (patch, conflicts, base features), with exact faster twins of
the others: segment tests that skip every run of obstacle-free strips in O(1)
(:func:`segment_blocked_counts`), the entry scan, waypoint tracker and moves built on them,
neighbours without allocation. It reads the planner's distances and successors straight from
the oracle's all-pairs tables (indexed by free-cell rows, ``oracle.free_index``) instead of
copying a column per target.

Its slow, obviously correct twin is the single env's simulation (``FlightState`` driven by
``FleetEnv``): ``tests/envs/test_fleet_vector_env.py`` checks that env ``i`` of the batch
gives exactly the observations, rewards, ends and metrics of a single env with the same seed
and actions, step for step and across resets. Every floating-point expression here is the
single env's, in the same order, so the results are bitwise equal.

Array layout (``N`` envs, ``K`` UAVs, ``I`` incidents per episode, ``S`` field slots: 1 for
a fixed field, ``N`` for regenerated ones):

- world: ``grids (S, H, W)`` uint8, ``counts (S, H + 1, W + 1)`` int32 their
  :func:`closed_counts` (every segment test reads them), ``tables (S, m, m)`` float32
  distances between free cells (``m`` free cells; row ``r`` is ``oracle.free_distances_to``
  of free cell ``r``),
  ``hops (S, m, H*W)`` int16 (int32 above 32,767 cells; row ``r`` is ``oracle.next_hops``
  of free cell ``r``),
  ``compacts (S, H*W)`` cell -> table row (-1 on obstacles), ``slot (N,)`` each env's slot;
- :data:`STATE` names the per-env state arrays, in the kernel's argument order.

Every kernel here is compiled without numba's reference counting
(:data:`~uav_dispatch.sim.flight.NO_REFCOUNT`, as are the three kernels of
:mod:`~uav_dispatch.sim.flight` it calls): the caller owns every array for the whole call,
and each view a kernel makes of an env's rows otherwise costs an atomic count up and down,
about a fifth of the step in a perf profile, contended between threads (measured, N = 256,
K = 10 on 60x60: the threaded kernel 0.74 ms against 0.88 ms). So nothing here allocates.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numba as nb
import numpy as np

from uav_dispatch.planner.threads import parallel_and_serial, run_serially
from uav_dispatch.sim import flight
from uav_dispatch.sim.batch import readonly_view
from uav_dispatch.sim.config import FlightConfig
from uav_dispatch.sim.flight import (
    ARRIVED,
    BLOCKED,
    BLOCKED_MOVES,
    CONFLICT,
    CONFLICT_STEPS,
    FLOWN,
    FLOWN_ON_LEG,
    LATTICE,
    MOVE_X,
    MOVE_Y,
    MOVED,
    NO_REFCOUNT,
    _closed,
    _fill_base,
    conflicts,
)
from uav_dispatch.sim.flight_state import EVENT_EPS, episode_metrics
from uav_dispatch.sim.incidents import IncidentSampler
from uav_dispatch.sim.routes import routes_for_config, use_demand_sites
from uav_dispatch.sim.simulator import episode_seeds
from uav_dispatch.world import Field

#: Incident states (as :mod:`uav_dispatch.sim.flight_state`).
WAITING, QUEUED, REACHED, DONE, DROPPED = 0, 1, 2, 3, -1
#: Columns of the per-env counters: steps, conflicting pair-steps, incidents finished (served
#: or dropped), next incident to dispatch.
STEPS, PAIRS, FINISHED, NEXT = range(4)
#: Float parameters: dt, arrival radius, separation, event tolerance, tie tolerance, gamma,
#: progress scale, arrival bonus, blocked penalty, conflict penalty.
FLOAT_PARAMS = (
    "dt", "arrival_radius", "min_separation", "eps", "tie_rtol", "gamma", "progress_scale",
    "arrival_bonus", "blocked_penalty", "conflict_penalty",
)  # fmt: skip
#: Integer parameters: max_cycles, patch size, neighbours, waypoint feature, stay after service.
INT_PARAMS = ("max_cycles", "patch_size", "n_neighbors", "waypoint_obs", "stay")
#: Per-env state arrays, in the kernels' argument order (shapes in :class:`BatchArrays`).
STATE = (
    "pos", "goal", "targets", "home", "waypoint", "seeking", "serving", "replan", "leg_new",
    "serve_until", "phi", "leg_plan", "motion", "request", "totals", "queue", "costs",
    "q_head", "q_tail", "counters", "n_inc", "inc_times", "inc_cells", "inc_service",
    "inc_uav", "inc_state", "inc_reached", "inc_legs", "inc_offset",
)  # fmt: skip
_HALF = LATTICE // 2
#: Default cap on a batch's tables (distances and next hops of every field slot).
MAX_TABLE_BYTES = 2 << 30


# ---------------------------------------------------------------------- table reads
@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def _dist(
    table: np.ndarray, compact: np.ndarray, trow: int, cell: int
) -> float:  # pragma: no cover
    """Planner distance from ``cell`` to the target of table row ``trow`` (``inf``: obstacle
    or unreachable); the float64 value of ``oracle.distances_to(target)[cell]``."""
    r = compact[cell]
    return np.float64(table[trow, r]) if r >= 0 else np.inf


def closed_counts(obstacles: np.ndarray) -> np.ndarray:
    """Summed-area table of a grid's obstacles: ``out[r, c]`` = closed cells in rows ``< r``
    and columns ``< c``, ``(H + 1, W + 1)`` int32 (:func:`rect_closed` reads it)."""
    height, width = obstacles.shape
    out = np.zeros((height + 1, width + 1), np.int32)
    out[1:, 1:] = (np.asarray(obstacles) != 0).cumsum(axis=0).cumsum(axis=1)
    return out


def padded_grid(obstacles: np.ndarray, pad: int) -> np.ndarray:
    """The grid as uint8 framed by ``pad`` closed cells on every side (outside = obstacle):
    ``out[row + pad, col + pad]`` is ``flight._closed(grid, row, col)`` for every cell within
    ``pad`` of the field, so :func:`fill_patch_padded` needs no bounds test."""
    return np.pad((np.asarray(obstacles) != 0).astype(np.uint8), pad, constant_values=1)


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def fill_patch_padded(
    padded: np.ndarray, row: int, col: int, size: int, out: np.ndarray, at: int
) -> None:  # pragma: no cover - compiled
    """:func:`uav_dispatch.sim.flight.fill_patch` read from :func:`padded_grid` with
    ``pad = size // 2`` (``(row, col)`` a cell of the field), into ``out[at:]``."""
    for i in range(size):
        for j in range(size):
            out[at + i * size + j] = 1.0 if padded[row + i, col + j] != 0 else 0.0


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def rect_closed(
    counts: np.ndarray, r0: int, r1: int, c0: int, c1: int
) -> bool:  # pragma: no cover - compiled
    """Whether rows ``r0..r1`` x columns ``c0..c1`` (a non-empty block) hold a closed cell:
    an obstacle (four reads of :func:`closed_counts`), or a cell outside the field."""
    if r0 < 0 or c0 < 0 or r1 >= counts.shape[0] - 1 or c1 >= counts.shape[1] - 1:
        return True
    return counts[r1 + 1, c1 + 1] - counts[r0, c1 + 1] - counts[r1 + 1, c0] + counts[r0, c0] != 0


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def _band(
    a0: int, b0: int, a1: int, da: int, db: int, s: int
) -> tuple[int, int]:  # pragma: no cover
    """The squares ``lo..hi`` of strip ``s`` that ``flight._sweep`` tests (its formula, for
    ``da > 0``)."""
    n0 = b0 * da + (max(a0, s * LATTICE) - a0) * db
    n1 = b0 * da + (min(a1, (s + 1) * LATTICE) - a0) * db
    m = da * LATTICE
    return (min(n0, n1) - 1) // m, max(n0, n1) // m


@nb.njit(cache=True, **NO_REFCOUNT)
def _sweep_counts(
    counts: np.ndarray, a0: int, b0: int, a1: int, b1: int, transposed: bool
) -> bool:  # pragma: no cover - compiled
    """``flight._sweep`` that tests runs of strips at once.

    The squares ``_sweep`` tests in strip ``s`` are ``lo(s)..hi(s)``, both monotone in ``s``,
    so those of strips ``s..e`` lie in the block of strips ``s..e`` x squares
    ``min(lo(s), lo(e))..max(hi(s), hi(e))``. A free block clears the whole run; a closed one
    is halved down to a single strip, whose block is exactly ``_sweep``'s squares. So the
    answer is ``_sweep``'s, in O(1) block reads when the segment's neighbourhood is free and
    O(log) per closed block met otherwise.
    """
    if a1 < a0:
        a0, b0, a1, b1 = a1, b1, a0, b0
    da = a1 - a0
    db = b1 - b0
    if da == 0:  # a point (db == 0 too: a is the major axis): _sweep's da == 0 band
        lo = (b0 - 1) // LATTICE
        hi = b0 // LATTICE
        s = (a0 - 1) // LATTICE
        e = a0 // LATTICE
        return (
            rect_closed(counts, s, e, lo, hi) if transposed else rect_closed(counts, lo, hi, s, e)
        )
    s = (a0 - 1) // LATTICE
    last = a1 // LATTICE
    run = last - s + 1
    while s <= last:
        e = min(s + run - 1, last)
        lo_s, hi_s = _band(a0, b0, a1, da, db, s)
        lo_e, hi_e = _band(a0, b0, a1, da, db, e)
        lo = min(lo_s, lo_e)
        hi = max(hi_s, hi_e)
        if transposed:
            closed = rect_closed(counts, s, e, lo, hi)
        else:
            closed = rect_closed(counts, lo, hi, s, e)
        if not closed:
            s = e + 1
            run *= 2
        elif e == s:
            return True
        else:
            run = (e - s + 1) // 2
    return False


@nb.njit(cache=True, **NO_REFCOUNT)
def segment_blocked_counts(
    counts: np.ndarray, x0: int, y0: int, x1: int, y1: int
) -> bool:  # pragma: no cover - compiled
    """:func:`uav_dispatch.sim.flight.segment_blocked` read from the grid's
    :func:`closed_counts` (the same answer, see :func:`_sweep_counts`).

    First one block read without a division: every square ``_sweep`` tests lies in the
    segment's bounding box of squares, ``(min - 1) // L .. max // L`` on both axes (its
    bands start at ``(b0 da - 1) // (da L) == (b0 - 1) // L`` and grow monotonically), so a
    free box means a free segment, the common case.
    """
    c0 = (min(x0, x1) - 1) // LATTICE
    c1 = max(x0, x1) // LATTICE
    r0 = (min(y0, y1) - 1) // LATTICE
    r1 = max(y0, y1) // LATTICE
    if not rect_closed(counts, r0, r1, c0, c1):
        return False
    if abs(x1 - x0) >= abs(y1 - y0):
        return _sweep_counts(counts, x0, y0, x1, y1, False)
    return _sweep_counts(counts, y0, x0, y1, x1, True)


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def _sees(
    counts: np.ndarray, width: int, px: int, py: int, cell: int
) -> bool:  # pragma: no cover - compiled
    """Whether the point sees the centre of ``cell``."""
    cx = (cell % width) * LATTICE + _HALF
    cy = (cell // width) * LATTICE + _HALF
    return not segment_blocked_counts(counts, px, py, cx, cy)


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def entry_table(
    grid: np.ndarray, counts: np.ndarray, px: int, py: int, table: np.ndarray,
    compact: np.ndarray, trow: int,
) -> tuple[float, int]:  # pragma: no cover - compiled  # fmt: skip
    """:func:`uav_dispatch.sim.flight.entry` with the distances read from table row ``trow``
    and the segment tests from ``counts`` (:func:`closed_counts`); the same scan, but

    - when the 3 x 3 block around the point's cell is free (one block read), no segment
      test: each segment to a centre of the block stays within half a cell of the point's
      cell, so the only closed squares it could meet are those 9;
    - a cell whose distance is not below the best is passed over without its ``hypot``: its
      value ``hypot / L + d`` rounds to at least ``d`` (rounding is monotone), so it cannot
      win (ties keep the first cell);
    - so is a cell whose value with the square root instead of ``hypot`` loses by a relative
      1e-9: the squares are exact (integers), the root is correctly rounded and libm's
      ``hypot`` within an ulp of the true length, so the two values differ by a few units in
      the last place and ``hypot``'s loses too (5.8 ``hypot`` calls per scan down to 3.4,
      counted over random flights on the paper's field).
    """
    width = grid.shape[1]
    r0 = py // LATTICE
    c0 = px // LATTICE
    free = not rect_closed(counts, r0 - 1, r0 + 1, c0 - 1, c0 + 1)
    best = np.inf
    best_cell = -1
    for r in range(r0 - 1, r0 + 2):
        for c in range(c0 - 1, c0 + 2):
            if not free and _closed(grid, r, c):
                continue
            d = np.float64(table[trow, compact[r * width + c]])
            if not d < best:  # also inf (unreachable)
                continue
            cx = c * LATTICE + _HALF
            cy = r * LATTICE + _HALF
            dx = float(px - cx)
            dy = float(py - cy)
            if math.sqrt(dx * dx + dy * dy) / LATTICE + d >= best * (1.0 + 1e-9):
                continue  # hypot's value loses too (see above)
            value = math.hypot(dx, dy) / LATTICE + d
            if value < best and (free or not segment_blocked_counts(counts, px, py, cx, cy)):
                best = value
                best_cell = r * width + c
    return best, best_cell


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def entry_memo(
    grid: np.ndarray, counts: np.ndarray, px: int, py: int, table: np.ndarray,
    compact: np.ndarray, trow: int, key: np.ndarray, value: np.ndarray, k: int,
) -> tuple[float, int]:  # pragma: no cover - compiled  # fmt: skip
    """:func:`entry_table`, remembered per UAV ``k``: ``key[k]`` is ``(px, py, trow, cell)``
    of its last call and ``value[k]`` its distance. A step asks twice for the same point and
    target (a busy UAV's head leg in the dispatch, then its observation; a chosen idle UAV's
    new target), a serving UAV every step; ``trow = -1`` in ``key`` forgets (a new field)."""
    if key[k, 2] == trow and key[k, 0] == px and key[k, 1] == py:
        return value[k], key[k, 3]
    d, cell = entry_table(grid, counts, px, py, table, compact, trow)
    key[k, 0] = px
    key[k, 1] = py
    key[k, 2] = trow
    key[k, 3] = cell
    value[k] = d
    return d, cell


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def hypot_within(dx: float, dy: float, r: float) -> bool:  # pragma: no cover - compiled
    """``math.hypot(dx, dy) <= r`` (``r >= 0``, finite arguments), calling ``hypot`` only
    near the edge (a sixth of the step was ``hypot``, by perf).

    The sum of squares and ``r * r`` are within a few units in the last place of the true
    squares, and libm's ``hypot`` within one of the true length, so a sum more than a
    relative 1e-9 below (above) ``r * r`` means ``hypot`` returns a value ``<= r`` (``> r``):
    the same answer, also where ``hypot`` and a square root of the sum differ in the last bit.
    """
    squares = dx * dx + dy * dy
    edge = r * r
    if squares < edge * (1.0 - 1e-9):
        return True
    if squares > edge * (1.0 + 1e-9):
        return False
    return math.hypot(dx, dy) <= r


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def hypot_at_least_one(dx: float, dy: float) -> float:  # pragma: no cover - compiled
    """``max(math.hypot(dx, dy), 1.0)``, without ``hypot`` inside the unit disc."""
    return 1.0 if hypot_within(dx, dy, 1.0) else math.hypot(dx, dy)


@nb.njit(cache=True, **NO_REFCOUNT)
def track_table(
    counts: np.ndarray, width: int, px: int, py: int, w: int, replan: bool, start: int,
    target: int, hops: np.ndarray, trow: int, reach: float,
) -> int:  # pragma: no cover - compiled  # fmt: skip
    """:func:`uav_dispatch.sim.flight.track_waypoint` with the next hops of table row
    ``trow`` (``hops[trow]`` is ``oracle.next_hops(target)``) and the segment tests from
    ``counts`` (:func:`closed_counts`)."""
    if replan or w < 0 or not _sees(counts, width, px, py, w):
        w = start
    if w < 0 or w == target:
        return w
    cx = (w % width) * LATTICE + _HALF
    cy = (w // width) * LATTICE + _HALF
    if hypot_within(float(px - cx), float(py - cy), reach * LATTICE):
        nxt_cell = hops[trow, w]
        if nxt_cell >= 0 and _sees(counts, width, px, py, nxt_cell):
            w = nxt_cell
    return w


@nb.njit(cache=True, **NO_REFCOUNT)
def advance_counts(
    counts: np.ndarray, pos: np.ndarray, actions: np.ndarray, step: np.ndarray,
    active: np.ndarray, goal: np.ndarray, seeking: np.ndarray, radius: float,
    separation: float, out: np.ndarray, request: np.ndarray, totals: np.ndarray,
) -> int:  # pragma: no cover - compiled  # fmt: skip
    """:func:`uav_dispatch.sim.flight.advance` with the moves' segment tests read from
    ``counts`` (:func:`closed_counts`); the same expressions in the same order."""
    r2 = (radius * LATTICE) ** 2
    for k in range(pos.shape[0]):
        _move_one(counts, pos, actions, step, active, k, out, request)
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


@nb.njit(cache=True, **NO_REFCOUNT)
def _move_one(
    counts: np.ndarray, pos: np.ndarray, actions: np.ndarray, step: np.ndarray,
    active: np.ndarray, k: int, out: np.ndarray, request: np.ndarray,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """``flight._move_one`` with :func:`segment_blocked_counts` (and its
    ``max(hypot(ax, ay), 1.0)`` without ``hypot`` inside the unit disc)."""
    ax = actions[k, 0]
    ay = actions[k, 1]
    scale = step[k] * LATTICE / hypot_at_least_one(ax, ay)
    x0 = pos[k, 0]
    y0 = pos[k, 1]
    x1 = x0
    y1 = y0
    if active[k]:
        x1 = x0 + np.int64(math.floor(ax * scale + 0.5))
        y1 = y0 + np.int64(math.floor(ay * scale + 0.5))
    request[k, 0] = x1
    request[k, 1] = y1
    for c in range(out.shape[1]):
        out[k, c] = 0.0
    if x1 == x0 and y1 == y0:
        return
    if segment_blocked_counts(counts, x0, y0, x1, y1):
        out[k, BLOCKED] = 1.0
        return
    pos[k, 0] = x1
    pos[k, 1] = y1
    out[k, MOVED] = math.hypot(x1 - x0, y1 - y0) / LATTICE
    unit = step[k] * LATTICE
    out[k, MOVE_X] = min(max((x1 - x0) / unit, -1.0), 1.0)
    out[k, MOVE_Y] = min(max((y1 - y0) / unit, -1.0), 1.0)


@nb.njit(cache=True, **NO_REFCOUNT)
def fill_neighbors_at(
    pos: np.ndarray, k: int, count: int, scale: float, out: np.ndarray, at: int, keyed: bool
) -> None:  # pragma: no cover - compiled
    """:func:`uav_dispatch.sim.flight.fill_neighbors` into ``out[at:]``, without its
    allocation (the kernels run without numba's reference counting, which cannot allocate):
    up to 4 neighbours in one pass, on integer keys where ``keyed`` (see
    :func:`exact_squares`; :func:`_fill_neighbors_keyed`) or else on floats
    (:func:`_fill_neighbors_few`), more by repeated scans (:func:`_fill_neighbors_many`)."""
    if count <= 4 and keyed:
        _fill_neighbors_keyed(pos, k, count, scale, out, at)
    elif count <= 4:
        _fill_neighbors_few(pos, k, count, scale, out, at)
    else:
        _fill_neighbors_many(pos, k, count, scale, out, at)


#: Bits of a UAV's index in :func:`_fill_neighbors_keyed`'s keys (so at most 1,024 UAVs).
_KEY_BITS = 10
_NO_KEY = np.iinfo(np.int64).max


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def exact_squares(height: int, width: int, k_count: int) -> bool:  # pragma: no cover
    """Whether :func:`_fill_neighbors_keyed` serves a fleet of ``k_count`` UAVs on a
    ``height x width`` field: every squared distance between two points of the field is
    below 2**53, so the float squares of ``flight.fill_neighbors`` are exact and order as
    the integers do, and a key (a square shifted by :data:`_KEY_BITS`, an index below
    ``2**_KEY_BITS - 1``) fits an int64 below :data:`_NO_KEY`. That holds where
    ``height**2 + width**2 < 8192``, 63 x 63 cells for a square field."""
    if height > 1024 or width > 1024 or k_count >= 1 << _KEY_BITS:
        return False  # (so the products below stay far from int64's range)
    h = height * LATTICE
    w = width * LATTICE
    return h * h + w * w < 1 << 53


@nb.njit(cache=True, **NO_REFCOUNT)
def _fill_neighbors_keyed(
    pos: np.ndarray, k: int, count: int, scale: float, out: np.ndarray, at: int
) -> None:  # pragma: no cover - compiled
    """:func:`fill_neighbors_at` for ``count <= 4`` where :func:`exact_squares`: each UAV's
    key is its squared distance shifted left by :data:`_KEY_BITS`, its index in the low
    bits, so the keys order as ``(distance, index)`` and the four least are kept by a chain
    of integer minima and maxima instead of float compares and selects (37 ns per UAV
    against 61 ns for :func:`_fill_neighbors_few`, 10 UAVs on 60 x 60, measured alone)."""
    a0 = a1 = a2 = a3 = _NO_KEY
    for j in range(pos.shape[0]):
        dx = pos[j, 0] - pos[k, 0]
        dy = pos[j, 1] - pos[k, 1]
        x = _NO_KEY if j == k else ((dx * dx + dy * dy) << _KEY_BITS) | j
        a0, x = min(a0, x), max(a0, x)
        a1, x = min(a1, x), max(a1, x)
        a2, x = min(a2, x), max(a2, x)
        a3 = min(a3, x)
    for n in range(count):
        key = a0 if n == 0 else a1 if n == 1 else a2 if n == 2 else a3
        best = -1 if key == _NO_KEY else key & ((1 << _KEY_BITS) - 1)
        _put_neighbor(pos, k, best, scale, out, at + 3 * n)


@nb.njit(cache=True, **NO_REFCOUNT)
def _fill_neighbors_few(
    pos: np.ndarray, k: int, count: int, scale: float, out: np.ndarray, at: int
) -> None:  # pragma: no cover - compiled
    """:func:`fill_neighbors_at` for ``count <= 4`` in one pass: the four nearest so far,
    sorted by ``(distance, index)``, in registers. Each UAV, met in index order (so after
    every kept one of its distance), goes where it is strictly nearer; the places below
    shift down. Four independent selects per place, no branch (1.4x faster on 10 UAVs than
    the scans of ``fill_neighbors``)."""
    d0 = d1 = d2 = d3 = np.inf
    j0 = j1 = j2 = j3 = -1
    for j in range(pos.shape[0]):
        if j == k:
            continue
        dx = float(pos[j, 0] - pos[k, 0])
        dy = float(pos[j, 1] - pos[k, 1])
        d = dx * dx + dy * dy
        t0, t1, t2, t3 = d < d0, d < d1, d < d2, d < d3
        d3, j3 = (d2, j2) if t2 else ((d, j) if t3 else (d3, j3))
        d2, j2 = (d1, j1) if t1 else ((d, j) if t2 else (d2, j2))
        d1, j1 = (d0, j0) if t0 else ((d, j) if t1 else (d1, j1))
        d0, j0 = (d, j) if t0 else (d0, j0)
    for n in range(count):
        best = j0 if n == 0 else j1 if n == 1 else j2 if n == 2 else j3
        _put_neighbor(pos, k, best, scale, out, at + 3 * n)


@nb.njit(cache=True, **NO_REFCOUNT)
def _fill_neighbors_many(
    pos: np.ndarray, k: int, count: int, scale: float, out: np.ndarray, at: int
) -> None:  # pragma: no cover - compiled
    """:func:`fill_neighbors_at` for any count, by ``count`` scans over the UAVs. The picks
    rise in the order of ``(distance, index)``, so the unused UAVs are those after the last
    pick in that order: no record of the used ones is needed."""
    last_d = -1.0  # (distance, index) of the last pick: every UAV comes after (-1, -1)
    last_j = -1
    for n in range(count):
        best = -1
        best_d = np.inf
        for j in range(pos.shape[0]):
            dx = float(pos[j, 0] - pos[k, 0])
            dy = float(pos[j, 1] - pos[k, 1])
            d = dx * dx + dy * dy
            after = d > last_d or (d == last_d and j > last_j)
            if j != k and after and d < best_d:
                best = j
                best_d = d
        _put_neighbor(pos, k, best, scale, out, at + 3 * n)
        last_d = best_d
        last_j = best


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def _put_neighbor(
    pos: np.ndarray, k: int, best: int, scale: float, out: np.ndarray, i: int
) -> None:  # pragma: no cover - compiled
    """One neighbour's ``dx, dy, 1`` at ``out[i:]`` (zeros when ``best`` is -1: none left)."""
    if best < 0:
        out[i] = out[i + 1] = out[i + 2] = 0.0
        return
    out[i] = (pos[best, 0] - pos[k, 0]) / scale
    out[i + 1] = (pos[best, 1] - pos[k, 1]) / scale
    out[i + 2] = 1.0


# ---------------------------------------------------------------------- one env's step
@nb.njit(cache=True, **NO_REFCOUNT)
def _set_target(e, k, cell, width, targets, goal, replan) -> None:  # pragma: no cover
    targets[e, k] = cell
    goal[e, k, 0] = (cell % width) * LATTICE + _HALF
    goal[e, k, 1] = (cell // width) * LATTICE + _HALF
    replan[e, k] = True


@nb.njit(cache=True, **NO_REFCOUNT)
def _events(
    e, grid, counts, table, compact, rows, speeds, fparams, iparams, pos, goal, targets, home,
    seeking,
    serving, replan, leg_new, serve_until, leg_plan, motion, totals, queue, costs, q_head,
    q_tail, counters, n_inc, inc_times, inc_cells, inc_service, inc_uav, inc_state,
    inc_reached, inc_legs, inc_offset, etas, ucells, ekey, evalue,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """``FlightState.handle_events``: arrivals, ends of service, then the incidents that
    arrived by now, dispatched by the oracle rule (``planner.rule.soonest``)."""
    width = grid.shape[1]
    k_count = pos.shape[1]
    t = counters[e, STEPS] * fparams[0]
    eps = fparams[3]
    for k in range(k_count):  # arrivals
        if motion[e, k, ARRIVED] != 0.0:
            i = queue[e, k, q_head[e, k]]
            inc_state[e, i] = REACHED
            inc_reached[e, i] = t
            dx = float(pos[e, k, 0] - goal[e, k, 0])
            dy = float(pos[e, k, 1] - goal[e, k, 1])
            inc_legs[e, i, 0] = totals[e, k, FLOWN_ON_LEG]
            inc_legs[e, i, 1] = leg_plan[e, k]
            # The residual |pos - goal| is taken in Python (metrics): its math.hypot and
            # libm's differ in the last bit.
            inc_offset[e, i, 0] = dx
            inc_offset[e, i, 1] = dy
            seeking[e, k] = False
            serving[e, k] = True
            serve_until[e, k] = t + inc_service[e, i]
    for k in range(k_count):  # ends of service
        if not (serving[e, k] and serve_until[e, k] <= t + eps):
            continue
        i = queue[e, k, q_head[e, k]]
        q_head[e, k] += 1
        inc_state[e, i] = DONE
        counters[e, FINISHED] += 1
        serving[e, k] = False
        if q_head[e, k] < q_tail[e, k]:
            cell = inc_cells[e, queue[e, k, q_head[e, k]]]
            _start_leg(e, k, cell, width, targets, goal, replan, seeking, totals, leg_new)
            continue
        if iparams[4]:
            home[e, k] = inc_cells[e, i]
        _set_target(e, k, home[e, k], width, targets, goal, replan)
    while counters[e, NEXT] < n_inc[e] and inc_times[e, counters[e, NEXT]] <= t + eps:
        i = counters[e, NEXT]
        _dispatch(
            e, i, t, grid, counts, table, compact, rows, speeds, fparams[4], pos, goal,
            targets, serving,
            replan, leg_new, serve_until, seeking, totals, queue, costs, q_head, q_tail,
            counters, inc_cells, inc_service, inc_uav, inc_state, etas[e], ucells[e], ekey[e],
            evalue[e],
        )  # fmt: skip
        counters[e, NEXT] += 1


@nb.njit(cache=True, **NO_REFCOUNT)
def _start_leg(
    e, k, cell, width, targets, goal, replan, seeking, totals, leg_new
) -> None:  # pragma: no cover
    _set_target(e, k, cell, width, targets, goal, replan)
    seeking[e, k] = True
    totals[e, k, FLOWN_ON_LEG] = 0.0
    leg_new[e, k] = True


@nb.njit(cache=True, **NO_REFCOUNT)
def _dispatch(
    e, i, t, grid, counts, table, compact, rows, speeds, tie_rtol, pos, goal, targets, serving,
    replan,
    leg_new, serve_until, seeking, totals, queue, costs, q_head, q_tail, counters, inc_cells,
    inc_service, inc_uav, inc_state, etas, ucells, ekey, evalue,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """``FlightState._dispatch`` of incident ``i`` with ``FlightState.dispatch_info``'s ETAs
    and the default dispatcher's choice (``OracleRule``: the soonest UAV, ties to the lowest)."""
    width = grid.shape[1]
    k_count = pos.shape[1]
    cell = inc_cells[e, i]
    trow = rows[cell]
    for k in range(k_count):
        if q_head[e, k] == q_tail[e, k]:  # idle: ready now, from its entry cell
            px, py = pos[e, k, 0], pos[e, k, 1]
            d, c = entry_memo(grid, counts, px, py, table, compact, trow, ekey, evalue, k)
            etas[k] = t + d / speeds[k]
            ucells[k] = c
            continue
        if serving[e, k]:
            r = serve_until[e, k]
        else:
            own = rows[targets[e, k]]
            px, py = pos[e, k, 0], pos[e, k, 1]
            head, _ = entry_memo(grid, counts, px, py, table, compact, own, ekey, evalue, k)
            r = t + head / speeds[k] + inc_service[e, queue[e, k, q_head[e, k]]]
        later = 0.0
        for j in range(q_head[e, k] + 1, q_tail[e, k]):
            later += costs[e, k, j]
        ready = r + later
        ucells[k] = inc_cells[e, queue[e, k, q_tail[e, k] - 1]]
        etas[k] = ready + _dist(table, compact, trow, ucells[k]) / speeds[k]
    best = etas[0]
    for k in range(1, k_count):
        best = min(best, etas[k])
    chosen = 0
    if math.isfinite(best):
        limit = best + tie_rtol * max(1.0, abs(best))
        for k in range(k_count):
            if etas[k] <= limit:
                chosen = k
                break
    k = chosen
    if not math.isfinite(etas[k]):
        inc_state[e, i] = DROPPED
        counters[e, FINISHED] += 1
        return
    inc_uav[e, i] = k
    inc_state[e, i] = QUEUED
    slot = q_tail[e, k]
    if slot > q_head[e, k]:
        leg = _dist(table, compact, trow, ucells[k]) / speeds[k]
        costs[e, k, slot] = leg + inc_service[e, i]
    else:
        costs[e, k, slot] = 0.0
    queue[e, k, slot] = i
    q_tail[e, k] = slot + 1
    if slot == q_head[e, k]:
        _start_leg(e, k, cell, width, targets, goal, replan, seeking, totals, leg_new)


@nb.njit(cache=True, **NO_REFCOUNT)
def _observe_env(
    e, grid, counts, padded, table, hops, compact, rows, speed_feature, fparams, iparams, pos,
    targets,
    seeking, serving, replan, leg_new, waypoint, phi, leg_plan, motion, obs, ekey, evalue,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """``FlightState.observe`` of env ``e``: ``obs[e]``, ``phi[e]``, the waypoint tracker and
    the planner distance of the legs that started this step."""
    height, width = grid.shape
    side = float(max(height, width)) * LATTICE
    reach = fparams[1]
    patch = iparams[1]
    n_neighbors = iparams[2]
    with_wp = iparams[3] != 0
    p = pos[e]
    keyed = exact_squares(height, width, p.shape[0])
    for k in range(p.shape[0]):
        px = p[k, 0]
        py = p[k, 1]
        trow = rows[targets[e, k]]
        d, start = entry_memo(grid, counts, px, py, table, compact, trow, ekey[e], evalue[e], k)
        phi[e, k] = d
        o = obs[e, k]
        _fill_base(grid, p, motion[e], speed_feature, targets[e], seeking[e], serving[e], k, d, o)
        j = len(flight.BASE_FEATURES)
        if with_wp:
            w = track_table(
                counts, width, px, py, waypoint[e, k], replan[e, k], start, targets[e, k], hops,
                trow, reach,
            )  # fmt: skip
            waypoint[e, k] = w
            o[j] = o[j + 1] = 0.0
            if w >= 0:
                dx = ((w % width) * LATTICE + _HALF - px) / LATTICE
                dy = ((w // width) * LATTICE + _HALF - py) / LATTICE
                shrink = hypot_at_least_one(dx, dy)
                o[j] = dx / shrink
                o[j + 1] = dy / shrink
            j += 2
        replan[e, k] = False
        fill_patch_padded(padded, py // LATTICE, px // LATTICE, patch, o, j)
        j += patch * patch
        fill_neighbors_at(p, k, n_neighbors, side, o, j, keyed)
        if leg_new[e, k]:
            leg_plan[e, k] = d
            leg_new[e, k] = False


@nb.njit(cache=True, **NO_REFCOUNT, inline="always")
def _events_due(
    e, fparams, motion, serving, serve_until, counters, n_inc, inc_times
) -> bool:  # pragma: no cover - compiled  # fmt: skip
    """Whether :func:`_events` has anything to do in env ``e``: an arrival, an end of service
    or an incident due (else its three loops change nothing, and the call, with its dozens
    of array arguments, is skipped)."""
    t = counters[e, STEPS] * fparams[0]
    eps = fparams[3]
    if counters[e, NEXT] < n_inc[e] and inc_times[e, counters[e, NEXT]] <= t + eps:
        return True
    for k in range(serving.shape[1]):
        if motion[e, k, ARRIVED] != 0.0 or (serving[e, k] and serve_until[e, k] <= t + eps):
            return True
    return False


@nb.njit(cache=True, **NO_REFCOUNT)
def _step_env(
    e, grids, counts, paddeds, tables, hops, compacts, row_maps, slot, step_len, speeds,
    speed_feature,
    fparams, iparams, pos, goal, targets, home, waypoint, seeking, serving, replan, leg_new,
    serve_until, phi, leg_plan, motion, request, totals, queue, costs, q_head, q_tail,
    counters, n_inc, inc_times, inc_cells, inc_service, inc_uav, inc_state, inc_reached,
    inc_legs, inc_offset, actions, obs, rewards, terminated, truncated, active, etas, ucells,
    ekey, evalue,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """``FleetEnv.step`` of env ``e``: move, events, observe, rewards and episode end."""
    g = slot[e]
    grid = grids[g]
    cnt = counts[g]
    table = tables[g]
    compact = compacts[g]
    rows = row_maps[g]
    k_count = pos.shape[1]
    for k in range(k_count):
        rewards[e, k] = phi[e, k]  # the potential distance before the step
        active[e, k] = not serving[e, k]
    counters[e, PAIRS] += advance_counts(
        cnt, pos[e], actions[e], step_len, active[e], goal[e], seeking[e], fparams[1],
        fparams[2], motion[e], request[e], totals[e],
    )  # fmt: skip
    counters[e, STEPS] += 1
    if _events_due(e, fparams, motion, serving, serve_until, counters, n_inc, inc_times):
        _events(
            e, grid, cnt, table, compact, rows, speeds, fparams, iparams, pos, goal, targets, home,
            seeking, serving, replan, leg_new, serve_until, leg_plan, motion, totals, queue,
            costs, q_head, q_tail, counters, n_inc, inc_times, inc_cells, inc_service, inc_uav,
            inc_state, inc_reached, inc_legs, inc_offset, etas, ucells, ekey, evalue,
        )  # fmt: skip
    _observe_env(
        e, grid, cnt, paddeds[g], table, hops[g], compact, rows, speed_feature, fparams,
        iparams, pos,
        targets, seeking, serving, replan, leg_new, waypoint, phi, leg_plan, motion, obs, ekey,
        evalue,
    )  # fmt: skip
    done = counters[e, FINISHED] == n_inc[e]
    terminated[e] = done
    truncated[e] = counters[e, STEPS] >= iparams[0]
    gamma, scale, bonus, blocked, conflict = (
        fparams[5],
        fparams[6],
        fparams[7],
        fparams[8],
        fparams[9],
    )
    for k in range(k_count):
        after = 0.0 if done else phi[e, k]
        m = motion[e, k]
        rewards[e, k] = (
            scale * (rewards[e, k] - gamma * after)
            + bonus * m[ARRIVED]
            - blocked * m[BLOCKED]
            - conflict * m[CONFLICT]
        )


#: Agents (envs x UAVs) from which ``parallel=None`` steps on threads. Measured with
#: ``uav_dispatch/tools/benchmarks/crossover.py`` (60x60, random actions, load average 0.9-1.1,
#: two runs): serial / parallel 1.3 at 12 agents, 1.4-1.9 at 80, 1.7-2.2 at 160 and 1.9-2.5 at
#: 320-2,560 as found; with the other core kept busy 0.34-1.39 at every size, as for every
#: threaded kernel here (no free core to gain). The switch sits where the idle gain is about 2x.
PARALLEL_MIN_AGENTS = 256


def _step_batch_impl(
    grids, counts, paddeds, tables, hops, compacts, row_maps, slot, step_len, speeds,
    speed_feature, fparams,
    iparams, pos, goal, targets, home, waypoint, seeking, serving, replan, leg_new,
    serve_until, phi, leg_plan, motion, request, totals, queue, costs, q_head, q_tail,
    counters, n_inc, inc_times, inc_cells, inc_service, inc_uav, inc_state, inc_reached,
    inc_legs, inc_offset, actions, obs, rewards, terminated, truncated, active, etas, ucells,
    ekey, evalue,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """One step of every env. Compiled twice (:func:`parallel_and_serial`): ``step_batch``
    in order, the serial path below :data:`PARALLEL_MIN_AGENTS` or with one thread (a parallel
    loop over a few envs costs more than it saves), and ``step_batch_parallel`` with the envs
    spread over numba's threads (each env writes only its own rows), bit-identical to it."""
    for e in nb.prange(pos.shape[0]):
        _step_env(
            e, grids, counts, paddeds, tables, hops, compacts, row_maps, slot, step_len, speeds,
            speed_feature, fparams, iparams, pos, goal, targets, home, waypoint, seeking, serving,
            replan, leg_new, serve_until, phi, leg_plan, motion, request, totals, queue, costs,
            q_head, q_tail, counters, n_inc, inc_times, inc_cells, inc_service, inc_uav,
            inc_state, inc_reached, inc_legs, inc_offset, actions, obs, rewards, terminated,
            truncated, active, etas, ucells, ekey, evalue,
        )  # fmt: skip


step_batch_parallel, step_batch = parallel_and_serial(_step_batch_impl, **NO_REFCOUNT)


@nb.njit(cache=True, **NO_REFCOUNT)
def observe_batch(
    envs, grids, counts, paddeds, tables, hops, compacts, row_maps, slot, speed_feature,
    fparams, iparams,
    pos, targets, seeking, serving, replan, leg_new, waypoint, phi, leg_plan, motion, obs, ekey,
    evalue,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """The observations of the envs ``envs`` (after their reset)."""
    for e in envs:
        g = slot[e]
        _observe_env(
            e, grids[g], counts[g], paddeds[g], tables[g], hops[g], compacts[g], row_maps[g],
            speed_feature,
            fparams, iparams, pos, targets, seeking, serving, replan, leg_new, waypoint, phi,
            leg_plan, motion, obs, ekey, evalue,
        )  # fmt: skip


@nb.njit(cache=True, **NO_REFCOUNT)
def reset_state(
    e, width, bases, times, cells, service, pos, goal, home, targets, replan, seeking, serving,
    motion, totals, leg_plan, leg_new, counters, q_head, q_tail, n_inc, inc_times, inc_cells,
    inc_service, inc_uav, inc_state, inc_reached, inc_legs, ekey,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """Env ``e``'s state at the start of an episode (``FlightState.reset``): the UAVs at the
    centres of their ``bases``, idle, heading home; the incidents ``times, cells, service``
    waiting; counters, queues and :func:`entry_memo`'s keys cleared (a regenerated field:
    its entries are new). One call instead of two dozen numpy writes (a reset was 179 us,
    135 us with it; numpy's draws are most of the rest)."""
    for k in range(bases.shape[0]):
        cell = bases[k]
        pos[e, k, 0] = goal[e, k, 0] = (cell % width) * LATTICE + _HALF
        pos[e, k, 1] = goal[e, k, 1] = (cell // width) * LATTICE + _HALF
        home[e, k] = targets[e, k] = cell
        replan[e, k] = True
        seeking[e, k] = serving[e, k] = leg_new[e, k] = False
        leg_plan[e, k] = 0.0
        for c in range(motion.shape[2]):
            motion[e, k, c] = 0.0
        for c in range(totals.shape[2]):
            totals[e, k, c] = 0.0
        q_head[e, k] = q_tail[e, k] = 0
        for c in range(ekey.shape[2]):
            ekey[e, k, c] = -1
    for c in range(counters.shape[1]):
        counters[e, c] = 0
    n_inc[e] = times.shape[0]
    for i in range(inc_uav.shape[1]):
        if i < times.shape[0]:
            inc_times[e, i] = times[i]
            inc_cells[e, i] = cells[i]
            inc_service[e, i] = service[i]
        inc_uav[e, i] = -1
        inc_state[e, i] = WAITING
        inc_reached[e, i] = np.nan
        for c in range(inc_legs.shape[2]):
            inc_legs[e, i, c] = np.nan


# ---------------------------------------------------------------------- the batch's state
class FlightBatch:
    """N fleets of one scenario, their state in ``(env, uav)`` arrays, stepped by
    :func:`step_batch` (the gym-free half of ``fleet_v0.vector_env``).

    Each env's episode is drawn exactly as :meth:`FlightState.reset
    <uav_dispatch.sim.flight_state.FlightState.reset>` draws it (the same calls on the same
    generator, the dispatcher seed included), so env ``i`` replays a single env's episodes.
    Only the default dispatcher (the oracle rule) exists here: it runs inside the kernel.

    Args:
        config: The scenario and the flight options.
        num_envs: N.
        params: The env's options the kernel needs: :data:`FLOAT_PARAMS` (but ``dt``,
            ``arrival_radius``, ``min_separation``, ``eps`` and ``tie_rtol``) and
            :data:`INT_PARAMS` (but ``stay``), by name.
        max_table_bytes: Refuse a batch whose distance and next-hop tables exceed this.
        parallel: Step on numba's threads (:func:`step_batch_parallel`): ``True``, ``False``,
            or ``None`` (default) for threads when the batch has at least
            :data:`PARALLEL_MIN_AGENTS` agents and more than one numba thread is set, decided at
            every step (so ``planner.threads.set_threads(1)`` makes it serial).

    Raises:
        ValueError: A field whose oracle has no all-pairs table, or tables above the cap.
    """

    def __init__(
        self,
        config: FlightConfig,
        num_envs: int,
        params: Mapping[str, float],
        max_table_bytes: int = MAX_TABLE_BYTES,
        parallel: bool | None = None,
    ) -> None:
        if parallel is not None and not isinstance(parallel, (bool, np.bool_)):
            raise TypeError(f"parallel must be True, False or None, got {parallel!r}")
        self.config = config
        self.parallel = None if parallel is None else bool(parallel)
        self.num_envs = n = num_envs
        self.max_table_bytes = max_table_bytes
        uavs = config.uavs
        k = uavs.n_uavs
        self.speeds = uavs.speed_array()
        self.step_len = self.speeds * config.dt
        self.speed_feature = self.speeds / self.speeds.max()
        values = {
            **params, "dt": config.dt, "arrival_radius": config.arrival_radius,
            "min_separation": config.min_separation, "eps": EVENT_EPS,
            "stay": config.after_service == "stay", "tie_rtol": 0.0,
        }  # fmt: skip
        self.fparams = np.array([float(values[name]) for name in FLOAT_PARAMS])
        self.iparams = np.array([int(values[name]) for name in INT_PARAMS], dtype=np.int64)
        self._pad = int(values["patch_size"]) // 2  # the frame of closed cells of paddeds
        i = config.incidents.n_incidents
        shapes: dict[str, tuple[tuple[int, ...], Any]] = {
            "pos": ((n, k, 2), np.int64), "goal": ((n, k, 2), np.int64),
            "targets": ((n, k), np.int64), "home": ((n, k), np.int64),
            "waypoint": ((n, k), np.int64), "seeking": ((n, k), np.bool_),
            "serving": ((n, k), np.bool_), "replan": ((n, k), np.bool_),
            "leg_new": ((n, k), np.bool_), "serve_until": ((n, k), np.float64),
            "phi": ((n, k), np.float64), "leg_plan": ((n, k), np.float64),
            "motion": ((n, k, 6), np.float64), "request": ((n, k, 2), np.int64),
            "totals": ((n, k, 4), np.float64), "queue": ((n, k, i), np.int64),
            "costs": ((n, k, i), np.float64), "q_head": ((n, k), np.int64),
            "q_tail": ((n, k), np.int64), "counters": ((n, 4), np.int64),
            "n_inc": ((n,), np.int64), "inc_times": ((n, i), np.float64),
            "inc_cells": ((n, i), np.int64), "inc_service": ((n, i), np.float64),
            "inc_uav": ((n, i), np.int64), "inc_state": ((n, i), np.int64),
            "inc_reached": ((n, i), np.float64), "inc_legs": ((n, i, 3), np.float64),
            "inc_offset": ((n, i, 2), np.float64),
        }  # fmt: skip
        self.state = {name: np.zeros(*shapes[name]) for name in STATE}
        self._scratch = (np.zeros((n, k), np.bool_), np.zeros((n, k)), np.zeros((n, k), np.int64))
        # entry_memo's key and value per UAV (trow -1: nothing remembered).
        self._memo = (np.full((n, k, 4), -1, np.int64), np.zeros((n, k)))
        self.fields: list[Field | None] = [None] * n
        self._samplers: list[IncidentSampler | None] = [None] * n
        self.slot = np.zeros(n, dtype=np.int64)
        self._world: tuple[Any, ...] | None = None  # regenerated: slots at the first reset
        if not config.field.regenerate:
            field = config.field.build()
            sampler = IncidentSampler(field, config.incidents)
            if sampler.sites is not None:
                self._world = _site_world(config, field, sampler.sites, max_table_bytes, self._pad)
            else:
                self._world = _world_tables(config, field, 1, max_table_bytes, pad=self._pad)
            self.fields = [field] * n
            self._samplers = [sampler] * n
            self.fparams[FLOAT_PARAMS.index("tie_rtol")] = self._world[3]

    # ------------------------------------------------------------------ episodes
    def reset_env(self, e: int, rng: np.random.Generator) -> None:
        """Draw env ``e``'s next episode from ``rng`` (as ``FlightState.reset``)."""
        config = self.config
        seeds = episode_seeds(rng)
        rng.integers(0, 2**63 - 1)  # FlightState.reset's dispatcher seed: keeps rng in step
        if config.field.regenerate:
            self._use_field(e, config.field.build(np.random.default_rng(seeds[0])))
        field = self.fields[e]
        sampler = self._samplers[e]
        assert field is not None and sampler is not None  # set above or in __init__
        bases = config.uavs.draw_bases(field, np.random.default_rng(seeds[1]))
        stream = sampler.draw(np.random.default_rng(seeds[2]))
        s = self.state
        reset_state(
            e, field.width, bases, stream.times, stream.cells, stream.service, s["pos"],
            s["goal"], s["home"], s["targets"], s["replan"], s["seeking"], s["serving"],
            s["motion"], s["totals"], s["leg_plan"], s["leg_new"], s["counters"], s["q_head"],
            s["q_tail"], s["n_inc"], s["inc_times"], s["inc_cells"], s["inc_service"],
            s["inc_uav"], s["inc_state"], s["inc_reached"], s["inc_legs"], self._memo[0],
        )  # fmt: skip

    def _use_field(self, e: int, field: Field) -> None:
        config = self.config
        config.uavs.check_field(field)
        self.fields[e] = field
        self._samplers[e] = IncidentSampler(field, config.incidents)
        if self._world is None:
            self._world = _world_tables(
                config, field, self.num_envs, self.max_table_bytes, e, self._pad
            )
            self.fparams[FLOAT_PARAMS.index("tie_rtol")] = self._world[3]
            self.slot[:] = np.arange(self.num_envs)
        else:
            _fill_slot(self._world, e, config, field)

    # ------------------------------------------------------------------ kernels
    def _world_arrays(self) -> tuple[np.ndarray, ...]:
        """``(grids, counts, paddeds, tables, hops, compacts, rows)``."""
        if self._world is None:
            raise RuntimeError("the batch has no field yet: reset every env first")
        grids, tables, hops, _, compacts, counts, paddeds, rows = self._world
        # The kernels only read the distance table. The site trees' table is read-only and the
        # others are not; numba compiles one specialisation per mutability, so every table is
        # handed over as a read-only view: one compile of each large kernel, not two.
        return grids, counts, paddeds, readonly_view(tables), hops, compacts, rows

    def step(self, actions: np.ndarray, obs: np.ndarray, rewards: np.ndarray,
             terminated: np.ndarray, truncated: np.ndarray) -> None:  # fmt: skip
        """One step of every env: velocity commands ``(N, K, 2)`` float64 (checked by the
        caller); writes the observations, rewards and episode ends in place."""
        args = (
            *self._world_arrays(), self.slot, self.step_len, self.speeds, self.speed_feature,
            self.fparams, self.iparams, *(self.state[name] for name in STATE), actions, obs,
            rewards, terminated, truncated, *self._scratch, *self._memo,
        )  # fmt: skip
        kernel = step_batch_parallel if self.uses_threads() else step_batch
        kernel(*args)

    def uses_threads(self) -> bool:
        """Whether the next :meth:`step` runs :func:`step_batch_parallel`."""
        if self.parallel is not None:
            return self.parallel
        agents = self.num_envs * self.speeds.shape[0]
        return not run_serially(agents, PARALLEL_MIN_AGENTS)

    def observe(self, envs: np.ndarray, obs: np.ndarray) -> None:
        """Observations of the envs ``envs`` (int64) into ``obs`` (after their reset)."""
        names = ("pos", "targets", "seeking", "serving", "replan", "leg_new", "waypoint", "phi",
                 "leg_plan", "motion")  # fmt: skip
        args = (
            envs, *self._world_arrays(), self.slot, self.speed_feature, self.fparams,
            self.iparams, *(self.state[name] for name in names), obs, *self._memo,
        )  # fmt: skip
        observe_batch(*args)

    def metrics(self, e: int) -> dict[str, Any]:
        """Env ``e``'s episode metrics (``FlightState.metrics``)."""
        s = self.state
        n_inc = int(s["n_inc"][e])
        steps = int(s["counters"][e, STEPS])
        legs = s["inc_legs"][e, :n_inc].copy()
        for i in np.flatnonzero(s["inc_state"][e, :n_inc] >= REACHED).tolist():
            legs[i, 2] = math.hypot(*s["inc_offset"][e, i]) / LATTICE
        return episode_metrics(
            s["inc_times"][e, :n_inc], s["inc_state"][e, :n_inc], s["inc_reached"][e, :n_inc],
            legs, s["totals"][e], int(s["counters"][e, PAIRS]), steps,
            steps * self.config.dt,
        )  # fmt: skip


def _oracle_tables(config: FlightConfig, field: Field) -> tuple[Any, np.ndarray, np.ndarray]:
    """``(oracle, distances (m, m) float32, next hops (m, n_cells) int16/32)`` of a field, read
    through the oracle's public queries (the same numbers the single env reads)."""
    oracle = routes_for_config(config.field, field).oracle
    if oracle.engine != "floyd_warshall":
        raise ValueError(
            f"fleet_v0.vector_env reads the all-pairs table, but field {field!r} uses the "
            f"{oracle.engine} engine (set field.engine to floyd_warshall, or use a field of at "
            "most 1,024 free cells when it is regenerated)"
        )
    free = field.free_cells
    table = np.stack([oracle.free_distances_to(int(c)) for c in free]).astype(np.float32)
    hops: np.ndarray = np.stack([oracle.next_hops(int(c)) for c in free]).astype(_hop_dtype(field))
    return oracle, table, hops


def _site_world(
    config: FlightConfig, field: Field, sites: np.ndarray, cap: int, pad: int
) -> tuple[Any, ...]:
    """The world of a fixed field with demand sites: the table is the site trees' float32
    distances (the sites and the fixed bases, one row each, no copy), the rows map a target
    cell to its tree, and the next hops are the trees' successors as cells (the single env's
    :meth:`SiteTrees.next_hops <uav_dispatch.planner.site_trees.SiteTrees.next_hops>`)."""
    if not isinstance(config.uavs.bases, tuple):
        raise ValueError(
            "fleet_v0.vector_env with incidents.sites needs fixed bases (a list of cells): "
            "a UAV flies home to its base, and a random base has no tree"
        )
    base = routes_for_config(config.field, field)
    routes = use_demand_sites(base, sites, config.uavs, config.field.cache_folder)
    (trees,) = routes.site_trees
    n_roots, n_cells = trees.sites.size, field.n_cells
    dtype = _hop_dtype(field)
    needed = n_roots * n_cells * np.dtype(dtype).itemsize
    if needed > cap:
        raise ValueError(
            f"fleet_v0.vector_env: {n_roots} site trees on the {field.height}x{field.width} "
            f"field need {needed / 1024**2:,.0f} MiB of next hops, above {cap / 1024**2:,.0f} MiB "
            "(use fewer sites)"
        )
    hops: np.ndarray = np.full((1, n_roots, n_cells), -1, dtype)
    free = field.free_cells
    for r in range(n_roots):  # one row at a time: no (roots x free) int64 temporary
        row = trees.next[r]
        ok = row != trees.unreached
        hops[0, r, free[ok]] = free[row[ok]]
    grids = field.obstacles.astype(np.uint8)[None]
    counts = closed_counts(field.obstacles)[None]
    paddeds = padded_grid(field.obstacles, pad)[None]
    compacts = routes.oracle.free_index[None, :].copy()
    rows = trees.row_of[None, :].copy()
    tie = float(routes.oracle.tie_rtol)
    return (grids, trees.dist[None], hops, tie, compacts, counts, paddeds, rows)


def _hop_dtype(field: Field) -> type:
    """int16 cells where they fit: half the memory traffic of the largest table."""
    return np.int16 if field.n_cells <= np.iinfo(np.int16).max else np.int32


def _world_tables(
    config: FlightConfig, field: Field, slots: int, cap: int, first: int = 0, pad: int = 0
) -> tuple[Any, ...]:
    """``(grids, tables, hops, tie_rtol, compacts, counts, paddeds)`` with ``slots`` slots
    (``paddeds``: :func:`padded_grid` with ``pad``), ``field`` in slot
    ``first`` (one slot: a fixed field; else one per env, rows up to ``n_cells``, each filled
    when its env draws its field)."""
    n_cells = field.n_cells
    m = field.n_free if slots == 1 else n_cells
    needed = slots * m * (m + n_cells) * 4
    if needed > cap:
        raise ValueError(
            f"fleet_v0.vector_env: {slots} field(s) of {field.height}x{field.width} need "
            f"{needed / 1024**2:,.0f} MiB of distance and next-hop tables, above "
            f"{cap / 1024**2:,.0f} MiB (use fewer envs or a smaller field)"
        )
    grids = np.zeros((slots, field.height, field.width), np.uint8)
    tables = np.full((slots, m, m), np.inf, np.float32)
    hops: np.ndarray = np.full((slots, m, n_cells), -1, _hop_dtype(field))
    compacts = np.full((slots, n_cells), -1, np.int64)
    counts = np.zeros((slots, field.height + 1, field.width + 1), np.int32)
    paddeds = np.ones((slots, field.height + 2 * pad, field.width + 2 * pad), np.uint8)
    # Rows of a slot's table are its compact cells: one map for rows and columns.
    world = (grids, tables, hops, 0.0, compacts, counts, paddeds, compacts)
    tie = _fill_slot(world, first, config, field)
    return (grids, tables, hops, tie, compacts, counts, paddeds, compacts)


def _fill_slot(world: tuple[Any, ...], e: int, config: FlightConfig, field: Field) -> float:
    """Write ``field``'s grid and tables into slot ``e``; returns the oracle's tie tolerance."""
    grids, tables, hops, _, compacts, counts, paddeds, _ = world
    if grids.shape[1:] != field.shape:
        raise ValueError(
            f"fleet_v0.vector_env: a regenerated field changed shape from {grids.shape[1:]} "
            f"to {field.shape}"
        )
    oracle, table, hop = _oracle_tables(config, field)
    m = table.shape[0]
    grids[e] = field.obstacles
    counts[e] = closed_counts(field.obstacles)
    paddeds[e] = padded_grid(field.obstacles, (paddeds.shape[1] - field.height) // 2)
    tables[e] = np.inf
    tables[e, :m, :m] = table
    hops[e] = -1
    hops[e, :m] = hop
    compacts[e] = oracle.free_index
    return float(oracle.tie_rtol)
