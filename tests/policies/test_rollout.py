"""Rollout dispatch: the oracle at H = 0, blind to the episode's real future, reproducible."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import uav_dispatch.envs  # noqa: F401 (registers the envs)
from uav_dispatch.policies.dispatch import OraclePolicy, make_policy
from uav_dispatch.policies.rollout import RolloutPolicy
from uav_dispatch.sim.incidents import IncidentStream

HOTSPOTS = "uav_dispatch/Dispatch-Hotspots-v0"


def play(env_id: str, policy, seed: int, steps: int | None = None) -> list[int]:
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    actions: list[int] = []
    done = False
    while not done and (steps is None or len(actions) < steps):
        actions.append(policy.act(obs, info))
        obs, _, terminated, truncated, info = env.step(actions[-1])
        done = terminated or truncated
    return actions


@pytest.mark.parametrize("options", [{"horizon": 0}, {"samples": 0}])
def test_no_lookahead_is_the_oracle(options):
    assert play("uav_dispatch/Dispatch-Tiny-v0", RolloutPolicy(**options), 3) == play(
        "uav_dispatch/Dispatch-Tiny-v0", OraclePolicy(), 3
    )
    rollout = play(HOTSPOTS, RolloutPolicy(**options), 0, steps=40)
    assert rollout == play(HOTSPOTS, OraclePolicy(), 0, steps=40)


def test_lookahead_departs_from_greedy_and_is_reproducible():
    first = play(HOTSPOTS, RolloutPolicy(samples=3, horizon=4), 2, steps=40)
    assert first == play(HOTSPOTS, RolloutPolicy(samples=3, horizon=4), 2, steps=40)
    assert first != play(HOTSPOTS, OraclePolicy(), 2, steps=40)


def test_the_episodes_real_future_is_never_read():
    env = gym.make(HOTSPOTS)
    policy = RolloutPolicy(samples=2, horizon=5)
    obs, info = env.reset(seed=5)
    policy.reset(env, seed=5)
    sim = env.unwrapped.sim
    real = sim.stream
    other = np.random.default_rng(99)
    for _ in range(25):
        i = sim.index
        rng = copy.deepcopy(policy.rng)
        action = policy.act(obs, info)
        # The same decision with another future: later times, cells and every service time.
        times = real.times.copy()
        times[i + 1 :] += np.cumsum(other.exponential(1.0, times.size - i - 1))
        cells = real.cells.copy()
        cells[i + 1 :] = other.choice(env.unwrapped.field.free_cells, cells.size - i - 1)
        service = other.uniform(0.0, 5.0, real.service.size)
        sim.stream = IncidentStream(times=times, cells=cells, service=service)
        policy.rng = rng
        assert policy.act(obs, info) == action
        assert policy._branch is not None and policy._branch.stream is not sim.stream
        sim.stream = real
        obs, _, _, _, info = env.step(action)


def test_specs_and_bad_input():
    policy = make_policy("rollout:M=3,H=7")
    assert (policy.samples, policy.horizon, policy.name) == (3, 7, "rollout:M=3,H=7")
    default = make_policy("rollout")
    assert (default.samples, default.horizon) == (RolloutPolicy().samples, RolloutPolicy().horizon)
    for spec, message in [
        ("rollout:M=-1", "M must be finite and >= 0"),
        ("rollout:H=2.5", "H must be an integer"),
        ("rollout:K=3", "bad option 'K=3'"),
    ]:
        with pytest.raises(ValueError, match=message):
            make_policy(spec)
    with pytest.raises(TypeError, match="samples must be an integer"):
        RolloutPolicy(samples=2.0)
    with pytest.raises(RuntimeError, match="reset"):
        RolloutPolicy().act(None, {"etas": np.zeros(2)})


def test_sampled_futures_follow_the_incident_model():
    env = gym.make(HOTSPOTS)
    env.reset(seed=0)
    sampler = env.unwrapped.sim.get_state().sampler
    future = sampler.sample(np.random.default_rng(1), (400, 50))
    assert future.times.shape == future.cells.shape == future.service.shape == (400, 50)
    gaps = np.diff(future.times, axis=1, prepend=0.0)
    assert (gaps > 0).all()
    rate = env.unwrapped.config.incidents.rate
    assert gaps.mean() == pytest.approx(1.0 / rate, rel=0.02)
    assert np.isin(future.cells, env.unwrapped.field.free_cells).all()
    # The hotspot (weight 25 within radius 4 of (6, 6)) draws its share of the incidents.
    field = env.unwrapped.field
    free_rows, free_cols = np.divmod(field.free_cells, field.width)
    inside = np.hypot(free_rows - 6, free_cols - 6) <= 4.0
    expected = 26 * inside.sum() / (26 * inside.sum() + (~inside).sum())
    rows, cols = np.divmod(future.cells, field.width)
    assert np.mean(np.hypot(rows - 6, cols - 6) <= 4.0) == pytest.approx(expected, abs=0.01)
    assert (future.service == 1.0).all()  # the scenario's constant service time


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        (HOTSPOTS, {}),
        ("uav_dispatch/Dispatch-Paper10x10-v0", {}),  # random bases
        ("uav_dispatch/Dispatch-Tiny-v0", {"after_service": "stay"}),  # two speeds, no return
    ],
)
def test_compiled_branches_equal_the_simulator_branches(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    fast = RolloutPolicy(samples=3, horizon=6)
    slow = RolloutPolicy(samples=3, horizon=6, compiled=False)
    obs, info = env.reset(seed=3)
    fast.reset(env, seed=3)
    slow.reset(env, seed=3)
    checked = 0
    for _ in range(30):
        state = env.unwrapped.sim.get_state()
        candidates = np.flatnonzero(np.isfinite(info["etas"]))
        horizon = min(6, env.unwrapped.config.incidents.n_incidents - state.decided - 1)
        if candidates.size > 1 and horizon > 0:
            slow.rng = copy.deepcopy(fast.rng)
            compiled = fast.future_costs(state, candidates, horizon)
            assert fast._tables is not None  # the kernel ran
            np.testing.assert_array_equal(compiled, slow.future_costs(state, candidates, horizon))
            checked += 1
        obs, _, terminated, _, info = env.step(fast.act(obs, info))
        if terminated:
            break
    assert checked >= 5


@pytest.mark.slow  # 20 hotspots episodes of the default rollout: about 10 s
def test_rollout_beats_the_oracle_on_hotspots():
    from uav_dispatch.envs.scenarios import load_scenario
    from uav_dispatch.tools.evaluation.evaluate import evaluate

    env_id, kwargs = load_scenario("hotspots")
    result = evaluate(env_id, kwargs, ["oracle", "coverage", "rollout"], 20, seed=500)
    rows = {row["policy"]: row for row in result.summary()}
    assert rows["coverage"]["regret_ci95_high"] < 0
    assert rows["rollout"]["regret_ci95_high"] < 0
