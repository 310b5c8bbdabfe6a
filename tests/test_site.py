"""The site's generated pages follow the code (``docs/_ext/uav_docs.py``), and the build fails on
what it promises to fail on. Needs the ``docs`` extra (skipped without it); ``.ci/run`` runs
this file again after installing it."""

from __future__ import annotations

import dataclasses
import importlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("myst_parser")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
uav_docs = importlib.import_module("uav_docs")


def test_the_arguments_table_has_every_field_of_the_config() -> None:
    from uav_dispatch.envs.config import DispatchConfig
    from uav_dispatch.envs.fleet_config import FleetEnvConfig
    from uav_dispatch.sim.config import FieldConfig, IncidentConfig

    for config in (DispatchConfig, FleetEnvConfig):
        table = "\n".join(uav_docs.config_table(config))
        for sub in (config, FieldConfig, IncidentConfig):
            for field in dataclasses.fields(sub):
                assert f"| ``{field.name}`` |" in table, (config.__name__, field.name)
    # Every row has its meaning from an Args: line (a missing one is a build warning).
    args = uav_docs.args_of(DispatchConfig)
    assert args["n_uavs"] == "Number of UAVs K."  # inherited from ScenarioConfig
    assert args["time_scale"].endswith("``max(height, width) / mean(speeds)``.")  # joined lines


def test_the_ids_table_lists_every_registered_id() -> None:
    from uav_dispatch.envs.registry import ENV_SPECS

    page = uav_docs.ids_page()
    rows = [line for line in page.splitlines() if line.startswith("| ``uav_dispatch/")]
    assert [row.split("``")[1] for row in rows] == [spec["id"] for spec in ENV_SPECS]
    assert "| ``uav_dispatch/Dispatch-Tiny-v0`` | ``tiny``: tiny 8x8" in page


def test_the_cli_reference_has_every_subcommand_and_option() -> None:
    from uav_dispatch.cli import COMMANDS, build_parser

    page = uav_docs.cli_page()
    for name in COMMANDS:
        assert f"## ``uav-dispatch {name}``" in page
    evaluate = build_parser(["evaluate"])._subparsers._group_actions[0].choices["evaluate"]
    for action in evaluate._actions:
        for flag in action.option_strings:
            if flag not in ("-h", "--help"):
                assert f"``{flag}``" in page, flag


def test_the_api_reference_has_every_public_name() -> None:
    pages = uav_docs.api_pages()
    assert set(pages) == set(uav_docs.PUBLIC_MODULES)
    text = "\n".join(pages.values())
    for modname in uav_docs.PUBLIC_MODULES:
        for name in importlib.import_module(modname).__all__:
            assert f"{modname}.{name}" in text or f"``{name}``" in text or f":: {name}" in text
    assert uav_docs.ALIASES["uav_dispatch.Oracle"] == "uav_dispatch.planner.Oracle"


def test_a_public_name_without_a_docstring_is_a_build_warning(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import types

    module = types.ModuleType("fake_public")
    exec("def documented():\n    'Says what it does.'\n\ndef bare():\n    pass\n", module.__dict__)
    module.__all__ = ["bare", "documented"]  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_public", module)
    monkeypatch.setattr(uav_docs, "PUBLIC_MODULES", ("fake_public",))
    with caplog.at_level("WARNING"):
        pages = uav_docs.api_pages()
    assert ".. autofunction:: fake_public.bare" in pages["fake_public"]
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert warned == ["fake_public.bare: a public function without a docstring"]


@pytest.mark.parametrize(
    ("target", "checked"),
    [
        ("uav_dispatch.planner.Oracle", True),
        ("uav_dispatch.planner.Oracle.dispatch", True),
        ("uav_dispatch.world", True),
        ("uav_dispatch.world.no_such_function", True),  # a typo, or missing from __all__
        ("uav_dispatch.sim.routes.engine_for", False),  # a private module's name
        ("uav_dispatch.sim.routes", False),
        ("uav_dispatch.tools", False),
        ("numpy.ndarray", False),
        ("Axes", False),
    ],
)
def test_nitpicky_checks_references_to_the_public_api(target: str, checked: bool) -> None:
    import re

    ignored = re.fullmatch(uav_docs.nitpick_ignore_pattern(), target) is not None
    assert ignored is not checked


def test_the_policies_table_has_every_registered_policy() -> None:
    from uav_dispatch.policies import FLIGHT_POLICIES, POLICIES

    page = uav_docs.policies_page()
    for name in [*POLICIES, *FLIGHT_POLICIES]:
        assert f"| ``{name}`` |" in page


def test_every_env_family_has_its_sections_and_gif() -> None:
    by_slug = {f.slug: f for f in uav_docs.FAMILIES}
    for family in uav_docs.FAMILIES:
        _, sections = uav_docs.docstring_sections(uav_docs.load(family.cls))
        fallback = by_slug.get(family.fallback or "")
        if fallback is not None:
            sections |= uav_docs.docstring_sections(uav_docs.load(fallback.cls))[1]
        for name in (s for s in uav_docs.SECTIONS if s != "Info"):  # Info: the dispatch envs
            assert name in sections, (family.slug, name)
        gif = ROOT / "docs" / "_static" / "envs" / family.gif
        assert gif.read_bytes()[:6] == b"GIF89a" and gif.stat().st_size < 400_000, gif


@pytest.mark.slow
def test_the_build_fails_on_a_broken_reference_and_a_missing_image(tmp_path: Path) -> None:
    """A copy of the site with a page referring to a public name that does not exist."""
    docs = tmp_path / "docs"
    shutil.copytree(
        ROOT / "docs", docs, ignore=shutil.ignore_patterns("_build", "generated", "results")
    )
    (docs / "broken.md").write_text(
        "# Broken\n\n{py:func}`uav_dispatch.world.no_such_function` and ![x](missing.png)\n"
    )
    index = docs / "index.md"
    index.write_text(index.read_text().replace("getting-started\n", "getting-started\nbroken\n"))
    (docs / "TRAINING.md").write_text("# Training\n")  # it links into results/, not copied
    (docs / "benchmarks.md").write_text("# Benchmarks\n")
    conf = docs / "conf.py"  # the copy's generator writes beside the copy
    conf.write_text(conf.read_text().replace("DOCS.parent", repr(str(ROOT))))
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(docs),
         str(tmp_path / "html")],
        capture_output=True, text=True, check=False, timeout=600,
    )  # fmt: skip
    assert result.returncode != 0
    assert "uav_dispatch.world.no_such_function" in result.stderr
    assert "missing.png" in result.stderr


def test_a_new_top_level_page_joins_the_site(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "index.md").write_text("```{toctree}\n:hidden:\n\nplanner\ngenerated/cli\n```\n")
    for name in ("planner", "hindsight"):
        (tmp_path / f"{name}.md").write_text(f"# {name}\n")
    monkeypatch.setattr(uav_docs, "DOCS", tmp_path)
    assert "\n/hindsight\n" in uav_docs.more_guides_page()
    assert "planner" not in uav_docs.more_guides_page()
    (tmp_path / "hindsight.md").unlink()
    assert uav_docs.more_guides_page() == ""
