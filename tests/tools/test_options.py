"""What every computing subcommand shares: ``--threads``, ``--out`` folders, progress bars."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numba
import pytest

from uav_dispatch.cli import build_parser, main
from uav_dispatch.tools import options, threads
from uav_dispatch.tools.benchmarks import command
from uav_dispatch.tools.benchmarks.planner import check_out

#: Every subcommand that computes, with the arguments it needs besides ``--threads``.
COMPUTING = {
    "demo": [],
    "bench": ["planner"],
    "evaluate": ["--config", "tiny"],
    "evaluate-fleet": ["--config", "fleet/tiny"],
    "train": ["--config", "configs/train/ppo.yml"],
    "report": ["--runs", "runs/x"],
    "render": [],
}


@pytest.mark.parametrize("command", sorted(COMPUTING))
def test_every_computing_subcommand_takes_threads_within_numba_s_pool(command, capsys):
    parser = build_parser([command])
    limit = numba.config.NUMBA_NUM_THREADS
    args = parser.parse_args([command, *COMPUTING[command], "--threads", str(limit)])
    assert args.threads == limit
    for bad in ("0", str(limit + 1), "two"):
        assert main([command, *COMPUTING[command], "--threads", bad]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--threads" in err, err


def test_check_threads_names_the_limit():
    limit = threads.max_threads()
    assert threads.check_threads(1) == 1 and threads.check_threads(limit) == limit
    with pytest.raises(ValueError, match=f"within 1..{limit}"):
        threads.check_threads(limit + 1)
    with pytest.raises(TypeError, match="integer"):
        threads.check_threads(1.0)


def test_set_threads_sets_numba_s_threads_before_the_work(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(numba, "set_num_threads", seen.append)
    threads.set_threads(None)
    assert seen == []
    out = tmp_path / "d.png"
    args = ["demo", "--size", "6", "--obstacles", "2", "--uavs", "2", "--threads", "1"]
    assert main([*args, "--out", str(out)]) == 0
    assert seen == [1] and out.is_file()


def test_out_folder_is_created_and_a_file_in_the_way_refused(tmp_path):
    made = options.out_folder(tmp_path / "a" / "b")
    assert made.is_dir()
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        options.out_folder(tmp_path / "f")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        options.out_folder(tmp_path / "f" / "below")


def test_out_file_creates_its_folder_and_checks_the_suffix(tmp_path):
    target = options.out_file(tmp_path / "x" / "y" / "t.md", (".md", ".json"))
    assert target.parent.is_dir() and not target.exists()
    with pytest.raises(ValueError, match=r"\.md or \.json"):
        options.out_file(tmp_path / "t.txt", (".md", ".json"))
    with pytest.raises(ValueError, match="is a folder"):
        options.out_file(tmp_path / "x", ())
    assert not (tmp_path / "z").exists() and options.out_file(tmp_path / "z" / "t", create=False)
    assert not (tmp_path / "z").exists()
    # The planner and city benches use it: a missing folder is no longer an error.
    assert check_out(tmp_path / "new" / "planner.json").parent.is_dir()


def test_evaluate_fleet_refuses_an_out_file_before_any_episode(tmp_path, capsys, monkeypatch):
    (tmp_path / "taken").write_text("x")
    ran = []
    monkeypatch.setattr(
        "uav_dispatch.tools.evaluation.fleet.compare_fleet", lambda *a, **k: ran.append(a)
    )
    code = main(["evaluate-fleet", "--config", "fleet/tiny", "--out", str(tmp_path / "taken")])
    assert code == 2 and ran == []
    assert "exists and is not a folder" in capsys.readouterr().err


def test_bad_input_leaves_no_out_folder_behind(tmp_path, capsys):
    out = tmp_path / "deep" / "report"
    assert main(["report", "--runs", str(tmp_path / "no-run"), "--out", str(out)]) == 2
    gif = tmp_path / "new" / "e.gif"
    assert main(["render", "--policy", "nope", "--out", str(gif)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2
    assert list(tmp_path.iterdir()) == []


def test_a_folder_that_cannot_be_made_is_refused_before_any_work(tmp_path, monkeypatch):
    # A read-only parent (os.access says so; as root every folder is writable).
    monkeypatch.setattr(os, "access", lambda path, mode: Path(path) != tmp_path)
    with pytest.raises(PermissionError, match="cannot create a folder in"):
        options.out_folder(tmp_path / "a" / "b", create=False)
    assert options.out_folder(tmp_path, create=False) == tmp_path  # it exists: nothing to make
    assert list(tmp_path.iterdir()) == []


def test_progress_only_on_a_terminal(monkeypatch):
    class Stream:
        def __init__(self, tty: bool) -> None:
            self.tty = tty

        def isatty(self) -> bool:
            return self.tty

    monkeypatch.setattr("sys.stderr", Stream(False))
    assert options.show_progress() is False
    monkeypatch.setattr("sys.stderr", Stream(True))
    assert options.show_progress() is True and options.show_progress(True) is False


def test_bench_study_draws_no_bar_into_a_log(monkeypatch):
    seen = {}
    monkeypatch.setattr(
        "uav_dispatch.tools.benchmarks.command.run_study",
        lambda names, out, **kwargs: seen.update(kwargs),
    )
    parser = build_parser(["bench"])
    args = parser.parse_args(["bench", "scenario3", "--quick"])
    assert isinstance(args, argparse.Namespace)
    monkeypatch.setattr("sys.stderr", type("Log", (), {"isatty": lambda self: False})())
    assert command.run(args) == 0
    assert seen["progress"] is False


def test_bench_env_and_fleet_refuse_an_out_they_would_ignore(capsys):
    for what in ("env", "fleet"):
        assert main(["bench", what, "--out", "table.md"]) == 2
        assert "--out is not used by bench" in capsys.readouterr().err
