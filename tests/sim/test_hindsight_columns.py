"""The column pool of the hindsight optimum against brute force: a column's cost is the
one-UAV replay and the fleet's plan cost is the sum of its columns; over a pool holding the
optimum's columns the master LP is at most the optimum and the integer master finds it; the
solver's plan replays in the env to exactly its value."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.sim.test_hindsight import _brute_force, _config, _mask_sequence, _sim
from uav_dispatch.sim.hindsight import HindsightSolver, compile_problem
from uav_dispatch.sim.hindsight_columns import ColumnGeneration, _uav_costs
from uav_dispatch.sim.hindsight_solve import solve_simulator


def _costs(solver: HindsightSolver, k: int, sets: np.ndarray) -> np.ndarray:
    p = solver.p
    return _uav_costs(k, np.atleast_2d(sets), p.times, p.inc, p.dist, p.service, p.bases,
                      p.speeds, p.returns, p.plan_cells, p.plan_times, p.plan_len)  # fmt: skip


def _subset_minimum(solver: HindsightSolver, k: int, pi: np.ndarray) -> float:
    """``min over S of cost_k(S) - pi(S)`` by enumerating every subset of ``k``'s incidents."""
    p = solver.p
    own = np.flatnonzero(p.mask[:, k])
    sets = np.zeros((2**own.size, p.n), dtype=np.bool_)
    for row, bits in enumerate(itertools.product((False, True), repeat=own.size)):
        sets[row, own] = bits
    return float((_costs(solver, k, sets) - sets.astype(float) @ pi).min())


@pytest.mark.slow  # compiles the kernels (tens of seconds from a cold numba cache)
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_plan_cost_is_the_sum_of_its_one_uav_columns(after_service: str) -> None:
    """Random mask plans: each UAV's column cost is the sum of its incidents' responses in the
    fleet replay (bit for bit up to the order of the sum), and they add up to the plan."""
    rng = np.random.default_rng(1)
    for case in range(6):
        config = _config(400 + case, 12, after_service=after_service, walled=case == 5)
        env = _sim(config, case)
        solver = HindsightSolver(compile_problem(env.sim))
        for _ in range(5):
            start = env.sim.get_state()
            actions = np.array(_mask_sequence(env.sim, rng))
            env.sim.set_state(start)
            responses = solver.responses(actions)
            total = 0.0
            for k in range(solver.p.k):
                chosen = (actions == k) & solver.p.mask.any(axis=1)
                cost = _costs(solver, k, chosen)[0]
                assert cost == pytest.approx(responses[chosen].sum(), rel=1e-12, abs=1e-12)
                total += cost
            assert total == pytest.approx(solver.cost(actions), rel=1e-12, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_integer_master_and_solver_plans_against_brute_force(after_service: str) -> None:
    """The integer master over the pool of the greedy and brute-force plans' columns finds a
    plan of exactly the optimum's cost (the optimum's columns are in the pool), the master LP
    is at most that, and the solver's plan replays in the env to exactly its value, with its
    bound below the optimum."""
    for case in range(5):
        config = _config(600 + case, 9, after_service=after_service, walled=case == 4)
        env = _sim(config, case)
        optimum, best = _brute_force(env.sim)
        solver = HindsightSolver(compile_problem(env.sim))
        greedy = solver.greedy()
        cg = ColumnGeneration(solver)
        cg.add_plan(greedy)
        cg.add_plan(np.array(best))
        assert cg.solve_lp() <= optimum * (1 + 1e-9) + 1e-9
        actions = cg.solve_integer(10.0)
        assert actions is not None
        assert solver.cost(actions) == pytest.approx(optimum, rel=1e-9, abs=1e-9)
        env.reset(seed=case)
        plan = solve_simulator(env.sim, time_limit=5.0)
        served = solver.p.served
        if served:
            assert plan.lower_bound <= optimum / served * (1 + 1e-12)
            assert plan.value * served >= optimum * (1 - 1e-12)
        env.reset(seed=case)
        for k in plan.actions:
            *_, terminated, _, info = env.step(k)
        assert terminated and info["metrics"]["mean_response_time"] == plan.value
