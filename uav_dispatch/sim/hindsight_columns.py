"""Column generation for the hindsight optimum: the linear relaxation of the set partition of
the incidents over per-UAV incident sets, and the Lagrangian bound at its duals.

A plan splits the servable incidents into one set per UAV, and its cost (the sum of the
responses) is ``sum_k cost_k(S_k)``, what each UAV alone pays to serve its set in arrival
order (UAVs interact only through the split). A *column* is one such ``(k, S)`` with its exact
cost. The master LP over a pool of columns::

    min sum_c cost_c x_c   s.t.  sum_{c covers j} x_c = 1   (each servable incident j)
                                 sum_{c of UAV k} x_c <= 1  (each UAV: one set, or none)
                                 x >= 0

gives duals ``pi`` (incidents) and ``mu`` (UAVs). Pricing looks for a column of negative
reduced cost ``cost_k(S) - pi(S) - mu_k`` with a beam DP over exact one-UAV labels
(:func:`_price_columns`; a heuristic: it keeps a few labels per code and drops the rest, so
every column it returns is a real set whose cost is then recomputed by the compiled one-UAV
transition, :func:`_uav_costs`).

The bound never relies on the pricing being exact: for any ``pi``,
``L(pi) = sum_j pi_j + sum_k min_S (cost_k(S) - pi(S))`` is a lower bound on every plan
(``docs/hindsight.md``), and the per-UAV minima are bounded from below by a one-UAV interval
DP with bucketed merges (:func:`_bucket_bound`), valid at any bucket width. The master's duals
are good multipliers: with exact pricing and no column left to add, ``L(pi)`` is the LP value.

The integer master over the pool (``scipy.optimize.milp``) picks one column per UAV that
cover every servable incident once: a partition, hence a plan, replayed exactly.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
import scipy.optimize
import scipy.sparse

from uav_dispatch.sim.hindsight import (
    DISTANCE_SLACK,
    HindsightProblem,
    HindsightSolver,
    _arrival_at,
    _arrival_range,
    _ready,
)

#: Labels per code the pricing beam keeps.
PRICING_BEAM = 16
#: The beams column generation prices with, each used until it finds no column.
PRICING_BEAMS = (16, 64, 256, 1024)
#: Columns (the cheapest exact final labels) the pricing returns per UAV and round: more per
#: round made fewer but slower rounds (bigger LPs) and no faster convergence on paper_10x10.
PRICING_COLUMNS = 1
#: Smallest reduced cost that counts as negative (relative to the incumbent's mean response).
REDUCED_COST_TOL = 1e-9


# ---------------------------------------------------------------------- exact column costs
@numba.njit(cache=True)
def _uav_costs(
    k: int, sets: np.ndarray, times: np.ndarray, inc: np.ndarray, dist: np.ndarray,
    service: np.ndarray, bases: np.ndarray, speeds: np.ndarray, returns: bool,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """``cost_k(S)`` of each row of ``sets`` (bool ``(m, n)``): UAV ``k`` alone serving the
    incidents of the row, in arrival order, by the compiled transition (``_ready`` then the
    ETA, as ``_replay``); ``inf`` when it cannot reach one of them."""
    k_count = speeds.size
    out = np.zeros(sets.shape[0])
    q = np.empty(k_count, dtype=np.int64)
    r = np.empty(k_count)
    for row in range(sets.shape[0]):
        fc = bases.copy()
        ft = np.zeros(k_count)
        pend = np.zeros(k_count, dtype=np.int64)
        plan = np.zeros(k_count, dtype=np.int64)
        total = 0.0
        for i in range(times.size):
            if not sets[row, i]:
                continue
            t = times[i]
            _ready(t, fc, ft, pend, plan, bases, plan_cells, plan_times, plan_len, q, r)
            d = dist[q[k], i]
            if d == np.inf:
                total = np.inf
                break
            arrival = r[k] + d / speeds[k]
            fc[k] = inc[i]
            ft[k] = arrival + service[i]
            pend[k] = 1 if (returns and inc[i] != bases[k]) else 0
            plan[k] = i
            total += arrival - t
        out[row] = total
    return out


# ---------------------------------------------------------------------- heuristic pricing
@numba.njit(cache=True)
def _price_columns(
    k: int, pi: np.ndarray, beam: int, n_out: int,
    times: np.ndarray, service: np.ndarray, inc: np.ndarray, dist: np.ndarray,
    bases: np.ndarray, speeds: np.ndarray, returns: bool, mask: np.ndarray,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray, n_cells: int,
    sets: np.ndarray, values: np.ndarray,
) -> tuple[float, int]:  # fmt: skip
    """Pricing of UAV ``k`` and a lower bound on ``min over S of cost_k(S) - pi(S)``.

    A DP over the incidents in arrival order whose labels are one-UAV states: a code (0: idle
    at its base; ``1 + i``: its last incident is ``i``; ``1 + n + r``: idle at cell ``r``), an
    interval ``[lo, hi]`` holding the free time of every history the label stands for, and
    the smallest reduced cost ``cost - pi(S)`` of those histories. A label is *exact* while
    its cost is its witness history's (the path of parents back to the start). At each stage
    each code keeps its ``beam`` cheapest labels and merges all the others into one (interval
    hull, smallest cost, not exact; ``_uav_dp``'s invariant, so the cheapest final label
    bounds the minimum from below). Only exact labels count towards the beam, so the exact
    ones are those of a beam search that drops the rest, and every column is a real set.

    Returns ``(bound, found)``: the bound, and how many of the cheapest exact final labels
    (at most ``n_out``) have their sets in ``sets`` (bool ``(n_out, n)``) and reduced costs
    in ``values``. When the cheapest final label is exact, ``values[0] == bound``: the
    pricing is exact.
    """
    n = times.size
    codes = 1 + n + n_cells
    cap = codes * (beam + 1) + 1
    code = np.zeros(cap, dtype=np.int64)
    lo = np.zeros(cap)
    hi = np.zeros(cap)
    red = np.zeros(cap)
    exact = np.ones(cap, dtype=np.bool_)
    c_code = np.zeros(2 * cap, dtype=np.int64)
    c_lo = np.zeros(2 * cap)
    c_hi = np.zeros(2 * cap)
    c_red = np.zeros(2 * cap)
    c_exact = np.zeros(2 * cap, dtype=np.bool_)
    c_from = np.zeros(2 * cap, dtype=np.int64)
    c_took = np.zeros(2 * cap, dtype=np.bool_)
    parents = np.zeros((n, cap), dtype=np.int32)
    took = np.zeros((n, cap), dtype=np.bool_)
    kept = np.zeros(codes, dtype=np.int64)
    spill = np.full(codes, -1, dtype=np.int64)
    head = np.full(codes, -1, dtype=np.int64)
    chain = np.full(cap, -1, dtype=np.int64)
    count = 1
    v = speeds[k]
    for j in range(n):
        t = times[j]
        # No canonical code after the last incident: its labels stay apart (more columns).
        t_next = times[j + 1] if j + 1 < n else -np.inf
        m = 0
        for x in range(count):
            for serve in range(2):
                if serve == 1 and not mask[j, k]:
                    break
                c2 = code[x]
                lo2 = lo[x]
                hi2 = hi[x]
                ex = exact[x]
                add = 0.0
                if serve == 1:
                    if c2 == 0:
                        a_lo = t + dist[bases[k], j] / v
                        a_hi = a_lo
                    elif c2 <= n and lo2 == hi2:
                        a_lo = _arrival_at(k, c2 - 1, lo2, j, times, inc, dist, bases, speeds,
                                           returns, plan_cells, plan_times, plan_len)  # fmt: skip
                        a_hi = a_lo
                    elif c2 <= n:
                        a_lo, a_hi = _arrival_range(k, c2 - 1, lo2, hi2, j, times, inc, dist,
                                                    bases, speeds, returns, plan_cells,
                                                    plan_times, plan_len)  # fmt: skip
                    else:
                        a_lo = t + dist[c2 - 1 - n, j] / v
                        a_hi = a_lo
                    c2 = 1 + j
                    lo2 = a_lo + service[j]
                    hi2 = a_hi + service[j]
                    add = a_lo - t - pi[j]
                if 1 <= c2 <= n:
                    # Canonical code at the next decision: certainly home, or idle (stay).
                    i = c2 - 1
                    if returns and inc[i] != bases[k]:
                        if hi2 + plan_times[k, i, plan_len[k, i] - 1] < t_next:
                            c2 = 0
                    elif hi2 < t_next:
                        c2 = 0 if inc[i] == bases[k] else 1 + n + inc[i]
                if c2 < 1 or c2 > n:
                    lo2 = 0.0
                    hi2 = 0.0
                c_code[m] = c2
                c_lo[m] = lo2
                c_hi[m] = hi2
                c_red[m] = red[x] + add
                c_exact[m] = ex
                c_from[m] = x
                c_took[m] = serve == 1
                m += 1
        # Each code keeps its ``beam`` cheapest labels (one per exact free time); the rest
        # of the code merge into one label.
        order = np.argsort(c_red[:m])
        for w in range(count):
            head[code[w]] = -1
        kept[:] = 0
        spill[:] = -1
        out = 0
        for z in range(m):
            y = order[z]
            c3 = c_code[y]
            if c3 < 1 or c3 > n:
                if kept[c3] == 0:  # the state needs no free time: the cheapest is all
                    kept[c3] = 1
                    code[out] = c3
                    lo[out] = 0.0
                    hi[out] = 0.0
                    red[out] = c_red[y]
                    exact[out] = c_exact[y]
                    parents[j, out] = c_from[y]
                    took[j, out] = c_took[y]
                    out += 1
                continue
            if kept[c3] < beam and c_exact[y]:
                duplicate = False
                if c_exact[y]:
                    w = head[c3]
                    while w >= 0:
                        if exact[w] and lo[w] == c_lo[y]:
                            duplicate = True
                            break
                        w = chain[w]
                if duplicate:  # same state, a costlier history: nothing to keep
                    continue
                kept[c3] += 1
                chain[out] = head[c3]
                head[c3] = out
                code[out] = c3
                lo[out] = c_lo[y]
                hi[out] = c_hi[y]
                red[out] = c_red[y]
                exact[out] = c_exact[y]
                parents[j, out] = c_from[y]
                took[j, out] = c_took[y]
                out += 1
            elif spill[c3] < 0:
                spill[c3] = out
                code[out] = c3
                lo[out] = c_lo[y]
                hi[out] = c_hi[y]
                red[out] = c_red[y]
                exact[out] = c_exact[y]
                parents[j, out] = c_from[y]
                took[j, out] = c_took[y]
                out += 1
            else:
                w = spill[c3]
                if c_lo[y] != lo[w] or c_hi[y] != hi[w] or not c_exact[y]:
                    exact[w] = False
                lo[w] = min(lo[w], c_lo[y])
                hi[w] = max(hi[w], c_hi[y])
        count = out
    order = np.argsort(red[:count])
    bound = red[order[0]]
    found = 0
    for z in range(count):
        if found >= n_out:
            break
        x = order[z]
        if not exact[x]:
            continue
        values[found] = red[x]
        for j in range(n - 1, -1, -1):
            sets[found, j] = took[j, x]
            x = parents[j, x]
        found += 1
    return bound, found


# ---------------------------------------------------------------------- the master
class ColumnGeneration:
    """Column generation on one compiled episode (see the module docstring).

    Args:
        solver: The episode's :class:`HindsightSolver`.
    """

    def __init__(self, solver: HindsightSolver) -> None:
        self.solver = solver
        p: HindsightProblem = solver.p
        self.p = p
        self.rows = np.flatnonzero(p.mask.any(axis=1))
        self.row_of = np.full(p.n, -1, dtype=np.int64)
        self.row_of[self.rows] = np.arange(self.rows.size)
        self.uav: list[int] = []
        self.sets: list[np.ndarray] = []
        self.costs: list[float] = []
        self._seen: set[tuple[int, bytes]] = set()
        self._hits: list[np.ndarray] = []
        self.pi = np.zeros(p.n)
        self.mu = np.zeros(p.k)
        self.lp_value = math.inf
        self.x = np.zeros(0)
        #: Per UAV, the smallest reduced cost of a real set the last pricing found (<= 0: the
        #: empty set).
        self.best_exact = np.zeros(p.k)
        #: The last pricing's bound was attained by a real set for every UAV (exact pricing).
        self.exact = False

    # -- the pool
    def add_plan(self, actions: np.ndarray) -> int:
        """Add the columns of a plan (one per UAV, its incidents); returns how many were new."""
        p = self.p
        added = 0
        served = p.mask.any(axis=1)
        for k in range(p.k):
            chosen = (np.asarray(actions) == k) & served
            added += self.add_columns(k, chosen[None, :])
        return added

    def add_columns(self, k: int, sets: np.ndarray) -> int:
        """Add the sets (bool rows) of UAV ``k`` not in the pool yet, with their exact cost."""
        p = self.p
        fresh = []
        for row in sets:
            key = (k, np.packbits(row).tobytes())
            if key in self._seen or not row.any():
                continue
            self._seen.add(key)
            fresh.append(row.copy())
        if not fresh:
            return 0
        block = np.array(fresh, dtype=np.bool_)
        costs = _uav_costs(k, block, p.times, p.inc, p.dist, p.service, p.bases, p.speeds,
                           p.returns, p.plan_cells, p.plan_times, p.plan_len)  # fmt: skip
        for row, c in zip(block, costs.tolist(), strict=True):
            if math.isfinite(c):
                self.uav.append(k)
                self.sets.append(row)
                self.costs.append(c)
        return len(fresh)

    def _matrices(self) -> tuple[scipy.sparse.csc_array, scipy.sparse.csc_array, np.ndarray]:
        """The master's equality (incidents) and inequality (UAVs) rows over the pool."""
        p = self.p
        n_cols = len(self.sets)
        while len(self._hits) < n_cols:
            self._hits.append(self.row_of[np.flatnonzero(self.sets[len(self._hits)])])
        sizes = np.fromiter((h.size for h in self._hits), dtype=np.int64, count=n_cols)
        indptr = np.zeros(n_cols + 1, dtype=np.int64)
        np.cumsum(sizes, out=indptr[1:])
        a_eq = scipy.sparse.csc_array(
            (np.ones(int(indptr[-1])), np.concatenate(self._hits), indptr),
            shape=(self.rows.size, n_cols),
        )
        a_ub = scipy.sparse.csc_array(
            (np.ones(n_cols), np.asarray(self.uav, dtype=np.int64), np.arange(n_cols + 1)),
            shape=(p.k, n_cols),
        )
        return a_eq, a_ub, np.asarray(self.costs)

    def solve_lp(self) -> float:
        """Solve the master LP over the pool; sets ``pi``, ``mu``, ``x``; returns its value."""
        a_eq, a_ub, c = self._matrices()
        res = scipy.optimize.linprog(
            c,
            A_ub=a_ub,
            b_ub=np.ones(self.p.k),
            A_eq=a_eq,
            b_eq=np.ones(self.rows.size),
            bounds=(0, None),
            method="highs",
        )
        if res.status != 0:
            raise RuntimeError(f"master LP failed: {res.message}")
        self.pi = np.zeros(self.p.n)
        self.pi[self.rows] = res.eqlin.marginals
        self.mu = np.asarray(res.ineqlin.marginals, dtype=np.float64)
        self.x = np.asarray(res.x)
        self.lp_value = float(res.fun)
        return self.lp_value

    def price(
        self, beam: int = PRICING_BEAM, n_out: int = PRICING_COLUMNS
    ) -> tuple[int, float, float]:
        """One pricing round on every UAV at the current duals.

        Returns ``(added, most, bound)``: the columns added, the most negative reduced cost
        ``cost_k(S) - pi(S) - mu_k`` found, and ``L(pi)``, a lower bound on every plan's sum
        of responses (``sum pi`` plus each UAV's bound on its minimum).
        """
        p = self.p
        added, most = 0, 0.0
        sets = np.zeros((n_out, p.n), dtype=np.bool_)
        values = np.zeros(n_out)
        tol = REDUCED_COST_TOL * (1.0 + abs(self.lp_value if math.isfinite(self.lp_value) else 0))
        bound = float(self.pi.sum())
        self.exact = True
        self.best_exact = np.zeros(p.k)
        for k in range(p.k):
            low, found = _price_columns(k, self.pi, beam, n_out, p.times, p.service, p.inc,
                                        p.dist, p.bases, p.speeds, p.returns, p.mask,
                                        p.plan_cells, p.plan_times, p.plan_len, p.cells.size,
                                        sets, values)  # fmt: skip
            bound += min(low, 0.0)
            if found:
                self.best_exact[k] = min(0.0, values[0])
            if not (found and values[0] == low):
                self.exact = False
            good = values[:found] - self.mu[k] < -tol
            if good.any():
                most = min(most, float((values[:found] - self.mu[k]).min()))
                added += self.add_columns(k, sets[:found][good])
        return added, most, bound

    def solve_integer(self, time_limit: float) -> np.ndarray | None:
        """The integer master over the pool: a plan (one UAV index per incident) or None."""
        p = self.p
        a_eq, a_ub, c = self._matrices()
        constraints = [
            scipy.optimize.LinearConstraint(a_eq, 1, 1),
            scipy.optimize.LinearConstraint(a_ub, 0, 1),
        ]
        res = scipy.optimize.milp(
            c,
            constraints=constraints,
            integrality=np.ones(c.size),
            bounds=scipy.optimize.Bounds(0, 1),
            options={"time_limit": max(time_limit, 0.01)},
        )
        if res.x is None:
            return None
        actions = np.zeros(p.n, dtype=np.int64)
        for col in np.flatnonzero(res.x > 0.5):
            actions[self.sets[col]] = self.uav[col]
        return actions


