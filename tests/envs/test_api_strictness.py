"""Every argument means what it says: API misuse that used to pass silently is an error."""

from __future__ import annotations

import numpy as np
import pytest

from uav_dispatch import fleet_v0
from uav_dispatch.envs.registry import make_env


def test_action_masks_before_reset_is_an_error():
    env = make_env("uav_dispatch/Dispatch-v0").unwrapped
    with pytest.raises(RuntimeError, match=r"action_masks\(\) called before reset\(\)"):
        env.action_masks()
    env.reset(seed=0)
    assert env.action_masks().dtype == np.bool_


@pytest.mark.parametrize("steps", [0, -1, True, 2.5])
def test_make_env_refuses_a_time_limit_below_one(steps):
    with pytest.raises(ValueError, match="max_episode_steps must be an integer >= 1"):
        make_env("uav_dispatch/Dispatch-v0", max_episode_steps=steps)


@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_bool_actions_are_refused_in_the_parallel_form(action_type):
    env = fleet_v0.parallel_env(n_uavs=2, action_type=action_type)
    env.reset(seed=0)
    good = {a: env.action_space(a).sample() for a in env.agents}
    for bad in (True, np.array([True, False]), [False, True], np.bool_(True)):
        if action_type == "discrete" and not np.isscalar(bad):
            continue
        with pytest.raises(TypeError, match=r"actions\['uav_1'\]"):
            env.step({**good, "uav_1": bad})
    env.step(good)  # the env is still usable


@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_a_bad_aec_action_is_blamed_on_its_agent_and_leaves_the_env_usable(action_type):
    env = fleet_v0.env(n_uavs=3, action_type=action_type)
    env.reset(seed=0)
    first = env.agent_selection
    env.step(env.action_space(first).sample())
    second = env.agent_selection
    bad = np.array([np.nan, 0.0], dtype=np.float32) if action_type == "continuous" else 99
    with pytest.raises(ValueError, match=rf"actions\['{second}'\]"):
        env.step(bad)
    with pytest.raises(TypeError, match=rf"actions\['{second}'\]"):
        env.step(True)
    assert env.agent_selection == second  # nothing stored: the same agent acts again
    steps = 0
    while env.agents and steps < 30:
        agent = env.agent_selection
        done = env.terminations[agent] or env.truncations[agent]
        env.step(None if done else env.action_space(agent).sample())
        steps += 1
    assert steps == 30 or not env.agents
