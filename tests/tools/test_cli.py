"""The ``uav-dispatch`` command line: the demo and one-line errors."""

from __future__ import annotations

import importlib.util
import re

import pytest
from PIL import Image

from uav_dispatch.cli import COMMANDS, main


def demo(*extra: str) -> list[str]:
    return ["demo", "--size", "10", "--obstacles", "20", "--uavs", "4", *extra]


def test_demo_prints_the_decision_and_writes_the_png(tmp_path, capsys):
    out = tmp_path / "dispatch.png"
    assert main([*demo("--seed", "3"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert re.search(r"decision: UAV \d at \(\d, \d\), ETA \d+\.\d{3}", printed)
    assert re.search(r"path \(row, col\): \(\d, \d\)( -> \(\d, \d\))+", printed)
    assert "dispatch query" in printed and "floyd_warshall" in printed
    assert len(re.findall(r"^\s+\d  \(\d, \d\)", printed, flags=re.MULTILINE)) == 4
    with Image.open(out) as image:
        assert image.format == "PNG" and min(image.size) > 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dispatch.png"]


def test_demo_reports_unreachable_uavs(tmp_path, capsys):
    # Seed 4 on a 10x10 field with 30 obstacles walls UAVs 2 and 5 off the target.
    args = ["demo", "--size", "10", "--obstacles", "30", "--uavs", "6", "--seed", "4"]
    assert main([*args, "--out", str(tmp_path / "d.png")]) == 0
    printed = capsys.readouterr().out
    assert "unreachable UAVs: [2, 5]" in printed
    rows = re.findall(r"^\s+(\d)  \(\d, \d\)\s+unreachable$", printed, flags=re.MULTILINE)
    assert rows == ["2", "5"]


def test_demo_writes_into_the_current_folder_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(demo()) == 0
    assert (tmp_path / "dispatch.png").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["nonsense"], "invalid choice"),
        (["demo", "--size", "1"], "--size"),
        (["demo", "--uavs", "0"], "--uavs"),
        (["demo", "--size", "4", "--obstacles", "15"], "--obstacles"),
        (["demo", "--size", "ten"], "invalid int"),
        (["demo", "--out", "plot.jpg"], ".png"),
        (["demo", "--threads", "0"], "--threads"),
        (["evaluate", "--config", "no-such.yaml"], "not found"),
        (["evaluate"], "--config"),
    ],
)
def test_bad_input_is_one_line_on_stderr_and_a_non_zero_exit(
    tmp_path, monkeypatch, capsys, args, message
):
    monkeypatch.chdir(tmp_path)
    assert main(args) != 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert "Traceback" not in captured.err
    assert list(tmp_path.iterdir()) == []


def test_demo_creates_a_missing_out_folder_and_refuses_one_in_the_way(tmp_path, capsys):
    out = tmp_path / "new" / "sub" / "d.png"
    assert main([*demo(), "--out", str(out)]) == 0
    assert out.is_file()
    printed = capsys.readouterr().out
    # The first planning (with numba's compile or cache load) is reported apart from the rest.
    assert re.search(r"^first planning and query: \d+\.\d\d s .*numba", printed, re.MULTILINE)
    assert re.search(r"^planner: floyd_warshall .* in \d+\.\d\d s", printed, re.MULTILINE)
    assert re.search(r"^total \d+\.\d s", printed, re.MULTILINE)
    (tmp_path / "file").write_text("x")
    for bad, message in ((tmp_path / "file" / "d.png", "is a file"), (tmp_path / "new", ".png")):
        assert main([*demo(), "--out", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err
    (tmp_path / "taken.png").mkdir()
    assert main([*demo(), "--out", str(tmp_path / "taken.png")]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_every_listed_subcommand_of_mine_is_in_the_table():
    assert COMMANDS["demo"][0] == "uav_dispatch.tools.demo"
    assert COMMANDS["evaluate"][0] == "uav_dispatch.tools.evaluation.evaluate"
    # Every module in the table exists (an unknown command builds every subcommand's parser).
    for module, _ in COMMANDS.values():
        assert importlib.util.find_spec(module) is not None, module
