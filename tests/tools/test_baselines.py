"""The baseline scripts run end to end (``--quick``) and write their tables."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BASELINES = Path(__file__).resolve().parents[2] / "baselines"


@pytest.mark.slow  # a baseline smoke run: real evaluations
def test_dispatch_baselines_quick_run_writes_the_table(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(BASELINES / "dispatch_baselines.py"), "--quick"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    table = (BASELINES / "results" / "dispatch_baselines" / "table.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| paper_")]
    # Two scenarios, four policies each; the oracle's regret against itself is zero.
    assert len(rows) == 8
    assert "| paper_10x10 | oracle |" in table and "+0.00 [+0.00, +0.00]" in table


def test_every_baseline_script_is_listed_in_its_readme() -> None:
    readme = (BASELINES / "README.md").read_text(encoding="utf-8")
    scripts = sorted(path.name for path in BASELINES.glob("*.py"))
    assert scripts, "no baseline scripts"
    for name in scripts:
        assert f"python baselines/{name}" in readme, name
