"""Column generation for the hindsight optimum against brute force: a column's cost is the
one-UAV replay and the fleet's plan cost is the sum of its columns; the pricing's exact labels
are real sets at their real reduced cost; no bound it computes (the pricing's, the bucket
DP's at any width, ``L(pi)`` at any multipliers) exceeds the brute-force minimum it bounds;
and the integer master's plan replays in the env to exactly its value."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tests.sim.test_hindsight import _brute_force, _config, _mask_sequence, _sim
from uav_dispatch.sim.hindsight import HindsightSolver, compile_problem
from uav_dispatch.sim.hindsight_columns import (
    ColumnGeneration,
    _bucket_bound,
    _price_columns,
    _uav_costs,
    bound_at,
    column_generation,
)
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


def _price(solver: HindsightSolver, k: int, pi: np.ndarray, beam: int, n_out: int = 8):
    p = solver.p
    sets = np.zeros((n_out, p.n), dtype=np.bool_)
    values = np.zeros(n_out)
    low, found = _price_columns(k, pi, beam, n_out, p.times, p.service, p.inc, p.dist, p.bases,
                                p.speeds, p.returns, p.mask, p.plan_cells, p.plan_times,
                                p.plan_len, p.cells.size, sets, values)  # fmt: skip
    return low, sets[:found], values[:found]


def _bucket(
    solver: HindsightSolver, k: int, pi: np.ndarray, width: float, upper: float = math.inf
) -> float:
    p = solver.p
    low, _ = _bucket_bound(k, pi, width, 2**62, upper, p.times, p.service, p.inc, p.dist,
                           p.bases, p.speeds, p.returns, p.mask, p.plan_cells, p.plan_times,
                           p.plan_len)  # fmt: skip
    return low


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
def test_pricing_and_bucket_bounds_hold_against_every_subset(after_service: str) -> None:
    """For random, large and negative multipliers: the pricing's exact labels are real sets at
    their replayed reduced cost; without merging (a wide beam) its bound is the minimum over
    every subset, with merging (beam 1) at most it; the bucket DP is at most it at every
    width and equals it when the buckets are too narrow to merge anything."""
    rng = np.random.default_rng(2)
    for case in range(6):
        config = _config(500 + case, 9, after_service=after_service, walled=case == 5)
        env = _sim(config, case)
        solver = HindsightSolver(compile_problem(env.sim))
        for scale in (0.0, 2.0, 20.0):
            pi = rng.normal(scale, 1.0 + scale, size=solver.p.n)
            for k in range(solver.p.k):
                minimum = _subset_minimum(solver, k, pi)
                tol = 1e-9 * (1.0 + abs(minimum))
                for beam in (10**4, 1):
                    low, sets, values = _price(solver, k, pi, beam)
                    assert low <= minimum + tol, (case, k, beam)
                    replayed = _costs(solver, k, sets) - sets.astype(float) @ pi
                    np.testing.assert_allclose(values, replayed, rtol=1e-12, atol=1e-12)
                    if beam > 1:
                        assert low == pytest.approx(minimum, rel=1e-9, abs=1e-9)
                        assert values[0] == pytest.approx(minimum, rel=1e-9, abs=1e-9)
                # Dropping labels by a real set's reduced cost (the pricing's best), by the
                # minimum itself, or by a value below it (too low: it must not break it).
                real = float(values[0]) if values.size else 0.0
                for width in (1e-9, 0.05, 0.5, 5.0, 1e3):
                    for upper in (math.inf, real, minimum, minimum - 5.0):
                        low = _bucket(solver, k, pi, width, upper)
                        assert low <= minimum + tol, (case, k, width, upper)
                        if width == 1e-9 and upper >= minimum:
                            assert low == pytest.approx(minimum, rel=1e-7, abs=1e-7)


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_column_generation_bound_and_plan_against_brute_force(after_service: str) -> None:
    """The bound of a column generation run is at most the brute-force optimum (the bound
    ``L(pi)`` at any duals too); its integer master's plan costs what it says, and the solver
    with it still replays its plan in the env to exactly its value."""
    rng = np.random.default_rng(3)
    for case in range(5):
        config = _config(600 + case, 9, after_service=after_service, walled=case == 4)
        env = _sim(config, case)
        optimum, _ = _brute_force(env.sim)
        solver = HindsightSolver(compile_problem(env.sim))
        greedy = solver.greedy()
        result = column_generation(solver, [greedy], math.inf)
        assert result.bound <= optimum + 1e-9 * (1 + optimum), case
        assert result.actions is not None
        assert result.cost == pytest.approx(solver.cost(result.actions), rel=1e-12)
        assert result.cost >= optimum * (1 - 1e-12)
        assert result.lp_value <= solver.cost(greedy) * (1 + 1e-9)
        cg = ColumnGeneration(solver)
        cg.add_plan(greedy)
        cg.solve_lp()
        for _ in range(3):
            cg.pi = rng.normal(3.0, 3.0, size=solver.p.n) * solver.p.mask.any(axis=1)
            for width in (0.01, 1.0):
                assert bound_at(cg, width)[0] <= optimum + 1e-9 * (1 + optimum), case
        env.reset(seed=case)
        plan = solve_simulator(env.sim, time_limit=5.0)
        served = solver.p.served
        if served:
            assert plan.lower_bound <= optimum / served * (1 + 1e-12)
        env.reset(seed=case)
        for k in plan.actions:
            *_, terminated, _, info = env.step(k)
        assert terminated and info["metrics"]["mean_response_time"] == plan.value
