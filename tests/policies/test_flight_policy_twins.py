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
