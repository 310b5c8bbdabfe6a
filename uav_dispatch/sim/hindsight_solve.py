"""The hindsight solver's schedule: which of its steps runs, for how long, in what order.

:func:`solve_simulator` runs the steps of :mod:`uav_dispatch.sim.hindsight` (greedy plan,
window local search, interval DP, branch and bound), the annealing of
:mod:`uav_dispatch.sim.hindsight_anneal` and the Lagrangian bound of
:mod:`uav_dispatch.sim.hindsight_pricing` within one time limit; :func:`warm_up` compiles all
their kernels. ``docs/hindsight.md`` describes
the schedule and why its bounds hold.
"""

from __future__ import annotations

import math
import time

import numpy as np

from uav_dispatch.sim.config import FieldConfig, IncidentConfig, UavConfig
from uav_dispatch.sim.hindsight import (
    DP_SHARE,
    DUAL_SHARE,
    OPTIMAL_RTOL,
    HindsightPlan,
    HindsightSolver,
    compile_problem,
)
from uav_dispatch.sim.hindsight_anneal import ANNEAL_MOVES_PER_INCIDENT, ANNEAL_SHARE, anneal
from uav_dispatch.sim.hindsight_pricing import dual_bound
from uav_dispatch.sim.simulator import DispatchSimulator


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel of the solver on a four-incident
    episode, so that timed solves measure the search only."""
    field = FieldConfig(kind="uniform", params={"height": 5, "width": 5, "n_obstacles": 3}, seed=0)
    sim = DispatchSimulator(field, UavConfig(n_uavs=2), IncidentConfig(n_incidents=4))
    sim.reset(np.random.default_rng(0))
    solver = HindsightSolver(compile_problem(sim))
    actions = solver.greedy()
    solver.local_search(actions, math.inf)
    anneal(solver.p, actions, -math.inf)
    solver.interval_bound(math.inf)
    solver.branch_and_bound(actions, math.inf)
    solver.bound_after(actions[:2])
    dual_bound(solver, [actions], time.perf_counter() + 1.0, solver.cost(actions))


def solve_simulator(
    sim: DispatchSimulator, time_limit: float = 10.0, *, local_share: float = 0.2
) -> HindsightPlan:
    """The hindsight optimum of ``sim``'s episode (just after ``reset``); ``sim`` is left
    after the episode played with the plan (its ``metrics()`` are the plan's).

    Steps: the greedy plan; the window local search (at most ``local_share`` of the time);
    the interval DP (:data:`DP_SHARE` of the time left; exact while its labels stay few,
    then merging; its bound and witness plan); unless that closed the gap, simulated
    annealing of the plan (:mod:`uav_dispatch.sim.hindsight_anneal`, :data:`ANNEAL_SHARE` of
    the time left, at most :data:`ANNEAL_MOVES_PER_INCIDENT` moves per incident), the
    Lagrangian bound with exact pricing (:data:`DUAL_SHARE` of the time left: subgradient
    steps, then column generation, and the integer master's plan,
    :func:`~uav_dispatch.sim.hindsight_pricing.dual_bound`); the branch and bound for the
    rest. The value is the best plan's mean replayed in ``sim``; the bound the best of the
    DP's, the Lagrangian's and the search's.

    Args:
        sim: A simulator at the start of an episode.
        time_limit: Seconds for the whole solve (positive); when it runs out the best plan
            so far is returned with status ``"gap"``.
        local_share: Share of the time limit the local search may take (it stops sooner when
            no window improves the plan).

    Raises:
        ValueError: A time limit that is not positive and finite, or a bad ``local_share``.
    """
    if isinstance(time_limit, bool) or not (
        isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0
    ):
        raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    if isinstance(local_share, bool) or not (
        isinstance(local_share, (int, float)) and 0 <= local_share <= 1
    ):
        raise ValueError(f"local_share must be in [0, 1], got {local_share!r}")
    started = time.perf_counter()
    deadline = started + time_limit
    solver = HindsightSolver(compile_problem(sim))
    served = solver.p.served
    greedy = solver.greedy()
    greedy_cost = solver.cost(greedy)
    actions = greedy.copy()
    cost, evaluated = solver.local_search(actions, started + local_share * time_limit)
    now = time.perf_counter()
    dp_bound, witness, labels = solver.interval_bound(now + DP_SHARE * (deadline - now))
    evaluated += labels
    if witness is not None:
        witness_cost, more = solver.local_search(witness, started + local_share * time_limit)
        evaluated += more
        if witness_cost < cost:
            actions, cost = witness, witness_cost

    def closes(bound: float) -> bool:
        return bool(served) and bound >= cost - OPTIMAL_RTOL * 1e-3 * abs(cost)

    if not closes(dp_bound) and served:
        now = time.perf_counter()
        annealed, annealed_cost, moves = anneal(
            solver.p,
            actions,
            now + ANNEAL_SHARE * (deadline - now),
            scale=greedy_cost / served,
            max_moves=ANNEAL_MOVES_PER_INCIDENT * solver.p.n,
        )
        evaluated += moves
        if annealed_cost < cost:
            # The window search polishes the annealed plan (it ends in a local minimum of
            # single moves and swaps, not of whole windows); it never makes a plan worse.
            cost, more = solver.local_search(
                annealed, time.perf_counter() + 0.05 * (deadline - now)
            )
            evaluated += more
            actions = annealed
    if not closes(dp_bound) and served:
        now = time.perf_counter()
        dual = dual_bound(solver, [greedy, actions], now + DUAL_SHARE * (deadline - now), cost)
        evaluated += dual.evaluations
        dp_bound = max(dp_bound, dual.bound)
        if dual.actions is not None and dual.cost < cost:
            actions, cost = dual.actions, dual.cost
    closed = closes(dp_bound)
    if closed or not served:
        plan, lower, expansions = actions, min(dp_bound, cost), 0
    else:
        plan, cost, lower, expansions, _ = solver.branch_and_bound(actions, deadline)
        lower = max(lower, min(dp_bound, cost))
    # The value is the simulator's own: replay the plan there.
    for k in plan.tolist():
        sim.decide(int(k))
    value = float(sim.metrics()["mean_response_time"])
    bound = lower / served if served else math.nan
    if served:
        # The plan's mean as the simulator computes it and the search's sum / served differ
        # by rounding only; the bound stays at or below the value.
        bound = min(bound, value)
    optimal = not served or abs(value - bound) <= OPTIMAL_RTOL * abs(value)
    return HindsightPlan(
        actions=[int(k) for k in plan.tolist()],
        value=value,
        lower_bound=float(bound),
        status="optimal" if optimal else "gap",
        seconds=time.perf_counter() - started,
        nodes=int(expansions + evaluated),
        greedy_value=greedy_cost / served if served else math.nan,
    )
