"""numba kernels of the simulator's hot path: one call each per dispatch decision.

Plain functions on arrays. A numpy op costs about a microsecond, and a decision needs a few
dozen of them on K-sized arrays, so the per-decision work (fleet ready state, ETAs, the
observation vector) is done in compiled loops instead. Each kernel's pure-Python original is
``kernel.py_func``; the tests check the compiled kernels against independent numpy twins
(``tests/test_sim.py``).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def ready_state(
    t: float,
    free_cell: np.ndarray,
    free_time: np.ndarray,
    bases: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    pending: np.ndarray,
    stop: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Where and when each UAV next becomes free, at decision time ``t``.

    Args:
        t: Decision time (non-decreasing between calls).
        free_cell, free_time: Cell and time at which each UAV's queued work ends (updated in
            place when a return home has finished by ``t``).
        bases: Base cells.
        plan_cells, plan_times: Row ``k``: the waypoints of UAV ``k``'s return home after its
            queued work and the times it reaches them (``plan_len[k]`` entries; 0: no return
            pending). ``plan_len`` is set to 0 in place when the return has finished.
        pending: Whether a return home follows UAV ``k``'s queued work; its plan may not be
            computed yet (``plan_len[k] == 0``). Cleared in place when the return is over.
        stop: Output: the index of the waypoint where a returning UAV becomes free; -1 for a
            UAV that is not on its way home; -2 for one whose return needs its plan first.

    Returns:
        ``(cells, ready, missing)``: int64 and float64 arrays of length K, and the number of
        UAVs marked -2 in ``stop`` (the caller plans their returns and calls again).
    """
    k_count = free_cell.size
    cells = np.empty(k_count, dtype=np.int64)
    ready = np.empty(k_count, dtype=np.float64)
    missing = 0
    for k in range(k_count):
        stop[k] = -1
        n = plan_len[k]
        if free_time[k] > t:
            cells[k] = free_cell[k]
            ready[k] = free_time[k]
        elif n > 0:
            j = 0
            while j < n and plan_times[k, j] < t:
                j += 1
            if j < n - 1 or (j == n - 1 and plan_times[k, j] > t):
                cells[k] = plan_cells[k, j]
                ready[k] = max(plan_times[k, j], t)
                stop[k] = j
            else:  # home: the return is over
                free_cell[k] = bases[k]
                free_time[k] = plan_times[k, n - 1]
                plan_len[k] = 0
                pending[k] = False
                cells[k] = bases[k]
                ready[k] = t
        elif pending[k]:
            stop[k] = -2
            missing += 1
            cells[k] = free_cell[k]
            ready[k] = t
        else:
            cells[k] = free_cell[k]
            ready[k] = t
    return cells, ready, missing


@numba.njit(cache=True)
def gather_distances(row: np.ndarray, index: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Distances ``row[index[cells]]`` as float64 (one table row, K cells)."""
    out = np.empty(cells.size, dtype=np.float64)
    for k in range(cells.size):
        out[k] = np.float64(row[index[cells[k]]])
    return out


@numba.njit(cache=True)
def decision_features(
    xy: np.ndarray,
    cells: np.ndarray,
    ready: np.ndarray,
    etas: np.ndarray,
    t: float,
    tau: float,
    speed_feature: np.ndarray,
    with_eta: bool,
    incident: int,
    progress: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flat observation vector, the idle flags and the action mask of one decision.

    Per UAV ``x, y, wait, speed, idle[, eta]`` then ``incident_x, incident_y, progress``
    (see :class:`~uav_dispatch.envs.dispatch_env.DispatchEnv`); durations ``d`` enter as
    ``d / (d + tau)``, an unreachable ETA as -1. ``incident < 0``: no incident (x, y = 0).
    The mask is ``etas < inf``, or all true when no UAV can reach the incident.
    """
    k_count = cells.size
    f = 6 if with_eta else 5
    vector = np.empty(k_count * f + 3, dtype=np.float32)
    idle = np.empty(k_count, dtype=np.bool_)
    mask = np.empty(k_count, dtype=np.bool_)
    decision_features_into(
        vector, idle, mask, xy, cells, ready, etas, t, tau, speed_feature, with_eta, incident,
        progress,
    )  # fmt: skip
    return vector, idle, mask


@numba.njit(cache=True)
def decision_features_into(
    vector: np.ndarray,
    idle: np.ndarray,
    mask: np.ndarray,
    xy: np.ndarray,
    cells: np.ndarray,
    ready: np.ndarray,
    etas: np.ndarray,
    t: float,
    tau: float,
    speed_feature: np.ndarray,
    with_eta: bool,
    incident: int,
    progress: float,
) -> None:
    """:func:`decision_features` written into given arrays (one row of a batch: the vector
    env's kernel and the single env share this code, so their observations are equal)."""
    k_count = cells.size
    f = 6 if with_eta else 5
    any_reachable = False
    for k in range(k_count):
        o = k * f
        cell = cells[k]
        vector[o] = xy[cell, 0]
        vector[o + 1] = xy[cell, 1]
        wait = ready[k] - t
        vector[o + 2] = wait / (wait + tau)
        vector[o + 3] = speed_feature[k]
        idle[k] = ready[k] <= t
        vector[o + 4] = 1.0 if idle[k] else 0.0
        mask[k] = etas[k] < np.inf
        any_reachable = any_reachable or mask[k]
        if with_eta:
            eta = etas[k] - t
            vector[o + 5] = eta / (eta + tau) if mask[k] else -1.0
    if not any_reachable:
        mask[:] = True
    o = k_count * f
    vector[o] = xy[incident, 0] if incident >= 0 else 0.0
    vector[o + 1] = xy[incident, 1] if incident >= 0 else 0.0
    vector[o + 2] = progress


@numba.njit(cache=True)
def path_lengths(cells: np.ndarray, width: int, total: float) -> np.ndarray:
    """Cumulative centre-to-centre length along a path of cells (float64, starts at 0).

    The last entry is set to ``total`` (the planner's distance, possibly float32-rounded) so
    that the time to fly the path equals the distance the ETAs were computed with.
    """
    n = cells.size
    out = np.zeros(n, dtype=np.float64)
    for i in range(1, n):
        dr = cells[i] // width - cells[i - 1] // width
        dc = cells[i] % width - cells[i - 1] % width
        out[i] = out[i - 1] + np.sqrt(dr * dr + dc * dc)
    if n > 1:
        out[n - 1] = total
    return out
