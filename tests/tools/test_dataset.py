"""``uav-dispatch dataset`` (Minari datasets) and ``uav-dispatch bc`` (behaviour cloning).

The recorded episodes are checked against an independent replay in a fresh env: the same
observations, and (for ``oracle``) every action the soonest UAV by the step's ETAs; a
``hindsight`` dataset (solved by the brute-force double of ``test_hindsight_cli``) holds
exactly the plan's actions. Behaviour cloning is checked to fit a small dataset exactly and
to give a model that ``make_policy("sb3:...")`` loads and evaluates.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from uav_dispatch.cli import main
from uav_dispatch.envs.registry import make_env
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.dispatch import make_policy
from uav_dispatch.tools import dataset as dataset_module
from uav_dispatch.tools.dataset import MISSING_EXTRA, dataset_id, datasets_path

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")

TINY_ID = "uav_dispatch/tiny/oracle-v0"


@pytest.fixture
def home(tmp_path, monkeypatch) -> Path:
    """A fake home folder, and no MINARI_DATASETS_PATH: nothing may be written there."""
    fake = tmp_path / "home"
    fake.mkdir()
    monkeypatch.setenv("HOME", str(fake))
    monkeypatch.delenv("MINARI_DATASETS_PATH", raising=False)
    return fake


@pytest.fixture(scope="module")
def tiny_oracle(tmp_path_factory) -> Path:
    """``dataset --config tiny --policy oracle --episodes 2`` (seeds 3, 4)."""
    out = tmp_path_factory.mktemp("data") / "tiny-oracle"
    argv = ["dataset", "--config", "tiny", "--policy", "oracle", "--episodes", "2"]
    assert main([*argv, "--seed", "3", "--out", str(out), "--no-progress"]) == 0
    return out


def replay(actions: np.ndarray, seed: int):
    """The observations and infos of the tiny episode ``seed`` played with ``actions``."""
    env_id, kwargs = load_scenario("tiny")
    env = make_env(env_id, disable_env_checker=True, **kwargs)
    obs, info = env.reset(seed=seed)
    observations, infos = [obs], [info]
    for action in actions:
        obs, _, terminated, truncated, info = env.step(int(action))
        observations.append(obs)
        infos.append(info)
    assert terminated and not truncated
    return np.stack(observations), infos


def test_oracle_dataset_loads_with_the_oracle_actions(tiny_oracle, home, monkeypatch) -> None:
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tiny_oracle))
    data = minari.load_dataset(TINY_ID)
    assert data.total_episodes == 2
    assert data.total_steps == 20  # tiny: 10 incidents, one decision each
    episodes = list(data.iterate_episodes())
    for seed, episode in zip((3, 4), episodes, strict=True):
        observations, infos = replay(episode.actions, seed)
        np.testing.assert_array_equal(episode.observations, observations)
        etas = np.stack([info["etas"] for info in infos])
        np.testing.assert_array_equal(episode.infos["etas"], etas)
        # The oracle sends the soonest UAV: the first minimum of the ETAs, step by step.
        np.testing.assert_array_equal(episode.actions, np.argmin(etas[:-1], axis=1))
        assert episode.terminations[-1] and not episode.truncations.any()
        assert episode.rewards.sum() == pytest.approx(
            -sum(info["response_time"] for info in infos[1:])
        )
    assert {int(e.id) for e in episodes} == {0, 1}
    record = json.loads((tiny_oracle / "dataset.json").read_text())
    assert record["dataset_id"] == TINY_ID
    assert record["seeds"] == [3, 4] and record["episodes"] == 2
    # Nothing went to the user's home folder.
    assert not any(home.iterdir())


def test_load_dataset_without_the_variable(tiny_oracle, home) -> None:
    data = dataset_module.load_dataset(tiny_oracle)
    assert data.total_episodes == 2
    assert "MINARI_DATASETS_PATH" not in os.environ


def test_datasets_path_restores_the_variable(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("MINARI_DATASETS_PATH", "/elsewhere")
    with datasets_path(tmp_path):
        assert os.environ["MINARI_DATASETS_PATH"] == str(tmp_path)
    assert os.environ["MINARI_DATASETS_PATH"] == "/elsewhere"


def test_dataset_id_uses_minari_characters() -> None:
    assert dataset_id("hotspots", "hindsight") == "uav_dispatch/hotspots/hindsight-v0"
    assert (
        dataset_id("tiny", "sb3:runs/a-b/model.zip")
        == "uav_dispatch/tiny/sb3_runs_a_b_model_zip-v0"
    )


def test_hindsight_dataset_holds_the_plan(tmp_path, home, monkeypatch) -> None:
    from tests.tools.test_hindsight_cli import brute_force
    from uav_dispatch.policies import hindsight_replay

    monkeypatch.setattr(hindsight_replay, "default_solver", lambda: brute_force)
    out = tmp_path / "tiny-hindsight"
    argv = ["dataset", "--config", "tiny", "--policy", "hindsight", "--episodes", "1"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    plans = [
        json.loads(line)
        for line in (out / "hindsight" / "plans.jsonl").read_text().split("\n")
        if line
    ]
    assert [p["seed"] for p in plans] == [0]
    data = dataset_module.load_dataset(out)
    (episode,) = data.iterate_episodes()
    assert episode.actions.tolist() == plans[0]["actions"]
    # Seed 0 of tiny: the optimum (2.137) is 20 % below greedy (2.674), so the plan is not greedy.
    assert plans[0]["value"] == pytest.approx(2.137, abs=5e-4)
    assert episode.actions.tolist() != np.argmin(episode.infos["etas"][:-1], axis=1).tolist()


def test_refuses_a_user_folder(tmp_path, capsys) -> None:
    out = tmp_path / "notes"
    out.mkdir()
    (out / "mine.txt").write_text("user data")
    argv = ["dataset", "--config", "tiny", "--policy", "oracle", "--episodes", "1"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2
    message = capsys.readouterr().err.strip()
    assert "--overwrite" in message and "\n" not in message
    assert (out / "mine.txt").read_text() == "user data"


def test_missing_extra_is_one_line(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)  # import minari raises ImportError
    out = tmp_path / "never"
    argv = ["dataset", "--config", "tiny", "--policy", "oracle", "--episodes", "1"]
    assert main([*argv, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"uav-dispatch: error: {MISSING_EXTRA}\n"
    assert "pip install 'uav-dispatch[dataset]'" in MISSING_EXTRA
    assert not out.exists()


@pytest.mark.parametrize(
    ("flag", "value", "words"),
    [
        ("--episodes", "0", "--episodes must be within 1..1000000"),
        ("--seed", "-1", "--seed must be >= 0"),
    ],
)
def test_bad_counts(tmp_path, capsys, flag, value, words) -> None:
    argv = ["dataset", "--config", "tiny", "--policy", "oracle", "--out", str(tmp_path / "x")]
    assert main([*argv, flag, value]) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


# ---------------------------------------------------------------------------- behaviour cloning
@pytest.mark.parametrize("algo", ["ppo", pytest.param("maskable_ppo", marks=pytest.mark.slow)])
def test_bc_fits_the_data_and_loads_as_sb3(tiny_oracle, tmp_path, algo) -> None:
    pytest.importorskip("stable_baselines3")
    if algo == "maskable_ppo":
        pytest.importorskip("sb3_contrib")
    out = tmp_path / f"bc-{algo}"
    argv = ["bc", "--dataset", str(tiny_oracle), "--out", str(out), "--algo", algo]
    # 20 steps, no held-out episode: a 64x64 network memorises them in a few dozen updates.
    extra = ["--epochs", "40", "--learning-rate", "0.03", "--validation", "0"]
    assert main([*argv, *extra]) == 0
    record = json.loads((out / "bc.json").read_text())
    assert record["train_steps"] == 20 and record["validation_steps"] == 0
    assert record["dataset_greedy_agreement"] == 1.0
    assert record["history"][-1]["train_accuracy"] == 1.0
    assert record["history"][-1]["loss"] < record["history"][0]["loss"]

    policy = make_policy(f"sb3:{out / 'model.zip'}")
    assert policy.name == f"bc-{algo}" and policy.algo == algo
    # Played in the env, the clone makes the oracle's decisions on its training episodes.
    env_id, kwargs = load_scenario("tiny")
    env = make_env(env_id, disable_env_checker=True, **kwargs)
    for seed in (3, 4):
        obs, info = env.reset(seed=seed)
        policy.reset(env, seed=seed)
        done = False
        while not done:
            action = policy.act(obs, info)
            assert action == int(np.argmin(info["etas"]))
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated


def test_bc_refuses_a_folder_that_is_no_dataset(tmp_path, capsys) -> None:
    assert main(["bc", "--dataset", str(tmp_path), "--out", str(tmp_path / "run")]) == 2
    assert "not a folder written by uav-dispatch dataset" in capsys.readouterr().err
