"""The README's commands and examples match the code; the layers import only downwards."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")

#: Each layer may import itself and the layers listed before it (docs/DESIGN.md, "Layers").
LAYERS = ("world", "planner", "sim", "render", "envs")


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
    setup = README.split("## Set-up", 1)[1]
    test_command = re.findall(r"```bash\n(.*?)```", setup, flags=re.S)[1].strip()
    ci_lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert test_command in ci_lines


@pytest.mark.parametrize(
    "block",
    re.findall(r"```python\n(.*?)```", README, flags=re.S),
    ids=lambda block: block.splitlines()[0][:40],
)
def test_readme_python_examples_run(block: str) -> None:
    exec(compile(block, "README.md", "exec"), {"__name__": "readme"})


def _imported_layers(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return {n.split(".")[1] for n in names if n.startswith("uav_dispatch.") and n.count(".")}


@pytest.mark.parametrize("layer", LAYERS)
def test_layers_import_only_downwards(layer: str) -> None:
    allowed = set(LAYERS[: LAYERS.index(layer) + 1])
    for path in sorted((ROOT / "uav_dispatch" / layer).rglob("*.py")):
        above = _imported_layers(path) & set(LAYERS) - allowed
        assert not above, f"{path.relative_to(ROOT)} imports {sorted(above)} from above {layer}"


def test_package_never_imports_baselines() -> None:
    for path in (ROOT / "uav_dispatch").rglob("*.py"):
        for line in path.read_text(encoding="utf-8").splitlines():
            assert not line.strip().startswith(("import baselines", "from baselines")), path


def test_sim_world_planner_know_nothing_of_gym() -> None:
    for layer in ("world", "planner", "sim"):
        for path in (ROOT / "uav_dispatch" / layer).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            assert "import gymnasium" not in text and "import pettingzoo" not in text, path
