"""Exact one-UAV pricing against brute force: the value functions' minimum is the minimum of
``cost_k(S) - pi(S)`` over every subset (never above it), the set they lead to replays at that
reduced cost, also where free times fall exactly on the jumps of the arrival (integer times
and distances); the lower envelope is the pointwise minimum; and the dual bound never
exceeds the brute-force optimum."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.sim.test_hindsight import _brute_force, _config, _sim
from tests.sim.test_hindsight_columns import _costs, _subset_minimum
from uav_dispatch.sim.hindsight import HindsightSolver, compile_problem
from uav_dispatch.sim.hindsight_pricing import _lower, _value, dual_bound, exact_pricing, lagrangian

ORTHOGONAL = "\n".join(["......", "..##..", "......", ".#....", "......"])


def _check_pricing(solver: HindsightSolver, pi: np.ndarray, label: object) -> None:
    p = solver.p
    for k in range(p.k):
        minimum = _subset_minimum(solver, k, pi)
        low, chosen = exact_pricing(p, k, pi)
        tol = 1e-9 * (1.0 + abs(minimum))
        assert low <= minimum + tol, (label, k, low, minimum)
        assert low >= minimum - 1e-7 * (1.0 + abs(minimum)), (label, k, low, minimum)
        replayed = float(_costs(solver, k, chosen)[0] - chosen.astype(float) @ pi)
        assert replayed == pytest.approx(min(minimum, 0.0), rel=1e-9, abs=1e-7), (label, k)
        assert not (chosen & ~p.mask[:, k]).any()
        # A short horizon (a tail floor past it) stays below; none at all is exact.
        for horizon in (0.3, 2.0, np.inf):
            low_h, _ = exact_pricing(p, k, pi, horizon)
            assert low_h <= minimum + tol, (label, k, horizon)
        assert low_h == pytest.approx(low, rel=1e-9, abs=1e-9)


@pytest.mark.slow  # compiles the pricing kernels and enumerates 2**10 subsets per UAV
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_exact_pricing_is_the_minimum_over_every_subset(after_service: str) -> None:
    """Random, large and negative multipliers on random small episodes (speeds, service
    times, rates, a walled field that cuts UAVs off)."""
    rng = np.random.default_rng(21)
    for case in range(8):
        config = _config(600 + case, 10, after_service=after_service, walled=case == 7)
        env = _sim(config, case)
        solver = HindsightSolver(compile_problem(env.sim))
        for scale in (0.0, 2.0, 6.0, 30.0):
            pi = rng.normal(scale, 1.0 + scale, size=solver.p.n)
            _check_pricing(solver, pi, (case, scale))


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_exact_pricing_on_free_times_at_the_jumps(after_service: str) -> None:
    """Integer arrival and service times on a field of unit steps: free times meet the
    decision times minus the way home's times exactly, where the arrival jumps (the
    simulator's float comparison decides there, and the functions must not be above it)."""
    rng = np.random.default_rng(22)
    for case in range(6):
        config = {
            "n_uavs": 2,
            "speeds": 1.0,
            "bases": [[0, 0], [4, 5]],
            "after_service": after_service,
            "field": {"kind": "ascii", "ascii": ORTHOGONAL},
            "incidents": {"rate": 1.0, "n_incidents": 10, "service_time": 1.0},
        }
        env = _sim(config, case)
        p = compile_problem(env.sim)
        times = np.floor(p.times) + (0.5 * rng.integers(0, 2, size=p.n) if case % 2 else 0.0)
        p = dataclasses.replace(p, times=np.maximum.accumulate(times))
        solver = HindsightSolver(p)
        for scale in (1.0, 4.0, 12.0):
            pi = np.round(rng.normal(scale, 1.0 + scale, size=p.n))
            _check_pricing(solver, pi, (case, scale))


def test_lower_envelope_is_the_pointwise_minimum() -> None:
    """Random runs of segments (slopes 0-3, jumps both ways): ``_lower`` agrees with the
    minimum of the two functions at every sample, inside and outside the second's domain."""
    rng = np.random.default_rng(23)

    def run(lo: float, hi: float, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.sort(np.concatenate(([lo, hi], rng.uniform(lo, hi, size=count - 1))))
        return x, rng.normal(0.0, 3.0, size=count), rng.integers(0, 4, size=count).astype(float)

    for _ in range(200):
        ax, ay, as_ = run(0.0, 10.0, int(rng.integers(1, 12)))
        lo, hi = np.sort(rng.uniform(0.0, 10.0, size=2))
        gx, gy, gs = run(lo, hi, int(rng.integers(1, 12)))
        size = 2 * (ax.size + gx.size) + 4
        ox, oy, os_ = np.zeros(size + 1), np.zeros(size), np.zeros(size)
        on = _lower(ax, ay, as_, ay.size, gx, gy, gs, gy.size, ox, oy, os_)
        assert ox[0] == ax[0] and ox[on] == ax[-1]
        assert np.all(np.diff(ox[: on + 1]) > 0)
        for at in rng.uniform(0.0, 10.0, size=50):
            want = _value(ax, ay, as_, 0, ay.size, at)
            if gx[0] <= at < gx[-1]:
                want = min(want, _value(gx, gy, gs, 0, gy.size, at))
            got = _value(ox, oy, os_, 0, on, at)
            assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_dual_bound_is_below_the_optimum_and_its_plan_is_real(after_service: str) -> None:
    """On random small episodes the dual bound (every ``L`` it evaluates) is at most the
    brute-force optimum, ``lagrangian`` at any multipliers too, and the integer master's plan
    costs what its replay says."""
    rng = np.random.default_rng(24)
    for case in range(5):
        config = _config(700 + case, 9, after_service=after_service, walled=case == 4)
        env = _sim(config, case)
        optimum, best = _brute_force(env.sim)
        solver = HindsightSolver(compile_problem(env.sim))
        greedy = solver.greedy()
        tol = 1e-9 * (1.0 + optimum)
        for scale in (0.0, 3.0, 20.0):
            value, sets = lagrangian(solver.p, rng.normal(scale, 1.0 + scale, size=solver.p.n))
            assert value <= optimum + tol, (case, scale)
            assert len(sets) == solver.p.k
        result = dual_bound(solver, [greedy], float("inf"), solver.cost(greedy))
        assert result.bound <= optimum + tol, case
        assert result.converged or result.bound >= solver.cost(greedy) - tol
        assert result.actions is not None
        assert result.cost == pytest.approx(solver.cost(result.actions), rel=1e-12)
        assert result.cost >= optimum - tol
        assert solver.cost(np.array(best)) == pytest.approx(optimum, rel=1e-9, abs=1e-9)
