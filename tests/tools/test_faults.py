"""Kill ``uav-dispatch evaluate`` and ``train`` with SIGKILL, SIGTERM and SIGINT at seeded random
moments (and during the final write), then check what is left and that resuming works.

Checked after every kill: no temporary file after SIGTERM / SIGINT (exit codes 143 / 130);
the evaluate output folder is absent, the complete old run or the complete new run, never a
mix; ``evaluate --resume`` gives byte-identical ``results.csv`` / ``summary.csv`` to an
uninterrupted run; ``run.json`` says ``interrupted`` after TERM / INT and stays ``running``
after KILL; every checkpoint zip loads; ``train --resume <run>`` continues from the last
complete checkpoint (and says so when the run was killed). Slow tier: a few minutes.
``pytest -s`` prints the matrix (command, signal, moment -> outcome).
"""

from __future__ import annotations

import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SIGNALS = (signal.SIGKILL, signal.SIGTERM, signal.SIGINT)
RNG = random.Random(20261216)
TINY = """\
kwargs:
  n_uavs: 3
  field: {kind: uniform, params: {height: 8, width: 8, n_obstacles: 12}, seed: 1}
  incidents: {rate: 0.5, n_incidents: 15}
"""
EVAL = ["--policies", "oracle,nearest_straight_line,random", "--no-progress"]
NEW_RUN = ["--episodes", "80", "--seed", "0"]
OLD_RUN = ["--episodes", "3", "--seed", "1000"]
#: An evaluation's folder: its ownership mark and its outputs.
OUT_FILES = [
    ".uav-dispatch.json",
    "response_times.png",
    "results.csv",
    "summary.csv",
    "summary.json",
]
TRAIN_STEPS = 3072
MATRIX: list[str] = []


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "uav_dispatch", *args]


def environment() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(cli(*args), capture_output=True, text=True, env=environment(), cwd=ROOT)


def leftovers(folder: Path) -> list[str]:
    return sorted(str(p) for p in folder.rglob("*") if ".tmp" in p.name or ".old-" in p.name)


