"""``uav-dispatch bench``: the quick planner table, the quick timing study, fits, budgets and
extrapolation, one-line errors and atomic outputs. Benchmarks are scripts, not timed tests:
nothing here asserts a speed."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from uav_dispatch import Field
from uav_dispatch.cli import main
from uav_dispatch.tools.benchmarks.planner import floyd_warshall_lines
from uav_dispatch.tools.benchmarks.study import engines as study_engines
from uav_dispatch.tools.benchmarks.study import run as study_run
from uav_dispatch.tools.benchmarks.study.engines import Measurement
from uav_dispatch.tools.benchmarks.study.fit import (
    fit_polynomial,
    fit_scale,
    format_polynomial,
    r_squared,
)
from uav_dispatch.tools.benchmarks.study.report import write_scenario
from uav_dispatch.tools.benchmarks.study.run import CSV_COLUMNS, Budget, Study
from uav_dispatch.tools.benchmarks.study.scenarios import SCENARIOS, make_case, scenario
from uav_dispatch.tools.io import MARK_NAME
from uav_dispatch.tools.machine import PeakMemory, machine_info, run_isolated

EXPECTED_CSV = ["scenario", "engine", "x", "repeat", "seed", "seconds", "n_free", "extrapolated"]


def _no_temporaries(folder) -> None:
    # The folder's ownership mark is the one dot file a command leaves on purpose.
    leftovers = [
        p.name
        for p in folder.iterdir()
        if (p.name.startswith(".") and p.name != MARK_NAME) or ".tmp" in p.name
    ]
    assert leftovers == []


# --------------------------------------------------------------------------- planner bench
@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    out = tmp_path_factory.mktemp("planner") / "planner.json"
    assert main(["bench", "planner", "--quick", "--repeats", "1", "--out", str(out)]) == 0
    return out


@pytest.mark.slow  # a benchmark smoke run
def test_quick_planner_bench_has_the_expected_rows(planner, capsys):
    result = json.loads(planner.read_text())
    keys = {row["key"] for row in result["rows"]}
    for size in (10, 20, 30):
        ours = {f"fw_dist/{size}", f"fw_sym/{size}", f"fw_succ/{size}", f"fw_sym_succ/{size}"}
        assert ours <= keys
        assert {f"scipy_dist/{size}", f"scipy_pred/{size}"} <= keys
    assert {"python/10", "python/20"} <= keys and "python/30" not in keys
    assert {"visibility_free/60", "visibility_all/60", "dijkstra/60", "dispatch/40"} <= keys
    assert not any(key.startswith("oracle/") for key in keys)  # no 100x100 in --quick
    for row in result["rows"]:
        assert math.isfinite(row["seconds"]) and row["seconds"] > 0, row
        assert row["runs"] >= 1 and row["n"] > 0
        if row["key"].startswith(("fw_", "scipy_", "python")):
            assert math.isfinite(row["relaxations_per_s"]) and row["vs_scipy"] > 0
    statuses = {target: status for target, _, status in result["targets"]}
    assert len(statuses) == 6 and set(statuses.values()) <= {"PASS", "FAIL", "not run"}
    assert statuses["FW 60x60 distances: >= 35x scipy"] == "not run"
    assert statuses["visibility 60x60 < 0.5 s"] in ("PASS", "FAIL")
    assert result["machine"]["numba_num_threads"] >= 1 and result["machine"]["cpu"]
    _no_temporaries(planner.parent)


@pytest.mark.slow  # a benchmark smoke run
def test_planner_markdown_is_a_table_with_targets_and_machine(planner):
    from uav_dispatch.tools.benchmarks.planner import planner_markdown

    text = planner_markdown(json.loads(planner.read_text()))
    header = "| work | engine | field | n | runs | seconds | relaxations/s | vs scipy |"
    assert header in text and "### Targets" in text and "### Machine" in text
    lines = text.splitlines()
    start = lines.index(header)
    table = lines[start : lines.index("", start)]
    assert len(table) == 2 + len(json.loads(planner.read_text())["rows"])
    assert all(line.count("|") == header.count("|") for line in table)


# --------------------------------------------------------------------------- the study
@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(["bench", "all", "--quick", "--no-progress", "--out", str(out)]) == 0
    return out


@pytest.mark.slow  # a benchmark smoke run
def test_quick_study_writes_csv_png_fits_and_summary(quick_study):
    names = {p.name for p in quick_study.iterdir()}
    for name in SCENARIOS:
        assert {f"{name}.csv", f"{name}.png", f"{name}_fits.json"} <= names
        with open(quick_study / f"{name}.csv", newline="") as handle:
            reader = csv.DictReader(handle)
            assert reader.fieldnames[: len(EXPECTED_CSV)] == EXPECTED_CSV
            rows = list(reader)
        assert {r["scenario"] for r in rows} == {name}
        assert {int(r["x"]) for r in rows} == {p.x for p in scenario(name, quick=True).points}
        assert all(float(r["seconds"]) > 0 for r in rows)
        assert (quick_study / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        fits = json.loads((quick_study / f"{name}_fits.json").read_text())
        assert "fw_pipeline" in fits["engines"] and fits["paper"]["r2"] > 0
    assert {"summary.md", "machine.json"} <= names
    _no_temporaries(quick_study)


@pytest.mark.slow  # a benchmark smoke run
def test_quick_study_summary_compares_with_the_paper(quick_study):
    text = (quick_study / "summary.md").read_text()
    for needle in (
        "6e-10 x^3 + 3e-06 x^2 - 0.0074",
        "0.995",
        "0.0532",
        "7e-05",
        "6100",
        "6,400",
        "largest field in 8 GB",
        "## Machine",
        "numba_num_threads",
    ):
        assert needle in text, needle


@pytest.mark.slow  # a benchmark smoke run
def test_quick_study_extrapolates_the_python_loop_beyond_its_budget(quick_study):
    with open(quick_study / "scenario3.csv", newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["engine"] == "python"]
    # The Python loop takes tens of seconds on a 30x30 field: every run is extrapolated.
    assert rows and all(r["extrapolated"] == "True" and r["eta"] == "" for r in rows)
    with open(quick_study / "scenario2.csv", newline="") as handle:
        fw = [r for r in csv.DictReader(handle) if r["engine"] == "fw"]
    assert fw and all(r["extrapolated"] == "False" and r["eta"] != "" for r in fw)


def test_engines_agree_on_the_dispatch_answer():
    case = make_case(scenario("scenario4", quick=True).points[2], 0, 5, 500)
    from uav_dispatch.planner import free_visibility_graph

    weights = free_visibility_graph(case.field, dtype=np.float64)
    etas = {
        m.engine: m.eta
        for group in ("fw", "dijkstra", "scipy")
        for m in study_engines.run_group(group, case, weights)
    }
    assert np.allclose(list(etas.values()), etas["scipy"], rtol=1e-5)


# --------------------------------------------------------------------------- fits
def test_fit_recovers_a_known_cubic_with_r2_one():
    x = np.array([100, 400, 900, 1600, 2500, 3600, 4900, 6400, 8100, 10000], dtype=float)
    truth = (6e-10, 3e-6, 1e-4, -0.0074)
    fit = fit_polynomial(x, np.polyval(truth, x), 3)
    assert fit is not None and fit.degree == 3 and fit.n_points == 10
    assert np.allclose(fit.coefficients, truth, rtol=1e-6, atol=1e-12)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    line = fit_polynomial([1, 2, 3], [2.0, 4.0, 6.0], 1)
    assert np.allclose(line.coefficients, (2.0, 0.0), atol=1e-12) and line.r2 == 1.0


def test_fit_edge_cases():
    assert fit_polynomial([1, 1, 2], [1.0, 2.0, 3.0], 3) is None  # 2 distinct x for 4 terms
    assert math.isnan(r_squared([2.0, 2.0, 2.0], [2.0, 2.0, 2.0]))  # no spread: undefined
    assert r_squared([1.0, 2.0, 3.0], [2.0, 2.0, 2.0]) == pytest.approx(0.0)
    assert fit_scale([10, 20, 20], [1.0, 4.0, 16.0], 3) == pytest.approx(1e-3)
    assert format_polynomial((6e-10, 3e-6, 0.0, -0.0074)) == "6e-10 x^3 + 3e-06 x^2 - 0.0074"
    with pytest.raises(ValueError):
        fit_scale([], [], 3)


# --------------------------------------------------------------------------- budgets
def _fake_group(group, case, weights=None):
    """Engines whose 'seconds' are exactly 1e-9 n^3 (no time spent), for the budget logic."""
    n = case.field.n_free
    names = [e.name for e in study_engines.ENGINES.values() if e.group == group]
    return [Measurement(name, 1e-9 * n**3, 1.0, 0, 1, 0) for name in names]


def test_runs_beyond_the_budget_are_extrapolated_from_the_engine_fit(monkeypatch):
    monkeypatch.setattr(study_run, "run_group", _fake_group)
    tight = {g: Budget(1e-9 * 800**3 * 1.01, 1e9) for g in study_engines.GROUPS}
    monkeypatch.setattr(study_run, "budgets_for", lambda *a, **k: tight)
    rows = Study(repeats=2, seed=0, quick=False, progress=False).run("scenario2")
    python = [r for r in rows if r["engine"] == "python"]
    assert len(python) == 24  # 12 sizes x 2 repeats, measured or extrapolated
    for row in python:
        assert row["extrapolated"] == (row["n_free"] > 800), row
        assert row["seconds"] == pytest.approx(1e-9 * row["n_free"] ** 3, rel=1e-9)
    assert all(not r["extrapolated"] for r in rows if r["engine"] == "dispatch")
    assert not any(r["engine"] == "dispatch" and r["n_free"] > 800 for r in rows)


def test_total_budget_limits_measured_seconds(monkeypatch):
    monkeypatch.setattr(study_run, "run_group", _fake_group)
    # 60x60 with 1 obstacle: 3,599 free cells, 46.6 "s" a run; with 1,000: 17.6 s. 70 s in
    # all buys those two, and no other point fits in the 5.8 s left.
    budget = {g: Budget(1e3, 70.0) for g in study_engines.GROUPS}
    monkeypatch.setattr(study_run, "budgets_for", lambda *a, **k: budget)
    rows = Study(repeats=1, progress=False).run("scenario3")
    scipy = [r for r in rows if r["engine"] == "scipy"]
    measured = sorted(r["x"] for r in scipy if not r["extrapolated"])
    assert measured == [1, 1000]  # the spread order measures the ends first
    assert len(scipy) == 11


def test_floyd_warshall_lines_put_the_kernels_beside_scipy():
    lines = floyd_warshall_lines(size=10, repeats=1)
    by_work = {what.split(", this project")[0].split(", scipy")[0]: (s, v) for what, s, v in lines}
    assert len(lines) == 6 and all(seconds > 0 for _, seconds, _ in lines)
    scipy = {what: seconds for what, seconds, _ in lines if ", scipy, " in what}
    assert len(scipy) == 2 and all("peer" in verdict for what, _, verdict in lines if what in scipy)
    seconds, verdict = by_work["Floyd-Warshall, distances + successors, symmetric kernel"]
    pred = next(s for what, s in scipy.items() if "predecessors" in what)
    assert verdict.startswith(f"{pred / seconds:.1f}x scipy; target 25x: ")
    assert "10x10, 20 obstacles (n = 80)" in lines[0][0]


# --------------------------------------------------------------------------- CLI errors
@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "scenario9"],
        ["bench", "all", "--repeats", "0"],
        ["bench", "planner", "--repeats", "-2"],
        ["bench", "scenario2", "--budget-scale", "0"],
        ["bench", "scenario2", "--seed", "-1"],
        ["bench", "planner", "--out", "table.txt"],
        ["bench", "planner", "--out", "/dev/null/table.md"],  # a file where a folder belongs
        ["bench", "planner", "--no-planner"],
        ["bench", "city", "--sites", "-1"],
        ["bench", "city", "--site-maps", "Atlantis"],
        ["bench", "city", "--sites", "0", "--sites-only"],
        ["bench"],
    ],
)
def test_bad_arguments_exit_non_zero_with_one_line(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1, captured.err


@pytest.mark.parametrize("what", ["scenario2", "full"])
def test_out_that_is_a_file_is_refused_before_any_work(what, tmp_path, capsys):
    target = tmp_path / "results"
    target.write_text("not a folder")
    assert main(["bench", what, "--quick", "--out", str(target)]) == 2
    captured = capsys.readouterr()
    assert "not a folder" in captured.err and captured.out == ""
    assert target.read_text() == "not a folder"


def test_study_rejects_bad_configuration():
    for kwargs in ({"repeats": 0}, {"repeats": True}, {"seed": -1}, {"budget_scale": math.nan}):
        with pytest.raises(ValueError):
            Study(**kwargs)
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario("scenario5")


# --------------------------------------------------------------------------- atomic output
class _FailingFigure:
    def savefig(self, path, **kwargs):
        with open(path, "wb") as handle:
            handle.write(b"\x89PNG half")
        raise RuntimeError("disk full")


def test_a_failed_write_leaves_nothing_half_written(tmp_path, monkeypatch):
    import uav_dispatch.tools.benchmarks.study.report as report

    rows = [
        dict.fromkeys(CSV_COLUMNS, 1)
        | {"engine": "fw", "extrapolated": False, "seconds": 0.5, "scenario": "scenario2", "x": 100}
    ]
    monkeypatch.setattr(report, "plot_scenario", lambda *a: _FailingFigure())
    with pytest.raises(RuntimeError, match="disk full"):
        write_scenario(tmp_path, scenario("scenario2", quick=True), rows)
    assert not (tmp_path / "scenario2.png").exists()
    _no_temporaries(tmp_path)


# --------------------------------------------------------------------------- machine
def test_machine_record_and_peak_memory():
    info = machine_info()
    for key in (
        "cpu",
        "logical_cores",
        "numba_num_threads",
        "thread_env",
        "numpy",
        "scipy",
        "numba",
        "python",
        "load_average_1m",
    ):
        assert key in info, key
    assert "OPENBLAS_NUM_THREADS" in info["thread_env"]
    with PeakMemory() as memory:
        block = np.ones(40_000_000 // 8)
        block += 1
    assert memory.increase >= 30_000_000 and memory.peak >= memory.before
    assert memory.method


def test_run_isolated_reports_the_child_peak():
    result = run_isolated("uav_dispatch.tools.machine:machine_info", {}, timeout=120)
    assert result["cpu"] and result["process_peak_rss_bytes"] > 1_000_000
    with pytest.raises(RuntimeError):
        run_isolated("uav_dispatch.tools.machine:no_such_function", {}, timeout=120)


@pytest.mark.slow  # a benchmark smoke run
def test_quick_city_bench_measures_the_engine_and_its_peers(tmp_path, capsys):
    out = tmp_path / "city.json"
    assert main(["bench", "city", "--quick", "--incidents", "20", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    row = results["random-64-64-20"]
    assert row["n_free"] == Field.from_map("random-64-64-20").n_free
    assert row["k10"]["calls"] == 20 and row["k10"]["median_ms"] > 0
    assert row["prepare_s"] > 0 and row["load_s"] > 0 and row["peak_rss_gb"] > 0
    peers = results["random-64-64-20.peers"]
    assert peers["scipy"]["max_rel_diff"] < 1e-9  # scipy agrees with the engine
    assert "| random-64-64-20 |" in capsys.readouterr().out
    assert not list(tmp_path.glob(".*tmp*"))


def test_city_markdown_sites_only_has_no_empty_engine_tables_and_one_load_line():
    """``bench city --sites-only`` prints the demand-site tables only (it printed the engine
    tables' headers with no rows, and the load line twice)."""
    from uav_dispatch.tools.benchmarks.city import city_markdown

    rates = {"dispatch_single": 2.0e4, "dispatch_vector": 2.5e5, "fleet_single": 5e3,
             "fleet_vector": 1.0e6, "fleet_vector_threads": 1.1e6}  # fmt: skip
    cold = {"oracle_s": 15.0, "trees_s": 413.1, "trees_per_s": 4.89, "roots": 2020,
            "trees_mb": 576.0, "file_mb": 576.2, "total_s": 428.1, "cached": False}  # fmt: skip
    berlin = {**rates, "cold": cold, "load_s": 0.79, "peak_rss_gb": 1.5,
              "anywhere": {"dispatch_single": 31.4, "fleet_single": 25.1}}  # fmt: skip
    load = [1.2, 1.5, 1.4]
    sites = {"sites": 2000, "cache": "/tmp/cache", "num_envs": 64, "fleets": 16,
             "Berlin_1_256": berlin, "paper_60x60": rates, "load_average": load}  # fmt: skip
    results = {"sites": sites, "targets": [], "machine": {"cpu": "test"}, "load_average": load}
    text = city_markdown(results)
    assert "free cells" not in text and "| map | peer |" not in text
    assert text.count("Load average at the end") == 1
    assert "| Berlin_1_256 | 2,020 | 15.0 + 413.1 s | 4.89 |" in text
    assert "| preparation cold <= 300 s | 428 s | FAIL |" in text
