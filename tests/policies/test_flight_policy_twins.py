"""The flight oracle's continuous commands against their slow twins: the per-UAV numpy
formulas the fast code replaced (``np.clip`` of the float32 scaled move, waypoints compared
as arrays), step for step over whole episodes, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_dispatch import fleet_v0
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.policies.flight import OracleFlightPolicy, _velocity
from uav_dispatch.sim import flight

L = flight.LATTICE


def velocity_twin(step: float, dx: int, dy: int) -> np.ndarray:
    """The command as first written: scaled move, float32 cast, then clipped."""
    length = math.hypot(dx, dy)
    scale = 1.0 / max(length, step) if length else 0.0
    return np.clip(np.array([dx * scale, dy * scale], dtype=np.float32), -1.0, 1.0)


def test_velocity_equals_its_twin() -> None:
    rng = np.random.default_rng(0)
    cases = [(0, 0, 0.5 * L), (L, 0, float(L)), (-L, 0, float(L)), (0, -3, 1.0), (3, 4, 5.0)]
    # Axis moves longer than the step: dx * (1 / dx) rounds to 1 + 1 ulp for some dx.
    cases += [(int(d), 0, 1.0) for d in rng.integers(1, 50 * L, size=2000)]
    cases += [(0, -int(d), 1.0) for d in rng.integers(1, 50 * L, size=2000)]
    moves = rng.integers(-3 * L, 3 * L, size=(5000, 2))
    steps = rng.uniform(0.01, 2.0, size=5000) * L
    cases += [(int(x), int(y), float(s)) for (x, y), s in zip(moves, steps, strict=True)]
    # Moves exactly one step long (length == step).
    cases += [(int(x), 0, float(abs(x))) for x in moves[:500, 0] if x]
    for dx, dy, step in cases:
        got, want = _velocity(step, dx, dy), velocity_twin(step, dx, dy)
        assert got.dtype == want.dtype == np.float32
        assert got.tobytes() == want.tobytes(), (dx, dy, step)
        assert (np.abs(got) <= 1.0).all()


class TwinOracleFlight:
    """The continuous branch of ``OracleFlightPolicy.act`` as first written (numpy arrays
    per UAV), planning with the policy under test's own :meth:`plan`."""

    def __init__(self, policy: OracleFlightPolicy) -> None:
        self.policy = policy
        k = policy.env.config.n_uavs
        self.plans: list[np.ndarray | None] = [None] * k
        self.targets = [-1] * k
        self.next = [0] * k

    def act(self) -> dict[str, np.ndarray]:
        env, sim = self.policy.env, self.policy.sim
        actions = {}
        for agent in env.agents:
            k = env.agent_index(agent)
            if sim.serving[k]:
                actions[agent] = np.zeros(2, dtype=np.float32)
                continue
            if self.plans[k] is None or self.targets[k] != sim.targets[k]:
                self.plans[k] = self.policy.plan(k)
                self.targets[k] = int(sim.targets[k])
                self.next[k] = 0
            waypoints, pos = self.plans[k], sim.pos[k]
            i = self.next[k]
            while i < len(waypoints) and (waypoints[i] == pos).all():
                i += 1
            self.next[k] = i
            if i == len(waypoints):
                actions[agent] = np.zeros(2, dtype=np.float32)
            else:
                dx, dy = (waypoints[i] - pos).tolist()
                actions[agent] = velocity_twin(sim.step_len[k] * L, dx, dy)
        return actions


@pytest.mark.parametrize("name", ["fleet/tiny", "fleet/rooms_hotspots"])
def test_oracle_flight_equals_its_twin_over_episodes(name: str) -> None:
    _, kwargs = load_fleet_scenario(name)
    env = fleet_v0.parallel_env(**kwargs)
    policy = OracleFlightPolicy()
    steps = 0
    for seed in (0, 1, 2):
        obs, infos = env.reset(seed=seed)
        policy.reset(env, seed)
        twin = TwinOracleFlight(policy)
        while env.agents:
            want = twin.act()
            got = policy.act(obs, infos)
            assert got.keys() == want.keys()
            for agent, action in got.items():
                assert action.dtype == np.float32
                assert action.tobytes() == want[agent].tobytes(), (seed, steps, agent)
            obs, _, _, _, infos = env.step(got)
            steps += 1
    assert steps > 100  # the comparison ran (episodes of tens of steps)


def discrete_heading_twin(policy: OracleFlightPolicy, state: dict, k: int) -> int:
    """``OracleFlightPolicy.discrete_heading`` as first written: the oracle's exact column of
    every target, the choice in one pass (its own per-leg ``state``)."""
    env, sim = policy.env, policy.sim
    target = int(sim.targets[k])
    if state.get(k, (None,))[0] != target:
        state[k] = (target, env.oracle.distances_to(target), set(), policy.heading_moves(k))
    _, column, visited, moves = state[k]
    x0, y0 = int(sim.pos[k, 0]), int(sim.pos[k, 1])
    visited.add((x0, y0))
    best, best_h, fallback, fallback_h = math.inf, 16, math.inf, 16
    for h in range(16):
        x1, y1 = x0 + int(moves[h, 0]), y0 + int(moves[h, 1])
        if flight.segment_blocked(sim.grid, x0, y0, x1, y1):
            continue
        value, _ = flight.entry(sim.grid, x1, y1, column)
        if value < fallback:
            fallback, fallback_h = value, h
        if value < best and (x1, y1) not in visited:
            best, best_h = value, h
    return best_h if best < math.inf else fallback_h


def test_discrete_oracle_flight_on_site_trees_equals_the_exact_column() -> None:
    # Discrete headings with demand sites and fixed bases (every target has a tree): the
    # policy reads the trees and hands near ties to the exact column; each heading equals
    # the exact column's, and both branches run.
    kwargs = {
        "n_uavs": 3,
        "speeds": [1.0, 1.5, 2.0],
        "bases": [[0, 0], [9, 9], [5, 2]],
        "field": {
            "kind": "uniform",
            "params": {"height": 10, "width": 10, "n_obstacles": 15},
            "seed": 1,
        },
        "incidents": {
            "rate": 0.5,
            "n_incidents": 10,
            "service_time": 0.5,
            "sites": {"count": 6, "seed": 3},
        },
        "action_type": "discrete",
        "max_cycles": 120,
        "arrival_radius": 1.5,
    }
    env = fleet_v0.parallel_env(**kwargs)
    policy = OracleFlightPolicy()
    tree_steps = switched = steps = 0
    for seed in (0, 1, 2):
        obs, infos = env.reset(seed=seed)
        policy.reset(env, seed)
        state: dict = {}
        while env.agents:
            before = list(zip(policy._targets, policy._exact, strict=True))
            want = {
                agent: 16 if policy.sim.serving[k] else discrete_heading_twin(policy, state, k)
                for agent, k in ((a, env.agent_index(a)) for a in env.agents)
            }
            got = policy.act(obs, infos)
            assert got == want, (seed, steps)
            after = list(zip(policy._targets, policy._exact, strict=True))
            tree_steps += sum(not exact for _, exact in after)
            switched += sum(b == (t, False) and a == (t, True) for b, a, t in
                            zip(before, after, policy._targets, strict=True))  # fmt: skip
            obs, _, _, _, infos = env.step(got)
            steps += 1
    assert steps > 100 and tree_steps > 0 and switched > 0, (steps, tree_steps, switched)
