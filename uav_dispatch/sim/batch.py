"""The batched dispatch simulator: N episodes stepped by one compiled call.

:func:`step_batch` does for every episode of a batch what
:meth:`~uav_dispatch.sim.simulator.DispatchSimulator.decide` and
:meth:`~uav_dispatch.sim.timelines.UavTimelines.ready_state` do for one: queue the pending
incident on the chosen UAV, advance to the next arrival, compute where and when each UAV next
becomes free, the distances to the new incident (a gather from the all-pairs table), the ETAs,
the observation vector and the action mask (:func:`~uav_dispatch.sim.kernels.
decision_features_into`, the single env's own code). Each episode's ``mode`` says what to do:
:data:`STEP` (decide and advance), :data:`START` (prepare the first decision of an episode
the caller has just reset) or :data:`SKIP` (leave it alone).

State per UAV is ``free_cell``, ``free_time`` and ``pending`` (a return home follows the
queued work), plus the planned return. As in the single simulator a return is planned once,
at the first decision after the work ends (:func:`plan_return`: waypoints along the table's
next hops toward the base, with :func:`~uav_dispatch.sim.kernels.path_lengths`' arithmetic,
centre-to-centre lengths with the last one pinned to the table distance, so the times are bit
for bit the same) and scanned at each decision (:func:`scan_plan`); a return longer than the
plan buffer is walked again each time instead (:func:`return_state`, the same values). The slow
twins of this module are the single env (``tests/envs/test_dispatch_vector_env.py`` compares
whole trajectories) and, for :func:`return_state`, :func:`plan_return` and :func:`scan_plan`,
a plain-Python plan and scan of the return in the same test file.

Tables (float32 distances and int32 next hops over the free cells, as the oracle's
Floyd-Warshall engine holds them): distances to cell ``t`` of episode ``i``'s field
are row ``dist_offset[i] + target_row[f, t]`` of ``dist`` (``f = field_of[i]``), distances to
its UAV's base ``b`` row ``dist_offset[i] + home_row[f, b]`` of ``home``; the next hop of compact
cell ``u`` toward UAV ``k``'s base is ``hops[hop_row[i, k], u]``, a compact index. With an
all-pairs table ``target_row`` and ``home_row`` are the compact index and ``home`` is ``dist``;
with demand sites ``dist`` holds one tree per site and ``home`` one per base
(:mod:`uav_dispatch.planner.site_trees`), each row indexed by its own map.
"""

from __future__ import annotations

import numba
import numpy as np

from uav_dispatch.sim.kernels import decision_features_into

# error_model="numpy": no zero-division checks in the loops; every divisor is positive
# (speeds, ``wait + tau``, the stream length), so the floats are the same.

#: ``mode`` values of :func:`step_batch`.
STEP, START, SKIP = 0, 1, 2


@numba.njit(cache=True, error_model="numpy")
def return_state(
    t: float,
    cell: int,
    start: float,
    base: int,
    speed: float,
    total: float,
    hop: np.ndarray,
    compact: np.ndarray,
    free: np.ndarray,
    width: int,
) -> tuple[int, float, bool, float]:
    """Where and when a UAV on its way home (since ``start``, from ``cell``) becomes free.

    ``hop``: compact next hop toward ``base`` of every compact cell; ``total``: the table
    distance from ``cell`` to ``base``. Returns ``(ready_cell, ready_time, home, home_time)``:
    the first waypoint reached at or after ``t`` and when, or ``home`` (the return is over by
    ``t``; ``home_time`` is when it ended).
    """
    u = cell
    cumulative = 0.0
    for _ in range(free.size + 1):
        last = u == base
        time = start + (total if last else cumulative) / speed
        if time >= t:
            if not last or time > t:
                return u, max(time, t), False, 0.0
            return base, t, True, time
        if last:
            return base, t, True, time
        nxt = free[hop[compact[u]]]
        dr = nxt // width - u // width
        dc = nxt % width - u % width
        cumulative = cumulative + np.sqrt(dr * dr + dc * dc)
        u = nxt
    raise RuntimeError("next-hop table has a cycle")


