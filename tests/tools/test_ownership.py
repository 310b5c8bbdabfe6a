"""No command deletes what it did not write: every subcommand that takes ``--out``, run as
real processes on a folder holding a user's file (``uav_dispatch.tools.io``'s ownership
rule), every subcommand whose ``--out`` is one file on a user's file of that name
(``check_output_file``), and the replacement of a command's own folder, ``--overwrite``,
links and long names.

One child process runs the whole matrix of refusals through ``uav_dispatch.cli.main`` (one
import of the package instead of one per case); the cases that must write run the same
``main`` in this process (1 episode each), in a folder of their own.
"""

from __future__ import annotations

import contextlib
import io as io_module
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from uav_dispatch.cli import main
from uav_dispatch.tools import io

ROOT = Path(__file__).resolve().parents[2]
TRAIN_CONFIG = str(ROOT / "configs" / "train" / "ppo.yml")
EVALUATE = ["evaluate", "--config", "tiny", "--episodes", "1", "--policies", "oracle"]
FLEET = ["evaluate-fleet", "--config", "fleet/tiny", "--episodes", "1", "--policies",
         "straight_line"]  # fmt: skip

#: Every subcommand that takes --out, pointed at the folder ``notes`` that holds a user's
#: file: each must exit 2 with one line and leave the file (and nothing else) there.
REFUSED = {
    "evaluate": [*EVALUATE, "--out", "notes"],
    "evaluate-fleet": [*FLEET, "--out", "notes"],
    "report": ["report", "--runs", "no-such-run", "--episodes", "1", "--out", "notes"],
    "train --name": [
        "train",
        "--config",
        TRAIN_CONFIG,
        "--scenario",
        "tiny",
        "--timesteps",
        "64",
        "--out",
        ".",
        "--name",
        "notes",
    ],
    "train --name ../x": [
        "train",
        "--config",
        TRAIN_CONFIG,
        "--scenario",
        "tiny",
        "--out",
        "notes",
        "--name",
        "../escape",
    ],
    "bench scenario2": ["bench", "scenario2", "--quick", "--out", "notes"],
    "bench full": ["bench", "full", "--quick", "--out", "notes"],
    "bench planner": ["bench", "planner", "--quick", "--out", "notes"],
    "bench city": ["bench", "city", "--quick", "--out", "notes"],
    "render": ["render", "--config", "tiny", "--out", "notes"],
    "demo": ["demo", "--size", "8", "--obstacles", "4", "--uavs", "2", "--out", "notes"],
    "evaluate --out .": [*EVALUATE, "--out", "."],
}

#: Every subcommand whose --out is one file, pointed at a user's file of that name in the
#: folder ``files``: each must exit 2 with one line before any work and leave it intact.
USER_FILES = ("episode.gif", "dispatch.png", "table.md", "city.json")
FILE_REFUSED = {
    "render file": ["render", "--config", "tiny", "--no-progress", "--out", "files/episode.gif"],
    "demo file": [
        "demo",
        "--size",
        "8",
        "--obstacles",
        "4",
        "--uavs",
        "2",
        "--out",
        "files/dispatch.png",
    ],
    "bench planner file": ["bench", "planner", "--quick", "--out", "files/table.md"],
    "bench city file": ["bench", "city", "--quick", "--out", "files/city.json"],
}

