"""Every subcommand over a corpus of bad inputs: exit code 2, one line on stderr, no traceback.

The corpus is ``tests/data/bad_inputs/``: YAML scenarios, fleet scenarios, MovingAI maps,
training configs, run folders and damaged model files, and ``cases.tsv`` listing per case the
argv and a fragment the one error line must contain (so each case fails for the reason it
was written for, not for an earlier one; ``A || B``: either, where two layers may refuse the
same input, such as an ``--out`` under a file). The cases run in-process through
:func:`uav_dispatch.cli.main`; a few also run as a real process, where a traceback or a stray
warning would show on the real stderr.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from uav_dispatch.cli import COMMANDS, main

DATA = Path(__file__).resolve().parents[1] / "data" / "bad_inputs"
ROOT = Path(__file__).resolve().parents[2]
#: Cases that import torch and stable-baselines3 (seconds each on a busy machine): slow tier.
SLOW_PREFIXES = (
    "train-",
    "resume-",
    "evaluate-sb3-",
    "evaluate-fleet-sb3-",
    "render-sb3-",
    "report-",
    "out-train-",
    "out-report-",
    "count-train-",
    "count-report-",
    "flag-train-",
)
#: Cases that also run as a separate process; the first in the default tier, the rest slow.
SUBPROCESS_CASES = (
    "scenario-malformed",
    "map-binary",
    "demo-out-under-file",
    "evaluate-sb3-corrupt_policy_pth",  # torch and SB3 may warn on the real stderr
)


def read_cases() -> list[tuple[str, str, str]]:
    """``(name, fragment, argv text)`` of every row of ``cases.tsv``."""
    rows = []
    for line in (DATA / "cases.tsv").read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, fragment, argv = line.split("\t")
            rows.append((name, fragment, argv))
    return rows


CASES = read_cases()


def argv_of(text: str, tmp_path: Path) -> list[str]:
    """The argv of a case, placeholders filled in."""
    plain = tmp_path / "plain.txt"
    plain.write_text("a plain file\n")
    filled = text.replace("{data}", str(DATA)).replace("{tmp}", str(tmp_path))
    return shlex.split(filled.replace("{file}", str(plain)))


def params() -> list[pytest.param]:
    return [
        pytest.param(
            name,
            fragment,
            argv,
            id=name,
            marks=[pytest.mark.slow] if name.startswith(SLOW_PREFIXES) else [],
        )
        for name, fragment, argv in CASES
    ]


def test_the_corpus_is_large_and_covers_every_subcommand() -> None:
    names = [name for name, _, _ in CASES]
    assert len(names) == len(set(names)) >= 260
    used = {shlex.split(argv)[0] for _, _, argv in CASES}
    assert used <= set(COMMANDS)
    assert set(COMMANDS) == used
    referenced = " ".join(argv for _, _, argv in CASES)
    for path in DATA.rglob("*"):
        if path.is_file() and path.name != "cases.tsv":
            # Every corpus file is used by some case (a run's files and an output folder's
            # by their folder, a progress file by the --out it sits beside).
            used_as = path.parent if path.parent.parent.name in ("runs", "outputs") else path
            if path.name.endswith(".progress.jsonl"):
                used_as = path.with_name(path.name.removesuffix(".progress.jsonl"))
            assert used_as.relative_to(DATA).as_posix() in referenced, path


@pytest.mark.parametrize(("name", "fragment", "argv"), params())
def test_bad_input_gives_one_line_and_exit_2(
    name: str, fragment: str, argv: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(argv_of(argv, tmp_path))
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code == 2, (name, err)
    assert len(lines) == 1, (name, err)
    assert "Traceback" not in err
    assert any(part in lines[0] for part in fragment.split(" || ")), (name, lines[0])
    assert lines[0].startswith("uav-dispatch")


@pytest.mark.parametrize(
    "name",
    [SUBPROCESS_CASES[0], *(pytest.param(n, marks=pytest.mark.slow) for n in SUBPROCESS_CASES[1:])],
)
def test_bad_input_in_a_real_process(name: str, tmp_path: Path) -> None:
    (fragment, argv) = next((f, a) for n, f, a in CASES if n == name)
    done = subprocess.run(
        [sys.executable, "-m", "uav_dispatch", *argv_of(argv, tmp_path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert any(part in done.stderr for part in fragment.split(" || "))