# ---------------------------------------------------------------------- the bound at given duals
@numba.njit(cache=True)
def _split_points(
    k: int, i: int, lo: float, hi: float, t: float, returns: bool, inc: np.ndarray,
    bases: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray, out: np.ndarray,
) -> int:  # fmt: skip
    """The free times ``t - T_m`` inside ``(lo, hi]`` where UAV ``k``'s ready waypoint at
    decision time ``t`` changes (its last incident ``i``), in increasing order, into ``out``;
    returns how many. Between two of them the arrival increases with the free time."""
    if not returns or inc[i] == bases[k]:
        return 0
    count = 0
    for m in range(plan_len[k, i] - 1, -1, -1):
        b = t - plan_times[k, i, m]
        if lo < b <= hi:
            out[count] = b
            count += 1
    return count


@numba.njit(cache=True)
def _bucket_bound(
    k: int, pi: np.ndarray, width: float, budget: int, upper: float,
    times: np.ndarray, service: np.ndarray, inc: np.ndarray, dist: np.ndarray,
    bases: np.ndarray, speeds: np.ndarray, returns: bool, mask: np.ndarray,
    plan_cells: np.ndarray, plan_times: np.ndarray, plan_len: np.ndarray,
) -> tuple[float, int]:  # fmt: skip
    """A lower bound on ``min over S of cost_k(S) - pi(S)``: a one-UAV interval DP (a label:
    a code, an interval ``[lo, hi]`` holding the free time of every history it stands for,
    the smallest reduced cost of those) whose labels of one code merge (interval hull,
    smallest cost) when their ends fall in the same buckets of ``width``.

    Intervals stay narrow: serving an incident splits a label's interval at the free times
    where the ready waypoint changes (:func:`_split_points`), and on each piece the arrival
    increases with slope 1, so each piece maps to an interval no wider than itself
    (:func:`_arrival_range` bounds it, whatever the split). The part of an interval that is
    certainly home by the next decision becomes the home label. Every history therefore keeps
    a label whose interval holds its free time and whose cost is at most its own
    (``_uav_dp``'s invariant): the cheapest final label is a valid bound, and ``width`` only
    sets how tight.

    Labels that cannot lead below ``upper`` are dropped: a label of code ``1 + i`` whose free
    times are at least ``lo`` puts UAV ``k`` at incident ``i``'s cell at ``F >= lo``, so by
    Lemma 1 (``docs/hindsight.md``) its response to each later incident ``j`` is at least
    ``lo + dist(i, j) (1 - slack) / v - t_j`` (and 0); a completion costs at least the sum
    over the later incidents of ``min(0, that - pi_j)``. A label whose cost plus that
    completion bound exceeds ``upper`` is dropped, and the bound returned is the smaller of
    the DP's and the smallest such sum dropped, so it stays valid whatever ``upper`` is (an
    ``upper`` at or above the true minimum, e.g. a real set's reduced cost, drops the most
    without lowering it).

    Returns the bound (``-inf`` when the labels of all stages together would exceed
    ``budget``: no bound, the time it would take is not there) and the number of labels
    made."""
    n = times.size
    v = speeds[k]
    code = np.zeros(1, dtype=np.int64)
    lo = np.zeros(1)
    hi = np.zeros(1)
    red = np.zeros(1)
    count = 1
    made = 0
    points = np.empty(plan_times.shape[2] + 1)
    # rest[j]: the completion bound after incident j of a UAV with no known position.
    rest = np.zeros(n + 1)
    for j in range(n - 1, -1, -1):
        rest[j] = rest[j + 1] + (min(0.0, -pi[j]) if mask[j, k] else 0.0)
    far = 0.0
    for r in range(dist.shape[0]):
        for j in range(n):
            if dist[r, j] < np.inf:
                far = max(far, dist[r, j])
    dropped = np.inf
    for j in range(n):
        t = times[j]
        t_next = times[j + 1] if j + 1 < n else np.inf
        table = numba.typed.Dict.empty(key_type=numba.types.int64, value_type=numba.types.int64)
        size = 4 * count + 16
        o_code = np.zeros(size, dtype=np.int64)
        o_lo = np.zeros(size)
        o_hi = np.zeros(size)
        o_red = np.zeros(size)
        out = 0
        for x in range(count):
            c0 = code[x]
            pieces = 1
            if mask[j, k] and 1 <= c0 <= n and hi[x] > lo[x]:
                pieces = 1 + _split_points(k, c0 - 1, lo[x], hi[x], t, returns, inc, bases,
                                           plan_times, plan_len, points)  # fmt: skip
            for piece in range(pieces + 1):
                # piece 0: skip j; piece p >= 1: serve j from the p-th piece of [lo, hi].
                if piece >= 1 and not mask[j, k]:
                    break
                c2 = c0
                lo2 = lo[x]
                hi2 = hi[x]
                add = 0.0
                if piece >= 1:
                    s = lo[x] if piece == 1 else points[piece - 2]
                    e = hi[x] if piece == pieces else np.nextafter(points[piece - 1], -np.inf)
                    if c2 == 0:
                        a_lo = t + dist[bases[k], j] / v
                        a_hi = a_lo
                    elif c2 <= n and s == e:
                        a_lo = _arrival_at(k, c2 - 1, s, j, times, inc, dist, bases, speeds,
                                           returns, plan_cells, plan_times, plan_len)  # fmt: skip
                        a_hi = a_lo
                    elif c2 <= n:
                        a_lo, a_hi = _arrival_range(k, c2 - 1, s, e, j, times, inc, dist,
                                                    bases, speeds, returns, plan_cells,
                                                    plan_times, plan_len)  # fmt: skip
                    else:
                        a_lo = t + dist[c2 - 1 - n, j] / v
                        a_hi = a_lo
                    c2 = 1 + j
                    lo2 = a_lo + service[j]
                    hi2 = a_hi + service[j]
                    add = a_lo - t - pi[j]
                new = red[x] + add
                for part in range(2):
                    # part 0: the histories still away at the next decision; part 1: those
                    # certainly home (return) or idle (stay) by then.
                    c3 = c2
                    lo3 = lo2
                    hi3 = hi2
                    if 1 <= c2 <= n:
                        i = c2 - 1
                        if returns and inc[i] != bases[k]:
                            home = t_next - plan_times[k, i, plan_len[k, i] - 1]
                            if part == 0:
                                if hi2 < home:
                                    continue
                                # Covers every free time F with F + T_last >= t_next.
                                lo3 = max(lo2, home - 1e-9 * (abs(home) + 1.0))
                            else:
                                if not lo2 < home:
                                    continue
                                c3 = 0
                        else:
                            if part == 0:
                                if hi2 < t_next:
                                    continue
                                lo3 = max(lo2, t_next - 1e-9 * (abs(t_next) + 1.0))
                            else:
                                if not lo2 < t_next:
                                    continue
                                c3 = 0 if inc[i] == bases[k] else 1 + n + inc[i]
                    elif part == 1:
                        continue
                    if 1 <= c3 <= n and upper < np.inf:
                        # The completion bound of a UAV at c3's cell from lo3 on.
                        floor = new + rest[j + 1]
                        i = c3 - 1
                        for jj in range(j + 1, n):
                            if times[jj] >= lo3 + far / v:
                                break
                            if mask[jj, k]:
                                reach = lo3 + dist[inc[i], jj] * (1.0 - DISTANCE_SLACK) / v
                                floor += min(0.0, max(0.0, reach - times[jj]) - pi[jj])
                                floor -= min(0.0, -pi[jj])
                        if floor > upper:
                            dropped = min(dropped, floor)
                            continue
                    if c3 < 1 or c3 > n:
                        lo3 = 0.0
                        hi3 = 0.0
                        key = c3
                    else:
                        # Codes never share a key (merging within a code is always valid,
                        # so the clamp on far buckets only loosens).
                        b1 = min(math.floor(lo3 / width), 2**36)
                        b2 = min(math.floor(hi3 / width), 2**36)
                        key = c3 * 2**40 + b1 * 8 + min(b2 - b1, 7)
                    if key in table:
                        y = table[key]
                        o_lo[y] = min(o_lo[y], lo3)
                        o_hi[y] = max(o_hi[y], hi3)
                        o_red[y] = min(o_red[y], new)
                        continue
                    if out == o_code.size:
                        o_code = np.concatenate((o_code, np.zeros(out, dtype=np.int64)))
                        o_lo = np.concatenate((o_lo, np.zeros(out)))
                        o_hi = np.concatenate((o_hi, np.zeros(out)))
                        o_red = np.concatenate((o_red, np.zeros(out)))
                    o_code[out] = c3
                    o_lo[out] = lo3
                    o_hi[out] = hi3
                    o_red[out] = new
                    table[key] = out
                    out += 1
        code, lo, hi, red, count = o_code[:out], o_lo[:out], o_hi[:out], o_red[:out], out
        made += count
        if made > budget:
            return -np.inf, made
    best = dropped
    for x in range(count):
        best = min(best, red[x])
    return best, made


