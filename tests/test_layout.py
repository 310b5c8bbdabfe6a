"""The package's structure: layers import only downwards, no cycles, no hidden imports, one
installed top-level package, docstrings that cite only what the repository holds."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "uav_dispatch"
#: Each layer may import itself and the layers listed before it (docs/DESIGN.md, "Layers").
LAYERS = ("world", "planner", "sim", "render", "envs", "policies", "tools")
#: Top-level modules of the package and the layer they belong to.
TOP_MODULES = {
    "lazy": "world",
    "fleet_v0": "envs",
    "cli": "tools",
    "__main__": "tools",
    "__init__": "envs",
}
#: Modules that may be imported inside a function: optional extras and slow imports of
#: headless paths (each such import says why in a comment).
LAZY_ALLOWED = {
    "matplotlib",
    "scipy",
    "stable_baselines3",
    "sb3_contrib",
    "supersuit",
    "torch",
    "imageio",
    "PIL",
    "uav_dispatch.render",
    # Ray and RLlib: the optional `ray` extra (distributed runs, RLlib training), slow to import.
    "ray",
    # Minari (and its HDF5 storage): the optional `dataset` extra of `uav-dispatch dataset`.
    "minari",
    "h5py",
}
GYM_FREE = ("world", "planner", "sim", "render")


def modules() -> Iterator[tuple[str, Path]]:
    """Every module of the package: dotted name and file."""
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        yield ".".join(parts), path


def imports(path: Path, *, local: bool | None = None) -> Iterator[tuple[str, int]]:
    """``(module, line)`` of each import; ``local``: only inside functions (True), only at
    module level and in classes (False), or all (None). ``from a import b`` yields ``a`` and
    ``a.b`` (``b`` may be a submodule)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside.update(id(n) for n in ast.walk(node) if n is not node)
    for node in ast.walk(tree):
        if local is not None and (id(node) in inside) != local:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, node.lineno
            for alias in node.names:
                yield f"{node.module}.{alias.name}", node.lineno


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "uav_dispatch":
        return None
    if len(parts) == 1:
        return TOP_MODULES["__init__"]
    return parts[1] if parts[1] in LAYERS else TOP_MODULES.get(parts[1])


def test_every_module_belongs_to_a_layer() -> None:
    for name, _ in modules():
        assert layer_of(name) is not None, f"{name} is in no layer of {LAYERS}"


@pytest.mark.parametrize("name,path", list(modules()), ids=lambda v: str(v))
def test_layers_import_only_downwards(name: str, path: Path) -> None:
    own = LAYERS.index(layer_of(name))  # type: ignore[arg-type]
    for module, line in imports(path):
        layer = layer_of(module)
        if layer is None or module == "uav_dispatch":
            continue
        assert LAYERS.index(layer) <= own, f"{path.name}:{line} imports {module} from above"


def test_world_planner_sim_render_import_no_gym() -> None:
    for layer in GYM_FREE:
        for path in (PACKAGE / layer).rglob("*.py"):
            for module, line in imports(path):
                top = module.split(".")[0]
                assert top not in {"gymnasium", "pettingzoo", "supersuit"}, f"{path}:{line}"


