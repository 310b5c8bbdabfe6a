"""The hindsight solver against brute force over the simulator itself: its compiled transition
gives the simulator's response times bit for bit, its value is the optimum over every mask
sequence, and no bound it uses (the branch and bound's, the interval DP's, merged or exact)
ever exceeds the brute-force optimum of the subtree it bounds."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from uav_dispatch.envs import DispatchEnv
from uav_dispatch.policies.hindsight import solve_hindsight
from uav_dispatch.sim.hindsight import (
    OPTIMAL_RTOL,
    HindsightSolver,
    _arrival_at,
    _arrival_range,
    compile_problem,
)
from uav_dispatch.sim.hindsight_solve import solve_simulator
from uav_dispatch.sim.simulator import DispatchSimulator

#: A wall with no door: UAV 2's base is on the right, the others' on the left, so incidents
#: on one side are reachable by one group only.
WALLED = "\n".join(["....#..."] * 6)


def _config(seed: int, n: int, *, after_service: str, walled: bool = False) -> dict[str, Any]:
    """A small random scenario: varied speeds, service times, rates and fields."""
    rng = np.random.default_rng(seed)
    k = 3 if walled else int(rng.integers(2, 4))
    field: dict[str, Any]
    if walled:
        field = {"kind": "ascii", "ascii": WALLED}
        bases: Any = [[0, 0], [5, 1], [2, 7]]
    else:
        field = {
            "kind": "uniform",
            "params": {"height": 7, "width": 7, "n_obstacles": int(rng.integers(0, 12))},
            "seed": int(rng.integers(100)),
        }
        bases = "random"
    return {
        "n_uavs": k,
        "speeds": [float(v) for v in rng.choice([0.5, 1.0, 1.0, 2.0], size=k)],
        "bases": bases,
        "after_service": after_service,
        "field": field,
        "incidents": {
            "rate": float(rng.choice([0.3, 1.0, 3.0])),
            "n_incidents": n,
            "service_time": float(rng.choice([0.0, 0.5, 2.0])),
            "service_distribution": str(rng.choice(["constant", "exponential", "uniform"])),
        },
    }


def _brute_force(sim: DispatchSimulator) -> tuple[float, list[int]]:
    """The smallest sum of served responses over every mask sequence from ``sim``'s current
    state (the simulator's own transition, through its snapshots), and one sequence."""
    best = [math.inf, []]

    def visit(prefix: list[int], so_far: float) -> None:
        if sim.done:
            if so_far < best[0]:
                best[0], best[1] = so_far, list(prefix)
            return
        state = sim.get_state()
        reachable = np.flatnonzero(np.isfinite(sim.etas)).tolist() or [0]
        for k in reachable:
            outcome = sim.decide(k)
            gain = outcome.response_time if outcome.served else 0.0
            visit([*prefix, k], so_far + gain)
            sim.set_state(state)

    visit([], 0.0)
    return float(best[0]), list(best[1])


def _sim(config: dict[str, Any], seed: int) -> DispatchEnv:
    env = DispatchEnv(**config)
    env.reset(seed=seed)
    return env


def _mask_sequence(sim: DispatchSimulator, rng: np.random.Generator) -> list[float]:
    out = []
    while not sim.done:
        reachable = np.flatnonzero(np.isfinite(sim.etas))
        k = int(rng.choice(reachable)) if reachable.size else int(rng.integers(len(sim.etas)))
        out.append(k)
        sim.decide(k)
    return out


@pytest.mark.slow  # compiles the solver's kernels (tens of seconds from a cold numba cache)
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_compiled_transition_is_the_simulators(after_service: str) -> None:
    rng = np.random.default_rng(0)
    for case in range(3):
        config = _config(case, 25, after_service=after_service, walled=case == 2)
        env = _sim(config, case)
        start = env.sim.get_state()
        solver = HindsightSolver(compile_problem(env.sim))
        for _ in range(3):
            env.sim.set_state(start)
            actions = _mask_sequence(env.sim, rng)
            assert np.array_equal(solver.responses(actions), env.sim.response_times)
        env.sim.set_state(start)
        greedy = solver.greedy()
        while not env.sim.done:
            env.sim.decide(int(np.argmin(env.sim.etas)))
        assert np.array_equal(solver.responses(greedy), env.sim.response_times)


@pytest.mark.slow  # compiles every solver kernel (tens of seconds from a cold numba cache)
def test_tiny_optimum_equals_brute_force_and_replays_exactly() -> None:
    """The issue's probe: Dispatch-Tiny-v0, seed 0, greedy 2.674, the optimum 2.137."""
    config = {
        "n_uavs": 2,
        "speeds": [1.0, 1.5],
        "field": {
            "kind": "uniform",
            "params": {"height": 8, "width": 8, "n_obstacles": 8},
            "seed": 0,
        },
        "incidents": {"rate": 0.3, "n_incidents": 10, "service_time": 0.5},
    }
    env = _sim(config, 0)
    served = compile_problem(env.sim).served
    brute, _ = _brute_force(env.sim)
    plan = solve_hindsight(config, 0, time_limit=30.0)
    assert plan.status == "optimal"
    assert plan.value == pytest.approx(brute / served, rel=1e-12)
    assert round(plan.value, 3) == 2.137 and round(plan.greedy_value, 3) == 2.674
    assert plan.lower_bound <= plan.value
    env.reset(seed=0)
    for k in plan.actions:
        *_, terminated, _, info = env.step(k)
    assert terminated and info["metrics"]["mean_response_time"] == plan.value


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_solver_matches_brute_force_on_random_scenarios(after_service: str) -> None:
    for case in range(8):
        n = 6 + case % 3
        config = _config(100 + case, n, after_service=after_service, walled=case % 4 == 3)
        env = _sim(config, case)
        brute, _ = _brute_force(env.sim)
        served = compile_problem(env.sim).served
        plan = solve_simulator(env.sim, time_limit=30.0)
        assert plan.status == "optimal", case
        if served:
            assert plan.value == pytest.approx(brute / served, rel=1e-12), case
            assert plan.lower_bound <= brute / served * (1 + 1e-12), case
            assert abs(plan.value - plan.lower_bound) <= OPTIMAL_RTOL * plan.value
        assert env.sim.done  # the plan was replayed in the simulator


@pytest.mark.slow
@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_bounds_never_exceed_the_subtree_optimum(after_service: str) -> None:
    """From random prefixes (random states), the branch and bound's bound of the subtree is at
    most the brute-force optimum of the subtree; the interval DP's bound, exact and with
    forced merges of every label of a code into one, at most the optimum of the episode."""
    rng = np.random.default_rng(5)
    for case in range(6):
        config = _config(200 + case, 9, after_service=after_service, walled=case == 5)
        env = _sim(config, case)
        sim = env.sim
        solver = HindsightSolver(compile_problem(sim))
        start = sim.get_state()
        optimum, _ = _brute_force(sim)
        for eps, key_cap in ((0.0, 10**6), (0.5, 2), (100.0, 1)):
            bound, witness, _ = solver.interval_bound(math.inf, eps=eps, key_cap=key_cap)
            assert bound <= optimum * (1 + 1e-12) + 1e-12, (case, eps)
            assert witness is not None and solver.cost(witness) >= optimum * (1 - 1e-12)
            if eps == 0.0:
                assert bound == pytest.approx(optimum, rel=1e-9, abs=1e-12)
        for _ in range(4):
            sim.set_state(start)
            depth = int(rng.integers(0, 9))
            prefix = []
            for _ in range(depth):
                reachable = np.flatnonzero(np.isfinite(sim.etas)).tolist() or [0]
                prefix.append(int(rng.choice(reachable)))
                sim.decide(prefix[-1])
            decided = sim.response_times[: sim.index]
            so_far = float(decided[np.isfinite(decided)].sum())
            rest, _ = _brute_force(sim)
            assert solver.bound_after(prefix) <= so_far + rest + 1e-9 * (1 + so_far + rest)


@pytest.mark.slow
def test_time_limit_returns_the_best_plan_so_far_with_a_gap() -> None:
    config = _config(7, 60, after_service="return")
    config["incidents"]["rate"] = 3.0
    env = _sim(config, 1)
    plan = solve_simulator(env.sim, time_limit=0.5)
    assert plan.status == "gap"
    assert plan.seconds < 5.0
    assert plan.lower_bound <= plan.value <= plan.greedy_value * (1 + 1e-12)
    assert env.sim.metrics()["mean_response_time"] == plan.value


def test_bad_arguments() -> None:
    config = _config(1, 5, after_service="return")
    with pytest.raises(ValueError, match="time_limit"):
        solve_hindsight(config, 0, time_limit=0.0)
    with pytest.raises(TypeError, match="seed"):
        solve_hindsight(config, 1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed"):
        solve_hindsight(config, -1)
    with pytest.raises(TypeError, match="config_or_env"):
        solve_hindsight(3, 0)
    env = _sim(config, 0)
    env.sim.decide(0)
    with pytest.raises(RuntimeError, match="start"):
        compile_problem(env.sim)


@pytest.mark.parametrize("after_service", ["return", "stay"])
def test_arrival_range_holds_every_free_time_in_the_interval(after_service: str) -> None:
    """The interval DP's range of arrivals contains the exact arrival at every sampled free
    time of the interval, the piece ends (where the ready waypoint changes) included."""
    rng = np.random.default_rng(11)
    config = _config(3, 40, after_service=after_service)
    config["incidents"]["rate"] = 1.0
    env = _sim(config, 2)
    p = compile_problem(env.sim)
    args = (p.times, p.inc, p.dist, p.bases, p.speeds, p.returns, p.plan_cells, p.plan_times)
    checked = 0
    for _ in range(300):
        j = int(rng.integers(1, p.n))
        i = int(rng.integers(0, j))
        k = int(rng.integers(p.k))
        if not (p.mask[i, k] and p.mask[j, k]):
            continue
        lo = p.times[i] + p.service[i] + float(rng.uniform(0, 3))
        hi = lo + float(rng.choice([0.0, 0.5, 5.0, 30.0]))
        low, high = _arrival_range(k, i, lo, hi, j, *args, p.plan_len)
        ends = p.times[j] - p.plan_times[k, i, : p.plan_len[k, i]]
        samples = np.concatenate([np.linspace(lo, hi, 301), ends[(ends >= lo) & (ends <= hi)]])
        for f in samples:
            exact = _arrival_at(k, i, float(f), j, *args, p.plan_len)
            assert low <= exact <= high, (i, j, k, lo, hi, f)
        checked += 1
    assert checked > 100
