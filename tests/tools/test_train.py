"""``uav-dispatch train``, the SB3 policy adapter and the fleet comparison: fast smoke runs."""

from __future__ import annotations

import csv
import json
import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from uav_dispatch.sim.scenario_files import SCENARIOS_DIR

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from uav_dispatch import cli
from uav_dispatch.cli import main
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies import learned  # registers the sb3 scheme
from uav_dispatch.policies.dispatch import make_policy
from uav_dispatch.tools import io
from uav_dispatch.tools.training.command import check_resume, train
from uav_dispatch.tools.training.config import load_train_config
from uav_dispatch.tools.training.results import decision_stats

ROOT = Path(__file__).resolve().parents[2]
TINY = SCENARIOS_DIR / "tiny.yaml"
PAPER = SCENARIOS_DIR / "paper_10x10.yaml"
FLEET_TINY = SCENARIOS_DIR / "fleet" / "tiny.yaml"
#: Tiny-run keys shared by every algorithm (a few hundred steps, evaluations, checkpoints).
RUN = {"n_timesteps": 256, "eval_freq": 128, "n_eval_episodes": 2, "save_freq": 128}
ALGO_KEYS = {
    "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "maskable_ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "dqn": {"learning_starts": 64, "buffer_size": 1000, "batch_size": 32},
}


