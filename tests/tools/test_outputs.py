"""Nothing half done, nothing lost: the pieces, fast (the kill matrix: tests/tools/test_faults.py).

Atomic folder replacement, output checks, signal deferral, the evaluation progress file and
``--resume``, episode limits that follow the scenario, and ``run.json`` status on errors.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from uav_dispatch.cli import main
from uav_dispatch.envs.registry import ENV_SPECS, make_env
from uav_dispatch.sim.config import IncidentConfig
from uav_dispatch.tools import io, signals
from uav_dispatch.tools.evaluation import evaluate as ev
from uav_dispatch.tools.evaluation.progress import EpisodeLog, progress_path

TINY = """\
kwargs:
  n_uavs: 3
  field: {kind: uniform, params: {height: 8, width: 8, n_obstacles: 12}, seed: 1}
  incidents: {rate: 0.5, n_incidents: 15}
"""


def leftovers(folder: Path) -> list[str]:
    """Temporary files and folders anywhere under ``folder``."""
    return sorted(str(p) for p in folder.rglob("*") if ".tmp" in p.name or ".old-" in p.name)


def make_folder(path: Path, files: dict[str, str]) -> Path:
    path.mkdir()
    for name, text in files.items():
        (path / name).write_text(text)
    return path


def contents(path: Path) -> dict[str, str]:
    """The files of ``path`` and their text, the ownership mark left out."""
    return {p.name: p.read_text() for p in sorted(path.iterdir()) if p.name != io.MARK_NAME}


# ---------------------------------------------------------------------------- folders
@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "rename-aside"])
def test_replace_folder_swaps_the_whole_folder(tmp_path, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(io, "_exchange", lambda a, b: False)
    target = make_folder(tmp_path / "out", {"a.txt": "old a", "only_old.txt": "x"})
    new = make_folder(tmp_path / "new", {"a.txt": "new a", "b.txt": "new b"})
    io.replace_folder(new, target)
    assert contents(target) == {"a.txt": "new a", "b.txt": "new b"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_staged_folder_replaces_on_success_and_keeps_the_old_on_error(tmp_path):
    target = make_folder(tmp_path / "out", {"a.txt": "old"})
    io.write_mark(target)  # the Python API's own folder: it may replace it
    with pytest.raises(RuntimeError), io.staged_folder(target) as staging:
        (staging / "a.txt").write_text("half")
        raise RuntimeError("boom")
    assert contents(target) == {"a.txt": "old"} and leftovers(tmp_path) == []
    called = []
    with io.staged_folder(target, then=lambda: called.append(1)) as staging:
        (staging / "b.txt").write_text("new")
    assert contents(target) == {"b.txt": "new"} and called == [1]
    assert leftovers(tmp_path) == []


def test_a_kill_between_the_two_renames_is_recovered(tmp_path):
    # The state a SIGKILL leaves between "old aside" and "new in": no target, the old aside.
    make_folder(tmp_path / ".out.old-abc", {"a.txt": "old"})
    io.write_mark(make_folder(tmp_path / ".out.tmp-def", {"a.txt": "half"}))  # as staged
    io.recover_folder(tmp_path / "out")
    assert contents(tmp_path / "out") == {"a.txt": "old"} and leftovers(tmp_path) == []
    # A folder of that name that this package did not make (no mark) is never deleted.
    make_folder(tmp_path / ".out.tmp-user", {"notes.txt": "mine"})
    io.recover_folder(tmp_path / "out")
    assert contents(tmp_path / ".out.tmp-user") == {"notes.txt": "mine"}


def test_a_kill_while_the_stage_is_marked_is_recovered(tmp_path):
    # SIGKILL inside staged_folder's first write_mark: the stage holds only the mark's
    # temporary file (the name atomic_path gives it), and no mark yet.
    target = tmp_path / "out"
    stage = make_folder(tmp_path / ".out.tmp-abc", {})
    with pytest.raises(RuntimeError), io.atomic_path(stage / io.MARK_NAME) as temporary:
        temporary.write_text('{"comm')
        kept = tmp_path / "kept.json"
        shutil.copy(temporary, kept)  # the file a kill would have left
        raise RuntimeError("killed")
    shutil.move(kept, temporary)
    assert [p.name for p in stage.iterdir()] == [temporary.name]
    io.recover_folder(target)
    assert not stage.exists() and leftovers(tmp_path) == []
    # Anything else beside it in an unmarked stage keeps the folder.
    for extra in ("notes.txt", ".uav-dispatch.json.xyz.tmp.json.bak"):
        stage = make_folder(tmp_path / ".out.tmp-def", {extra: "mine"})
        (stage / temporary.name).write_text("{")
        io.recover_folder(target)
        assert (stage / extra).read_text() == "mine"
        shutil.rmtree(stage)


def test_check_output_folder(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        io.check_output_folder(tmp_path / "afile")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        io.check_output_folder(tmp_path / "afile" / "sub")
    target = io.check_output_folder(tmp_path / "a" / "b" / "out")
    # Only checked: the missing folders are made once the work starts (the lock, the stage).
    assert not (tmp_path / "a").exists() and leftovers(tmp_path) == []
    with io.output_lock(target), io.staged_folder(target) as staging:
        (staging / "x.txt").write_text("x")
    assert contents(target) == {"x.txt": "x"} and leftovers(tmp_path) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_parent_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(PermissionError, match="cannot write"):
            io.check_output_folder(locked / "out")
    finally:
        locked.chmod(0o700)


# ---------------------------------------------------------------------------- signals
def test_a_signal_inside_deferred_waits_for_the_block_to_end():
    finished = []
    with signals.handle_signals():
        with pytest.raises(signals.Interrupted) as caught, signals.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            finished.append(True)
        assert finished == [True] and caught.value.exit_code == 143
        with pytest.raises(signals.Interrupted) as caught:
            os.kill(os.getpid(), signal.SIGINT)  # the handler runs before the next line
            finished.append(False)
        assert caught.value.exit_code == 130 and caught.value.name == "SIGINT"
        assert finished == [True]
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_an_interruption_wrapped_by_a_kernel_callback_is_still_one(tmp_path, monkeypatch, capsys):
    # A signal handler may run inside Python code a numba kernel calls back into; numba then
    # raises SystemError caused by the Interrupted (seen in the kill test).
    stop = signals.Interrupted(signal.SIGTERM)
    wrapped = SystemError("CPUDispatcher(...) returned a result with an exception set")
    wrapped.__cause__ = stop
    assert signals.interruption(wrapped) is stop and signals.interruption(ValueError()) is None
    real, calls = ev._episode, []

    def episode(*args):
        calls.append(1)
        if len(calls) == 3:
            raise wrapped
        return real(*args)

    monkeypatch.setattr(ev, "_episode", episode)
    out = tmp_path / "out"
    argv = ["evaluate", "--config", "tiny", "--episodes", "2", "--no-progress", "--out", str(out)]
    assert main([*argv, "--policies", "oracle,random"]) == 143
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "interrupted (SIGTERM): 2 episodes kept" in err[0], err
    assert progress_path(out).exists() and not out.exists()


# ---------------------------------------------------------------------------- progress file
def test_episode_log_drops_a_torn_line_and_refuses_another_run(tmp_path):
    path = tmp_path / "p.jsonl"
    with EpisodeLog(path, {"seed": 0}, resume=False) as log:
        log.append({"policy": "a", "episode": 0, "seed": 0, "x": float("nan")})
        log.append({"policy": "a", "episode": 1, "seed": 1, "x": np.float64(2.5)})
    with open(path, "a") as handle:
        handle.write('{"policy": "a", "epis')  # a SIGKILL in the middle of a write
    with pytest.raises(ValueError, match="--resume"):
        EpisodeLog(path, {"seed": 0}, resume=False)
    with pytest.raises(ValueError, match="another run"):
        EpisodeLog(path, {"seed": 1}, resume=True)
    log = EpisodeLog(path, {"seed": 0}, resume=True)
    assert log.resumed == 2 and log.get("a", 1)["x"] == 2.5 and np.isnan(log.get("a", 0)["x"])
    with log:
        log.append({"policy": "a", "episode": 2, "seed": 2, "x": 1.0})
    assert EpisodeLog(path, {"seed": 0}, resume=True).resumed == 3


def _evaluate(config: Path, out: Path, *extra: str) -> int:
    args = ["evaluate", "--config", str(config), "--policies", "oracle,random"]
    return main([*args, "--episodes", "4", "--out", str(out), "--no-progress", *extra])


def test_sigterm_keeps_the_episodes_and_resume_matches_a_full_run(tmp_path, monkeypatch, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    assert _evaluate(config, tmp_path / "full") == 0
    played = []
    episode = ev._episode

    def killed_after_three(env, policy, index, seed):
        if len(played) == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        played.append((policy.name, index))
        return episode(env, policy, index, seed)

    monkeypatch.setattr(ev, "_episode", killed_after_three)
    out = tmp_path / "out"
    capsys.readouterr()
    assert _evaluate(config, out) == 143
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "SIGTERM" in err[0] and "--resume" in err[0], err
    assert not out.exists() and leftovers(tmp_path) == []
    assert len(progress_path(out).read_text().splitlines()) == 1 + 3  # fingerprint + episodes
    assert _evaluate(config, out) == 2  # no silent restart over kept episodes
    assert "--resume" in capsys.readouterr().err
    monkeypatch.setattr(ev, "_episode", episode)
    assert _evaluate(config, out, "--env-kwarg", "n_uavs=2", "--resume") == 2  # other config
    assert "another run" in capsys.readouterr().err
    played.clear()
    monkeypatch.setattr(ev, "_episode", lambda *a: played.append(a[2]) or episode(*a))
    assert _evaluate(config, out, "--resume") == 0
    assert len(played) == 8 - 3  # only the missing episodes ran
    for name in ("results.csv", "summary.csv"):
        assert (out / name).read_bytes() == (tmp_path / "full" / name).read_bytes()
    assert not progress_path(out).exists() and leftovers(tmp_path) == []


def test_out_is_checked_before_any_episode(tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    (tmp_path / "afile").write_text("x")
    for out in (tmp_path / "afile", tmp_path / "afile" / "sub"):
        assert _evaluate(config, out) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "--out" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "tiny.yaml"]


# ---------------------------------------------------------------------------- episode limits
def test_the_time_limit_follows_the_incident_count(tmp_path):
    limits = [s["max_episode_steps"] for s in ENV_SPECS]
    assert IncidentConfig().n_incidents <= min(limits)  # the default needs no raise
    incidents = {"rate": 2.0, "n_incidents": 1200}
    env = make_env("uav_dispatch/Dispatch-v0", incidents=incidents)
    assert env.spec.max_episode_steps == 1200
    _, info = env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(int(np.argmin(info["etas"])))
        steps, done = steps + 1, terminated or truncated
    assert terminated and steps == 1200 and info["metrics"]["n_incidents"] == 1200
    with pytest.raises(ValueError, match=r"below incidents\.n_incidents=1200"):
        make_env("uav_dispatch/Dispatch-v0", max_episode_steps=1000, incidents=incidents)
    # Plain gymnasium.make keeps the registered limit (the tools all go through make_env).
    assert gym.make("uav_dispatch/Dispatch-v0", incidents=incidents).spec.max_episode_steps == 1000


def test_evaluate_a_scenario_longer_than_the_registered_limit(tmp_path):
    config = tmp_path / "long.yaml"
    config.write_text(TINY.replace("n_incidents: 15", "n_incidents: 1001"))
    args = ["evaluate", "--config", str(config), "--policies", "oracle", "--episodes", "1"]
    assert main([*args, "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    with open(tmp_path / "out" / "results.csv", newline="") as handle:
        (row,) = list(csv.DictReader(handle))
    assert row["steps"] == row["n_incidents"] == "1001"


def test_a_fleet_horizon_shorter_than_the_stream_is_refused(tmp_path, capsys):
    config = tmp_path / "fleet.yaml"
    config.write_text(
        "env_id: uav_dispatch/Fleet-v0\nkwargs:\n  n_uavs: 2\n  max_cycles: 10\n"
        "  incidents: {rate: 0.5, n_incidents: 6}\n"
    )
    args = ["evaluate-fleet", "--config", str(config), "--out", str(tmp_path / "out")]
    assert main(args) == 2
    line = capsys.readouterr().err.strip()
    assert "max_cycles * dt = 5 is below" in line and "max_cycles to >= 24" in line


def test_fleet_resume_matches_a_full_run(tmp_path, monkeypatch):
    from uav_dispatch.tools.evaluation import fleet

    def run(out, *extra):
        args = ["evaluate-fleet", "--config", "fleet/tiny", "--policies", "straight_line,random"]
        return main([*args, "--episodes", "3", "--out", str(out), *extra])

    assert run(tmp_path / "full") == 0
    episode, played = fleet.fleet_episode, []

    def killed(env, policy, index, seed):
        if len(played) == 2:
            raise KeyboardInterrupt
        played.append(index)
        return episode(env, policy, index, seed)

    monkeypatch.setattr(fleet, "fleet_episode", killed)
    assert run(tmp_path / "out") == 130
    monkeypatch.setattr(fleet, "fleet_episode", episode)
    assert run(tmp_path / "out", "--resume") == 0
    for name in ("fleet_results.csv", "fleet_summary.csv"):
        full = (tmp_path / "full" / name).read_bytes()
        assert (tmp_path / "out" / name).read_bytes() == full
    assert leftovers(tmp_path) == [] and not progress_path(tmp_path / "out").exists()


# ---------------------------------------------------------------------------- checkpoints
def _fake_checkpoint(path: Path, complete: bool) -> None:
    if not complete:
        path.write_bytes(b"")  # what a kill during SB3's in-place save left
        return
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", "{}")


def test_last_checkpoint_skips_incomplete_zips_and_deletes_temporaries(tmp_path):
    pytest.importorskip("stable_baselines3")
    from uav_dispatch.tools.training.checkpoints import last_checkpoint

    _fake_checkpoint(tmp_path / "ppo_128_steps.zip", True)
    _fake_checkpoint(tmp_path / "ppo_256_steps.zip", True)
    _fake_checkpoint(tmp_path / "ppo_1000_steps.zip", False)
    (tmp_path / ".ppo_1128_steps.zip.x1.tmp.zip").write_bytes(b"PK")
    found, skipped = last_checkpoint(tmp_path)
    assert found == tmp_path / "ppo_256_steps.zip"
    assert skipped == [tmp_path / "ppo_1000_steps.zip"] and leftovers(tmp_path) == []


@pytest.mark.parametrize(
    ("error", "status"),
    [(RuntimeError("env exploded"), "failed"), (KeyboardInterrupt(), "interrupted")],
)
def test_run_json_is_honest_when_training_stops(tmp_path, monkeypatch, error, status):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from uav_dispatch.sim.scenario_files import SCENARIOS_DIR
    from uav_dispatch.tools.training import run as run_module
    from uav_dispatch.tools.training.command import train
    from uav_dispatch.tools.training.config import load_train_config

    block = {"algo": "ppo", "scenario": str(SCENARIOS_DIR / "tiny.yaml"), "n_timesteps": 512,
             "n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "save_freq": 0,
             "eval_freq": 0}  # fmt: skip
    config = tmp_path / "ppo.yml"
    config.write_text(json.dumps({"default": block}))

    def learn_then_fail(model, spec, resume, callbacks, progress):
        model.learn(total_timesteps=64)
        raise error

    monkeypatch.setattr(run_module, "_learn", learn_then_fail)
    with pytest.raises(type(error)):
        train(load_train_config(config), tmp_path / "runs", eval_episodes=0)
    (run_dir,) = (tmp_path / "runs").iterdir()
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == status and record["stage"] == "training"
    assert record["error"] == ("RuntimeError: env exploded" if status == "failed" else "SIGINT")
    checkpoint = Path(record["checkpoint"])
    assert checkpoint.name == "ppo_64_steps.zip"
    assert PPO.load(checkpoint, device="cpu").num_timesteps == 64
    assert leftovers(run_dir) == []


# ---------------------------------------------------------------------------- one run per --out
def test_a_second_run_on_the_same_out_is_refused_while_the_first_runs(tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    out = tmp_path / "res"
    with io.output_lock(out):
        assert io.lock_path(out).read_text() == str(os.getpid())
        assert _evaluate(config, out) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1, lines
        assert f"is being written by another run (pid {os.getpid()})" in lines[0]
        # The refused run touched nothing: no progress file, no output, no staging.
        assert not progress_path(out).exists() and not out.exists()
        with pytest.raises(ValueError, match="another run"), io.output_lock(out):
            pass
    assert not io.lock_path(out).exists()  # released and removed on the way out
    assert _evaluate(config, out) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "tiny.yaml"]


def test_a_killed_holder_leaves_the_out_free(tmp_path):
    out = tmp_path / "res"
    code = (
        "import os, sys, time\n"
        "from uav_dispatch.tools import io\n"
        "with io.output_lock(sys.argv[1]):\n"
        "    print('held', flush=True)\n"
        "    time.sleep(60)\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "held"
        with pytest.raises(ValueError, match=f"pid {child.pid}"), io.output_lock(out):
            pass
    finally:
        child.kill()
        child.wait()
    assert io.lock_path(out).exists()  # SIGKILL leaves the file, but the OS freed the lock
    with io.output_lock(out):
        assert io.lock_path(out).read_text() == str(os.getpid())
    assert not io.lock_path(out).exists()