# ---------------------------------------------------------------------- driver
#: Bucket widths of the bound's one-UAV DP, coarse to fine (time units of the episode).
BOUND_WIDTHS = (1.0, 0.3, 0.1, 0.03, 0.01, 0.003)


class ColumnResult:
    """What :func:`column_generation` found.

    Attributes:
        bound: A lower bound on every plan's sum of responses (``-inf`` if none was made).
        lp_value: The master LP's value over the generated columns when pricing stopped (an
            upper bound on the LP relaxation's value unless the pricing was exact).
        actions: The integer master's plan (or None), cost ``cost``.
        columns, rounds: Columns in the pool, pricing rounds run.
        converged: The heuristic pricing found no column of negative reduced cost.
        width: The finest bucket width whose bound was computed.
        pi: The master's last duals (one per incident, 0 for those no UAV can reach).
    """

    def __init__(self) -> None:
        self.bound = -math.inf
        self.lp_value = math.inf
        self.actions: np.ndarray | None = None
        self.cost = math.inf
        self.columns = 0
        self.rounds = 0
        self.converged = False
        self.width = math.nan
        self.pi: np.ndarray | None = None


def bound_at(
    cg: ColumnGeneration, width: float, budget: int = 2**62, upper: np.ndarray | None = None
) -> tuple[float, int]:
    """``L(pi)`` at the master's duals, each UAV's minimum bounded by :func:`_bucket_bound`
    (``-inf`` when a UAV's DP would make more than ``budget`` labels; ``upper[k]``: the
    reduced cost of a real set of UAV ``k``, to drop labels by); returns it and the labels
    made."""
    p = cg.p
    total = float(cg.pi.sum())
    made = 0
    for k in range(p.k):
        up = math.inf if upper is None else float(upper[k])
        low, count = _bucket_bound(k, cg.pi, width, budget, up, p.times, p.service, p.inc,
                                   p.dist,
                                   p.bases, p.speeds, p.returns, p.mask, p.plan_cells,
                                   p.plan_times, p.plan_len)  # fmt: skip
        made += count
        if low == -math.inf:
            return -math.inf, made
        total += min(low, 0.0)
    return total, made


