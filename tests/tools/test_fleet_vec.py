"""The SB3 adapter of ``fleet_v0.vector_env`` (``tools/training/fleet_vec.py``) against the
SuperSuit path it replaces, and ``uav-dispatch train --vec native``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("supersuit")

from uav_dispatch.cli import main
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.sim.scenario_files import SCENARIOS_DIR
from uav_dispatch.tools.training.config import load_train_config
from uav_dispatch.tools.training.envs import make_train_env
from uav_dispatch.tools.training.fleet_vec import FleetVecEnv

FLEET_TINY = SCENARIOS_DIR / "fleet" / "tiny.yaml"


def _config(folder: Path, **extra) -> Path:
    block = {
        "algo": "ppo", "scenario": str(FLEET_TINY), "n_timesteps": 256, "n_envs": 2,
        "n_steps": 64, "batch_size": 64, "n_epochs": 1, "eval_freq": 128,
        "n_eval_episodes": 1, "save_freq": 0, **extra,
    }  # fmt: skip
    path = folder / "ppo_fleet.yml"
    path.write_text(json.dumps({"default": block}), encoding="utf-8")
    return path


def test_native_rows_equal_the_supersuit_rows(tmp_path: Path) -> None:
    """Same seed, same actions: the same observations, rewards, dones and terminal
    observations row for row, across the episode ends of both fleets."""
    short = {"env_kwargs": {"max_cycles": 40}}
    sb3 = load_train_config(_config(tmp_path, **short))
    native = load_train_config(_config(tmp_path, vec="native", **short))
    assert (sb3.vec, native.vec) == ("sb3", "native")
    old = make_train_env(sb3, n_envs=3, seed=4)
    new = make_train_env(native, n_envs=3, seed=4)
    assert new.num_envs == old.num_envs == 6
    assert new.observation_space == old.observation_space
    np.testing.assert_array_equal(new.reset(), old.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for step in range(90):
        actions = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        got = new.step(actions)
        want = old.step(actions)
        for a, b in zip(got[:3], want[:3], strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"step {step}")
        for row, (mine, theirs) in enumerate(zip(got[3], want[3], strict=True)):
            assert ("terminal_observation" in mine) == ("terminal_observation" in theirs)
            if "terminal_observation" in mine:
                ends += 1
                np.testing.assert_array_equal(
                    mine["terminal_observation"], theirs["terminal_observation"]
                )
                assert mine["episode"]["r"] == pytest.approx(theirs["episode"]["r"]), row
                assert mine["TimeLimit.truncated"] == (mine["metrics"]["steps"] == 40)
    assert ends >= 12  # every row ended twice (max_cycles 40)


def test_adapter_checks_and_plumbing() -> None:
    _, kwargs = load_scenario(FLEET_TINY)
    env = FleetVecEnv(2, seed=0, **kwargs)
    assert env.seed(3) == [3, 3, 4, 4]
    first = env.reset()
    assert first.shape == (4, env.observation_space.shape[0])
    assert env.get_attr("render_mode") == [None] * 4
    assert env.env_is_wrapped(object, indices=[0, 1]) == [False, False]
    env.step_async(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="4 rows"):
        env.step_wait()
    env.step_async(np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match=r"env 0, agent 'uav_0'.*not finite"):
        env.step_wait()


def test_train_vec_native(tmp_path: Path, capsys) -> None:
    config = _config(tmp_path)
    args = ["train", "--config", str(config), "--vec", "native", "--out", str(tmp_path / "runs")]
    assert main([*args, "--eval-episodes", "0", "--no-progress"]) == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert saved["vec"] == "native" and saved["vec_env"] == "dummy"
    assert (run_dir / "model.zip").is_file()
    assert list((run_dir / "monitor").glob("*.monitor.csv"))
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "finished" and record["num_timesteps"] >= 256
