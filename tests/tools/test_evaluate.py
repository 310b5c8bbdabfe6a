"""``uav-dispatch evaluate`` and its Python API on a tiny scenario."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from PIL import Image

from uav_dispatch.cli import main
from uav_dispatch.policies.dispatch import RandomPolicy
from uav_dispatch.tools.evaluation import evaluate as ev

TINY = """\
description: tiny test scenario
kwargs:
  n_uavs: 3
  field: {kind: uniform, params: {height: 8, width: 8, n_obstacles: 12}, seed: 1}
  incidents: {rate: 0.5, n_incidents: 15}
"""
POLICY_LIST = "oracle,nearest_straight_line,random"


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def run_cli(config, out, *extra: str) -> int:
    args = ["evaluate", "--config", str(config), "--policies", POLICY_LIST]
    return main(
        [*args, "--episodes", "2", "--seed", "0", "--out", str(out), "--no-progress", *extra]
    )


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_end_to_end_writes_every_file(tiny, tmp_path, capsys):
    out = tmp_path / "results"
    assert run_cli(tiny, out) == 0
    printed = capsys.readouterr().out
    for name in POLICY_LIST.split(","):
        assert any(line.startswith(name) for line in printed.splitlines())
    names = ["response_times.png", "results.csv", "summary.csv", "summary.json"]
    # ... and no temporary file; the mark lists exactly what the command wrote.
    assert sorted(p.name for p in out.iterdir()) == [".uav-dispatch.json", *names]
    assert json.loads((out / ".uav-dispatch.json").read_text())["files"] == names

    rows = read_csv(out / "results.csv")
    assert [(r["policy"], r["seed"]) for r in rows] == [
        (p, s) for s in ("0", "1") for p in POLICY_LIST.split(",")
    ]
    for row in rows:
        assert int(row["n_incidents"]) == 15 == int(row["served"]) + int(row["dropped"])
        assert math.isfinite(float(row["mean_response_time"]))
        assert int(row["steps"]) == 15

    summary = {r["policy"]: r for r in read_csv(out / "summary.csv")}
    assert list(summary) == POLICY_LIST.split(",")
    for row in summary.values():
        assert all(math.isfinite(float(row[k])) for k in ("mean_response_time", "ci95_low"))
        assert float(row["ci95_low"]) <= float(row["mean_response_time"]) <= float(row["ci95_high"])
    oracle = summary["oracle"]
    assert float(oracle["regret"]) == 0.0
    assert float(oracle["regret_ci95_low"]) == float(oracle["regret_ci95_high"]) == 0.0
    assert float(summary["random"]["regret"]) > 0

    document = json.loads((out / "summary.json").read_text())
    assert document["env_id"] == "uav_dispatch/Dispatch-v0"
    assert document["seeds"] == [0, 1] and document["episodes"] == 2
    assert document["config"]["n_uavs"] == 3
    assert document["config"]["field"]["params"] == {"height": 8, "width": 8, "n_obstacles": 12}
    assert set(document["versions"]) >= {"uav_dispatch", "numpy", "numba", "gymnasium", "python"}
    assert "Student t" in document["interval"]
    with Image.open(out / "response_times.png") as image:
        assert image.format == "PNG"


def test_identical_seeds_give_identical_csvs(tiny, tmp_path):
    assert run_cli(tiny, tmp_path / "a") == 0
    assert run_cli(tiny, tmp_path / "b") == 0
    for name in ("results.csv", "summary.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_env_kwarg_overrides_a_nested_key(tiny, tmp_path):
    out = tmp_path / "out"
    assert run_cli(tiny, out, "--env-kwarg", "incidents.n_incidents=4") == 0
    assert {r["n_incidents"] for r in read_csv(out / "results.csv")} == {"4"}
    document = json.loads((out / "summary.json").read_text())
    assert document["config"]["incidents"]["rate"] == 0.5  # the rest of the block is kept


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"--policies": "oracle,greedy"}, "unknown policy 'greedy'"),
        ({"--config": "missing.yaml"}, "not found"),
        ({"--episodes": "0"}, "--episodes must be within 1..1000000"),
        ({"--episodes": "-3"}, "--episodes must be within 1..1000000"),
        ({"--seed": "-1"}, "--seed must be >= 0"),
        ({"--config": "bogus"}, "bogus"),
        ({"--env-kwarg": "n_uavs"}, "KEY=VALUE"),
        ({"--env-kwarg": "n_uavs=0"}, "n_uavs"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tiny, tmp_path, capsys, change, message):
    bogus = tmp_path / "bogus.yaml"
    bogus.write_text(TINY.replace("n_uavs: 3", "n_uavs: 3\n  bogus_key: 1"))
    options = {"--config": str(tiny), "--policies": POLICY_LIST, "--episodes": "2"}
    options.update(change)
    if options["--config"] == "bogus":
        options["--config"] = str(bogus)
    elif options["--config"] == "missing.yaml":
        options["--config"] = str(tmp_path / "missing.yaml")
    out = tmp_path / "results"
    args = ["evaluate", *[x for kv in options.items() for x in kv], "--out", str(out)]
    assert main([*args, "--no-progress"]) != 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], captured.err
    assert captured.out == ""
    assert not out.exists()


def test_python_api_pairs_episodes_and_accepts_policy_objects():
    kwargs = {"n_uavs": 2, "incidents": {"n_incidents": 6, "rate": 0.4}}
    policies = ["oracle", RandomPolicy()]
    result = ev.evaluate("uav_dispatch/Dispatch-v0", kwargs, policies, episodes=3, seed=10)
    assert result.seeds == (10, 11, 12) and result.policies == ("oracle", "random")
    assert len(result.episodes) == 6
    for oracle_run, random_run in zip(result.of("oracle"), result.of("random"), strict=True):
        assert oracle_run.seed == random_run.seed
        assert oracle_run.n_incidents == random_run.n_incidents == 6
    again = ev.evaluate("uav_dispatch/Dispatch-v0", kwargs, policies, episodes=3, seed=10)
    assert [e.row() for e in again.episodes] == [e.row() for e in result.episodes]
    with pytest.raises(ValueError, match="unique"):
        ev.evaluate("uav_dispatch/Dispatch-v0", kwargs, ["oracle", "oracle"], episodes=1)
    with pytest.raises(ValueError, match="episodes"):
        ev.evaluate("uav_dispatch/Dispatch-v0", kwargs, ["oracle"], episodes=0)


def test_t_interval_matches_scipy():
    stats = pytest.importorskip("scipy.stats")
    for df in (1, 2, 5, 29, 30, 31, 45, 200, 5000):
        assert ev.t_quantile_975(df) == pytest.approx(stats.t.ppf(0.975, df), abs=1e-6)
    values = [3.0, 5.0, 4.5, 7.0, float("nan")]
    mean, low, high = ev.mean_interval(values)
    finite = np.array(values[:4])
    half = stats.t.ppf(0.975, 3) * finite.std(ddof=1) / 2
    assert (mean, low, high) == pytest.approx(
        (finite.mean(), finite.mean() - half, finite.mean() + half)
    )
    assert math.isnan(ev.mean_interval([2.0])[1]) and math.isnan(ev.mean_interval([])[0])