def wait_for(condition, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError("the subprocess never reached the moment to kill it")
        time.sleep(0.005)


def kill_at(args: list[str], started, delay, number: int) -> tuple[int, str, str]:
    """Start ``args``; once ``started()`` holds, wait ``delay`` s (a callable: poll it) and
    send signal ``number``; return the exit code, stdout and stderr."""
    process = subprocess.Popen(
        cli(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=environment(), cwd=ROOT,
    )  # fmt: skip
    try:
        wait_for(lambda: started() or process.poll() is not None)
        if callable(delay):
            wait_for(lambda: delay() or process.poll() is not None)
        else:
            end = time.monotonic() + delay
            wait_for(lambda: time.monotonic() >= end or process.poll() is not None, 600)
        if process.poll() is None:
            process.send_signal(number)
        output, errors = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode, output, errors


def expected_code(number: int) -> int:
    return -signal.SIGKILL if number == signal.SIGKILL else 128 + number


# ---------------------------------------------------------------------------- evaluate
def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def which_run(out: Path) -> str:
    """``absent``, ``old`` or ``new``; fails on a mixed or incomplete folder."""
    if not out.exists():
        return "absent"
    assert sorted(p.name for p in out.iterdir()) == OUT_FILES, sorted(out.iterdir())
    seeds = {r["seed"] for r in read_csv(out / "results.csv")}
    episodes = {r["episodes"] for r in read_csv(out / "summary.csv")}
    document = json.loads((out / "summary.json").read_text())
    origins = {
        "old" if seeds == {"1000", "1001", "1002"} else "new" if len(seeds) == 80 else "?",
        "old" if episodes == {"3"} else "new" if episodes == {"80"} else "?",
        "old" if document["seeds"][0] == 1000 else "new" if document["episodes"] == 80 else "?",
    }
    assert len(origins) == 1 and "?" not in origins, f"mixed folder {out}: {origins}"
    return origins.pop()


@pytest.fixture(scope="module")
def evaluate_reference(tmp_path_factory):
    """The scenario, an old run to overwrite, and an uninterrupted new run (with its time)."""
    folder = tmp_path_factory.mktemp("evaluate")
    config = folder / "tiny.yaml"
    config.write_text(TINY)
    old = run("evaluate", "--config", str(config), *EVAL, *OLD_RUN, "--out", str(folder / "old"))
    assert old.returncode == 0, old.stderr
    # Signal 0 checks the process and sends nothing: an uninterrupted run, timed from its
    # first episode (the progress file appears) to its last (the staging folder appears).
    progress = folder / "new.progress.jsonl"
    marks: list[float] = []
    args = ["evaluate", "--config", str(config), *EVAL, *NEW_RUN, "--out", str(folder / "new")]
    started = lambda: progress.exists() and not marks.append(time.monotonic())  # noqa: E731
    staged = lambda: any(folder.glob(".new.tmp-*")) and not marks.append(time.monotonic())  # noqa: E731
    code, _, errors = kill_at(args, started, staged, 0)
    assert code == 0 and (folder / "new").is_dir() and len(marks) == 2, errors
    return config, folder, marks[1] - marks[0]


EVALUATE_CASES = [
    (number, moment)
    for number in SIGNALS
    for moment in (RNG.uniform(0.05, 0.45), RNG.uniform(0.45, 0.9), "final write")
]


@pytest.mark.parametrize(("number", "moment"), EVALUATE_CASES)
def test_kill_evaluate(evaluate_reference, tmp_path, number, moment):
    config, reference, seconds = evaluate_reference
    out = tmp_path / "out"
    shutil.copytree(reference / "old", out)
    progress = tmp_path / "out.progress.jsonl"
    args = ["evaluate", "--config", str(config), *EVAL, *NEW_RUN, "--out", str(out)]
    if moment == "final write":
        delay = lambda: any(tmp_path.glob(".out.tmp-*"))  # noqa: E731 (the staging folder)
    else:
        delay = moment * seconds
    code, output, errors = kill_at(args, progress.exists, delay, number)
    output += errors
    state = which_run(out)
    kept = max(len(progress.read_text().splitlines()) - 1, 0) if progress.exists() else 0
    if state == "new" and not progress.exists():
        # Finished before the signal came (it may still end the exiting process: -N).
        assert code in (0, -number), output
    else:
        assert code == expected_code(number), output
        if number != signal.SIGKILL:
            assert leftovers(tmp_path) == [], output
            lines = errors.strip().splitlines()
            assert len(lines) == 1 and signal.Signals(number).name in lines[0], errors
        assert state in ("old", "new", "absent")
    resumed = run(*args, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    for name in ("results.csv", "summary.csv"):
        assert (out / name).read_bytes() == (reference / "new" / name).read_bytes()
    assert leftovers(tmp_path) == [] and not progress.exists()
    when = moment if isinstance(moment, str) else f"{moment:.0%} of the run"
    MATRIX.append(
        f"evaluate {signal.Signals(number).name:<7} at {when:<13} -> exit {code}, folder: "
        f"{state}, {kept} episodes kept; --resume identical"
    )


# ---------------------------------------------------------------------------- train
def write_train_config(folder: Path) -> Path:
    block = {
        "algo": "ppo", "scenario": str(ROOT / "uav_dispatch" / "scenarios" / "tiny.yaml"),
        "n_timesteps": TRAIN_STEPS, "n_envs": 1, "n_steps": 64, "batch_size": 64,
        "n_epochs": 1, "save_freq": 256, "eval_freq": 0,
    }  # fmt: skip
    path = folder / "ppo.yml"
    path.write_text(json.dumps({"default": block}))
    return path


def checkpoints(run_dir: Path) -> dict[Path, int]:
    """Every checkpoint zip of a run and its step count (each must load)."""
    from stable_baselines3 import PPO

    found = {}
    for path in sorted((run_dir / "checkpoints").glob("ppo_*_steps.zip")):
        found[path] = int(PPO.load(path, device="cpu").num_timesteps)
    return found


TRAIN_CASES = [
    (number, moment) for number in SIGNALS for moment in (RNG.uniform(0.2, 0.9), "final write")
]


@pytest.mark.parametrize(("number", "moment"), TRAIN_CASES)
def test_kill_train(tmp_path, number, moment):
    pytest.importorskip("stable_baselines3")
    config = write_train_config(tmp_path)
    runs = tmp_path / "runs"
    run_dir = runs / "ppo-tiny-s0"
    args = ["train", "--config", str(config), "--out", str(runs), "--eval-episodes", "0"]
    if moment == "final write":
        delay = (run_dir / "model.zip").exists
    else:
        # After the first checkpoint, then part of the time a run of this size trains.
        first = lambda: any((run_dir / "checkpoints").glob("ppo_*_steps.zip"))  # noqa: E731
        delay_seconds = moment * 4.0
        waited = {"since": None}

        def delay() -> bool:
            if waited["since"] is None:
                if not first():
                    return False
                waited["since"] = time.monotonic()
            return time.monotonic() - waited["since"] >= delay_seconds

    code, output, errors = kill_at(args, (run_dir / "run.json").exists, delay, number)
    output += errors
    record = json.loads((run_dir / "run.json").read_text())
    found = checkpoints(run_dir)  # every zip loads
    if record["status"] == "finished":
        status_expected = "finished"  # done before the signal came
        assert code in (0, -number), output
    else:
        assert code == expected_code(number), output
        status_expected = "running" if number == signal.SIGKILL else "interrupted"
    assert record["status"] == status_expected, (record, output)
    if status_expected == "interrupted":
        assert leftovers(tmp_path) == [], output
        assert record["error"] == signal.Signals(number).name
        assert record["stage"] == "report" or Path(record["checkpoint"]) in found
    if (run_dir / "model.zip").exists():
        from stable_baselines3 import PPO

        PPO.load(run_dir / "model.zip", device="cpu")
    last = max(found.values())
    resumed = run(*args, "--resume", str(run_dir), "--timesteps", str(TRAIN_STEPS + 512))
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert ("still says 'running'" in resumed.stdout) == (status_expected == "running")
    after = json.loads((runs / "ppo-tiny-s0-resume" / "run.json").read_text())
    assert after["status"] == "finished" and after["resumed_at_steps"] == last
    assert after["num_timesteps"] >= TRAIN_STEPS + 512
    assert leftovers(tmp_path) == []  # a KILL's temporary checkpoint is cleaned on resume
    when = moment if isinstance(moment, str) else f"{moment * 4:.1f} s after 1st ckpt"
    MATRIX.append(
        f"train    {signal.Signals(number).name:<7} at {when:<21} -> exit {code}, run.json "
        f"{record['status']}{'/' + record['stage'] if 'stage' in record else ''}, "
        f"{len(found)} checkpoints load; --resume from {last} steps -> finished"
    )


@pytest.fixture(scope="module", autouse=True)
def print_matrix():
    """After the module: the matrix of the kills (shown with ``pytest -s``)."""
    yield
    print("\n" + "\n".join(MATRIX))