@numba.njit(cache=True, error_model="numpy")
def plan_return(
    cell: int,
    start: float,
    base: int,
    speed: float,
    total: float,
    hop: np.ndarray,
    compact: np.ndarray,
    free: np.ndarray,
    width: int,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
) -> int:
    """Write a return home (waypoints and the times they are reached, as
    :func:`return_state` walks them) into ``plan_cells`` / ``plan_times``; returns the number
    of waypoints, or -1 when they do not fit (the caller then walks with
    :func:`return_state` at each decision)."""
    u = cell
    cumulative = 0.0
    for j in range(plan_cells.size):
        last = u == base
        plan_cells[j] = u
        plan_times[j] = start + (total if last else cumulative) / speed
        if last:
            return j + 1
        nxt = free[hop[compact[u]]]
        dr = nxt // width - u // width
        dc = nxt % width - u % width
        cumulative = cumulative + np.sqrt(dr * dr + dc * dc)
        u = nxt
    return -1


@numba.njit(cache=True, error_model="numpy")
def scan_plan(
    t: float, plan_cells: np.ndarray, plan_times: np.ndarray, n: int
) -> tuple[int, float, bool, float]:
    """:func:`return_state` read off a stored plan of ``n`` waypoints (the scan of
    :func:`uav_dispatch.sim.kernels.ready_state`)."""
    j = 0
    while j < n and plan_times[j] < t:
        j += 1
    if j < n - 1 or (j == n - 1 and plan_times[j] > t):
        return plan_cells[j], max(plan_times[j], t), False, 0.0
    return plan_cells[n - 1], t, True, plan_times[n - 1]


@numba.njit(cache=True, error_model="numpy")
def soonest_row(etas: np.ndarray, tie_rtol: float) -> int:
    """:func:`uav_dispatch.planner.rule.soonest` of one row (its twin, with the same
    arithmetic), 0 when no ETA is finite (the oracle policy's choice then)."""
    best = np.inf
    for k in range(etas.size):
        best = min(best, etas[k])
    if not best < np.inf:
        return 0
    limit = best + tie_rtol * max(1.0, abs(best))
    for k in range(etas.size):
        if etas[k] <= limit:
            return k
    return 0


@numba.njit(cache=True, error_model="numpy")
def _prepare(
    i: int,
    t: float,
    target: int,
    f: int,
    tables: tuple,
    speeds: np.ndarray,
    state: tuple,
) -> None:
    """The pending decision of episode ``i`` at time ``t`` for an incident at ``target``."""
    dist, dist_offset, target_row, home, home_row, hops, hop_row, compact, free = tables[:9]
    width = tables[11]
    bases, free_cell, free_time, pending, uav_cells, ready, dist_now, etas = state[:8]
    plan_cells, plan_times, plan_len = state[8], state[9], state[10]
    comp = compact[f]
    rows, homes = target_row[f], home_row[f]
    for k in range(speeds.size):
        if free_time[i, k] > t:
            uav_cells[i, k] = free_cell[i, k]
            ready[i, k] = free_time[i, k]
        elif pending[i, k]:
            base = bases[i, k]
            if plan_len[i, k] == 0:  # first look at this return: plan it once
                total = np.float64(home[dist_offset[i] + homes[base], comp[free_cell[i, k]]])
                plan_len[i, k] = plan_return(
                    free_cell[i, k], free_time[i, k], base, speeds[k], total,
                    hops[hop_row[i, k]], comp, free[f], width, plan_cells[i, k],
                    plan_times[i, k],
                )  # fmt: skip
            if plan_len[i, k] > 0:
                cell, when, at_home, home_time = scan_plan(
                    t, plan_cells[i, k], plan_times[i, k], plan_len[i, k]
                )
            else:  # longer than the plan buffer: walk it again
                total = np.float64(home[dist_offset[i] + homes[base], comp[free_cell[i, k]]])
                cell, when, at_home, home_time = return_state(
                    t, free_cell[i, k], free_time[i, k], base, speeds[k], total,
                    hops[hop_row[i, k]], comp, free[f], width,
                )  # fmt: skip
            if at_home:
                free_cell[i, k] = base
                free_time[i, k] = home_time
                pending[i, k] = False
                plan_len[i, k] = 0
            uav_cells[i, k] = cell
            ready[i, k] = when
        else:
            uav_cells[i, k] = free_cell[i, k]
            ready[i, k] = t
    for k in range(speeds.size):
        if target < 0:
            dist_now[i, k] = np.inf
        else:
            d = dist[dist_offset[i] + rows[target], comp[uav_cells[i, k]]]
            dist_now[i, k] = np.float64(d)
        etas[i, k] = ready[i, k] + dist_now[i, k] / speeds[k]


