"""The SB3 adapter of the native vector env: step for step equal to SB3's own ``DummyVecEnv``
over single envs (its twin), MaskablePPO's masks, and ``uav-dispatch train --vec native``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import gymnasium as gym
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from uav_dispatch.cli import main
from uav_dispatch.envs import load_scenario
from uav_dispatch.sim.scenario_files import SCENARIOS_DIR
from uav_dispatch.tools.training.config import load_train_config, vec_overrides
from uav_dispatch.tools.training.envs import make_eval_env, make_train_env
from uav_dispatch.tools.training.fleet_vec import FleetVecEnv
from uav_dispatch.tools.training.native_vec import NativeVecEnv

KWARGS = {
    "n_uavs": 3,
    "field": {"kind": "uniform", "params": {"height": 8, "width": 8, "n_obstacles": 12}},
    "incidents": {"rate": 0.7, "n_incidents": 9},
}


def _native(n: int, **kwargs) -> NativeVecEnv:
    venv = gym.make_vec(
        "uav_dispatch/Dispatch-v0", num_envs=n, vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP, **kwargs,
    )  # fmt: skip
    return NativeVecEnv(venv)


def _dummy(n: int, **kwargs) -> DummyVecEnv:
    return DummyVecEnv([lambda: gym.make("uav_dispatch/Dispatch-v0", **kwargs) for _ in range(n)])


@pytest.mark.parametrize("max_steps", [None, 4])
def test_native_vec_env_equals_dummy_vec_env(max_steps: int | None) -> None:
    extra = {} if max_steps is None else {"max_episode_steps": max_steps}
    native, dummy = _native(3, **KWARGS, **extra), _dummy(3, **KWARGS, **extra)
    for env in (native, dummy):
        env.seed(7)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for step in range(40):
        masks = native.env_method("action_masks")
        np.testing.assert_array_equal(masks, dummy.env_method("action_masks"))
        actions = rng.integers(0, 3, 3)
        got, want = native.step(actions), dummy.step(actions)
        for g, w in zip(got[:3], want[:3], strict=True):
            assert g.dtype == w.dtype
            np.testing.assert_array_equal(g, w, err_msg=f"step {step}")
        for i, (g, w) in enumerate(zip(got[3], want[3], strict=True)):
            assert ("terminal_observation" in g) == ("terminal_observation" in w)
            if "terminal_observation" in w:
                ends += 1
                np.testing.assert_array_equal(g["terminal_observation"], w["terminal_observation"])
                assert g["TimeLimit.truncated"] == w["TimeLimit.truncated"]
                if "metrics" in w:
                    for key, value in w["metrics"].items():
                        np.testing.assert_equal(g["metrics"][key], value, err_msg=f"{key} env {i}")
                else:
                    assert "metrics" not in g
    assert ends >= 9


def test_attributes_methods_and_bad_input() -> None:
    native = _native(2, **KWARGS)
    native.reset()
    assert native.has_attr("action_masks") and native.get_attr("render_mode") == [None, None]
    assert native.env_method("action_masks", indices=[1])[0].shape == (3,)
    assert native.env_is_wrapped(gym.Wrapper) == [False, False]
    with pytest.raises(AttributeError, match="action_masks"):
        native.env_method("reset")
    with pytest.raises(ValueError, match=r"actions\[1\]=9 \(env 1\)"):
        native.step(np.array([0, 9]))
    plain = gym.make_vec("uav_dispatch/Dispatch-v0", num_envs=2, vectorization_mode="sync")
    with pytest.raises(ValueError, match="SAME_STEP"):
        NativeVecEnv(plain)


@pytest.mark.slow  # the train command test below runs MaskablePPO on it in the fast tier
def test_maskable_ppo_learns_on_it() -> None:
    from sb3_contrib import MaskablePPO

    env = VecMonitor(_native(4, **KWARGS))
    model = MaskablePPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    model.learn(128)
    assert model.num_timesteps >= 128
    assert len(env.episode_returns) > 0 or model.ep_info_buffer


def test_vec_flag_and_train_env(tmp_path: Path) -> None:
    assert vec_overrides("native") == {"vec_env": None, "vec": "native"}
    assert vec_overrides("subproc") == {"vec_env": "subproc", "vec": "sb3"}
    with pytest.raises(ValueError, match="--vec"):
        vec_overrides("ray")
    config = tmp_path / "ppo.yml"
    block = {"algo": "ppo", "scenario": str(SCENARIOS_DIR / "tiny.yaml"), "n_envs": 3}
    config.write_text(json.dumps({"default": block}), encoding="utf-8")
    spec = load_train_config(config, vec="native")
    assert spec.vec == "native"
    env = make_train_env(spec, monitor_dir=tmp_path / "monitor")
    assert isinstance(env.venv, NativeVecEnv) and env.num_envs == 3
    env.close()
    assert isinstance(make_eval_env(spec), DummyVecEnv)
    with pytest.raises(ValueError, match="vec must be one of"):
        load_train_config(config, vec="fast")
    fleet = tmp_path / "fleet.yml"
    block = {"algo": "ppo", "scenario": str(SCENARIOS_DIR / "fleet" / "tiny.yaml")}
    fleet.write_text(json.dumps({"default": block}), encoding="utf-8")
    fleet_env = make_train_env(load_train_config(fleet, vec="native"))
    assert isinstance(fleet_env.venv, FleetVecEnv)  # the fleet env's batched env
    fleet_env.close()


def test_train_command_with_native_vec(tmp_path: Path, capsys) -> None:
    config = tmp_path / "ppo.yml"
    block = {
        "algo": "maskable_ppo", "scenario": str(SCENARIOS_DIR / "tiny.yaml"), "n_envs": 4,
        "n_timesteps": 128, "n_steps": 32, "batch_size": 64, "n_epochs": 1, "eval_freq": 0,
        "save_freq": 0,
    }  # fmt: skip
    config.write_text(json.dumps({"default": block}), encoding="utf-8")
    argv = ["train", "--config", str(config), "--vec", "native", "--out", str(tmp_path / "runs")]
    assert main([*argv, "--eval-episodes", "0", "--no-progress"]) == 0
    run = next((tmp_path / "runs").iterdir())
    assert (run / "model.zip").is_file()
    assert list((run / "monitor").glob("native.monitor.csv"))
    assert load_scenario("tiny")[0] == "uav_dispatch/Dispatch-v0"
    assert "model:" in capsys.readouterr().out