def test_no_import_cycles() -> None:
    names = {name for name, _ in modules()}
    graph = {
        name: {m for m, _ in imports(path, local=False) if m in names and m != name}
        for name, path in modules()
    }
    # A package imports its own submodules when it re-exports: those edges point down.
    for name in graph:
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = [*trail[trail.index(nxt) :], nxt] if nxt in trail else [node, nxt]
                pytest.fail(f"import cycle: {' -> '.join(cycle)}")
            if nxt not in state:
                visit(nxt, [*trail, nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_function_local_imports_are_only_optional_or_slow_ones() -> None:
    for _, path in modules():
        for module, line in imports(path, local=True):
            allowed = any(module == m or module.startswith(m + ".") for m in LAZY_ALLOWED)
            assert allowed, f"{path.relative_to(ROOT)}:{line} imports {module} inside a function"


#: Import names of the distributions that differ from them.
IMPORT_NAMES = {"pyyaml": "yaml"}
#: Packages that only the commands of an extra import, and that extra (``train``: ``rl``).
EXTRA_PACKAGES = {"uav_dispatch.tools.training": "rl"}


def _import_names(specs: list[str]) -> set[str]:
    names = {re.split(r"[<>=!~\[ ;]", spec)[0].lower() for spec in specs}
    return {IMPORT_NAMES.get(name, name.replace("-", "_")) for name in names}


def test_module_level_imports_are_core_dependencies() -> None:
    """A plain ``pip install`` must import every module: each third-party module imported at
    module level is in ``[project] dependencies`` (optional extras are imported lazily), or,
    in a package of :data:`EXTRA_PACKAGES`, in that extra."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    core = _import_names(project["dependencies"])
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    for name, path in modules():
        allowed = set(core)
        for package, extra in EXTRA_PACKAGES.items():
            if name == package or name.startswith(package + "."):
                allowed |= _import_names(project["optional-dependencies"][extra])
        # Imports under ``if TYPE_CHECKING:`` are for annotations only; they never run.
        tree = ast.parse(path.read_text(encoding="utf-8"))
        typing_only = {
            inner.lineno
            for node in ast.walk(tree)
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
            for inner in ast.walk(node)
            if isinstance(inner, (ast.Import, ast.ImportFrom))
        }
        for module, line in imports(path, local=False):
            top = module.split(".")[0]
            if top in stdlib or top == "uav_dispatch" or line in typing_only:
                continue
            where = f"{path.relative_to(ROOT)}:{line}"
            assert top in allowed, f"{where} imports {module} at module level"


def test_docstrings_and_comments_cite_only_the_repository() -> None:
    # Spelled in pieces so that this file does not match its own pattern.
    names = ("DESIGN" + " section", "DESIGN" + " §", "PERF" + "-NOTES", r"\.\./" + "shared")
    outside = re.compile("|".join((*names, r"\b[Ii]ssue" + r" \d")))
    for path in [*PACKAGE.rglob("*.py"), *(ROOT / "tests").rglob("*.py")]:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            assert not outside.search(line), f"{path.relative_to(ROOT)}:{number}: {line.strip()}"


def test_only_uav_dispatch_is_installed() -> None:
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert 'include = ["uav_dispatch", "uav_dispatch.*"]' in text
    assert 'uav-dispatch = "uav_dispatch.cli:main"' in text
    assert not (ROOT / "baselines" / "__init__.py").exists()


def test_cli_works_beside_another_projects_baselines_package(tmp_path: Path) -> None:
    # Many research repositories have a baselines/ package; it must not shadow ours.
    foreign = tmp_path / "baselines"
    foreign.mkdir()
    (foreign / "__init__.py").write_text("raise ImportError('the other baselines')\n")
    (foreign / "cli.py").write_text("raise ImportError('the other baselines.cli')\n")
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    done = subprocess.run(
        [sys.executable, "-m", "uav_dispatch", "--help"],
        cwd=tmp_path, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "usage: uav-dispatch" in done.stdout and "evaluate-fleet" in done.stdout


def test_importing_the_world_compiles_nothing() -> None:
    code = "import sys, uav_dispatch.world; print('numba' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr


def test_the_version_is_written_once() -> None:
    import uav_dispatch

    assert 'dynamic = ["version"]' in (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert re.fullmatch(r"\d+\.\d+\.\d+", uav_dispatch.__version__)


@pytest.mark.slow  # builds the wheel
def test_the_wheel_holds_uav_dispatch_only_with_its_maps_and_scenarios(tmp_path: Path) -> None:
    import zipfile

    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(tmp_path), str(ROOT)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("uav_dispatch-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {n.split("/")[0] for n in names} == {"uav_dispatch", wheel.name.split("-py3")[0]
                                                + ".dist-info"}  # fmt: skip
    shipped = {Path(n).name for n in names}
    assert {"Berlin_1_256.map", "README.md", "hotspots.yaml", "py.typed"} <= shipped
    assert sum(n.startswith("uav_dispatch/scenarios/fleet/") for n in names) >= 4
