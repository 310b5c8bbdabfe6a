"""The hindsight optimum of a dispatch episode: the decision sequence that minimises its mean
response time knowing the whole incident stream, with a proven lower bound.

Works on a :class:`~uav_dispatch.sim.simulator.DispatchSimulator` just after ``reset`` (the
env-level entry point is :func:`uav_dispatch.policies.hindsight.solve_hindsight`). The episode
is compiled into arrays (:class:`HindsightProblem`): the incidents, every cell a UAV can become
free at (bases, incident cells, the waypoints of each incident's way home) and the planner
distances from those cells to every incident, read through the simulator's own
``routes.distances`` and ``routes.route``. A compiled transition (:func:`_ready`,
:func:`_assign`) then repeats the simulator's arithmetic operation for operation (FIFO queues,
service times, the return home interruptible at each waypoint, or ``stay``), so that response
times agree bit for bit (``tests/sim/test_hindsight.py`` checks it against the simulator).

Search (``docs/hindsight.md`` has the argument):

1. incumbent: the greedy (oracle) plan, improved by a window local search: every combination
   of the decisions of a window of ``w`` consecutive incidents (``K**w <= 1024``), the rest
   kept, each evaluated exactly to the episode's end; windows slide until no change helps;
2. bounds: an interval DP over the incidents (:func:`_dp_stage`; exact while its labels
   stay few, so it solves small episodes outright); on the episodes it does not solve,
   simulated annealing improves the incumbent (:mod:`uav_dispatch.sim.hindsight_anneal`:
   single reassignments and swaps anywhere in the episode, each evaluated exactly), then the
   Lagrangian relaxation of "each incident served once", whose per-UAV problems are solved
   exactly (:mod:`uav_dispatch.sim.hindsight_pricing`), raised by subgradient steps and
   column generation over the set partition's master LP, whose integer master also makes a
   plan (:mod:`uav_dispatch.sim.hindsight_columns`);
3. depth-first branch and bound over the compiled transition, children in bound then ETA
   order, pruned by a valid lower bound (:func:`_bound`): the cost so far plus, for every
   undecided incident, the smallest lower bound over its reachable UAVs of that UAV's
   response.

Decisions are restricted to the ``action_mask`` UAVs (those that can reach the incident): a
plan never drops an incident some UAV can reach, so the number of served incidents is the
same for every plan, and minimising the mean is minimising the sum. An incident no UAV can
reach is dropped by every plan (its decision is UAV 0, the oracle's choice).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

from uav_dispatch.sim.simulator import DispatchSimulator

#: Relative agreement of value and bound that makes a solve ``optimal``.
OPTIMAL_RTOL = 1e-9
#: Relative slack on planner distances in the bound's triangle-inequality term: the tables
#: hold float32 distances, whose triangle inequality holds only up to rounding.
DISTANCE_SLACK = 1e-5
#: Nodes the compiled search expands between two looks at the clock.
CHUNK_NODES = 20_000
#: Largest number of combinations of one local-search window.
WINDOW_COMBINATIONS = 1024
#: Share of the time left after the local search that the interval DP may take.
DP_SHARE = 0.05
#: Share of the time left after the annealing that the Lagrangian bound may take.
DUAL_SHARE = 0.85

Status = Literal["optimal", "gap"]


@dataclass(frozen=True)
class HindsightPlan:
    """The result of a hindsight solve.

    Attributes:
        actions: One UAV index per decision (the plan): replayed in ``Dispatch-v0`` from
            ``reset(seed=seed)`` it gives ``value`` exactly.
        value: The plan's ``mean_response_time`` (NaN when no incident can be served).
        lower_bound: A proven lower bound on the mean response time of every plan that serves
            each incident some UAV can reach.
        status: ``"optimal"`` when ``value`` and ``lower_bound`` agree within
            :data:`OPTIMAL_RTOL` (relative), else ``"gap"`` (the time limit ran out first).
        seconds: Wall time of the solve (compiling the episode included).
        nodes: Search nodes expanded (branch and bound) plus plans evaluated (local search).
        greedy_value: The greedy (oracle) plan's mean response time, for reference.
    """

    actions: list[int]
    value: float
    lower_bound: float
    status: Status
    seconds: float
    nodes: int
    greedy_value: float

    @property
    def gap(self) -> float:
        """``(value - lower_bound) / value`` (0 when optimal)."""
        if not self.value > 0:
            return 0.0
        return max(0.0, (self.value - self.lower_bound) / self.value)


# ---------------------------------------------------------------------- the episode as arrays
@dataclass(frozen=True, eq=False)
class HindsightProblem:
    """One episode compiled for the search (see the module docstring).

    Attributes:
        times, service: Arrival and service time of each incident, float64 ``(n,)``.
        inc: Index (into ``cells``) of each incident's cell, int64 ``(n,)``.
        cells: The cells a UAV can become free at, int64 ``(m,)``.
        dist: float64 ``(m, n)``: planner distance from ``cells[r]`` to incident ``j``.
        bases: Index of each UAV's base in ``cells``, int64 ``(K,)``.
        speeds: float64 ``(K,)``.
        returns: ``after_service == "return"``.
        mask: bool ``(n, K)``: UAV ``k`` can reach incident ``j``.
        plan_cells, plan_times: ``(K, n, L)``: the waypoints (indices into ``cells``) of UAV
            ``k``'s way home from incident ``i``'s cell and ``cumulative / speed`` at each, as
            the timelines compute them; ``plan_len`` ``(K, n)`` entries (0: none).
        served: Number of incidents some UAV can reach (every plan serves exactly these).
    """

    times: np.ndarray
    service: np.ndarray
    inc: np.ndarray
    cells: np.ndarray
    dist: np.ndarray
    bases: np.ndarray
    speeds: np.ndarray
    returns: bool
    mask: np.ndarray
    plan_cells: np.ndarray
    plan_times: np.ndarray
    plan_len: np.ndarray
    served: int

    @property
    def n(self) -> int:
        """Number of incidents."""
        return int(self.times.size)

    @property
    def k(self) -> int:
        """Number of UAVs."""
        return int(self.speeds.size)


def compile_problem(sim: DispatchSimulator) -> HindsightProblem:
    """The episode of ``sim`` (just after ``reset``) as :class:`HindsightProblem` arrays.

    Raises:
        RuntimeError: ``sim`` has not been reset, or has decided incidents already.
    """
    if sim.stream is None or sim.timelines is None or sim.routes is None:
        raise RuntimeError("call sim.reset() before compiling its episode")
    if sim.index != 0:
        raise RuntimeError(f"the episode must be at its start, {sim.index} incidents are decided")
    routes, stream, timelines = sim.routes, sim.stream, sim.timelines
    n, k = len(stream), timelines.n_uavs
    bases = timelines.bases.astype(np.int64)
    speeds = np.asarray(timelines.speeds, dtype=np.float64)
    incident_cells = stream.cells.astype(np.int64)
    index: dict[int, int] = {}

    def cell_index(cell: int) -> int:
        if cell not in index:
            index[cell] = len(index)
        return index[cell]

    for cell in bases.tolist() + incident_cells.tolist():
        cell_index(cell)
    # Reachability from the bases decides the mask (a UAV never leaves its base's component).
    base_cells = np.array(sorted(set(bases.tolist())), dtype=np.int64)
    reach = np.zeros((n, k), dtype=np.bool_)
    by_cell: dict[int, np.ndarray] = {}
    for j, cell in enumerate(incident_cells.tolist()):
        if cell not in by_cell:
            d = routes.distances(bases, cell)
            by_cell[cell] = np.isfinite(d)
        reach[j] = by_cell[cell]
    del base_cells
    routes_of: dict[tuple[int, int], tuple[list[int], np.ndarray]] = {}
    width = 1
    if timelines.returns:
        for kk in range(k):
            base = int(bases[kk])
            for j, cell in enumerate(incident_cells.tolist()):
                if not reach[j, kk] or cell == base or (cell, kk) in routes_of:
                    continue
                route = routes.route(cell, base)
                if route is None:  # pragma: no cover - reach says the base is reachable
                    continue
                path, cumulative = route
                routes_of[(cell, kk)] = ([cell_index(c) for c in path.tolist()], cumulative)
                width = max(width, path.size)
    plan_cells = np.zeros((k, n, width), dtype=np.int64)
    plan_times = np.zeros((k, n, width))
    plan_len = np.zeros((k, n), dtype=np.int64)
    for kk in range(k):
        for j, cell in enumerate(incident_cells.tolist()):
            found = routes_of.get((cell, kk))
            if found is None:
                continue
            path_index, cumulative = found
            size = len(path_index)
            plan_cells[kk, j, :size] = path_index
            # The timelines' plan_times are start + cumulative / speed: the division first.
            plan_times[kk, j, :size] = cumulative / speeds[kk]
            plan_len[kk, j] = size
    cells = np.array(list(index), dtype=np.int64)
    dist = np.empty((cells.size, n))
    columns: dict[int, np.ndarray] = {}
    for j, cell in enumerate(incident_cells.tolist()):
        if cell not in columns:
            columns[cell] = np.asarray(routes.distances(cells, cell), dtype=np.float64)
        dist[:, j] = columns[cell]
    inc = np.array([index[c] for c in incident_cells.tolist()], dtype=np.int64)
    return HindsightProblem(
        times=np.asarray(stream.times, dtype=np.float64),
        service=np.asarray(stream.service, dtype=np.float64),
        inc=inc,
        cells=cells,
        dist=dist,
        bases=np.array([index[int(b)] for b in bases.tolist()], dtype=np.int64),
        speeds=speeds,
        returns=bool(timelines.returns),
        mask=reach,
        plan_cells=plan_cells,
        plan_times=plan_times,
        plan_len=plan_len,
        served=int(reach.any(axis=1).sum()),
    )


# ---------------------------------------------------------------------- compiled transition
# A fleet state is four (K,) rows: free cell (index into cells), free time, whether a return
# home follows (0/1), and the incident whose way home that return follows.


@numba.njit(cache=True)
def _ready(
    t: float,
    fc: np.ndarray,
    ft: np.ndarray,
    pend: np.ndarray,
    plan: np.ndarray,
    bases: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
) -> None:
    """Where (``q``) and when (``r``) each UAV next becomes free at decision time ``t``; a
    finished return home is applied to the state in place (``kernels.ready_state``'s rules)."""
    for k in range(fc.size):
        if ft[k] > t:
            q[k] = fc[k]
            r[k] = ft[k]
        elif pend[k]:
            i = plan[k]
            n = plan_len[k, i]
            j = 0
            while j < n and ft[k] + plan_times[k, i, j] < t:
                j += 1
            if j < n - 1 or (j == n - 1 and ft[k] + plan_times[k, i, j] > t):
                q[k] = plan_cells[k, i, j]
                r[k] = max(ft[k] + plan_times[k, i, j], t)
            else:  # home: the return is over
                ft[k] = ft[k] + plan_times[k, i, n - 1]
                fc[k] = bases[k]
                pend[k] = 0
                q[k] = bases[k]
                r[k] = t
        else:
            q[k] = fc[k]
            r[k] = t


@numba.njit(cache=True)
def _assign(
    k: int,
    i: int,
    arrival: float,
    service: float,
    cell: int,
    returns: bool,
    bases: np.ndarray,
    fc: np.ndarray,
    ft: np.ndarray,
    pend: np.ndarray,
    plan: np.ndarray,
) -> None:
    """Queue incident ``i`` (at ``cell``) on UAV ``k``, which arrives at ``arrival``."""
    fc[k] = cell
    ft[k] = arrival + service
    pend[k] = 1 if (returns and cell != bases[k]) else 0
    plan[k] = i


@numba.njit(cache=True)
def _replay(
    actions: np.ndarray,
    times: np.ndarray,
    service: np.ndarray,
    inc: np.ndarray,
    dist: np.ndarray,
    bases: np.ndarray,
    speeds: np.ndarray,
    returns: bool,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    start: int,
    stop: int,
    fc: np.ndarray,
    ft: np.ndarray,
    pend: np.ndarray,
    plan: np.ndarray,
    responses: np.ndarray,
) -> float:
    """Apply ``actions[start:stop]`` from the state before incident ``start`` (changed in
    place); each response into ``responses`` (``inf``: dropped); returns the sum of the
    finite ones."""
    k_count = speeds.size
    q = np.empty(k_count, dtype=np.int64)
    r = np.empty(k_count)
    total = 0.0
    for i in range(start, stop):
        t = times[i]
        _ready(t, fc, ft, pend, plan, bases, plan_cells, plan_times, plan_len, q, r)
        k = actions[i]
        d = dist[q[k], i]
        if d == np.inf:
            responses[i] = np.inf
            continue
        arrival = r[k] + d / speeds[k]
        _assign(k, i, arrival, service[i], inc[i], returns, bases, fc, ft, pend, plan)
        responses[i] = arrival - t
        total += arrival - t
    return total


# ---------------------------------------------------------------------- the lower bound
@numba.njit(cache=True)
def static_bounds(
    times: np.ndarray,
    service: np.ndarray,
    inc: np.ndarray,
    dist: np.ndarray,
    bases: np.ndarray,
    speeds: np.ndarray,
    returns: bool,
    mask: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
) -> np.ndarray:
    """``S[k, d, j]`` (``d <= j``): a lower bound on UAV ``k``'s response to incident ``j``
    when the last incident queued on it before ``j`` is one of ``d .. j - 1`` (``inf`` for
    ``d == j``, an empty range).

    If that last incident is ``i``, UAV ``k`` is free at ``j``'s arrival ``t_j`` at a cell
    ``p`` of ``{cell of i} + waypoints of i's way home`` (``return``; only ``i``'s cell with
    ``stay``), no earlier than ``t_i + s_i + plan_time(p)`` (it arrives at ``i`` no earlier
    than ``t_i``, serves ``s_i``, then flies the way home) nor than ``t_j``: its response is at
    least ``max(t_j, t_i + s_i + plan_time(p)) + dist(p, j) / v_k - t_j``.
    """
    n = times.size
    k_count = speeds.size
    out = np.full((k_count, n + 1, n), np.inf)
    for k in range(k_count):
        for j in range(n):
            if not mask[j, k]:
                continue
            best = np.inf
            for i in range(j - 1, -1, -1):
                if mask[i, k]:
                    lo = times[i] + service[i]
                    m = np.inf
                    v = max(times[j], lo) + dist[inc[i], j] / speeds[k] - times[j]
                    m = min(m, v)
                    if returns:
                        for w in range(plan_len[k, i]):
                            v = (
                                max(times[j], lo + plan_times[k, i, w])
                                + dist[plan_cells[k, i, w], j] / speeds[k]
                                - times[j]
                            )
                            m = min(m, v)
                    best = min(best, m)
                out[k, i, j] = best
    return out


@numba.njit(cache=True)
def _bound(
    d0: int,
    fc: np.ndarray,
    ft: np.ndarray,
    pend: np.ndarray,
    plan: np.ndarray,
    times: np.ndarray,
    dist: np.ndarray,
    bases: np.ndarray,
    speeds: np.ndarray,
    mask: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    static: np.ndarray,
    slack: float,
) -> float:
    """A lower bound on the sum of the responses of incidents ``d0 ..`` from a fleet state at
    the decision of incident ``d0`` (not changed), for any later decisions.

    For incident ``j`` and UAV ``k`` able to reach it, ``k``'s response is at least
    ``max(A, min(E, S))``: ``A = r_k + dist(q_k, j) (1 - slack) / v_k - t_j`` from its ready
    point ``(q_k, r_k)`` at ``t_{d0}`` (it cannot be anywhere sooner than flying straight
    from there: triangle inequality), ``E`` its exact response if nothing more is queued on it
    before ``j``, ``S = static[k, d0, j]`` (:func:`static_bounds`) if something is. Each
    incident adds the smallest of these over its UAVs (none: dropped, 0).
    """
    n = times.size
    k_count = speeds.size
    if d0 >= n:
        return 0.0
    # Ready points now, from a copy (``_ready`` applies finished returns in place).
    fc2 = fc.copy()
    ft2 = ft.copy()
    pend2 = pend.copy()
    q = np.empty(k_count, dtype=np.int64)
    r = np.empty(k_count)
    _ready(times[d0], fc2, ft2, pend2, plan, bases, plan_cells, plan_times, plan_len, q, r)
    # E: each UAV left alone, its ready point at each later arrival, walked forward.
    total = 0.0
    qe = np.empty(k_count, dtype=np.int64)
    re = np.empty(k_count)
    for j in range(d0, n):
        t = times[j]
        _ready(t, fc2, ft2, pend2, plan, bases, plan_cells, plan_times, plan_len, qe, re)
        best = np.inf
        any_k = False
        for k in range(k_count):
            if not mask[j, k]:
                continue
            any_k = True
            a = r[k] + dist[q[k], j] * (1.0 - slack) / speeds[k] - t
            e = re[k] + dist[qe[k], j] / speeds[k] - t
            s = static[k, d0, j]
            low = max(a, min(e, s))
            if low < best:
                best = low
        if any_k:
            total += max(best, 0.0)
    return total


# ---------------------------------------------------------------------- branch and bound
@numba.njit(cache=True)
def _search(
    budget: int,
    depth0: int,
    times: np.ndarray,
    service: np.ndarray,
    inc: np.ndarray,
    dist: np.ndarray,
    bases: np.ndarray,
    speeds: np.ndarray,
    returns: bool,
    mask: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    static: np.ndarray,
    slack: float,
    rtol: float,
    s_fc: np.ndarray,
    s_ft: np.ndarray,
    s_pend: np.ndarray,
    s_plan: np.ndarray,
    g: np.ndarray,
    c_fc: np.ndarray,
    c_ft: np.ndarray,
    c_pend: np.ndarray,
    c_plan: np.ndarray,
    c_cost: np.ndarray,
    c_lb: np.ndarray,
    c_act: np.ndarray,
    c_count: np.ndarray,
    c_next: np.ndarray,
    path: np.ndarray,
    best: np.ndarray,
    best_actions: np.ndarray,
    pruned_low: np.ndarray,
) -> tuple[int, int]:
    """Depth-first branch and bound, resumable: runs ``budget`` expansions from the stack in
    the arrays (``depth0``: the depth on top, -1 when the search is over); returns
    ``(depth, expansions)``.

    Row ``d`` of ``s_*`` is the fleet state before deciding incident ``d`` and ``g[d]`` its
    cost so far; ``c_*[d, c]`` the children of that node (state after the decision), with
    their cost, bound and action, ``c_count[d]`` of them, ``c_next[d]`` the next to visit.
    ``best[0]`` is the incumbent's cost, ``best_actions`` its plan; ``pruned_low[0]`` the
    smallest bound of a node pruned within ``rtol`` of the incumbent (the proof's slack).
    """
    n = times.size
    k_count = speeds.size
    q = np.empty(k_count, dtype=np.int64)
    r = np.empty(k_count)
    depth = depth0
    expansions = 0
    while depth >= 0 and expansions < budget:
        if c_next[depth] < 0:
            # Expand: the children of the node at ``depth``, sorted by bound (then ETA).
            expansions += 1
            fc = s_fc[depth].copy()
            ft = s_ft[depth].copy()
            pend = s_pend[depth].copy()
            plan = s_plan[depth].copy()
            t = times[depth]
            _ready(t, fc, ft, pend, plan, bases, plan_cells, plan_times, plan_len, q, r)
            count = 0
            reachable = False
            for k in range(k_count):
                if mask[depth, k]:
                    reachable = True
            for k in range(k_count):
                if reachable and not mask[depth, k]:
                    continue
                if not reachable and k > 0:
                    break
                c_fc[depth, count] = fc
                c_ft[depth, count] = ft
                c_pend[depth, count] = pend
                c_plan[depth, count] = plan
                cost = 0.0
                if reachable:
                    arrival = r[k] + dist[q[k], depth] / speeds[k]
                    _assign(k, depth, arrival, service[depth], inc[depth], returns, bases,
                            c_fc[depth, count], c_ft[depth, count], c_pend[depth, count],
                            c_plan[depth, count])  # fmt: skip
                    cost = arrival - t
                c_cost[depth, count] = cost
                lb = g[depth] + cost
                lb += _bound(
                    depth + 1, c_fc[depth, count], c_ft[depth, count], c_pend[depth, count],
                    c_plan[depth, count], times, dist, bases, speeds, mask, plan_cells,
                    plan_times, plan_len, static, slack,
                )  # fmt: skip
                c_lb[depth, count] = lb
                c_act[depth, count] = k
                count += 1
            # Insertion sort of the few children by (bound, cost).
            for a in range(1, count):
                b = a
                while b > 0 and (
                    c_lb[depth, b] < c_lb[depth, b - 1]
                    or (
                        c_lb[depth, b] == c_lb[depth, b - 1]
                        and c_cost[depth, b] < c_cost[depth, b - 1]
                    )
                ):
                    _swap(depth, b, c_fc, c_ft, c_pend, c_plan, c_cost, c_lb, c_act)
                    b -= 1
            c_count[depth] = count
            c_next[depth] = 0
        c = c_next[depth]
        if c >= c_count[depth]:
            c_next[depth] = -1
            depth -= 1
            continue
        c_next[depth] = c + 1
        lb = c_lb[depth, c]
        threshold = best[0] - rtol * abs(best[0])
        if lb >= threshold:
            if lb < best[0]:
                pruned_low[0] = min(pruned_low[0], lb)
            # Sorted by bound: the rest are pruned too.
            for rest in range(c + 1, c_count[depth]):
                if c_lb[depth, rest] < best[0]:
                    pruned_low[0] = min(pruned_low[0], c_lb[depth, rest])
            c_next[depth] = c_count[depth]
            continue
        path[depth] = c_act[depth, c]
        cost = g[depth] + c_cost[depth, c]
        if depth + 1 == n:
            if cost < best[0]:
                best[0] = cost
                best_actions[:] = path
            continue
        s_fc[depth + 1] = c_fc[depth, c]
        s_ft[depth + 1] = c_ft[depth, c]
        s_pend[depth + 1] = c_pend[depth, c]
        s_plan[depth + 1] = c_plan[depth, c]
        g[depth + 1] = cost
        c_next[depth + 1] = -1
        depth += 1
    return depth, expansions


@numba.njit(cache=True)
def _swap(
    d: int,
    b: int,
    c_fc: np.ndarray,
    c_ft: np.ndarray,
    c_pend: np.ndarray,
    c_plan: np.ndarray,
    c_cost: np.ndarray,
    c_lb: np.ndarray,
    c_act: np.ndarray,
) -> None:
    """Swap children ``b - 1`` and ``b`` of depth ``d``."""
    a = b - 1
    for u in range(c_fc.shape[2]):
        c_fc[d, a, u], c_fc[d, b, u] = c_fc[d, b, u], c_fc[d, a, u]
        c_ft[d, a, u], c_ft[d, b, u] = c_ft[d, b, u], c_ft[d, a, u]
        c_pend[d, a, u], c_pend[d, b, u] = c_pend[d, b, u], c_pend[d, a, u]
        c_plan[d, a, u], c_plan[d, b, u] = c_plan[d, b, u], c_plan[d, a, u]
    c_cost[d, a], c_cost[d, b] = c_cost[d, b], c_cost[d, a]
    c_lb[d, a], c_lb[d, b] = c_lb[d, b], c_lb[d, a]
    c_act[d, a], c_act[d, b] = c_act[d, b], c_act[d, a]


@numba.njit(cache=True)
def _open_bound(
    depth: int, root: float, c_lb: np.ndarray, c_count: np.ndarray, c_next: np.ndarray
) -> float:
    """The smallest bound of the open nodes of the stack (depths ``0..depth``): the children
    not yet visited, and the top node itself while it is not expanded."""
    low = np.inf
    if c_next[depth] < 0:
        low = root if depth == 0 else c_lb[depth - 1, c_next[depth - 1] - 1]
    for d in range(depth + 1):
        start = max(c_next[d], 0)
        for c in range(start, c_count[d]):
            low = min(low, c_lb[d, c])
    return low


# ---------------------------------------------------------------------- local search
@numba.njit(cache=True)
def _window_search(
    actions: np.ndarray,
    width: int,
    times: np.ndarray,
    service: np.ndarray,
    inc: np.ndarray,
    dist: np.ndarray,
    bases: np.ndarray,
    speeds: np.ndarray,
    returns: bool,
    mask: np.ndarray,
    plan_cells: np.ndarray,
    plan_times: np.ndarray,
    plan_len: np.ndarray,
    start: int,
    stop: int,
) -> tuple[float, int]:
    """One pass of the window local search over window starts ``start .. stop - 1``: at each,
    every combination of the window's decisions (each UAV that can reach its incident) with
    the rest of ``actions`` kept, evaluated exactly; the best replaces ``actions`` in place.
    Returns the plan's cost and the number of plans evaluated."""
    n = times.size
    k_count = speeds.size
    responses = np.empty(n)
    # States before each incident along the current plan (recomputed after a change).
    fc0 = bases.copy()
    ft0 = np.zeros(k_count)
    pend0 = np.zeros(k_count, dtype=np.int64)
    plan0 = np.zeros(k_count, dtype=np.int64)
    best_cost = _replay(actions, times, service, inc, dist, bases, speeds, returns, plan_cells,
                        plan_times, plan_len, 0, n, fc0.copy(), ft0.copy(), pend0.copy(),
                        plan0.copy(), responses)  # fmt: skip
    evaluated = 1
    trial = actions.copy()
    choice = np.zeros(width, dtype=np.int64)
    for a in range(start, min(stop, n)):
        w = min(width, n - a)
        # State before incident a and the cost of the prefix.
        fc = fc0.copy()
        ft = ft0.copy()
        pend = pend0.copy()
        plan = plan0.copy()
        prefix = 0.0
        if a > 0:
            prefix = _replay(actions, times, service, inc, dist, bases, speeds, returns,
                             plan_cells, plan_times, plan_len, 0, a, fc, ft, pend, plan,
                             responses)  # fmt: skip
        # Options per window slot: the UAVs that can reach it (UAV 0 alone when none can).
        choice[:w] = 0
        trial[:] = actions
        while True:
            ok = True
            for s in range(w):
                i = a + s
                reachable = False
                for k in range(k_count):
                    if mask[i, k]:
                        reachable = True
                k = choice[s]
                if (reachable and not mask[i, k]) or (not reachable and k > 0):
                    ok = False
                trial[i] = k
            if ok:
                cost = prefix + _replay(trial, times, service, inc, dist, bases, speeds,
                                        returns, plan_cells, plan_times, plan_len, a,
                                        n, fc.copy(), ft.copy(), pend.copy(), plan.copy(),
                                        responses)  # fmt: skip
                evaluated += 1
                if cost < best_cost:
                    best_cost = cost
                    actions[a : a + w] = trial[a : a + w]
            # Next combination (odometer).
            s = 0
            while s < w:
                choice[s] += 1
                if choice[s] < k_count:
                    break
                choice[s] = 0
                s += 1
            if s == w:
                break
    return best_cost, evaluated


# ---------------------------------------------------------------------- interval DP bound
# A DP over the incidents in arrival order whose state is, per UAV, a code (0: idle at its
# base; 1 + i: its last incident is i, its free time F in an interval [lo, hi]; 1 + n + r:
# idle at cell r, ``stay``) and a lower bound on the cost so far. UAVs interact only through
# which incidents each one gets, so with exact intervals (width 0) this is the exact problem;
# labels of one code whose intervals lie within ``eps`` of each other are merged (interval
# hull, smallest cost), which relaxes it: the bound stays valid because every arrival is
# bounded over the whole interval (:func:`_arrival_range`).


@numba.njit(cache=True)
def _arrival_at(
    k: int, i: int, f: float, j: int, times: np.ndarray, inc: np.ndarray, dist: np.ndarray,
    bases: np.ndarray, speeds: np.ndarray, returns: bool, plan_cells: np.ndarray,
    plan_times: np.ndarray, plan_len: np.ndarray,
) -> float:  # fmt: skip
    """UAV ``k``'s exact arrival at incident ``j`` when its last incident is ``i``, finished
    at ``f`` (the transition's arithmetic: :func:`_ready` then ETA)."""
    t = times[j]
    v = speeds[k]
    if f > t:
        return f + dist[inc[i], j] / v
    if returns and inc[i] != bases[k]:
        n = plan_len[k, i]
        m = 0
        while m < n and f + plan_times[k, i, m] < t:
            m += 1
        if m < n - 1 or (m == n - 1 and f + plan_times[k, i, m] > t):
            return max(f + plan_times[k, i, m], t) + dist[plan_cells[k, i, m], j] / v
        return t + dist[bases[k], j] / v
    return t + dist[inc[i], j] / v


@numba.njit(cache=True)
def _arrival_range(
    k: int, i: int, lo: float, hi: float, j: int, times: np.ndarray, inc: np.ndarray,
    dist: np.ndarray, bases: np.ndarray, speeds: np.ndarray, returns: bool,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray,
) -> tuple[float, float]:  # fmt: skip
    """Smallest and largest arrival of UAV ``k`` at incident ``j`` over free times ``F`` in
    ``[lo, hi]`` after its last incident ``i``.

    The arrival is increasing in ``F`` on each piece where one waypoint ``m`` is the ready
    point (``F`` in ``[t_j - T_m, t_j - T_{m-1})``, ``T`` the plan times) and jumps at the
    piece ends, so the extremes are at ``lo``, ``hi`` and the piece ends inside the interval:
    from the right ``t_j + dist(w_m, j) / v``, from the left the next waypoint's value.
    """
    a_lo = _arrival_at(k, i, lo, j, times, inc, dist, bases, speeds, returns, plan_cells,
                       plan_times, plan_len)  # fmt: skip
    a_hi = _arrival_at(k, i, hi, j, times, inc, dist, bases, speeds, returns, plan_cells,
                       plan_times, plan_len)  # fmt: skip
    low = min(a_lo, a_hi)
    high = max(a_lo, a_hi)
    if hi > lo:
        t = times[j]
        v = speeds[k]
        if returns and inc[i] != bases[k]:
            n = plan_len[k, i]
            for m in range(n):
                b = t - plan_times[k, i, m]
                if lo < b <= hi:
                    low = min(low, t + dist[plan_cells[k, i, m], j] / v)
                    if m + 1 < n:
                        left = b + plan_times[k, i, m + 1] + dist[plan_cells[k, i, m + 1], j] / v
                        high = max(high, left)
        # Busy or idle at the incident: increasing in F, the ends suffice.
    scale = 1e-12 * (abs(low) + abs(high) + 1.0)
    return low - scale, high + scale


@numba.njit(cache=True)
def _dp_stage(
    j: int, t_next: float, eps: float, key_cap: int,
    comp: np.ndarray, lo: np.ndarray, hi: np.ndarray, cost: np.ndarray, count: int,
    times: np.ndarray, service: np.ndarray, inc: np.ndarray, dist: np.ndarray,
    bases: np.ndarray, speeds: np.ndarray, returns: bool, mask: np.ndarray,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray, radix: int,
    o_comp: np.ndarray, o_lo: np.ndarray, o_hi: np.ndarray, o_cost: np.ndarray,
    o_parent: np.ndarray, o_action: np.ndarray,
) -> int:  # fmt: skip
    """Labels after deciding incident ``j`` from ``count`` labels before it; returns how
    many (the ``o_*`` arrays hold at least ``count * K``)."""
    n = times.size
    k_count = speeds.size
    table = numba.typed.Dict.empty(key_type=numba.types.int64, value_type=numba.types.int64)
    chain = np.full(o_cost.size, -1, dtype=np.int64)
    out = 0
    reachable = False
    for k in range(k_count):
        if mask[j, k]:
            reachable = True
    c2 = np.empty(k_count, dtype=np.int64)
    lo2 = np.empty(k_count)
    hi2 = np.empty(k_count)
    for x in range(count):
        for k in range(k_count):
            if reachable and not mask[j, k]:
                continue
            if not reachable and k > 0:
                break
            c2[:] = comp[x]
            lo2[:] = lo[x]
            hi2[:] = hi[x]
            add = 0.0
            if reachable:
                code = comp[x, k]
                t = times[j]
                if code == 0:
                    a_lo = t + dist[bases[k], j] / speeds[k]
                    a_hi = a_lo
                elif code <= n:
                    a_lo, a_hi = _arrival_range(k, code - 1, lo[x, k], hi[x, k], j, times, inc,
                                                dist, bases, speeds, returns, plan_cells,
                                                plan_times, plan_len)  # fmt: skip
                else:
                    a_lo = t + dist[code - 1 - n, j] / speeds[k]
                    a_hi = a_lo
                c2[k] = 1 + j
                lo2[k] = a_lo + service[j]
                hi2[k] = a_hi + service[j]
                add = a_lo - t
            # Canonical codes at the next decision: certainly home, or idle where it stayed.
            for u in range(k_count):
                code = c2[u]
                if code < 1 or code > n:
                    continue
                i = code - 1
                if returns and inc[i] != bases[u]:
                    done = hi2[u] + plan_times[u, i, plan_len[u, i] - 1]
                    if done < t_next:
                        c2[u] = 0
                elif hi2[u] < t_next:
                    c2[u] = 0 if inc[i] == bases[u] else 1 + n + inc[i]
                if c2[u] != code:
                    lo2[u] = 0.0
                    hi2[u] = 0.0
            key = 0
            for u in range(k_count):
                key = key * radix + c2[u]
            new_cost = cost[x] + add
            # Merge into a label of the same code whose intervals stay within eps.
            head = -1
            if key in table:
                head = table[key]
            target = -1
            widest = np.inf
            length = 0
            y = head
            while y >= 0:
                length += 1
                width = 0.0
                for u in range(k_count):
                    if 1 <= c2[u] <= n:
                        width = max(width, max(hi2[u], o_hi[y, u]) - min(lo2[u], o_lo[y, u]))
                if width < widest:
                    widest = width
                    target = y
                y = chain[y]
            if target >= 0 and (widest <= eps or length >= key_cap):
                for u in range(k_count):
                    o_lo[target, u] = min(o_lo[target, u], lo2[u])
                    o_hi[target, u] = max(o_hi[target, u], hi2[u])
                if new_cost < o_cost[target]:
                    o_cost[target] = new_cost
                    o_parent[target] = x
                    o_action[target] = k
            else:
                o_comp[out] = c2
                o_lo[out] = lo2
                o_hi[out] = hi2
                o_cost[out] = new_cost
                o_parent[out] = x
                o_action[out] = k
                chain[out] = head
                table[key] = out
                out += 1
    return out


# ---------------------------------------------------------------------- driver
class HindsightSolver:
    """The search on one compiled episode
    (:func:`uav_dispatch.sim.hindsight_solve.solve_simulator` runs it).

    Args:
        problem: The episode.
    """

    def __init__(self, problem: HindsightProblem) -> None:
        self.p = problem
        p = problem
        self.static = static_bounds(
            p.times,
            p.service,
            p.inc,
            p.dist,
            p.bases,
            p.speeds,
            p.returns,
            p.mask,
            p.plan_cells,
            p.plan_times,
            p.plan_len,
        )

    def initial_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The fleet at time 0: idle at base."""
        k = self.p.k
        return (
            self.p.bases.copy(),
            np.zeros(k),
            np.zeros(k, dtype=np.int64),
            np.zeros(k, dtype=np.int64),
        )

    def responses(
        self, actions: np.ndarray | list[int], start_state: tuple | None = None
    ) -> np.ndarray:
        """Response time of each incident under ``actions`` (``inf``: dropped)."""
        p = self.p
        fc, ft, pend, plan = start_state or self.initial_state()
        out = np.full(p.n, np.inf)
        _replay(
            np.asarray(actions, dtype=np.int64),
            p.times,
            p.service,
            p.inc,
            p.dist,
            p.bases,
            p.speeds,
            p.returns,
            p.plan_cells,
            p.plan_times,
            p.plan_len,
            0,
            p.n,
            fc,
            ft,
            pend,
            plan,
            out,
        )
        return out

    def cost(self, actions: np.ndarray | list[int]) -> float:
        """Sum of the served responses of a plan."""
        values = self.responses(actions)
        return float(values[np.isfinite(values)].sum())

    def greedy(self) -> np.ndarray:
        """The oracle's plan: at each incident the first UAV with the smallest ETA."""
        p = self.p
        fc, ft, pend, plan = self.initial_state()
        q = np.empty(p.k, dtype=np.int64)
        r = np.empty(p.k)
        actions = np.zeros(p.n, dtype=np.int64)
        for i in range(p.n):
            _ready(
                p.times[i],
                fc,
                ft,
                pend,
                plan,
                p.bases,
                p.plan_cells,
                p.plan_times,
                p.plan_len,
                q,
                r,
            )
            etas = r + p.dist[q, i] / p.speeds
            k = int(np.argmin(etas))
            actions[i] = k
            if etas[k] < np.inf:
                _assign(
                    k,
                    i,
                    float(etas[k]),
                    float(p.service[i]),
                    int(p.inc[i]),
                    p.returns,
                    p.bases,
                    fc,
                    ft,
                    pend,
                    plan,
                )
        return actions

    def bound_after(self, prefix: list[int] | np.ndarray) -> float:
        """Lower bound on the sum of responses of every plan that starts with ``prefix``
        (mask UAVs only): its cost so far plus :func:`_bound` of the state it leads to."""
        p = self.p
        prefix = np.asarray(prefix, dtype=np.int64)
        fc, ft, pend, plan = self.initial_state()
        out = np.full(p.n, np.inf)
        d = prefix.size
        full = np.zeros(p.n, dtype=np.int64)
        full[:d] = prefix
        so_far = _replay(
            full,
            p.times,
            p.service,
            p.inc,
            p.dist,
            p.bases,
            p.speeds,
            p.returns,
            p.plan_cells,
            p.plan_times,
            p.plan_len,
            0,
            d,
            fc,
            ft,
            pend,
            plan,
            out,
        )
        return so_far + self._state_bound(d, fc, ft, pend, plan)

    def interval_bound(
        self, deadline: float, eps: float = 0.0, key_cap: int = 8, max_labels: int = 200_000
    ) -> tuple[float, np.ndarray | None, int]:
        """The interval DP's lower bound on the sum of responses and its witness plan (the
        path of the cheapest final label, a real plan), or ``(-inf, None, labels)`` when the
        radix of its codes overflows or the deadline passes. Merging widens (``eps`` doubles
        for the next incidents) while a stage holds more than ``max_labels`` labels."""
        p = self.p
        n, k = p.n, p.k
        radix = 1 + n + p.cells.size
        if radix**k >= 2**62:
            return -math.inf, None, 0
        comp = np.zeros((1, k), dtype=np.int64)
        lo = np.zeros((1, k))
        hi = np.zeros((1, k))
        cost = np.zeros(1)
        count = 1
        parents: list[np.ndarray] = []
        actions: list[np.ndarray] = []
        total = 0
        for j in range(n):
            if time.perf_counter() >= deadline:
                return -math.inf, None, total
            size = count * k
            o_comp = np.empty((size, k), dtype=np.int64)
            o_lo = np.empty((size, k))
            o_hi = np.empty((size, k))
            o_cost = np.empty(size)
            o_parent = np.empty(size, dtype=np.int64)
            o_action = np.empty(size, dtype=np.int64)
            t_next = float(p.times[j + 1]) if j + 1 < n else math.inf
            count = _dp_stage(
                j,
                t_next,
                eps,
                key_cap,
                comp,
                lo,
                hi,
                cost,
                count,
                p.times,
                p.service,
                p.inc,
                p.dist,
                p.bases,
                p.speeds,
                p.returns,
                p.mask,
                p.plan_cells,
                p.plan_times,
                p.plan_len,
                radix,
                o_comp,
                o_lo,
                o_hi,
                o_cost,
                o_parent,
                o_action,
            )
            total += count
            comp, lo, hi, cost = o_comp[:count], o_lo[:count], o_hi[:count], o_cost[:count]
            parents.append(o_parent[:count].copy())
            actions.append(o_action[:count].copy())
            if count > max_labels:
                eps = max(2.0 * eps, 1e-3)
        best = int(np.argmin(cost))
        plan = np.zeros(n, dtype=np.int64)
        x = best
        for j in range(n - 1, -1, -1):
            plan[j] = actions[j][x]
            x = int(parents[j][x])
        return float(cost[best]), plan, total

    def local_search(self, actions: np.ndarray, deadline: float) -> tuple[float, int]:
        """Window passes until no window improves the plan or the deadline; ``actions`` is
        improved in place. Returns its cost and the plans evaluated."""
        p = self.p
        width = max(1, math.floor(math.log(WINDOW_COMBINATIONS) / math.log(max(p.k, 2))))
        width = min(width, p.n)
        cost = self.cost(actions)
        evaluated = 0
        step = max(1, 64 // max(width, 1))
        while time.perf_counter() < deadline:
            before = cost
            for start in range(0, p.n, step):
                if time.perf_counter() >= deadline:
                    break
                cost, count = _window_search(
                    actions,
                    width,
                    p.times,
                    p.service,
                    p.inc,
                    p.dist,
                    p.bases,
                    p.speeds,
                    p.returns,
                    p.mask,
                    p.plan_cells,
                    p.plan_times,
                    p.plan_len,
                    start,
                    start + step,
                )
                evaluated += count
            if not cost < before:
                break
        return cost, evaluated

    def branch_and_bound(
        self, incumbent: np.ndarray, deadline: float
    ) -> tuple[np.ndarray, float, float, int, bool]:
        """Depth-first branch and bound from ``incumbent`` until done or ``deadline``.

        Returns ``(plan, cost, lower bound, expansions, finished)``.
        """
        p = self.p
        n, k = p.n, p.k
        fc0, ft0, pend0, plan0 = self.initial_state()
        s_fc = np.zeros((n + 1, k), dtype=np.int64)
        s_ft = np.zeros((n + 1, k))
        s_pend = np.zeros((n + 1, k), dtype=np.int64)
        s_plan = np.zeros((n + 1, k), dtype=np.int64)
        s_fc[0], s_ft[0], s_pend[0], s_plan[0] = fc0, ft0, pend0, plan0
        g = np.zeros(n + 1)
        c_fc = np.zeros((n + 1, k, k), dtype=np.int64)
        c_ft = np.zeros((n + 1, k, k))
        c_pend = np.zeros((n + 1, k, k), dtype=np.int64)
        c_plan = np.zeros((n + 1, k, k), dtype=np.int64)
        c_cost = np.zeros((n + 1, k))
        c_lb = np.zeros((n + 1, k))
        c_act = np.zeros((n + 1, k), dtype=np.int64)
        c_count = np.zeros(n + 1, dtype=np.int64)
        c_next = np.full(n + 1, -1, dtype=np.int64)
        path = np.zeros(n, dtype=np.int64)
        best_actions = incumbent.astype(np.int64).copy()
        best = np.array([self.cost(best_actions)])
        pruned_low = np.array([np.inf])
        root = self._root_bound()
        depth, total = 0, 0
        while depth >= 0:
            depth, count = _search(
                CHUNK_NODES,
                depth,
                p.times,
                p.service,
                p.inc,
                p.dist,
                p.bases,
                p.speeds,
                p.returns,
                p.mask,
                p.plan_cells,
                p.plan_times,
                p.plan_len,
                self.static,
                DISTANCE_SLACK,
                OPTIMAL_RTOL * 1e-3,
                s_fc,
                s_ft,
                s_pend,
                s_plan,
                g,
                c_fc,
                c_ft,
                c_pend,
                c_plan,
                c_cost,
                c_lb,
                c_act,
                c_count,
                c_next,
                path,
                best,
                best_actions,
                pruned_low,
            )
            total += count
            if depth >= 0 and time.perf_counter() >= deadline:
                break
        finished = depth < 0
        cost = float(best[0])
        if finished:
            lower = min(cost, float(pruned_low[0]))
        else:
            lower = min(cost, float(pruned_low[0]), _open_bound(depth, root, c_lb, c_count, c_next))
            lower = max(lower, min(root, cost))
        return best_actions, cost, lower, total, finished

    def _root_bound(self) -> float:
        fc, ft, pend, plan = self.initial_state()
        return self._state_bound(0, fc, ft, pend, plan)

    def _state_bound(
        self, d: int, fc: np.ndarray, ft: np.ndarray, pend: np.ndarray, plan: np.ndarray
    ) -> float:
        """:func:`_bound` of the fleet state ``(fc, ft, pend, plan)`` before incident ``d``."""
        p = self.p
        return float(
            _bound(
                d,
                fc,
                ft,
                pend,
                plan,
                p.times,
                p.dist,
                p.bases,
                p.speeds,
                p.mask,
                p.plan_cells,
                p.plan_times,
                p.plan_len,
                self.static,
                DISTANCE_SLACK,
            )
        )
