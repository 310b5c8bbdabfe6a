"""The rollout policy's compiled branches: M sampled futures x C candidates of greedy dispatch.

:func:`greedy_rollouts` plays, for each future and candidate, the simulator's own transition
(:mod:`uav_dispatch.sim.timelines`: FIFO work, the interruptible return home along the
planner's path, the ready state of :func:`uav_dispatch.sim.kernels.ready_state`) on plain
arrays: the all-pairs distance table and, per base, the return route from every free cell,
both prepared once per field (:class:`RolloutTables`). Its slow twin is the policy's branch on a
:class:`~uav_dispatch.sim.simulator.DispatchSimulator` (``RolloutPolicy(compiled=False)``); the
tests check that both give the same costs to the last bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from uav_dispatch.sim import kernels


class RolloutTables(NamedTuple):
    """What :func:`greedy_rollouts` reads of a field and its bases.

    Attributes:
        table: The all-pairs distances between free cells (the oracle's, ``(F, F)``).
        compact: Cell -> its row of ``table`` (the oracle's ``free_index``).
        route_cells: ``(K, n_cells, L)`` int64: UAV ``k``'s return route from each cell to
            its base (the simulator's ``routes.route``), padded.
        route_cum: ``(K, n_cells, L)`` float64: the cumulative lengths along it.
        route_len: ``(K, n_cells)`` int64: its number of cells (0: unreachable).
    """

    table: np.ndarray
    compact: np.ndarray
    route_cells: np.ndarray
    route_cum: np.ndarray
    route_len: np.ndarray


def rollout_tables(routes, bases: np.ndarray) -> RolloutTables:
    """The tables of a Floyd-Warshall oracle's field for UAVs at ``bases``."""
    oracle = routes.oracle
    field = oracle.field
    free = field.free_cells
    table = np.stack([oracle.free_distances_to(int(c)) for c in free.tolist()])
    found = {}
    for k, base in enumerate(bases.tolist()):
        for cell in free.tolist():
            found[k, cell] = routes.route(cell, base)
    width = max((r[0].size for r in found.values() if r is not None), default=1)
    shape = (bases.size, field.n_cells, width)
    route_cells = np.zeros(shape, dtype=np.int64)
    route_cum = np.zeros(shape)
    route_len = np.zeros(shape[:2], dtype=np.int64)
    for (k, cell), route in found.items():
        if route is not None:
            n = route[0].size
            route_cells[k, cell, :n] = route[0]
            route_cum[k, cell, :n] = route[1]
            route_len[k, cell] = n
    return RolloutTables(table, oracle.free_index, route_cells, route_cum, route_len)


@numba.njit(cache=True)
def _plan_returns(
    stop, free_cell, free_time, plan_cells, plan_times, plan_len, speeds, route_cells,
    route_cum, route_len,
):  # fmt: skip
    """``UavTimelines._plan_return`` of every UAV marked -2 by ``ready_state``."""
    for k in range(stop.size):
        if stop[k] == -2:
            cell = free_cell[k]
            n = route_len[k, cell]
            start = free_time[k]
            for j in range(n):
                plan_cells[k, j] = route_cells[k, cell, j]
                plan_times[k, j] = start + route_cum[k, cell, j] / speeds[k]
            plan_len[k] = n


@numba.njit(cache=True)
def greedy_rollouts(
    free_cell: np.ndarray,
    free_time: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    pending: np.ndarray,
    bases: np.ndarray,
    speeds: np.ndarray,
    returns: bool,
    table: np.ndarray,
    compact: np.ndarray,
    route_cells: np.ndarray,
    route_cum: np.ndarray,
    route_len: np.ndarray,
    candidates: np.ndarray,
    etas: np.ndarray,
    incident: int,
    times: np.ndarray,
    cells: np.ndarray,
    service: np.ndarray,
    tie_rtol: float,
) -> np.ndarray:
    """float64 ``(M, C)``: per future ``m`` and candidate ``c``, the summed response times of
    the sampled incidents after giving the current one to ``candidates[c]``, all dispatched
    by the greedy rule.

    Args:
        free_cell, free_time, plan_cells, plan_times, plan_len, pending: The fleet at the
            decision (a timelines snapshot, after its ready state at the decision time;
            ``plan_*`` at least as wide as the routes).
        bases, speeds, returns: The UAVs (``returns``: ``after_service == "return"``).
        table, compact, route_cells, route_cum, route_len: :class:`RolloutTables`.
        candidates: UAVs that can reach the current incident.
        etas: Their arrival times at it (the decision's ETAs).
        incident: Its cell.
        times, cells: ``(M, H)``: the sampled incidents' absolute arrival times and cells.
        service: ``(M, H + 1)``: service times, column 0 the current incident's.
        tie_rtol: The greedy rule's tie tolerance.
    """
    n_futures, horizon = times.shape
    k_count = free_cell.size
    costs = np.zeros((n_futures, candidates.size))
    stop = np.empty(k_count, dtype=np.int64)
    dist = np.empty(k_count)
    for m in range(n_futures):
        for c in range(candidates.size):
            fc, ft = free_cell.copy(), free_time.copy()
            pc, pt = plan_cells.copy(), plan_times.copy()
            pl, pe = plan_len.copy(), pending.copy()
            k = candidates[c]
            fc[k] = incident
            ft[k] = etas[k] + service[m, 0]
            pl[k] = 0
            pe[k] = returns and incident != bases[k]
            total = 0.0
            for h in range(horizon):
                t = times[m, h]
                target = cells[m, h]
                rc, rr, missing = kernels.ready_state(t, fc, ft, bases, pc, pt, pl, pe, stop)
                if missing:
                    _plan_returns(stop, fc, ft, pc, pt, pl, speeds, route_cells, route_cum,
                                  route_len)  # fmt: skip
                    rc, rr, missing = kernels.ready_state(t, fc, ft, bases, pc, pt, pl, pe, stop)
                row = compact[target]
                best = np.inf
                for j in range(k_count):
                    dist[j] = np.float64(table[row, compact[rc[j]]])
                    best = min(best, rr[j] + dist[j] / speeds[j])
                if best == np.inf:
                    continue  # nobody can reach it: dropped, the fleet unchanged
                limit = best + tie_rtol * max(1.0, abs(best))
                chosen = 0
                for j in range(k_count):
                    if rr[j] + dist[j] / speeds[j] <= limit:
                        chosen = j
                        break
                arrival = rr[chosen] + dist[chosen] / speeds[chosen]
                total += arrival - t
                fc[chosen] = target
                ft[chosen] = arrival + service[m, h + 1]
                pl[chosen] = 0
                pe[chosen] = returns and target != bases[chosen]
            costs[m, c] = total
    return costs
