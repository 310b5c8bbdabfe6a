"""Ray: distributed evaluation equals the serial run; RLlib training, checkpoints, ``rllib:``.

Needs the ``ray`` extra (skipped without it); ``.ci/run`` runs these in ``.venv-ray``. One
local Ray with 2 CPUs serves the whole module.
"""

from __future__ import annotations

import functools
import json
import operator
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

ray = pytest.importorskip("ray")

from uav_dispatch.cli import main  # noqa: E402
from uav_dispatch.envs.scenarios import load_fleet_scenario, load_scenario  # noqa: E402
from uav_dispatch.policies.dispatch import make_policy  # noqa: E402
from uav_dispatch.sim.scenario_files import resolve_scenario  # noqa: E402
from uav_dispatch.tools.distributed import run_episodes  # noqa: E402
from uav_dispatch.tools.evaluation.evaluate import evaluate  # noqa: E402
from uav_dispatch.tools.evaluation.fleet import evaluate_fleet  # noqa: E402

pytestmark = pytest.mark.ray
ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs" / "train"


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def dispatch_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    code = main(["train", "--backend", "rllib", "--config", str(CONFIGS / "rllib_ppo_tiny.yml"),
                 "--out", str(out), "--eval-episodes", "0"])  # fmt: skip
    assert code == 0
    return out / "rllib_ppo-tiny-s0"


@pytest.fixture(scope="module")
def fleet_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fleet_runs")
    code = main(["train", "--backend", "rllib", "--config", str(CONFIGS / "rllib_fleet_tiny.yml"),
                 "--out", str(out), "--eval-episodes", "0"])  # fmt: skip
    assert code == 0
    return out / "rllib_ppo-fleet-tiny-s0"


# ---------------------------------------------------------------------------- distributed
def test_results_come_back_in_task_order():
    tasks = list(range(12))
    setup = functools.partial(int, 100)
    serial = list(run_episodes(tasks, 1, setup=setup, work=operator.add))
    parallel = list(run_episodes(tasks, 2, setup=setup, work=operator.add))
    assert serial == parallel == [100 + t for t in tasks]


