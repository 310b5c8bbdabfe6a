"""The README's commands and examples match the code."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import pytest

import uav_dispatch  # registers the ids
from uav_dispatch import make_field

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def bash_blocks() -> list[str]:
    return re.findall(r"```bash\n(.*?)```", README, flags=re.S)


def test_readme_starts_with_exactly_two_setup_commands() -> None:
    setup = README.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)```", setup, flags=re.S)
    assert len(commands) == 2
    main_job, tests = (c.strip() for c in commands)
    assert main_job.endswith("uav-dispatch demo")
    assert "torch==2.13.0" in tests and tests.index("torch==2.13.0") < tests.index("[test,rl]")


def test_ci_runs_the_readme_test_command() -> None:
    # CI runs the same command, with lint and the type check between install and tests.
    setup = README.split("## Set-up", 1)[1]
    test_command = re.findall(r"```bash\n(.*?)```", setup, flags=re.S)[1].strip()
    install, tests = test_command.rsplit(" && ", 1)
    ci_lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert install in ci_lines and tests in ci_lines
    assert ci_lines.index(install) < ci_lines.index(".venv/bin/ruff check .")
    assert ci_lines.index(".venv/bin/mypy") < ci_lines.index(tests)
    assert ".venv/bin/python -m pytest -q -m slow" in ci_lines


def python_blocks() -> list:
    """The README's Python examples; the city-map one (seconds of preparation) is slow."""
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    slow = pytest.mark.slow
    return [
        pytest.param(b, id=b.splitlines()[0][:40], marks=[slow] if "from_map(" in b else [])
        for b in blocks
    ]


@pytest.mark.parametrize("block", python_blocks())
def test_readme_python_examples_run(
    block: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # examples may write files (berlin.npz)
    exec(compile(block, "README.md", "exec"), {"__name__": "readme"})


DOCS = [
    ROOT / "README.md",
    ROOT / "baselines" / "README.md",
    *sorted((ROOT / "docs").rglob("*.md")),
]
#: A full id (``uav_dispatch/Dispatch-Hotspots-v0``) or the README's short form of a scenario
#: id in backticks (`` `-Paris-` `` for ``uav_dispatch/Dispatch-Paris-v0``).
FULL_ID = re.compile(r"uav_dispatch/[A-Za-z0-9]+(?:-[A-Za-z0-9]+)*-v\d+")
SHORT_ID = re.compile(r"`-([A-Z][A-Za-z0-9]*)-`")


def mentioned_ids() -> list[tuple[str, str]]:
    found = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        name = str(path.relative_to(ROOT))
        found += [(name, env_id) for env_id in FULL_ID.findall(text)]
        found += [(name, f"uav_dispatch/Dispatch-{short}-v0") for short in SHORT_ID.findall(text)]
    return found


def test_docs_name_only_registered_gymnasium_ids() -> None:
    found = mentioned_ids()
    assert len(found) >= 10  # the README names the scenario ids, in full and short
    unknown = sorted({f"{name}: {env_id}" for name, env_id in found if env_id not in gym.registry})
    # The fleet env is PettingZoo's, not a Gymnasium id: docs call it uav_dispatch.fleet_v0.
    assert not unknown, unknown


def test_the_readme_names_import_from_the_package() -> None:
    for name in uav_dispatch.__all__:
        assert getattr(uav_dispatch, name) is not None, name
    assert make_field("uniform", height=6, width=5, n_obstacles=3, seed=0).shape == (6, 5)
    assert "make_field(" in README
