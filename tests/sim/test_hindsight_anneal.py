"""The annealing of hindsight plans against its slow twin, the full replay: a move's cost with
the early stop (the fleet state back on the cached plan's) is the replayed cost of the changed
plan, bit for bit; the plan it returns costs what it says, keeps to the mask and never costs
more than where it started; and on small episodes it finds the brute-force optimum."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from tests.sim.test_hindsight import _brute_force, _config, _mask_sequence, _sim
from uav_dispatch.sim.hindsight import HindsightSolver, compile_problem
from uav_dispatch.sim.hindsight_anneal import _fill_states, _move_cost, anneal


def _cached(solver: HindsightSolver, actions: np.ndarray):
    p = solver.p
    n, k = p.n, p.k
    s_fc = np.empty((n + 1, k), dtype=np.int64)
    s_fc[0] = p.bases
    s_ft = np.zeros((n + 1, k))
    s_pend = np.zeros((n + 1, k), dtype=np.int64)
    s_plan = np.zeros((n + 1, k), dtype=np.int64)
    cum = np.zeros(n + 1)
    _fill_states(actions, 0, p.times, p.service, p.inc, p.dist, p.bases, p.speeds, p.returns,
                 p.plan_cells, p.plan_times, p.plan_len, s_fc, s_ft, s_pend, s_plan,
                 cum)  # fmt: skip
    return s_fc, s_ft, s_pend, s_plan, cum


@pytest.mark.slow  # compiles the solver's kernels (tens of seconds from a cold numba cache)
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_move_cost_with_the_early_stop_is_the_full_replay(after_service: str) -> None:
    """Random plans and random one- and two-decision changes (any UAV, in the mask or not):
    the cached cost is the full replay's (up to the order of the sum), and the cache's total
    is the plan's cost."""
    rng = np.random.default_rng(7)
    for case in range(8):
        config = _config(700 + case, 30, after_service=after_service, walled=case == 7)
        env = _sim(config, case)
        solver = HindsightSolver(compile_problem(env.sim))
        p = solver.p
        actions = np.array(_mask_sequence(env.sim, rng), dtype=np.int64)
        cache = _cached(solver, actions)
        assert cache[4][-1] == pytest.approx(solver.cost(actions), rel=1e-12)
        for _ in range(60):
            changed = actions.copy()
            i = int(rng.integers(p.n))
            j = min(p.n - 1, i + int(rng.integers(0, 6)))
            changed[i] = rng.integers(p.k)
            changed[j] = rng.integers(p.k)
            fast = _move_cost(changed, i, j, p.times, p.service, p.inc, p.dist, p.bases,
                              p.speeds, p.returns, p.plan_cells, p.plan_times, p.plan_len,
                              *cache)  # fmt: skip
            responses = solver.responses(changed)
            slow = float(responses[np.isfinite(responses)].sum())
            # The same operations in another order of summation: equal to rounding.
            assert fast == pytest.approx(slow, rel=1e-12, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_annealing_finds_the_brute_force_optimum_on_small_episodes(after_service: str) -> None:
    """Seven-incident episodes: the annealed plan's cost is the replay's, it keeps to the mask,
    it is no worse than the greedy plan and equals the optimum over every mask sequence."""
    for case in range(5):
        config = _config(800 + case, 7, after_service=after_service, walled=case == 4)
        env = _sim(config, case)
        solver = HindsightSolver(compile_problem(env.sim))
        optimum, _ = _brute_force(env.sim)
        greedy = solver.greedy()
        plan, cost, moves = anneal(solver.p, greedy, time.perf_counter() + 60.0, seed=case,
                                   scale=1.0, max_moves=100_000)  # fmt: skip
        assert moves >= 100_000
        assert cost == pytest.approx(solver.cost(plan), rel=1e-12)
        assert cost <= solver.cost(greedy) * (1 + 1e-12)
        served = solver.p.mask.any(axis=1)
        assert solver.p.mask[np.flatnonzero(served), plan[served]].all()
        assert cost == pytest.approx(optimum, rel=1e-12, abs=1e-12)


@pytest.mark.slow
def test_annealing_improves_a_long_greedy_plan_and_is_reproducible() -> None:
    """A 60-incident episode of a busy field: the annealed plan is cheaper than greedy, its
    cost the replay's; the same seed and number of moves give the same plan."""
    config = _config(901, 60, after_service="return")
    config["incidents"]["rate"] = 3.0
    env = _sim(config, 0)
    solver = HindsightSolver(compile_problem(env.sim))
    greedy = solver.greedy()
    runs = [
        anneal(solver.p, greedy, math.inf, seed=3, scale=1.0, max_moves=60_000) for _ in range(2)
    ]
    (plan, cost, _), (again, cost_again, _) = runs
    assert cost < solver.cost(greedy)
    assert cost == pytest.approx(solver.cost(plan), rel=1e-12)
    assert np.array_equal(plan, again) and cost == cost_again
