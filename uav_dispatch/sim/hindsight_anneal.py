"""Simulated annealing over hindsight plans: the upper bound of long episodes.

A plan is one UAV index per incident (mask UAVs only). A move changes one or two decisions:
*reassign* one incident to another UAV, or *swap* the UAVs of two incidents at most
:data:`SWAP_REACH` apart. Every move is evaluated exactly, by the compiled transition of
:mod:`uav_dispatch.sim.hindsight` from the cached state before the first changed decision.
The evaluation stops early where the changed plan's fleet state at a later decision equals
the cached one of the current plan (each UAV with the same queue and return, or idle at the
same cell): from there both plans run alike, so the rest of the cost is the cached rest.
A worse move is accepted with probability ``exp(-delta / T)``; the temperature ``T`` falls
geometrically over the run, and the best plan seen is returned.

The window local search of the solver changes a few consecutive decisions at a time; the
annealing changes decisions anywhere in the episode and walks through worse plans, which on
the 150-incident ``hotspots`` episodes gives plans about 8 % cheaper than the solver found
without it, at 30 s and at 60 s per episode (``docs/hindsight.md``, ``docs/baselines.md``).
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from uav_dispatch.sim.hindsight import HindsightProblem, _assign, _ready

#: Largest distance (in incidents) between the two decisions of a swap move.
SWAP_REACH = 10
#: Moves between two looks at the clock.
ANNEAL_CHUNK = 20_000
#: Share of the solve's time left after the interval DP that the annealing may take.
ANNEAL_SHARE = 0.5
#: Most annealing moves per incident of the episode (it stops sooner at its deadline).
ANNEAL_MOVES_PER_INCIDENT = 40_000
#: Start and end temperatures, in units of the greedy plan's mean response time.
ANNEAL_TEMPERATURES = (1.5, 1e-4)


@numba.njit(cache=True)
def _cached_state(
    s_fc: np.ndarray, s_ft: np.ndarray, s_pend: np.ndarray, s_plan: np.ndarray, i: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A copy of the cached fleet state at decision ``i``, to replay from."""
    return s_fc[i].copy(), s_ft[i].copy(), s_pend[i].copy(), s_plan[i].copy()


@numba.njit(cache=True)
def _fill_states(
    actions: np.ndarray, start: int, times: np.ndarray, service: np.ndarray, inc: np.ndarray,
    dist: np.ndarray, bases: np.ndarray, speeds: np.ndarray, returns: bool,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray,
    s_fc: np.ndarray, s_ft: np.ndarray, s_pend: np.ndarray, s_plan: np.ndarray,
    cum: np.ndarray,
) -> None:  # fmt: skip
    """Replay ``actions`` from decision ``start`` (whose row of the ``s_*`` arrays holds the
    state before its ``_ready``): row ``i`` gets the fleet state at decision ``i`` after
    ``_ready``, ``cum[i]`` the cost of the decisions before ``i``."""
    n = times.size
    fc, ft, pend, plan = _cached_state(s_fc, s_ft, s_pend, s_plan, start)
    q = np.empty(speeds.size, dtype=np.int64)
    r = np.empty(speeds.size)
    for i in range(start, n):
        _ready(times[i], fc, ft, pend, plan, bases, plan_cells, plan_times, plan_len, q, r)
        s_fc[i] = fc
        s_ft[i] = ft
        s_pend[i] = pend
        s_plan[i] = plan
        k = actions[i]
        d = dist[q[k], i]
        if d == np.inf:
            cum[i + 1] = cum[i]
            continue
        arrival = r[k] + d / speeds[k]
        _assign(k, i, arrival, service[i], inc[i], returns, bases, fc, ft, pend, plan)
        cum[i + 1] = cum[i] + (arrival - times[i])