def test_evaluate_on_two_workers_writes_the_serial_files_byte_for_byte(tmp_path):
    outs = {}
    for workers in (1, 2):
        outs[workers] = tmp_path / f"w{workers}"
        code = main(["evaluate", "--config", "tiny", "--episodes", "5", "--seed", "3", "--workers",
                     str(workers), "--out", str(outs[workers]), "--no-progress"])  # fmt: skip
        assert code == 0
    for name in ("results.csv", "summary.csv"):
        assert (outs[1] / name).read_bytes() == (outs[2] / name).read_bytes()
    rows = (outs[2] / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 5 * 4  # header, 5 episodes x 4 policies, episode-major


def test_evaluate_fleet_on_two_workers_equals_serial():
    _, kwargs = load_fleet_scenario("fleet/tiny")
    policies = ["oracle_flight", "straight_line", "random"]
    serial = evaluate_fleet(kwargs, policies, 3, seed=7)
    parallel = evaluate_fleet(kwargs, policies, 3, seed=7, workers=2)
    assert repr(serial) == repr(parallel)  # repr: nan (no served incident) != nan
    assert [r["seed"] for r in parallel] == [7, 7, 7, 8, 8, 8, 9, 9, 9]


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "extra, message",
    [
        (["--workers", "0"], "--workers must be >= 1"),
        (["--workers", "2", "--ray-address", "not an address"], "is not a Ray address"),
        (["--workers", "2", "--ray-address", "no-such-host.invalid:6379"], "cannot reach"),
        (["--policies", "oracle,rllib:/no/such/checkpoint"], "not found"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(tmp_path, capsys, extra, message):
    if "cannot reach" in message:
        ray.shutdown()  # a running session would be joined whatever the address
    try:
        args = ["evaluate", "--config", "tiny", "--episodes", "2", "--out", str(tmp_path)]
        assert main([*args, *extra]) == 2
    finally:
        if not ray.is_initialized():
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_train_rejects_a_missing_checkpoint_before_any_folder(tmp_path, capsys):
    config = str(CONFIGS / "rllib_ppo_tiny.yml")
    code = main(["train", "--backend", "rllib", "--config", config, "--out", str(tmp_path),
                 "--resume", str(tmp_path / "nope")])  # fmt: skip
    assert code == 2
    assert "not found" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------- RLlib: dispatch
def test_dispatch_run_has_the_sb3_layout_and_records(dispatch_run):
    record = json.loads((dispatch_run / "run.json").read_text())
    assert record["status"] == "finished" and record["backend"] == "rllib"
    assert record["num_timesteps"] == 512 and record["iterations"] == 2
    assert {"ray", "torch", "gymnasium"} <= set(record["versions"])
    assert record["machine"] and record["oracle_reference"]["policy"] == "oracle"
    for name in ("config.yaml", "learning_curve.png", "logs/progress.csv", "model"):
        assert (dispatch_run / name).exists(), name
    names = sorted(p.name for p in (dispatch_run / "checkpoints").iterdir())
    assert names == ["ppo_256_steps", "ppo_512_steps"]
    rows = (dispatch_run / "logs" / "progress.csv").read_text().splitlines()
    assert [r.split(",")[1] for r in rows[1:]] == ["256", "512"]
    meta = json.loads((dispatch_run / "model" / "uav_dispatch.json").read_text())
    assert meta["steps"] == 512 and meta["fleet"] is False


def test_checkpoint_round_trip_evaluates_against_the_oracle(dispatch_run):
    env_id, kwargs = load_scenario(resolve_scenario("tiny"))
    model, last = dispatch_run / "model", dispatch_run / "checkpoints" / "ppo_512_steps"
    result = evaluate(env_id, kwargs, ["oracle", f"rllib:{model}", f"rllib:{last}"], 3, 11)
    assert result.policies[1] == "rllib:rllib_ppo-tiny-s0"
    trained, checkpoint = result.of(result.policies[1]), result.of(result.policies[2])
    # The final model and the checkpoint at the same step are the same weights.
    assert [e.response_times for e in trained] == [e.response_times for e in checkpoint]
    assert [e.seed for e in trained] == [e.seed for e in result.of("oracle")] == [11, 12, 13]
    assert all(e.n_incidents == 10 for e in trained)


def test_the_policy_only_picks_uavs_the_mask_allows(dispatch_run):
    policy = make_policy(f"rllib:{dispatch_run / 'model'}")
    env_id, kwargs = load_scenario(resolve_scenario("tiny"))
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=0)
    policy.reset(env)
    for allowed in range(2):
        mask = np.zeros(2, dtype=bool)
        mask[allowed] = True
        assert policy.act(obs, {"action_mask": mask}) == allowed


def test_resume_continues_a_checkpoint_to_n_timesteps(dispatch_run, tmp_path):
    config = str(CONFIGS / "rllib_ppo_tiny.yml")
    start = dispatch_run / "checkpoints" / "ppo_256_steps"
    code = main(["train", "--backend", "rllib", "--config", config, "--out", str(tmp_path),
                 "--resume", str(start), "--eval-episodes", "0"])  # fmt: skip
    assert code == 0
    record = json.loads((tmp_path / "rllib_ppo-tiny-s0-resume" / "run.json").read_text())
    assert record["resumed_at_steps"] == 256 and record["num_timesteps"] == 512
    assert record["iterations"] == 1


def test_a_checkpoint_of_another_env_is_refused(fleet_run, capsys):
    code = main(["evaluate", "--config", "tiny", "--episodes", "1",
                 "--policies", f"rllib:{fleet_run / 'model'}"])  # fmt: skip
    assert code == 2 and "fleet-env checkpoint" in capsys.readouterr().err


# ---------------------------------------------------------------------------- RLlib: fleet
def test_fleet_run_trains_one_shared_policy_and_evaluates(fleet_run, tmp_path):
    record = json.loads((fleet_run / "run.json").read_text())
    assert record["status"] == "finished" and record["num_timesteps"] == 400
    assert record["agent_steps"] == 2 * 400  # two UAVs, every step moves both
    modules = fleet_run / "model" / "learner_group" / "learner" / "rl_module"
    assert sorted(p.name for p in modules.iterdir() if p.is_dir()) == ["shared"]
    out = tmp_path / "fleet"
    code = main(["evaluate-fleet", "--config", "fleet/tiny", "--episodes", "2",
                 "--policies", f"oracle_flight,rllib:{fleet_run / 'model'}", "--out", str(out),
                 "--workers", "2"])  # fmt: skip
    assert code == 0
    rows = (out / "fleet_results.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2 and "rllib:rllib_ppo-fleet-tiny-s0" in rows[2]
