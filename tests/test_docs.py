"""The README's and the site's commands and examples match the code."""

from __future__ import annotations

import re
import shlex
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
    ROOT / "CHANGELOG.md",
    ROOT / "baselines" / "README.md",
    # docs/generated/ is written by the site's build from the registry and the code.
    *sorted(p for p in (ROOT / "docs").rglob("*.md") if not {"_build", "generated"} & set(p.parts)),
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


# ----------------------------------------------------------------------------- the site
GETTING_STARTED = (ROOT / "docs" / "getting-started.md").read_text(encoding="utf-8")


def cli_blocks(text: str) -> list[str]:
    """The ``uav-dispatch ...`` commands of a page's bash blocks (install lines are CI's)."""
    return [
        line.strip()
        for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)
        for line in block.replace("\\\n", " ").splitlines()
        if line.strip().startswith("uav-dispatch ")
    ]


def run_cli(command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run a documented command in-process from an empty folder (``configs/`` linked in)."""
    from uav_dispatch.cli import main

    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(command)[1:]
    assert main(argv) == 0, command
    out = argv[argv.index("--out") + 1]
    assert (tmp_path / out).is_dir() and any((tmp_path / out).iterdir()), out


def doc_commands() -> list:
    params = []
    for name, text in (("README", README), ("getting-started", GETTING_STARTED)):
        for command in cli_blocks(text):
            # Training needs torch and takes seconds even when tiny: the slow tier.
            marks = [pytest.mark.slow] if " train " in command else []
            params.append(pytest.param(command, id=f"{name}: {command[:40]}", marks=marks))
    return params


def test_the_pages_document_the_commands_they_promise() -> None:
    commands = cli_blocks(README) + cli_blocks(GETTING_STARTED)
    assert any(c.startswith("uav-dispatch evaluate ") for c in cli_blocks(README))
    assert {c.split()[1] for c in cli_blocks(GETTING_STARTED)} == {"evaluate", "train"}
    assert all("--out " in c for c in commands)  # run_cli checks what they write
    assert len(re.findall(r"```python\n", GETTING_STARTED)) >= 2


@pytest.mark.parametrize("command", doc_commands())
def test_documented_commands_run(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_cli(command, tmp_path, monkeypatch)


@pytest.mark.parametrize(
    "block",
    re.findall(r"```python\n(.*?)```", GETTING_STARTED, flags=re.S),
    ids=lambda block: block.splitlines()[0][:40],
)
def test_getting_started_python_blocks_run(
    block: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "getting-started.md", "exec"), {"__name__": "getting_started"})


#: A repository path in a page: a link target, or a path under one of the repository's folders.
REPO_PATH = re.compile(
    r"(?<![\w/.-])((?:uav_dispatch|tests|docs|baselines|configs|\.ci)/[\w./*<>{}-]*[\w/*>}])"
)
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
#: Paths the build or a command writes (not in a clean checkout).
WRITTEN = ("docs/_build", "docs/generated", "baselines/results")
#: A Minari dataset id (``uav-dispatch dataset``: namespace/scenario/policy-vN), not a path.
DATASET_ID = re.compile(r"uav_dispatch/[\w.-]+/[\w.-]+-v\d+")


def mentioned_paths(path: Path) -> list[tuple[str, Path]]:
    """(as written, resolved) for every repository path a page or module mentions."""
    text = path.read_text(encoding="utf-8")
    found = []
    if path.suffix == ".md":
        for target in LINK.findall(text):
            if "://" in target or target.startswith(("mailto:", "/_static")):
                continue
            found.append((target, (path.parent / target).resolve()))
    pattern = REPO_PATH if path.suffix == ".md" else re.compile(r"(docs/[\w./-]*\w)")
    for match in pattern.findall(text):
        if (
            set("<*{") & set(match)
            or match.startswith(WRITTEN)
            or FULL_ID.match(match)
            or DATASET_ID.fullmatch(match)
        ):
            continue
        found.append((match, (ROOT / match).resolve()))
    return found


def test_no_page_names_a_file_that_does_not_exist(tmp_path: Path) -> None:
    pages = [*DOCS, ROOT / "CITATION.cff", *sorted((ROOT / "uav_dispatch").rglob("*.py"))]
    missing = sorted(
        f"{page.relative_to(ROOT)}: {written}"
        for page in pages
        for written, resolved in mentioned_paths(page)
        if not resolved.exists()
    )
    assert not missing, missing
    # The check sees what it should: a path that is there, and ones that are not.
    probe = ROOT / "docs" / "planner.md"
    assert any(w == "uav_dispatch/planner/oracle.py" for w, _ in mentioned_paths(probe))
    page = tmp_path / "page.md"
    page.write_text("see `docs/exact-engine.md`, [x](gone.md) and `configs/train/*.yml`\n")
    found = {w: r.exists() for w, r in mentioned_paths(page)}
    assert found == {"docs/exact-engine.md": False, "gone.md": False}, found


def test_the_readme_ids_table_lists_every_registered_id() -> None:
    from uav_dispatch.envs.registry import ENV_IDS

    table = README.split("## Environments", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"^\| `(uav_dispatch/[^`]+)`", table, flags=re.M))
    assert listed == set(ENV_IDS), (
        f"README's ids table: add {sorted(set(ENV_IDS) - listed)}, "
        f"remove {sorted(listed - set(ENV_IDS))}"
    )