@numba.njit(cache=True)
def _same_state(
    fc: np.ndarray, ft: np.ndarray, pend: np.ndarray, plan: np.ndarray, t: float,
    s_fc: np.ndarray, s_ft: np.ndarray, s_pend: np.ndarray, s_plan: np.ndarray, i: int,
) -> bool:  # fmt: skip
    """Whether the fleet state (after ``_ready`` at decision time ``t``) behaves exactly like
    row ``i`` of the cached states from here on: per UAV the same queue end and return, or
    idle at the same cell (a free time already past only says when it got there)."""
    for k in range(fc.size):
        if fc[k] != s_fc[i, k] or pend[k] != s_pend[i, k]:
            return False
        if pend[k] == 0 and ft[k] <= t and s_ft[i, k] <= t:
            continue
        if ft[k] != s_ft[i, k] or plan[k] != s_plan[i, k]:
            return False
    return True


@numba.njit(cache=True)
def _move_cost(
    actions: np.ndarray, start: int, last: int, times: np.ndarray, service: np.ndarray,
    inc: np.ndarray, dist: np.ndarray, bases: np.ndarray, speeds: np.ndarray, returns: bool,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray,
    s_fc: np.ndarray, s_ft: np.ndarray, s_pend: np.ndarray, s_plan: np.ndarray,
    cum: np.ndarray,
) -> float:  # fmt: skip
    """The cost of ``actions``, which differ from the cached plan only at decisions
    ``start .. last``: the cached cost before ``start``, the replay from there, and the cached
    rest from the first decision after ``last`` whose state equals the cached one."""
    n = times.size
    fc, ft, pend, plan = _cached_state(s_fc, s_ft, s_pend, s_plan, start)
    q = np.empty(speeds.size, dtype=np.int64)
    r = np.empty(speeds.size)
    total = cum[start]
    for i in range(start, n):
        t = times[i]
        _ready(t, fc, ft, pend, plan, bases, plan_cells, plan_times, plan_len, q, r)
        if i > last and _same_state(fc, ft, pend, plan, t, s_fc, s_ft, s_pend, s_plan, i):
            return total + (cum[n] - cum[i])
        k = actions[i]
        d = dist[q[k], i]
        if d == np.inf:
            continue
        arrival = r[k] + d / speeds[k]
        _assign(k, i, arrival, service[i], inc[i], returns, bases, fc, ft, pend, plan)
        total += arrival - t
    return total


@numba.njit(cache=True)
def _anneal(
    actions: np.ndarray, moves: int, temp_from: float, temp_to: float, reach: int, seed: int,
    times: np.ndarray, service: np.ndarray, inc: np.ndarray, dist: np.ndarray,
    bases: np.ndarray, speeds: np.ndarray, returns: bool, mask: np.ndarray,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray,
    best_actions: np.ndarray,
) -> float:  # fmt: skip
    """``moves`` annealing moves from ``actions`` (changed in place: the plan where the walk
    ends), the temperature falling geometrically from ``temp_from`` to ``temp_to``; the best
    plan seen goes into ``best_actions``. Returns its cost.
    """
    np.random.seed(seed)
    n = times.size
    k_count = speeds.size
    s_fc = np.empty((n + 1, k_count), dtype=np.int64)
    s_ft = np.zeros((n + 1, k_count))
    s_pend = np.zeros((n + 1, k_count), dtype=np.int64)
    s_plan = np.zeros((n + 1, k_count), dtype=np.int64)
    s_fc[0] = bases
    cum = np.zeros(n + 1)
    _fill_states(actions, 0, times, service, inc, dist, bases, speeds, returns, plan_cells,
                 plan_times, plan_len, s_fc, s_ft, s_pend, s_plan, cum)  # fmt: skip
    cost = cum[n]
    best = cost
    best_actions[:] = actions
    # Incidents with a choice: at least two UAVs can reach them.
    movable = mask.sum(axis=1) >= 2
    ratio = temp_to / temp_from
    for move in range(moves):
        i = np.random.randint(n)
        if not movable[i]:
            continue
        if np.random.random() < 0.5:
            k = np.random.randint(k_count)
            if k == actions[i] or not mask[i, k]:
                continue
            j = i
            old_i = actions[i]
            old_j = old_i
            actions[i] = k
        else:
            j = i + 1 + np.random.randint(reach)
            if j >= n:
                continue
            old_i = actions[i]
            old_j = actions[j]
            if old_i == old_j or not mask[i, old_j] or not mask[j, old_i]:
                continue
            actions[i] = old_j
            actions[j] = old_i
        trial = _move_cost(actions, i, j, times, service, inc, dist, bases, speeds, returns,
                           plan_cells, plan_times, plan_len, s_fc, s_ft, s_pend, s_plan,
                           cum)  # fmt: skip
        delta = trial - cost
        temp = temp_from * ratio ** (move / moves)
        if delta < 0.0 or np.random.random() < math.exp(-delta / temp):
            # Re-cache from the first changed decision; the replayed sum is the new cost.
            _fill_states(actions, i, times, service, inc, dist, bases, speeds, returns,
                         plan_cells, plan_times, plan_len, s_fc, s_ft, s_pend, s_plan,
                         cum)  # fmt: skip
            cost = cum[n]
            if cost < best:
                best = cost
                best_actions[:] = actions
        else:
            actions[i] = old_i
            actions[j] = old_j
    return best


