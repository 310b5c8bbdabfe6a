"""``hindsight`` in ``uav-dispatch evaluate``: plans.jsonl, the replay check, the scores.

The solver here is a test double: exhaustive search over every action sequence of a tiny
episode (2 UAVs, 10 incidents: 1,024 sequences) through the simulator's snapshots, which is
the exact optimum and so a fair stand-in for the package's solver.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from uav_dispatch.cli import main
from uav_dispatch.envs.dispatch_env import DispatchEnv
from uav_dispatch.policies import hindsight_replay as hindsight_policy
from uav_dispatch.policies.dispatch import make_policy
from uav_dispatch.policies.hindsight_replay import PLAN_KEYS, HindsightPolicy


def brute_force(config, seed: int, time_limit: float):
    """The best of all K^N action sequences (mean response time of the served incidents)."""
    env = DispatchEnv(config=config)
    env.reset(seed=seed)
    sim = env.sim
    start = sim.get_state()
    n, k = config.incidents.n_incidents, config.n_uavs
    best_value, best = math.inf, None
    for actions in itertools.product(range(k), repeat=n):
        sim.set_state(start)
        for a in actions:
            sim.decide(a)
        value = sim.metrics()["mean_response_time"]
        if value < best_value:
            best_value, best = value, actions
    return SimpleNamespace(
        actions=list(best), value=best_value, lower_bound=best_value, status="optimal",
        seconds=0.01,
    )  # fmt: skip


@pytest.fixture
def solver(monkeypatch):
    calls = []

    def solve(config, seed, time_limit):
        calls.append((seed, time_limit))
        return brute_force(config, seed, time_limit)

    monkeypatch.setattr(hindsight_policy, "default_solver", lambda: solve)
    return calls


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow  # the package's solver: its compile dominates (the double covers the CLI)
def test_evaluate_with_the_package_solver_gives_the_brute_force_optimum(tmp_path):
    out = tmp_path / "out"
    args = ["evaluate", "--config", "tiny", "--policies", "oracle,hindsight,nearest_idle"]
    assert main([*args, "--episodes", "2", "--out", str(out), "--no-progress"]) == 0
    plans = [
        json.loads(line) for line in (out / "hindsight" / "plans.jsonl").read_text().splitlines()
    ]
    assert [list(p) for p in plans] == [list(PLAN_KEYS)] * 2
    config = make_env_config()
    for plan in plans:
        assert plan["status"] == "optimal" and plan["lower_bound"] == pytest.approx(plan["value"])
        assert plan["value"] == pytest.approx(
            brute_force(config, plan["seed"], 1.0).value, rel=1e-12
        )
    summary = {r["policy"]: r for r in read_csv(out / "summary.csv")}
    assert float(summary["hindsight"]["hindsight_regret"]) == 0.0
    assert float(summary["oracle"]["hindsight_regret"]) > 0  # seed 0: 2.674 against 2.137


def test_evaluate_writes_plans_and_scores(solver, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["evaluate", "--config", "tiny", "--policies", "oracle,hindsight,nearest_idle"]
    code = main([*args, "--episodes", "2", "--out", str(out), "--no-progress",
                 "--hindsight-time-limit", "3.5"])  # fmt: skip
    assert code == 0
    assert solver == [(0, 3.5), (1, 3.5)]
    printed = capsys.readouterr().out
    assert "gap closed" in printed and f"wrote {out / 'hindsight' / 'plans.jsonl'}" in printed
    lines = (out / "hindsight" / "plans.jsonl").read_text().splitlines()
    plans = [json.loads(line) for line in lines]
    assert [list(p) for p in plans] == [list(PLAN_KEYS)] * 2
    assert [p["seed"] for p in plans] == [0, 1]
    results = read_csv(out / "results.csv")
    by = {(r["policy"], int(r["seed"])): float(r["mean_response_time"]) for r in results}
    for plan in plans:
        assert len(plan["actions"]) == 10 and set(plan["actions"]) <= {0, 1}
        assert by["hindsight", plan["seed"]] == plan["value"]  # the replay gives the value
        assert plan["value"] <= min(by["oracle", plan["seed"]], by["nearest_idle", plan["seed"]])
    summary = {r["policy"]: r for r in read_csv(out / "summary.csv")}
    for name in ("hindsight_regret", "gap_closed", "gap_closed_ci95_low"):
        assert name in summary["oracle"]
    assert float(summary["hindsight"]["hindsight_regret"]) == 0.0
    gap = np.mean([by["oracle", s] - by["hindsight", s] for s in (0, 1)])
    assert float(summary["oracle"]["hindsight_regret"]) == pytest.approx(gap)
    if gap > 0:
        assert float(summary["oracle"]["gap_closed"]) == 0.0
        assert float(summary["hindsight"]["gap_closed"]) == pytest.approx(1.0)


def test_bad_time_limit_is_one_line(tmp_path, capsys):
    for value in ("0", "-1", "nan", "inf"):
        args = ["evaluate", "--config", "tiny", "--policies", "oracle", "--episodes", "1"]
        code = main([*args, "--out", str(tmp_path / "o"), "--hindsight-time-limit", value])
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--hindsight-time-limit" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_replay_that_misses_the_value_is_an_error():
    def wrong(config, seed, time_limit):
        plan = brute_force(config, seed, time_limit)
        return SimpleNamespace(**{**vars(plan), "value": plan.value - 1e-12})

    env = DispatchEnv(config=make_env_config())
    policy = HindsightPolicy(solver=wrong)
    obs, info = env.reset(seed=0)
    policy.reset(env, seed=0)
    done = False
    while not done:
        obs, _, done, _, info = env.step(policy.act(obs, info))
    with pytest.raises(RuntimeError, match="replayed to mean response time"):
        policy.episode_record(info["metrics"])
    with pytest.raises(RuntimeError, match="has 10 actions"):
        policy.act(obs, info)
    with pytest.raises(ValueError, match="seed"):
        policy.reset(env)
    with pytest.raises(ValueError, match="time_limit"):
        HindsightPolicy(time_limit=0)
    assert make_policy("hindsight").name == "hindsight"


def make_env_config():
    from uav_dispatch.envs.config import DispatchConfig
    from uav_dispatch.envs.scenarios import load_scenario

    _, kwargs = load_scenario("tiny")
    return DispatchConfig.from_dict(kwargs)


def test_plans_survive_the_progress_log_and_specs_with_options_split(tmp_path):
    from uav_dispatch.tools.evaluation import evaluate as ev

    plan = {"seed": 3, "actions": [0, 1], "value": 1.5, "lower_bound": 1.25, "status": "gap",
            "seconds": 0.5}  # fmt: skip
    result = ev.EpisodeResult("hindsight", 0, 3, 2, 2, 0, 1.5, 1.5, 1.5, -3.0, 2, (1.0, 2.0), plan)
    back = ev.EpisodeResult.from_record(json.loads(json.dumps(result.record())))
    assert back == result
    old = {k: v for k, v in result.record().items() if k != "plan"}  # a record without plans
    assert ev.EpisodeResult.from_record(old).plan is None
    out = tmp_path / "out"
    args = [
        "evaluate",
        "--config",
        "tiny",
        "--policies",
        "oracle,rollout:M=2,H=3,coverage:weight=1",
    ]
    assert main([*args, "--episodes", "1", "--out", str(out), "--no-progress"]) == 0
    names = [r["policy"] for r in read_csv(out / "summary.csv")]
    assert names == ["oracle", "rollout:M=2,H=3", "coverage:weight=1"]
    assert not (out / "hindsight").exists()


def test_the_solve_bar_counts_seconds(capsys):
    import time

    with hindsight_policy.solve_bar(2.0, "hindsight seed 7", True):
        time.sleep(0.8)
    err = capsys.readouterr().err
    assert "hindsight seed 7" in err and "/2 s" in err
    with hindsight_policy.solve_bar(2.0, "quiet", False):
        pass
    assert "quiet" not in capsys.readouterr().err


@pytest.mark.slow  # the ladder script end to end on two tiny episodes (about 30 s)
def test_hindsight_ladder_quick_run_writes_the_table(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "baselines" / "hindsight_ladder.py"
    out = tmp_path / "ladder"
    command = [sys.executable, str(script), "--quick", "--out", str(out)]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    table = (out / "table.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| tiny |")]
    assert len(rows) >= 7 and "| tiny | hindsight |" in table
    assert "| tiny | oracle |" in table and "| 0.000 [0.000, 0.000] |" in table
    # The table again from the folder, without evaluating.
    (out / "table.md").unlink()
    done = subprocess.run([*command, "--table-only"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "| tiny | hindsight |" in (out / "table.md").read_text()
    missing = [sys.executable, str(script), "--table-only", "--out", str(tmp_path / "none")]
    done = subprocess.run(missing, capture_output=True, text=True, timeout=600)
    assert done.returncode != 0 and "holds no evaluation" in done.stderr
    assert not (tmp_path / "none").exists()  # refused before anything is made
    # A user's folder is refused before any work, and nothing in it is touched.
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    done = subprocess.run(
        [sys.executable, str(script), "--quick", "--out", str(mine)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode != 0 and "not written by uav-dispatch" in done.stderr
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    assert (mine / "notes.txt").read_text() == "keep"
    # A rerun into the ladder's own folder replaces what it wrote.
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr


def test_hindsight_ladder_caps_the_long_scenarios():
    """The ladder's long scenarios run at most their own episodes and seconds; the others what
    the command line says."""
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "baselines" / "hindsight_ladder.py"
    spec = importlib.util.spec_from_file_location("hindsight_ladder", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert set(module.LONG) <= set(module.SCENARIOS)
    assert {"paper_60x60", "rooms", "city", "berlin"} <= set(module.SCENARIOS)
    assert module.settings("tiny", 20, 60.0) == (20, 60.0)
    assert module.settings("berlin", 20, 60.0) == (5, 30)
    assert module.settings("city", 3, 5.0) == (3, 5.0)
