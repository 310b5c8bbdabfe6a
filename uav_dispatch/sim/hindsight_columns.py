"""The column pool of the hindsight optimum's Lagrangian bound: per-UAV incident sets with
their exact costs, the master LP over them and its integer version.

A plan splits the servable incidents into one set per UAV, and its cost (the sum of the
responses) is ``sum_k cost_k(S_k)``, what each UAV alone pays to serve its set in arrival
order (UAVs interact only through the split). A *column* is one such ``(k, S)`` with its exact
cost (:func:`_uav_costs`, the compiled one-UAV transition). The master LP over a pool of
columns::

    min sum_c cost_c x_c   s.t.  sum_{c covers j} x_c = 1   (each servable incident j)
                                 sum_{c of UAV k} x_c <= 1  (each UAV: one set, or none)
                                 x >= 0

gives duals ``pi`` (incidents) and ``mu`` (UAVs); :mod:`uav_dispatch.sim.hindsight_pricing`
prices them exactly. The integer master over the pool (``scipy.optimize.milp``) picks one
column per UAV that cover every servable incident once: a partition, hence a plan, replayed
exactly.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import scipy.optimize
import scipy.sparse

from uav_dispatch.sim.hindsight import HindsightProblem, HindsightSolver, _ready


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


# ---------------------------------------------------------------------- the master
class ColumnGeneration:
    """The column pool and master problems of one compiled episode (see the module
    docstring).

    Args:
        solver: The episode's :class:`HindsightSolver`.
    """

    def __init__(self, solver: HindsightSolver) -> None:
        p: HindsightProblem = solver.p
        self.p = p
        self.rows = np.flatnonzero(p.mask.any(axis=1))
        self.row_of = np.full(p.n, -1, dtype=np.int64)
        self.row_of[self.rows] = np.arange(self.rows.size)
        self.uav: list[int] = []
        self.sets: list[np.ndarray] = []
        self.costs: list[float] = []
        self._cost: dict[tuple[int, bytes], float] = {}  # every set seen, with its cost
        self._hits: list[np.ndarray] = []
        self.pi = np.zeros(p.n)
        self.mu = np.zeros(p.k)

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
            if row.any() and self._key(k, row) not in self._cost:
                fresh.append(row.copy())
        if not fresh:
            return 0
        block = np.array(fresh, dtype=np.bool_)
        costs = _uav_costs(k, block, p.times, p.inc, p.dist, p.service, p.bases, p.speeds,
                           p.returns, p.plan_cells, p.plan_times, p.plan_len)  # fmt: skip
        for row, c in zip(block, costs.tolist(), strict=True):
            self._cost[self._key(k, row)] = c
            if math.isfinite(c):
                self.uav.append(k)
                self.sets.append(row)
                self.costs.append(c)
        return len(fresh)

    def cost(self, k: int, row: np.ndarray) -> float:
        """``cost_k`` of the set ``row`` (0 for the empty set), from the pool once it is in."""
        if not row.any():
            return 0.0
        self.add_columns(k, row[None, :])
        return self._cost[self._key(k, row)]

    @staticmethod
    def _key(k: int, row: np.ndarray) -> tuple[int, bytes]:
        return k, np.packbits(row).tobytes()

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
        """Solve the master LP over the pool; sets ``pi`` and ``mu``; returns its value."""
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
        return float(res.fun)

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
