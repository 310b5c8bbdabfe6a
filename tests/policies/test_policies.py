"""Baseline dispatch policies: the oracle rule, straight line, nearest idle, random."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import uav_dispatch.envs  # noqa: F401 (registers the envs)
from uav_dispatch import Field, Oracle
from uav_dispatch.policies import dispatch as policies
from uav_dispatch.policies.dispatch import (
    POLICIES,
    DispatchPolicy,
    NearestIdlePolicy,
    NearestStraightLinePolicy,
    OraclePolicy,
    RandomPolicy,
    make_policy,
)

FIELD = Field.random(12, 12, 30, seed=5)
ORACLE = Oracle(FIELD)

# Row 1 is a full wall: (0, 0) is 2 cells from (2, 0) in a straight line but cannot reach it.
WALLED = Field.from_ascii(
    """
    ......
    @@@@@@
    ......
    ......
    """
)


def fake_env(field: Field, oracle: Oracle | None = None) -> SimpleNamespace:
    unwrapped = SimpleNamespace(field=field, oracle=oracle or Oracle(field))
    return SimpleNamespace(unwrapped=unwrapped)


def state_info(oracle: Oracle, cells, target, speeds, ready, now=0.0) -> dict:
    decision = oracle.dispatch(cells, target, speeds, ready)
    etas = np.array(decision.etas)
    return {
        "etas": etas,
        "action_mask": np.isfinite(etas) if np.isfinite(etas).any() else np.ones(len(etas), bool),
        "incident": int(target),
        "uav_cells": np.asarray(cells, dtype=np.int64),
        "ready_times": np.asarray(ready, dtype=np.float64),
        "speeds": np.asarray(speeds, dtype=np.float64),
        "time": now,
        "idle": np.asarray(ready) <= now,
    }


@st.composite
def fleet_states(draw):
    k = draw(st.integers(1, 8))
    free = FIELD.free_cells
    index = st.integers(0, len(free) - 1)
    cells = [int(free[draw(index)]) for _ in range(k)]
    target = int(free[draw(index)])
    # Few distinct speeds and ready times, so exact ties happen often.
    speeds = [draw(st.sampled_from([0.5, 1.0, 2.0])) for _ in range(k)]
    ready = [draw(st.sampled_from([0.0, 0.0, 1.0, 3.5])) for _ in range(k)]
    return cells, target, speeds, ready


@settings(max_examples=150, deadline=None)
@given(fleet_states())
def test_oracle_policy_equals_oracle_dispatch(state):
    cells, target, speeds, ready = state
    policy = OraclePolicy()
    policy.reset(fake_env(FIELD, ORACLE))
    decision = ORACLE.dispatch(cells, target, speeds, ready)
    action = policy.act(None, state_info(ORACLE, cells, target, speeds, ready))
    assert action == (0 if decision.uav is None else decision.uav)


def test_oracle_policy_breaks_ties_to_the_lowest_index():
    policy = OraclePolicy()
    assert policy.act(None, {"etas": np.array([2.0, 1.0, 1.0 + 1e-9, 1.0])}) == 1
    assert policy.act(None, {"etas": np.array([np.inf, np.inf])}) == 0


def test_oracle_policy_follows_the_env_oracle_over_whole_episodes():
    env = gym.make("uav_dispatch/Dispatch-v0", n_uavs=4, disable_env_checker=True)
    policy = make_policy("oracle")
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        policy.reset(env, seed)
        oracle = env.unwrapped.oracle
        done = False
        while not done:
            action = policy.act(obs, info)
            decision = oracle.dispatch(
                info["uav_cells"], info["incident"], info["speeds"], info["ready_times"]
            )
            assert action == decision.uav
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert info["metrics"]["dropped"] == 0


def test_straight_line_picks_the_euclidean_nearest_even_when_walled_off():
    wall = WALLED.cell_index
    cells = [wall(0, 0), wall(3, 5)]
    target = wall(2, 0)
    info = state_info(Oracle(WALLED), cells, target, [1.0, 1.0], [0.0, 0.0])
    assert not np.isfinite(info["etas"][0])  # the row-1 wall has no gap
    policy = NearestStraightLinePolicy()
    policy.reset(fake_env(WALLED))
    assert policy.act(None, info) == 0
    assert make_policy("oracle").act(None, info) == 1


@settings(max_examples=100, deadline=None)
@given(fleet_states())
def test_straight_line_minimises_ready_plus_euclidean_over_speed(state):
    cells, target, speeds, ready = state
    policy = NearestStraightLinePolicy()
    policy.reset(fake_env(FIELD, ORACLE))
    action = policy.act(None, state_info(ORACLE, cells, target, speeds, ready))
    tx, ty = FIELD.cell_center(target)
    etas = [
        r + np.hypot(FIELD.cell_center(c)[0] - tx, FIELD.cell_center(c)[1] - ty) / s
        for c, s, r in zip(cells, speeds, ready, strict=True)
    ]
    assert action == int(np.argmin(etas))


def test_nearest_idle_uses_planner_distance_among_idle_then_falls_back():
    cells = [int(c) for c in FIELD.free_cells[[0, 40, 80, 100]]]
    target = int(FIELD.free_cells[60])
    distance = ORACLE.distances_to(target)[cells]
    policy = NearestIdlePolicy()
    policy.reset(fake_env(FIELD, ORACLE))
    # UAV speeds make ETAs disagree with distances: nearest idle ignores them.
    info = state_info(ORACLE, cells, target, [0.1, 5.0, 5.0, 5.0], [0.0, 0.0, 2.0, 0.0])
    idle = np.flatnonzero(info["idle"])
    assert policy.act(None, info) == idle[np.argmin(distance[idle])]
    busy = state_info(ORACLE, cells, target, [1.0] * 4, [1.0, 2.0, 0.5, 3.0])
    assert not busy["idle"].any()
    assert policy.act(None, busy) == OraclePolicy().act(None, busy)


def test_random_respects_the_mask_and_is_reproducible_per_seed():
    mask = np.array([False, True, False, True, True])
    info = {"action_mask": mask}
    policy = RandomPolicy()

    def draws(seed: int) -> list[int]:
        policy.reset(None, seed)
        return [policy.act(None, info) for _ in range(300)]

    first = draws(7)
    assert set(first) == {1, 3, 4}
    assert draws(7) == first
    assert draws(8) != first
    assert set(draws(1)) <= {1, 3, 4}
    assert RandomPolicy().act(None, {"action_mask": np.zeros(3, bool)}) in {0, 1, 2}


def test_make_policy_knows_every_baseline_and_rejects_the_rest(monkeypatch):
    for name, factory in POLICIES.items():
        policy = make_policy(name)
        assert isinstance(policy, DispatchPolicy) and policy.name == name
        assert isinstance(policy, factory)
    with pytest.raises(ValueError, match="oracle, nearest_straight_line, nearest_idle, random"):
        make_policy("greedy")
    with pytest.raises(ValueError, match="known schemes"):
        make_policy("onnx:models/ppo.onnx")
    with pytest.raises(TypeError):
        make_policy(3)

    class Loaded(OraclePolicy):
        def __init__(self, path: str) -> None:
            super().__init__()
            self.path = path

    monkeypatch.setattr(policies, "POLICY_SCHEMES", {})
    policies.register_policy("sb3", Loaded, scheme=True)
    assert make_policy("sb3:models/ppo.zip").path == "models/ppo.zip"
    with pytest.raises(ValueError, match="sb3"):
        make_policy("sb3:")


@pytest.mark.parametrize("name", list(POLICIES))
def test_every_baseline_plays_a_whole_episode(name):
    env = gym.make(
        "uav_dispatch/Dispatch-v0",
        field={"kind": "uniform", "params": {"height": 8, "width": 8, "n_obstacles": 16}},
        incidents={"n_incidents": 20, "rate": 0.5},
        disable_env_checker=True,
    )
    policy = make_policy(name)
    obs, info = env.reset(seed=3)
    policy.reset(env, 3)
    steps, done = 0, False
    while not done:
        action = policy.act(obs, info)
        assert isinstance(action, int) and 0 <= action < env.action_space.n
        obs, _, terminated, truncated, info = env.step(action)
        steps, done = steps + 1, terminated or truncated
    assert steps == 20 and info["metrics"]["n_incidents"] == 20


def test_sb3_scheme_is_loaded_on_first_use(tmp_path):
    # uav_dispatch.policies.learned registers "sb3" when imported; make_policy imports it lazily.
    with pytest.raises(FileNotFoundError, match="not found"):
        make_policy(f"sb3:{tmp_path / 'missing.zip'}")


def counted(function: Any, calls: list) -> Any:
    """``function``, logging each argument in ``calls``."""

    def wrapper(argument: Any) -> Any:
        calls.append(argument)
        return function(argument)

    return wrapper


@pytest.mark.parametrize("engine", ["floyd_warshall", "visibility_search"])
def test_nearest_idle_on_site_trees_equals_the_exact_search(engine: str) -> None:
    """With demand sites nearest-idle reads the incident's tree, and hands near ties between
    different cells to the exact search: every choice equals the exact search's alone (its
    slow twin: the policy with no routes), and both branches run."""
    # Bases at the corners of an open square and sites on its axes: idle UAVs are often
    # at equal distances from an incident (exact ties of different cells).
    kwargs = {
        "n_uavs": 5,
        "bases": [[0, 0], [0, 8], [8, 0], [8, 8], [4, 1]],
        "field": {"kind": "ascii", "ascii": "\n".join(["." * 9] * 9), "engine": engine},
        "incidents": {
            "rate": 0.4,
            "n_incidents": 60,
            "sites": [[4, 4], [0, 4], [4, 0], [8, 4], [4, 8], [2, 6], [6, 2], [1, 1]],
        },
    }
    env = gym.make("uav_dispatch/Dispatch-v0", **kwargs)
    fast, twin = NearestIdlePolicy(), NearestIdlePolicy()
    searches, decisions = [], 0
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        fast.reset(env, seed)
        twin.reset(env, seed)
        twin.routes = None  # the exact search only
        assert fast.routes is not None and fast.routes.site_trees
        fast.oracle = SimpleNamespace(distances_to=counted(fast.oracle.distances_to, searches))
        done = False
        while not done:
            action = fast.act(obs, info)
            assert action == twin.act(obs, info), (seed, decisions)
            obs, _, terminated, truncated, info = env.step(action)
            done, decisions = terminated or truncated, decisions + 1
    # Most decisions were look-ups; some near ties went to the search.
    assert 0 < len(searches) < decisions / 2, (len(searches), decisions)