def column_generation(
    solver: HindsightSolver,
    plans: list[np.ndarray],
    deadline: float,
    *,
    pricing_share: float = 0.7,
    upper: float = math.inf,
) -> ColumnResult:
    """Column generation from the columns of ``plans`` until ``deadline``.

    The first ``pricing_share`` of the time goes to master LPs and heuristic pricing rounds
    (one column per UAV and round, with the beams of :data:`PRICING_BEAMS` in turn); the rest
    to the valid bound at the last duals, with ever finer bucket widths (:data:`BOUND_WIDTHS`)
    while the next one is expected to fit, and to the integer master over the pool.
    ``upper`` (the incumbent's cost) stops the bound early when the bound meets it.
    """
    started = time.perf_counter()
    result = ColumnResult()
    cg = ColumnGeneration(solver)
    for plan in plans:
        cg.add_plan(plan)
    stop = started + pricing_share * (deadline - started)
    beams = iter(PRICING_BEAMS)
    beam = next(beams)
    while time.perf_counter() < stop:
        cg.solve_lp()
        result.rounds += 1
        added, _, _ = cg.price(beam=beam)
        if added == 0:
            # A narrow beam can stop at degenerate duals (the LP at the incumbent) that a
            # wider one still prices out: widen it before calling the pricing converged.
            beam = next(beams, 0)
            if beam == 0:
                result.converged = True
                break
    result.lp_value = cg.solve_lp()
    result.pi = cg.pi.copy()
    cg.price()  # real sets at these duals: they let the bound's DP drop labels
    result.columns = len(cg.sets)
    rate = 1e6  # labels per second, measured by each width for the next
    for width in BOUND_WIDTHS:
        now = time.perf_counter()
        left = math.inf if deadline == math.inf else deadline - 0.1 * (deadline - started) - now
        if left <= 0:
            break
        budget = 2**62 if left == math.inf else int(rate * left / cg.p.k) + 1
        bound, made = bound_at(cg, width, budget, cg.best_exact)
        spent = time.perf_counter() - now
        rate = max(made / max(spent, 1e-6), 1e4)
        if bound == -math.inf:
            break
        result.bound = max(result.bound, bound)
        result.width = width
        if result.bound >= upper - 1e-12 * abs(upper):
            break
    actions = cg.solve_integer(max(deadline - time.perf_counter(), 0.05))
    if actions is not None:
        result.actions = actions
        result.cost = solver.cost(actions)
    return result