def anneal(
    problem: HindsightProblem,
    actions: np.ndarray,
    deadline: float,
    *,
    seed: int = 0,
    scale: float = 1.0,
    temperatures: tuple[float, float] = ANNEAL_TEMPERATURES,
    max_moves: int | None = None,
) -> tuple[np.ndarray, float, int]:
    """Anneal from ``actions`` until ``deadline`` (``time.perf_counter()`` seconds) or
    ``max_moves`` moves (rounded up to whole chunks), whichever comes first.

    The run is cut into chunks of :data:`ANNEAL_CHUNK` moves; the temperature falls
    geometrically from ``temperatures[0] * scale`` to ``temperatures[1] * scale`` over the
    time, each chunk taking its part of that fall (``scale``: the greedy plan's mean
    response time makes the temperatures relative to the episode). ``seed`` fixes the moves:
    the run is reproducible for a given number of chunks.

    Returns ``(best plan, its cost, moves made)``; ``actions`` is not changed.
    """
    p = problem
    walk = np.array(actions, dtype=np.int64)
    best = walk.copy()
    chunk_best = walk.copy()
    if not (math.isfinite(scale) and scale > 0):
        scale = 1.0  # an episode whose greedy responses are all 0: any positive scale
    hot, cold = temperatures[0] * scale, temperatures[1] * scale
    budget = math.inf if max_moves is None else max(int(max_moves), 1)
    started = time.perf_counter()
    span = max(deadline - started, 1e-9)
    best_cost = math.inf
    moves = 0
    while moves == 0 or (time.perf_counter() < deadline and moves < budget):
        elapsed = time.perf_counter() - started
        # Progress through the fall: by time or by moves, whichever is further; a chunk
        # takes the share it is expected to use (its moves at the rate so far).
        done = min(max(elapsed / span, moves / budget), 1.0)
        rate = moves / elapsed if moves and elapsed > 0 else math.inf
        share = max(ANNEAL_CHUNK / rate / span, ANNEAL_CHUNK / budget)
        temp_from = hot * (cold / hot) ** done
        temp_to = hot * (cold / hot) ** min(done + share, 1.0)
        cost = _anneal(walk, ANNEAL_CHUNK, temp_from, temp_to, SWAP_REACH,
                          seed + moves // ANNEAL_CHUNK, p.times, p.service, p.inc, p.dist,
                          p.bases, p.speeds, p.returns, p.mask, p.plan_cells, p.plan_times,
                          p.plan_len, chunk_best)  # fmt: skip
        moves += ANNEAL_CHUNK
        if cost < best_cost:
            best_cost = cost
            best[:] = chunk_best
    return best, best_cost, moves
