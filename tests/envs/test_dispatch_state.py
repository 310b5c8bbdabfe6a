"""``DispatchEnv.get_state`` / ``set_state`` and the simulator's snapshots: a restored env
continues bit for bit as an untouched twin that took the same actions."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uav_dispatch.envs import DispatchEnv
from uav_dispatch.envs.dispatch_env import DispatchEnvState
from uav_dispatch.sim.simulator import DispatchSimulator, SimState

#: A small fixed field with obstacles, 3 UAVs of different speeds, busy enough that UAVs are
#: often interrupted on their way home.
FIXED: dict[str, Any] = {
    "n_uavs": 3,
    "speeds": [1.0, 1.5, 0.7],
    "bases": "random",
    "field": {"kind": "uniform", "params": {"height": 9, "width": 9, "n_obstacles": 20}, "seed": 3},
    "incidents": {
        "rate": 0.6,
        "n_incidents": 30,
        "service_time": 0.5,
        "service_distribution": "exponential",
    },
}
#: A field drawn anew every episode (the snapshot carries its own field and routes).
REGENERATED: dict[str, Any] = {
    **FIXED,
    "field": {
        "kind": "rooms",
        "params": {"height": 12, "width": 12, "room_size": 4, "door_width": 1},
        "regenerate": True,
    },
}


def _equal(a: Any, b: Any) -> bool:
    """Exact equality of observations, infos and metrics (nested dicts, arrays, floats)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[key], b[key]) for key in a)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return type(a) is type(b) and a == b


def _random_action(env: DispatchEnv, rng: np.random.Generator) -> int:
    return int(rng.integers(env.action_space.n))


def _play(env: DispatchEnv, actions: list[int]) -> list[tuple]:
    out = []
    for action in actions:
        out.append(env.step(action))
        if out[-1][2]:
            break
    return out


def _assert_same_steps(left: list[tuple], right: list[tuple]) -> None:
    assert len(left) == len(right)
    for i, (a, b) in enumerate(zip(left, right, strict=True)):
        for part, x, y in zip(
            ("obs", "reward", "terminated", "truncated", "info"), a, b, strict=True
        ):
            assert _equal(x, y), f"step {i}: {part} differs"


@pytest.mark.parametrize("after_service", ["return", "stay"])
@pytest.mark.parametrize("kwargs", [FIXED, REGENERATED], ids=["fixed", "regenerated"])
def test_restored_env_continues_as_its_twin(kwargs: dict, after_service: str) -> None:
    config = {**kwargs, "after_service": after_service}
    env, twin = DispatchEnv(**config), DispatchEnv(**config)
    rng = np.random.default_rng(7)
    env.reset(seed=11)
    twin.reset(seed=11)
    prefix = [_random_action(env, rng) for _ in range(12)]
    _assert_same_steps(_play(env, prefix), _play(twin, prefix))
    state = env.get_state()
    # Several cycles: wander off on other actions (to the episode's end, and into a new
    # episode on another field), come back, and the continuation is the twin's.
    for cycle in range(3):
        _play(env, [_random_action(env, rng) for _ in range(8 + 10 * cycle)])
        if cycle == 1:
            env.reset(seed=99)
            _play(env, [0, 1, 2])
        env.set_state(state)
    rest = [_random_action(env, rng) for _ in range(40)]
    _assert_same_steps(_play(env, rest), _play(twin, rest))
    assert env.sim.done and twin.sim.done
    # np_random is part of the state: the next unseeded episodes agree too.
    first, second = env.reset(), twin.reset()
    assert _equal(first[0], second[0]) and _equal(first[1], second[1])


def test_state_moves_to_a_fresh_env_of_an_equal_config() -> None:
    source = DispatchEnv(**REGENERATED)
    source.reset(seed=5)
    _play(source, [1, 0, 2, 2, 1])
    state = source.get_state()
    target = DispatchEnv(**REGENERATED)  # never reset: the snapshot brings its field
    target.set_state(state)
    assert target.field is source.field
    actions = [int(a) for a in np.random.default_rng(1).integers(3, size=40)]
    _assert_same_steps(_play(target, actions), _play(source, actions))


def test_snapshot_is_not_changed_by_the_episode() -> None:
    env = DispatchEnv(**FIXED)
    env.reset(seed=2)
    _play(env, [0, 1, 2, 0])
    state = env.get_state()
    frozen = [np.copy(x) for x in _arrays(state)]
    legs = state.sim.timelines.legs
    for cycle in range(2):
        _, _, _, _, info = env.step(1)
        info["etas"][:] = -1.0  # a caller scribbling on its info must not reach the snapshot
        info["action_mask"][:] = False
        _play(env, [2, 0] * 6)
        now = _arrays(state)
        assert len(now) == len(frozen) == 18
        assert all(np.array_equal(a, b) for a, b in zip(frozen, now, strict=True)), cycle
        assert state.sim.timelines.legs == legs
        env.set_state(state)


def _arrays(state: tuple) -> list[np.ndarray]:
    """Every array of a (nested) snapshot."""
    out = []
    for x in state:
        if isinstance(x, np.ndarray):
            out.append(x)
        elif isinstance(x, tuple) and not isinstance(x, str):
            out.extend(_arrays(x))
    return out


def test_simulator_snapshots_branch_like_fresh_replays() -> None:
    """The planner's use: from one snapshot, each first decision then the oracle to the end
    gives the metrics of a simulator replayed from the start with those decisions."""
    env = DispatchEnv(**FIXED)
    env.reset(seed=4)
    sim = env.sim
    prefix = [2, 0, 1, 1, 0]
    for k in prefix:
        sim.decide(k)
    root = sim.get_state()
    for first in range(3):
        sim.set_state(root)
        chosen = [first]
        sim.decide(first)
        while not sim.done:
            chosen.append(int(np.argmin(sim.etas)))
            sim.decide(chosen[-1])
        branched = sim.metrics()
        replay = DispatchEnv(**FIXED)
        replay.reset(seed=4)
        for k in prefix + chosen:
            replay.sim.decide(k)
        assert _equal(branched, replay.sim.metrics())


def test_bad_states_are_refused() -> None:
    env = DispatchEnv(**FIXED)
    with pytest.raises(RuntimeError, match="before reset"):
        env.get_state()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="DispatchEnvState"):
        env.set_state(env.sim.get_state())  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="SimState"):
        env.sim.set_state(env.get_state())  # type: ignore[arg-type]
    other_k = DispatchEnv(**{**FIXED, "n_uavs": 2, "speeds": 1.0})
    other_k.reset(seed=0)
    with pytest.raises(ValueError, match="another config"):
        env.set_state(other_k.get_state())
    with pytest.raises(ValueError, match="UAV options"):
        env.sim.set_state(other_k.sim.get_state())
    moved = {**FIXED, "field": {**FIXED["field"], "seed": 4}}
    other_field = DispatchEnv(**moved)
    other_field.reset(seed=0)
    with pytest.raises(ValueError, match="another config"):
        env.set_state(other_field.get_state())
    with pytest.raises(ValueError, match="another field"):
        env.sim.set_state(other_field.sim.get_state())
    sim = DispatchSimulator(env.config.field, env.config.uavs, env.config.incidents)
    with pytest.raises(RuntimeError, match="before get_state"):
        sim.get_state()
    assert isinstance(env.get_state(), DispatchEnvState)
    assert isinstance(env.get_state().sim, SimState)