DRIVER = """
import contextlib, io, json, sys
from uav_dispatch.cli import main
cases = json.loads(sys.argv[1])
results = {}
for name, argv in cases.items():
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    results[name] = [code, err.getvalue()]
print(json.dumps(results))
"""


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``uav-dispatch ARGS`` in folder ``cwd``: its exit code and stderr."""
    out, err = io_module.StringIO(), io_module.StringIO()
    previous = Path.cwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(args)
    finally:
        os.chdir(previous)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def _user_folder(parent: Path) -> Path:
    notes = parent / "notes"
    notes.mkdir()
    (notes / "thesis.txt").write_text("a user's file\n")
    return notes


def _user_files(parent: Path) -> Path:
    files = parent / "files"
    files.mkdir()
    for name in USER_FILES:
        (files / name).write_text(f"a user's {name}\n")
    return files


@pytest.fixture(scope="module")
def refusals(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("refusals")
    _user_folder(cwd)
    _user_files(cwd)
    child = subprocess.run(
        [sys.executable, "-c", DRIVER, json.dumps({**REFUSED, **FILE_REFUSED})],
        cwd=cwd, env=_env(), capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert child.returncode == 0, child.stderr[-2000:]
    return cwd, json.loads(child.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", list(REFUSED))
def test_a_users_folder_survives_every_subcommand(refusals, case):
    cwd, results = refusals
    code, err = results[case]
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err)
    assert "Traceback" not in err and "PosixPath" not in err
    # The user's file is intact, and nothing was added beside it or into its folder.
    assert (cwd / "notes" / "thesis.txt").read_text() == "a user's file\n"
    assert sorted(p.name for p in (cwd / "notes").iterdir()) == ["thesis.txt"]
    assert sorted(p.name for p in cwd.iterdir()) == ["files", "notes"]


@pytest.mark.parametrize("case", list(FILE_REFUSED))
def test_a_users_file_survives_every_single_file_subcommand(refusals, case):
    cwd, results = refusals
    code, err = results[case]
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err)
    assert "Traceback" not in err and "PosixPath" not in err
    target = FILE_REFUSED[case][-1]
    assert f"--out {target!r} exists: refusing to replace it" in lines[0]
    assert "--overwrite" in lines[0]
    # Every user's file is intact, and nothing (no temporary, no lock) was left beside them.
    for name in USER_FILES:
        assert (cwd / "files" / name).read_text() == f"a user's {name}\n"
    assert sorted(p.name for p in (cwd / "files").iterdir()) == sorted(USER_FILES)


def test_overwrite_replaces_a_file_and_a_link_keeps_pointing_at_it(tmp_path):
    files = _user_files(tmp_path)
    ran = _run(["demo", "--size", "8", "--obstacles", "4", "--uavs", "2", "--out",
                "files/dispatch.png", "--overwrite"], tmp_path)  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    assert (files / "dispatch.png").read_bytes().startswith(b"\x89PNG")
    # A link to a user's file: refused, then with --overwrite its target is replaced and the
    # link stays a link.
    (files / "link.gif").symlink_to("episode.gif")
    render = ["render", "--config", "tiny", "--no-progress", "--max-steps", "2", "--out",
              "files/link.gif"]  # fmt: skip
    ran = _run(render, tmp_path)
    assert ran.returncode == 2 and "(-> " in ran.stderr and "--overwrite" in ran.stderr
    assert (files / "episode.gif").read_text() == "a user's episode.gif\n"
    assert _run([*render, "--overwrite"], tmp_path).returncode == 0
    assert (files / "link.gif").is_symlink()
    assert (files / "episode.gif").read_bytes().startswith(b"GIF8")
    assert sorted(p.name for p in files.iterdir()) == sorted([*USER_FILES, "link.gif"])


def test_check_output_file_refuses_what_is_not_a_new_or_replaceable_file(tmp_path):
    (tmp_path / "mine.md").write_text("mine\n")
    os.mkfifo(tmp_path / "pipe.md")
    (tmp_path / "folder.md").mkdir()
    (tmp_path / "dangling.md").symlink_to("missing.md")
    (tmp_path / "device.md").symlink_to(os.devnull)
    refused = {
        "mine.md": "exists: refusing to replace it; choose another --out, or add --overwrite",
        "pipe.md": "is a FIFO, not a file",
        "folder.md": "is a folder; give a file name",
        "dangling.md": "is a link to nothing",
        "device.md": "is a character device, not a file",
        "mine.md/x.md": "mine.md' is a file, not a folder",
        "x.txt": "--out must end in .md or .json, got",
        "": "--out is empty",
    }
    for name, message in refused.items():
        path = tmp_path / name if name else ""
        with pytest.raises((ValueError, OSError), match=re.escape(message)) as caught:
            io.check_output_file(path, suffixes=(".md", ".json"))
        assert "PosixPath" not in str(caught.value), name
    # Only a regular file is replaced with overwrite; the others stay refused.
    assert io.check_output_file(tmp_path / "mine.md", overwrite=True) == tmp_path / "mine.md"
    for name in ("pipe.md", "folder.md", "dangling.md", "device.md"):
        with pytest.raises(ValueError):
            io.check_output_file(tmp_path / name, overwrite=True)
    new = tmp_path / "a" / "b" / "new.json"
    assert io.check_output_file(new, "--x", suffixes=(".json",)) == new
    assert not (tmp_path / "a").exists()  # nothing is created by the check
    assert (tmp_path / "mine.md").read_text() == "mine\n"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_check_output_file_refuses_an_unwritable_folder(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(PermissionError, match="cannot write in"):
            io.check_output_file(locked / "x.png", "--out")
    finally:
        locked.chmod(0o700)


def test_the_refusals_say_what_to_do(refusals):
    _, results = refusals
    for case in ("evaluate", "evaluate-fleet", "report", "train --name", "bench scenario2"):
        assert "--overwrite" in results[case][1] and "notes" in results[case][1], case
    assert "one folder name inside --out" in results["train --name ../x"][1]
    assert "must end in .gif" in results["render"][1] and "must end in .png" in results["demo"][1]
    assert "current folder" in results["evaluate --out ."][1]


def test_own_folders_are_replaced_and_others_only_with_overwrite(tmp_path):
    notes = _user_folder(tmp_path)
    ran = _run([*EVALUATE, "--out", "res"], tmp_path)
    assert ran.returncode == 0, ran.stderr
    mark = io.read_mark(tmp_path / "res")
    assert mark is not None and mark["command"] == "evaluate"
    assert mark["files"] == sorted(p.name for p in (tmp_path / "res").iterdir()
                                   if p.name != io.MARK_NAME)  # fmt: skip
    # A second run replaces its own folder; a file saved into it since makes it the user's.
    (tmp_path / "res" / "results.csv").write_text("stale\n")
    assert _run([*EVALUATE, "--out", "res"], tmp_path).returncode == 0
    assert (tmp_path / "res" / "results.csv").read_text() != "stale\n"
    (tmp_path / "res" / "mine.txt").write_text("keep\n")
    ran = _run([*FLEET, "--out", "res"], tmp_path)  # another command's folder, too
    assert ran.returncode == 2 and "evaluate" in ran.stderr, ran.stderr
    assert (tmp_path / "res" / "mine.txt").read_text() == "keep\n"
    # --overwrite forces it (and the folder is the new command's from then on).
    ran = _run([*FLEET, "--out", "notes", "--overwrite"], tmp_path)
    assert ran.returncode == 0, ran.stderr
    assert not (notes / "thesis.txt").exists() and (notes / "fleet_summary.csv").is_file()
    assert io.read_mark(notes)["command"] == "evaluate-fleet"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes", "res"]


def test_a_linked_out_writes_the_target_and_keeps_the_link(tmp_path):
    long_name = "r" * 250  # every temporary name beside it must stay within 255 bytes
    (tmp_path / "link").symlink_to(long_name)
    ran = _run([*EVALUATE, "--out", "link"], tmp_path)
    assert ran.returncode == 0, ran.stderr
    assert (tmp_path / "link").is_symlink() and os.readlink(tmp_path / "link") == long_name
    assert (tmp_path / long_name / "summary.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["link", long_name])


def test_side_names_stay_within_the_name_limit(tmp_path):
    for name in ("r" * 250, "é" * 127, "x"):
        for tag in ("tmp-", "old-", "probe-", "lock", "progress.jsonl"):
            side = io.side_name(tmp_path / name, tag)
            assert len(os.fsencode(side)) + 10 <= 255 and side.endswith(tag)
            side.encode("utf-8")  # no half character left by the cut
    assert io.side_name(tmp_path / "res", "lock") == ".res.lock"
    assert io.side_name("r" * 250, "lock") != io.side_name("r" * 249 + "s", "lock")


def test_foreign_entry_rules(tmp_path):
    folder = tmp_path / "out"
    assert io.foreign_entry(folder, "evaluate") is None  # missing
    folder.mkdir()
    assert io.foreign_entry(folder, "evaluate") is None  # empty
    (folder / "sub").mkdir()
    (folder / "sub" / "a.csv").write_text("1\n")
    assert "not written by uav-dispatch" in io.foreign_entry(folder, "evaluate")
    io.write_mark(folder, "evaluate")
    assert io.read_mark(folder)["files"] == ["sub", "sub/a.csv"]
    assert io.foreign_entry(folder, "evaluate") is None
    assert "written by uav-dispatch evaluate, not report" in io.foreign_entry(folder, "report")
    (folder / "sub" / "b.txt").write_text("mine\n")
    assert "'sub/b.txt'" in io.foreign_entry(folder, "evaluate")
    (folder / io.MARK_NAME).write_text("{not json")
    assert "not written by uav-dispatch" in io.foreign_entry(folder, "evaluate")


def test_staged_folder_checks_again_after_the_work(tmp_path):
    target = tmp_path / "out"
    refused = pytest.raises(ValueError, match="not written by uav-dispatch")
    with refused, io.staged_folder(target) as staging:
        (staging / "a.txt").write_text("new")
        target.mkdir()
        (target / "late.txt").write_text("saved meanwhile")
    assert (target / "late.txt").read_text() == "saved meanwhile"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_claim_folder_adds_and_keeps(tmp_path):
    folder = io.claim_folder(tmp_path / "study", command="bench")
    (folder / "a.csv").write_text("1\n")
    io.mark_written(folder, ["a.csv"], "bench")
    folder = io.claim_folder(tmp_path / "study", command="bench")
    (folder / "b.csv").write_text("2\n")
    io.mark_written(folder, [folder / "b.csv"], "bench")
    assert io.read_mark(folder)["files"] == ["a.csv", "b.csv"]
    with pytest.raises(ValueError, match="not evaluate"):
        io.claim_folder(folder, command="evaluate")


def test_render_removes_the_temporaries_a_killed_save_left(tmp_path):
    from uav_dispatch.render.animation import atomic_path, stale_temporaries

    target = tmp_path / "episode.gif"
    # What a SIGKILL inside save_animation leaves: a temporary file atomic_path named.
    with pytest.raises(RuntimeError), atomic_path(target) as temporary:
        left = temporary.with_name(temporary.name)  # the same name, kept by a copy below
        temporary.write_bytes(b"GIF89a half")
        os.link(temporary, tmp_path / "copy")
        raise RuntimeError("killed")
    os.rename(tmp_path / "copy", left)
    (tmp_path / ".episode.gif.notes.txt").write_text("mine")  # not a temporary: kept
    assert stale_temporaries(target) == [left]
    ran = _run(["render", "--config", "tiny", "--no-progress", "--max-steps", "2",
                "--out", "episode.gif"], tmp_path)  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [".episode.gif.notes.txt",
                                                            "episode.gif"]  # fmt: skip


def test_a_long_file_name_gets_its_temporary(tmp_path):
    from uav_dispatch.render.animation import atomic_path

    target = tmp_path / ("g" * 250 + ".gif")
    with atomic_path(target) as temporary:
        temporary.write_bytes(b"x")
    assert target.read_bytes() == b"x" and sorted(tmp_path.iterdir()) == [target]


def test_a_policy_that_cannot_play_the_env_fails_before_the_first_episode(tmp_path):
    from uav_dispatch.policies.dispatch import DispatchPolicy, make_policy
    from uav_dispatch.tools.evaluation.evaluate import evaluate

    played = []

    class Counting(DispatchPolicy):
        name = "counting"

        def __init__(self):
            self.inner = make_policy("oracle")

        def reset(self, env, seed=None):
            played.append(seed)
            self.inner.reset(env, seed)

        def act(self, obs, info):
            return self.inner.act(obs, info)

    class Misfit(Counting):
        name = "misfit"

        def check(self, env):  # what SB3Policy.check says of a model of another scenario
            raise ValueError("model m.zip does not fit uav_dispatch/Dispatch-v0")

    with pytest.raises(ValueError, match="does not fit"):
        evaluate("uav_dispatch/Dispatch-v0", {}, [Counting(), Misfit()], 2, 0)
    assert played == []  # not even the first policy's first episode ran


def test_workers_without_ray_name_the_extra(monkeypatch):
    from uav_dispatch.tools import distributed

    real = distributed.importlib.util.find_spec
    monkeypatch.setattr(
        distributed.importlib.util, "find_spec", lambda n, *a: None if n == "ray" else real(n, *a)
    )
    with pytest.raises(ValueError, match=r"--workers 2 needs Ray.*uav-dispatch\[ray\]"):
        distributed.check_worker_options(2, None)
    assert distributed.check_worker_options(1, None) == (1, None)
    with pytest.raises(ValueError, match="--ray-address is used only with --workers N > 1"):
        distributed.check_worker_options(1, "auto")


def test_train_run_folders_follow_the_rule(tmp_path):
    from uav_dispatch.tools.training.command import check_run_dir, new_run_dir

    runs = tmp_path / "runs"
    first = new_run_dir(runs, "ppo-tiny-s0")
    assert io.read_mark(first)["command"] == "train"
    assert new_run_dir(runs, "ppo-tiny-s0").name == "ppo-tiny-s0-2"  # a default name: -2
    (first / "model.zip").write_text("trained for hours")
    with pytest.raises(ValueError, match="exists: choose another --name, or add --overwrite"):
        new_run_dir(runs, "ppo-tiny-s0", explicit=True)
    with pytest.raises(ValueError, match="holds the checkpoint --resume continues"):
        check_run_dir(runs, "ppo-tiny-s0", True, True, keep=first / "model.zip")
    assert (first / "model.zip").read_text() == "trained for hours"
    (runs / "empty").mkdir()
    assert new_run_dir(runs, "empty", explicit=True) == runs / "empty"  # an empty one is used
    again = new_run_dir(runs, "ppo-tiny-s0", explicit=True, overwrite=True)
    assert again == first and sorted(p.name for p in again.iterdir()) == [io.MARK_NAME]
    (tmp_path / "link").symlink_to(runs)
    made = new_run_dir(tmp_path / "link", "via-link")
    assert made == runs / "via-link" and (tmp_path / "link").is_symlink()
    for bad in ("../x", "..", ".", "a/b", "", "x" * 256):
        with pytest.raises(ValueError, match="--name"):
            check_run_dir(runs, bad, True)


def test_a_file_saved_at_the_target_during_the_work_survives(tmp_path, monkeypatch):
    from uav_dispatch.tools import demo

    plan = demo._plan

    def plan_while_a_user_saves(*args):
        (tmp_path / "d.png").write_text("saved while the demo planned\n")
        return plan(*args)

    monkeypatch.setattr(demo, "_plan", plan_while_a_user_saves)
    ran = _run(["demo", "--size", "8", "--obstacles", "4", "--uavs", "2", "--out", "d.png"],
               tmp_path)  # fmt: skip
    assert ran.returncode == 2 and "'d.png' exists" in ran.stderr, ran.stderr
    assert (tmp_path / "d.png").read_text() == "saved while the demo planned\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.png"]