@numba.njit(cache=True, error_model="numpy")
def step_batch(
    mode: np.ndarray,
    actions: np.ndarray,
    tables: tuple,
    fleet: tuple,
    streams: tuple,
    episode: tuple,
    logs: tuple,
    out: tuple,
) -> None:
    """Decide the pending incident of every episode in mode :data:`STEP` (UAV
    ``actions[i]``) and advance it to its next incident; prepare the first decision of those
    in mode :data:`START`; skip those in mode :data:`SKIP`.

    Args:
        mode: int8 ``(N,)``: :data:`STEP`, :data:`START` or :data:`SKIP` per episode.
        actions: int64 ``(N,)``, valid UAV indices (checked by the caller).
        tables: ``(dist, dist_offset, target_row, home, home_row, hops, hop_row, compact,
            free, field_of, xy, width)`` (see the module docstring).
        fleet: ``(speeds, speed_feature, returns, with_eta, tau, reward_scale, drop_penalty,
            tie_rtol)``.
        streams: ``(times, cells, service)``, ``(N, n)`` each.
        episode: ``(bases, free_cell, free_time, pending, uav_cells, ready, dist_now, etas,
            index, time, incident, plan_cells, plan_times, plan_len)``, updated in place
            (``plan_*``: each UAV's planned return, ``(N, K, L)``; ``plan_len`` 0: none yet).
        logs: ``(response, flown, assigned)`` ``(N, n)``: per incident, updated in place.
        out: ``(obs, idle, mask, reward, terminated, response_time, dropped, oracle)``,
            written (``oracle``: :func:`soonest_row` of the new ETAs, 0 when none is finite).
    """
    field_of, xy = tables[9], tables[10]
    speeds, speed_feature, returns, with_eta, tau, reward_scale, drop_penalty, tie_rtol = fleet
    times, cells, service = streams
    (
        bases,
        free_cell,
        free_time,
        pending,
        uav_cells,
        ready,
        dist_now,
        etas,
        index,
        clock,
        incident,
        plan_cells,
        plan_times,
        plan_len,
    ) = episode
    response_log, flown_log, assigned_log = logs
    obs, idle, mask, reward, terminated, response_time, dropped, oracle = out
    state = (bases, free_cell, free_time, pending, uav_cells, ready, dist_now, etas,
             plan_cells, plan_times, plan_len)  # fmt: skip
    n = times.shape[1]
    for i in range(mode.size):
        if mode[i] == SKIP:
            continue
        f = field_of[i]
        reward[i] = 0.0
        response_time[i] = np.inf
        dropped[i] = False
        if mode[i] == START:
            t, target = times[i, 0], cells[i, 0]
        else:
            j = index[i]
            if j >= n:  # the caller resets finished episodes first; never read past a stream
                raise ValueError("step_batch: an episode has no incident left (reset it)")
            k = actions[i]
            d = dist_now[i, k]
            if d != np.inf:
                arrival = ready[i, k] + d / speeds[k]
                target = incident[i]
                free_cell[i, k] = target
                free_time[i, k] = arrival + service[i, j]
                pending[i, k] = returns and target != bases[i, k]
                plan_len[i, k] = 0
                response_time[i] = arrival - clock[i]
                response_log[i, j] = response_time[i]
                flown_log[i, j] = d
                assigned_log[i, j] = k
                reward[i] = -reward_scale * response_time[i]
            else:
                dropped[i] = True
                reward[i] = -drop_penalty
            index[i] = j + 1
            if j + 1 < n:
                t, target = times[i, j + 1], cells[i, j + 1]
            else:
                t, target = clock[i], -1
        clock[i] = t
        incident[i] = target
        _prepare(i, t, target, f, tables, speeds, state)
        terminated[i] = index[i] >= n
        decision_features_into(
            obs[i], idle[i], mask[i], xy, uav_cells[i], ready[i], etas[i], t, tau,
            speed_feature, with_eta, target, index[i] / n,
        )  # fmt: skip
        oracle[i] = soonest_row(etas[i], tie_rtol)


def readonly_view(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array`` (the array itself when it is read-only already); its
    owner can still write through ``array``."""
    if not array.flags.writeable:
        return array
    view = array.view()
    view.setflags(write=False)
    return view