def write_config(folder: Path, algo: str, scenario: Path = TINY, **extra) -> Path:
    """A one-block hyperparameter file for a tiny run."""
    block = {"algo": algo, "scenario": str(scenario), **RUN, **ALGO_KEYS.get(algo, {}), **extra}
    path = folder / f"{algo}.yml"
    path.write_text(json.dumps({"default": block}), encoding="utf-8")  # JSON is YAML
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` and its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """One tiny PPO run shared by the round-trip, resume and comparison tests."""
    folder = tmp_path_factory.mktemp("ppo")
    spec = load_train_config(write_config(folder, "ppo"))
    return train(spec, folder / "runs")


# ---------------------------------------------------------------------------- smoke runs
def check_run_folder(run_dir: Path, algo: str) -> None:
    for name in ("model.zip", "config.yaml", "run.json", "learning_curve.png"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "monitor").glob("*.monitor.csv"))
    assert (run_dir / "eval" / "evaluations.npz").is_file()
    assert list((run_dir / "checkpoints").glob(f"{algo}_*_steps.zip"))
    assert any(p.is_file() for p in (run_dir / "tb").rglob("events.out.tfevents*"))
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "finished" and record["algo"] == algo
    assert record["num_timesteps"] >= RUN["n_timesteps"]
    assert {"stable_baselines3", "torch", "gymnasium"} <= set(record["versions"])
    assert "cpu" in record["machine"] and math.isfinite(
        record["oracle_reference"]["episode_return"]
    )
    assert not list(run_dir.rglob("*.tmp*"))


@pytest.mark.parametrize("algo", ["dqn", "maskable_ppo"])
def test_smoke_run_writes_one_run_folder(algo: str, tmp_path: Path) -> None:
    result = train(load_train_config(write_config(tmp_path, algo)), tmp_path / "runs")
    assert result.run_dir == tmp_path / "runs" / f"{algo}-tiny-s0"
    assert result.model_path.is_file() and result.num_timesteps >= 256
    check_run_folder(result.run_dir, algo)
    assert learned.detect_algorithm(result.model_path) == algo


def test_ppo_smoke_run_and_config_saved(ppo_run) -> None:
    check_run_folder(ppo_run.run_dir, "ppo")
    import yaml

    saved = yaml.safe_load((ppo_run.run_dir / "config.yaml").read_text())
    assert saved["algo"] == "ppo" and saved["hyperparams"]["n_steps"] == 64
    assert saved["env_kwargs"]["n_uavs"] == 2 and saved["scenario"].endswith("tiny.yaml")


def test_fleet_ppo_with_parameter_sharing(tmp_path: Path) -> None:
    pytest.importorskip("supersuit")
    from uav_dispatch.policies.learned import SB3FlightPolicy
    from uav_dispatch.tools.evaluation.fleet import evaluate_fleet

    config = write_config(
        tmp_path, "ppo", FLEET_TINY, n_envs=1, n_steps=64, batch_size=64, n_epochs=1
    )
    result = train(load_train_config(config), tmp_path / "runs", eval_episodes=2)
    assert result.run_dir.name == "ppo-fleet-tiny-s0"
    check_run_folder(result.run_dir, "ppo")
    with open(result.run_dir / "evaluation" / "fleet_summary.csv", newline="") as handle:
        rows = {r["policy"]: r for r in csv.DictReader(handle)}
    assert list(rows) == ["oracle_flight", "straight_line", "ppo-fleet-tiny-s0"]
    assert float(rows["oracle_flight"]["flown_excess"]) == 0.0
    assert math.isfinite(float(rows["ppo-fleet-tiny-s0"]["flown_length"]))
    _, kwargs = load_scenario(FLEET_TINY)
    policy = SB3FlightPolicy(result.model_path)
    (row,) = evaluate_fleet({**kwargs, "max_cycles": 30}, [policy], 1, 3)
    assert row["policy"] == "ppo-fleet-tiny-s0" and row["steps"] <= 30


# ---------------------------------------------------------------------------- round trip
def test_sb3_scheme_plays_the_models_deterministic_actions(ppo_run) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO

    policy = make_policy(f"sb3:{ppo_run.model_path}")
    assert isinstance(policy, learned.SB3Policy) and policy.name == "ppo-tiny-s0"
    model = PPO.load(ppo_run.model_path, device="cpu")
    env_id, kwargs = load_scenario(TINY)
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=7)
    policy.reset(env, seed=7)
    done, steps = False, 0
    while not done:
        action = policy.act(obs, info)
        expected, _ = model.predict(obs, deterministic=True)
        assert action == int(expected)
        obs, _, terminated, truncated, info = env.step(action)
        done, steps = terminated or truncated, steps + 1
    assert steps == 10 and "metrics" in info


def test_resume_continues_the_step_count(ppo_run) -> None:
    before = snapshot(ppo_run.run_dir)
    checkpoint = ppo_run.run_dir / "checkpoints" / "ppo_128_steps.zip"
    spec = load_train_config(ppo_run.run_dir.parent.parent / "ppo.yml", n_timesteps=512)
    result = train(spec, ppo_run.run_dir.parent, resume=checkpoint)
    assert result.run_dir.name == "ppo-tiny-s0-resume"
    assert result.num_timesteps >= 512
    record = json.loads((result.run_dir / "run.json").read_text())
    assert record["resumed_at_steps"] == 128 and record["resumed_from"] == str(checkpoint)
    steps = sorted(
        int(p.stem.split("_")[1]) for p in (result.run_dir / "checkpoints").glob("*.zip")
    )
    assert steps and steps[0] > 128  # checkpoints count on from the resumed step
    assert snapshot(ppo_run.run_dir) == before  # the original run is untouched


def test_resume_removes_what_a_killed_run_left_half_written(ppo_run, tmp_path) -> None:
    # SIGKILL during the report or a checkpoint save leaves the writer's temporary file.
    run_dir = tmp_path / "killed"
    shutil.copytree(ppo_run.run_dir, run_dir)
    stale = [
        run_dir / ".learning_curve.png.k3j9.tmp.png",
        run_dir / ".run.json.q1.tmp",
        run_dir / "checkpoints" / ".ppo_384_steps.zip.x7.tmp.zip",
    ]
    for path in stale:
        path.write_bytes(b"half")
    kept = sorted(p for p in run_dir.rglob("*") if p not in stale)
    spec = load_train_config(ppo_run.run_dir.parent.parent / "ppo.yml", n_timesteps=512)
    resume = check_resume(spec, run_dir)
    newest = max((run_dir / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem[4:-6]))
    assert resume is not None and resume.path == newest
    assert sorted(run_dir.rglob("*")) == kept  # the temporaries, and nothing else, are gone


# ---------------------------------------------------------------------------- comparison
def test_comparison_table_has_a_row_per_policy(ppo_run, tmp_path: Path, capsys) -> None:
    out = tmp_path / "compare"
    policies = f"oracle,nearest_straight_line,random,sb3:{ppo_run.model_path}"
    args = ["--config", str(TINY), "--policies", policies, "--episodes", "3", "--out", str(out)]
    assert cli.main(["evaluate", *args, "--no-progress"]) == 0
    with open(out / "summary.csv", newline="") as handle:
        rows = {r["policy"]: r for r in csv.DictReader(handle)}
    assert list(rows) == ["oracle", "nearest_straight_line", "random", "ppo-tiny-s0"]
    for row in rows.values():
        for key in ("mean_response_time", "ci95_low", "ci95_high", "p90_response_time", "regret"):
            assert math.isfinite(float(row[key])), (row["policy"], key)
        assert int(row["served"]) + int(row["dropped"]) == int(row["n_incidents"]) == 30
    assert "ppo-tiny-s0" in capsys.readouterr().out


# ---------------------------------------------------------------------------- bad input
def one_line_error(capsys, *argv: str) -> str:
    code = main(list(argv))
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ({"algo": "a2c"}, "unknown algorithm 'a2c'"),
        ({"algo": "ppo", "env_id": "uav_dispatch/Nope-v0"}, "unknown env id"),
        ({"algo": "ppo", "scenario": str(TINY), "n_step": 64}, "unknown ppo hyperparameter"),
        ({"algo": "ppo", "scenario": str(TINY), "learning_rate": "cos_1"}, "schedule"),
        ({"algo": "dqn", "scenario": str(TINY), "batch_size": "big"}, "batch_size must be"),
        ({"algo": "ppo", "scenario": str(TINY), "n_envs": 0}, "n_envs must be >= 1"),
    ],
)
def test_bad_config_is_one_line_and_writes_nothing(block, message, tmp_path, capsys) -> None:
    config = tmp_path / "bad.yml"
    config.write_text(json.dumps({"default": block}), encoding="utf-8")
    err = one_line_error(capsys, "train", "--config", str(config), "--out", str(tmp_path / "r"))
    assert message in err
    assert not (tmp_path / "r").exists()


def test_missing_inputs_are_one_line_errors(ppo_run, tmp_path, capsys) -> None:
    config = ppo_run.run_dir.parent.parent / "ppo.yml"
    out = ppo_run.run_dir.parent
    before = snapshot(out)
    err = one_line_error(capsys, "train", "--config", str(tmp_path / "none.yml"))
    assert "not found" in err
    err = one_line_error(
        capsys,
        "train",
        "--config",
        str(config),
        "--out",
        str(out),
        "--resume",
        str(tmp_path / "missing.zip"),
    )
    assert "checkpoint" in err and "not found" in err
    err = one_line_error(
        capsys,
        "train",
        "--config",
        str(config),
        "--scenario",
        str(PAPER),
        "--out",
        str(out),
        "--resume",
        str(ppo_run.run_dir / "checkpoints" / "ppo_128_steps.zip"),
    )
    assert "observation space" in err
    err = one_line_error(
        capsys, "train", "--config", str(config), "--out", str(out), "--name", ppo_run.run_dir.name
    )
    assert "exists" in err
    assert snapshot(out) == before  # nothing overwritten, no new run folder


def test_model_for_another_env_is_rejected(ppo_run, tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    code = cli.main(
        [
            "evaluate",
            "--config",
            str(PAPER),
            "--policies",
            f"oracle,sb3:{ppo_run.model_path}",
            "--episodes",
            "1",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "Box(float32, (15,))" in err and "Box(float32, (21,))" in err
    assert not out.exists()
    with pytest.raises(ValueError, match="not a stable-baselines3 model"):
        make_policy(f"sb3:{TINY}")
    with pytest.raises(FileNotFoundError):
        make_policy(f"sb3:{tmp_path / 'none.zip'}")


# ---------------------------------------------------------------------------- config format
def test_blocks_merge_default_then_env_id_then_scenario_then_cli(tmp_path: Path) -> None:
    config = tmp_path / "ppo.yml"
    config.write_text(
        f"default: {{algo: ppo, scenario: {TINY}, n_steps: 16, gamma: 0.9, n_envs: 2}}\n"
        "uav_dispatch/Dispatch-v0: {n_steps: 32, ent_coef: 0.1}\n"
        "tiny: {n_steps: 64, learning_rate: lin_1.0e-3,"
        " policy_kwargs: {net_arch: [8], activation_fn: relu}}\n"
        "paper_10x10: {n_steps: 128}\n",
        encoding="utf-8",
    )
    spec = load_train_config(config, n_envs=3, seed=5)
    assert spec.blocks == ("default", "uav_dispatch/Dispatch-v0", "tiny")
    assert spec.hyperparams["n_steps"] == 64 and spec.hyperparams["ent_coef"] == 0.1
    assert spec.n_envs == 3 and spec.seed == 5 and spec.hyperparams["gamma"] == 0.9
    other = load_train_config(config, scenario=PAPER)
    assert other.hyperparams["n_steps"] == 128 and other.env_kwargs["n_uavs"] == 3
    from uav_dispatch.tools.training.config import build_hyperparams

    built = build_hyperparams(spec.hyperparams)
    assert built["learning_rate"](1.0) == pytest.approx(1e-3) and built["learning_rate"](0.0) == 0
    import torch

    assert built["policy_kwargs"]["activation_fn"] is torch.nn.ReLU
    assert np.isfinite(built["learning_rate"](0.5))


def test_shipped_training_configs_resolve() -> None:
    for name in ("ppo", "dqn", "maskable_ppo"):
        spec = load_train_config(ROOT / "configs" / "train" / f"{name}.yml", scenario=PAPER)
        assert spec.algo == name and spec.blocks[-1] == "paper_10x10"
        assert spec.env_kwargs["reward_scale"] == 0.1
    fleet = load_train_config(ROOT / "configs" / "train" / "ppo_fleet.yml")
    assert fleet.is_fleet and fleet.env_id == "uav_dispatch/Fleet-v0"


# ---------------------------------------------------------------------------- results
def test_results_collect_tables_and_plots(ppo_run, tmp_path: Path) -> None:
    from uav_dispatch.tools.training.results import collect

    path = collect([ppo_run.run_dir], episodes=2, out=tmp_path / "results")
    text = path.read_text()
    assert "### tiny (2 episodes, seeds 20000..20001)" in text and "| ppo-tiny-s0 | ppo |" in text
    folder = tmp_path / "results" / "tiny"
    for name in ("summary.csv", "summary.json", "response_times.png", "learning_curves.png"):
        assert (folder / name).is_file(), name
    assert (tmp_path / "results" / "training_runs.csv").is_file()
    assert (tmp_path / "results" / "runs" / "ppo-tiny-s0" / "config.yaml").is_file()


def test_results_collect_with_the_hindsight_optimum(ppo_run, tmp_path: Path) -> None:
    from uav_dispatch.tools.training.results import collect

    collect([ppo_run.run_dir], episodes=2, out=tmp_path / "results", hindsight_time_limit=2.0)
    folder = tmp_path / "results" / "tiny"
    rows = {r["policy"]: r for r in json.loads((folder / "summary.json").read_text())["summary"]}
    assert "hindsight" in rows and rows["hindsight"]["hindsight_regret"] == 0.0
    assert rows["oracle"]["hindsight_regret"] >= 0.0
    plans = (folder / "hindsight" / "plans.jsonl").read_text().splitlines()
    assert len(plans) == 2


def test_unfinished_run_and_bad_fleet_input_are_rejected(tmp_path: Path, capsys) -> None:
    assert cli.main(["report", "--runs", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    code = cli.main(
        [
            "evaluate-fleet",
            "--config",
            str(FLEET_TINY),
            "--policies",
            "oracle_flight,nope",
            "--episodes",
            "1",
            "--out",
            str(tmp_path / "f"),
        ]
    )
    assert code == 2 and "unknown flight policy 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "f").exists()


def test_evaluating_into_a_run_folder_keeps_the_model(ppo_run, capsys) -> None:
    # The case: --out naming the run whose model is evaluated used to delete the run.
    run_dir = ppo_run.run_dir
    before = sorted(p.relative_to(run_dir) for p in run_dir.rglob("*"))
    model = f"sb3:{run_dir / 'model.zip'}"
    for argv in (
        ["evaluate", "--config", "tiny", "--policies", f"oracle,{model}", "--episodes", "1"],
        ["report", "--runs", str(run_dir), "--episodes", "1"],
    ):
        assert cli.main([*argv, "--out", str(run_dir)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "written by uav-dispatch train" in err[0], err
    assert sorted(p.relative_to(run_dir) for p in run_dir.rglob("*")) == before
    assert io.read_mark(run_dir)["command"] == "train" and (run_dir / "model.zip").is_file()


def test_report_replaces_its_folder_as_a_whole(ppo_run, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    argv = ["report", "--runs", str(ppo_run.run_dir), "--episodes", "1", "--out", str(out)]
    assert cli.main(argv) == 0
    assert io.read_mark(out)["command"] == "report" and (out / "results.md").is_file()
    # A stale sub-folder listed in the mark (as from an earlier report) is gone afterwards.
    (out / "old-scenario").mkdir()
    (out / "old-scenario" / "summary.csv").write_text("stale\n")
    io.mark_written(out, ["old-scenario/summary.csv"], "report")
    assert cli.main(argv) == 0
    assert not (out / "old-scenario").exists() and (out / "tiny" / "summary.csv").is_file()
    capsys.readouterr()


def test_decision_stats_leave_out_incidents_no_uav_reaches() -> None:
    # Both bases left of a wall with no door: every incident on the right is dropped whatever
    # the choice (all ETAs inf). Those decisions count, but give up no ETA, and warn nothing.
    kwargs = {
        "field": {"kind": "ascii", "ascii": "...#...\n...#..."},
        "n_uavs": 2,
        "bases": [0, 1],
        "incidents": {"n_incidents": 30},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (row,) = decision_stats("uav_dispatch/Dispatch-v0", kwargs, ["oracle"], 2, 0)
    assert row["decisions"] == 60 and row["agree_with_oracle"] == 1.0
    assert row["mean_extra_eta"] == 0.0
