"""Sphinx extension: the pages of this site that are generated from the code.

Run by ``conf.py`` when the build starts (``builder-inited``); it writes Markdown into
``docs/generated/`` (ignored by git), so every page below follows the code it describes:

- ``generated/envs/<family>.md``: one page per registered env family, in the Gymnasium
  layout: the env class's ``## Section`` docstring, a spaces table made by building the
  registered env itself, the arguments table read from the config dataclass (its fields, their
  types and defaults, the ``Args:`` lines of its docstrings).
- ``generated/ids.md``: the table of registered ids (:data:`uav_dispatch.envs.ENV_SPECS` and
  the PettingZoo envs).
- ``generated/policies.md``: the registered dispatch and flight policies.
- ``generated/cli.md``: every subcommand and option of ``uav_dispatch.cli.build_parser()``.
- ``generated/api/<module>.md``: autodoc entries for every name in ``__all__`` of the public
  modules; a public function or class without a docstring is a warning (an error under
  ``-W``).
- ``generated/more_guides.md``: a toctree of the top-level pages ``index.md`` does not list.
- ``generated/gallery.md``: one picture and one line for every shipped scenario and map;
  missing pictures are drawn into ``docs/_static/gallery/`` (checked in) at build time.

Nothing here is hand-maintained per id, subcommand or name: a new scenario, id, option or
public function appears on the next build.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import re
import typing
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging

logger = logging.getLogger(__name__)

DOCS = Path(__file__).resolve().parents[1]
OUT = DOCS / "generated"
GALLERY = DOCS / "_static" / "gallery"

#: The public modules, in the order their names are documented: a name exported by several
#: of them (``Field`` by ``uav_dispatch`` and ``uav_dispatch.world``) is documented under the
#: first and linked from the others.
PUBLIC_MODULES: tuple[str, ...] = (
    "uav_dispatch.world",
    "uav_dispatch.planner",
    "uav_dispatch.sim",
    "uav_dispatch.render",
    "uav_dispatch.envs",
    "uav_dispatch.policies",
    "uav_dispatch.fleet_v0",
    "uav_dispatch",
)


@dataclasses.dataclass(frozen=True)
class Family:
    """One env page: a registered id (or PettingZoo constructor) and what builds it."""

    slug: str
    title: str
    cls: str  # "module:Class" whose docstring gives the sections
    config: str  # "module:Class", the config dataclass of the arguments table
    make: str  # the Python that builds it (shown on the page, and run for the spaces table)
    gif: str  # under _static/envs/
    gif_command: str
    fallback: str | None = None  # the family whose sections apply where this one has none


FAMILIES: tuple[Family, ...] = (
    Family(
        slug="dispatch",
        title="Dispatch-v0 and the scenario ids",
        cls="uav_dispatch.envs.dispatch_env:DispatchEnv",
        config="uav_dispatch.envs.config:DispatchConfig",
        make='gymnasium.make("uav_dispatch/Dispatch-v0")',
        gif="dispatch.gif",
        gif_command="uav-dispatch render --config hotspots --policy oracle --seed 0 "
        "--max-steps 30 --size 320 --overwrite --out docs/_static/envs/dispatch.gif",
    ),
    Family(
        slug="dispatch_vector",
        title="DispatchVectorEnv: N dispatch episodes in one call",
        cls="uav_dispatch.envs.dispatch_vector_env:DispatchVectorEnv",
        config="uav_dispatch.envs.config:DispatchConfig",
        make='gymnasium.make_vec("uav_dispatch/Dispatch-v0", num_envs=4, '
        'vectorization_mode="vector_entry_point")',
        gif="dispatch_vector.gif",
        gif_command="uav-dispatch render --config paper_60x60 --policy oracle --seed 0 "
        "--max-steps 30 --size 320 --overwrite --out docs/_static/envs/dispatch_vector.gif",
        fallback="dispatch",
    ),
    Family(
        slug="fleet",
        title="fleet_v0: every UAV an agent (PettingZoo)",
        cls="uav_dispatch.envs.fleet_env:FleetEnv",
        config="uav_dispatch.envs.fleet_config:FleetEnvConfig",
        make="uav_dispatch.fleet_v0.parallel_env()",
        gif="fleet.gif",
        gif_command="uav-dispatch render --config fleet/tiny --policy oracle_flight --seed 0 "
        "--max-steps 80 --size 320 --overwrite --out docs/_static/envs/fleet.gif",
    ),
    Family(
        slug="fleet_vector",
        title="fleet_v0.vector_env: N fleets in one call",
        cls="uav_dispatch.envs.fleet_vector_env:FleetVectorEnv",
        config="uav_dispatch.envs.fleet_config:FleetEnvConfig",
        make="uav_dispatch.fleet_v0.vector_env(num_envs=4)",
        gif="fleet_vector.gif",
        gif_command="uav-dispatch render --config fleet/paper_60x60 --policy oracle_flight "
        "--seed 0 --max-steps 60 --size 320 --overwrite --out docs/_static/envs/fleet_vector.gif",
        fallback="fleet",
    ),
)

#: The sections every env page has, in this order (Gymnasium's, plus this project's Info).
SECTIONS: tuple[str, ...] = (
    "Description",
    "Action Space",
    "Observation Space",
    "Rewards",
    "Starting State",
    "Episode End",
    "Info",
    "Arguments",
    "Version History",
)


# ----------------------------------------------------------------------------- helpers
def load(target: str) -> Any:
    """``"module:attr"`` -> the object."""
    module, _, attr = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split(".") if attr else ():
        obj = getattr(obj, part)
    return obj


_ROLE = re.compile(r":(class|func|meth|attr|data|mod|exc|obj|const):`([^`]+)`")


def rst_to_myst(text: str) -> str:
    """Docstring text (Markdown with RST roles) as MyST: ``:class:`X``` -> ``{py:class}`X```."""
    return _ROLE.sub(lambda m: f"{{py:{m.group(1)}}}`{m.group(2)}`", text)


def docstring_sections(obj: Any) -> tuple[str, dict[str, str]]:
    """``(summary, {section: body})`` of a docstring written with ``## Section`` headings."""
    doc = inspect.getdoc(obj) or ""
    parts = re.split(r"^## +(.+?) *$", doc, flags=re.M)
    sections = {parts[i].strip(): parts[i + 1].strip() for i in range(1, len(parts) - 1, 2)}
    return parts[0].strip(), sections


def args_of(cls: type) -> dict[str, str]:
    """Field name -> its ``Args:`` entry, over the class and its bases (nearest first)."""
    found: dict[str, str] = {}
    for klass in cls.__mro__:
        for name, text in _own_args(inspect.getdoc(klass) or "").items():
            found.setdefault(name, text)
    return found


def _own_args(doc: str) -> dict[str, str]:
    """The entries of one docstring's ``Args:`` block, continuation lines joined."""
    block = re.split(r"^Args:\s*$", doc, flags=re.M)
    entries: dict[str, str] = {}
    if len(block) < 2:
        return entries
    name = None
    for line in block[1].split("\n\n")[0].splitlines():
        match = re.match(r"^    (\w+): (.*)$", line)
        if match:
            name = match.group(1)
            entries[name] = match.group(2).strip()
        elif name is not None and line.startswith("        "):
            entries[name] += " " + line.strip()
    return entries


def type_name(tp: Any) -> str:
    """A readable annotation."""
    if isinstance(tp, str):
        return tp
    if isinstance(tp, type):
        return tp.__name__
    text = repr(tp).replace("typing.", "")
    return re.sub(r"\b(?:[a-z_]+\.)+([A-Z]\w*)", r"\1", text)


def default_of(field: dataclasses.Field) -> str:
    if field.default is not dataclasses.MISSING:
        return repr(field.default)
    if field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
        if dataclasses.is_dataclass(value):
            return f"{type(value).__name__}()"
        return repr(value)
    return "required"


def cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def config_table(cls: type, nested: bool = True) -> list[str]:
    """The arguments of a config dataclass as a Markdown table, nested configs after it."""
    hints = typing.get_type_hints(cls)
    args = args_of(cls)
    rows = ["| argument | type | default | meaning |", "|---|---|---|---|"]
    subs = []
    for field in dataclasses.fields(cls):
        if field.name.startswith("_"):
            continue
        tp = hints.get(field.name, field.type)
        meaning = args.get(field.name)
        if meaning is None:
            logger.warning(f"{cls.__qualname__}.{field.name}: no Args: line in its docstring")
            meaning = ""
        rows.append(
            f"| ``{field.name}`` | {cell('``' + type_name(tp) + '``')} | "
            f"{cell('``' + default_of(field) + '``')} | {cell(rst_to_myst(meaning))} |"
        )
        if nested and dataclasses.is_dataclass(tp):
            subs.append((field.name, tp))
    lines = rows
    for name, sub in subs:
        lines += ["", f"``{name}``: a dict of these keys (or a ``{sub.__name__}``):", ""]
        lines += config_table(sub, nested=False)
    return lines


def space_rows(label: str, space: Any) -> list[str]:
    """Rows of a spaces table: the space's repr, shape and dtype."""
    shape = getattr(space, "shape", None)
    dtype = getattr(space, "dtype", None)
    text = repr(space)
    if len(text) > 80:  # Box bounds of every feature: the shape says it
        text = f"{type(space).__name__}(shape={shape}, dtype={dtype})"
        low, high = getattr(space, "low", None), getattr(space, "high", None)
        if low is not None and high is not None:
            text += f", bounds [{low.min():g}, {high.max():g}]"
    return [f"| {label} | {cell('``' + text + '``')} |"]


def spaces_table(family: Family) -> list[str]:
    """Build the family's registered env and read its spaces (so the table cannot drift)."""
    import gymnasium

    import uav_dispatch

    env = eval(family.make, {"gymnasium": gymnasium, "uav_dispatch": uav_dispatch})
    rows = ["| | |", "|---|---|", f"| made by | ``{family.make}`` |"]
    try:
        if hasattr(env, "possible_agents"):  # PettingZoo
            agent = env.possible_agents[0]
            rows.append(f"| agents | ``{', '.join(env.possible_agents)}`` |")
            rows += space_rows(f"action space ({agent})", env.action_space(agent))
            rows += space_rows(f"observation space ({agent})", env.observation_space(agent))
        else:
            for name in ("single_action_space", "single_observation_space"):
                if hasattr(env, name):
                    rows += space_rows(name.replace("_", " "), getattr(env, name))
            rows += space_rows("action space", env.action_space)
            rows += space_rows("observation space", env.observation_space)
        spec = getattr(env, "spec", None)
        if spec is not None and getattr(spec, "max_episode_steps", None):
            rows.append(f"| max episode steps | {spec.max_episode_steps} |")
        meta = getattr(env, "metadata", {}) or {}
        if meta.get("render_modes"):
            rows.append(f"| render modes | ``{', '.join(meta['render_modes'])}`` |")
        if meta.get("autoreset_mode") is not None:
            rows.append(f"| autoreset | ``{meta['autoreset_mode']}`` |")
    finally:
        close = getattr(env, "close", None)
        if close is not None:
            close()
    return rows


def read_scenario_description(name: str) -> str:
    """The ``description`` line of a shipped scenario file (empty when it has none)."""
    from uav_dispatch.sim.scenario_files import resolve_scenario
    from uav_dispatch.sim.yaml_io import load_yaml

    data = load_yaml(resolve_scenario(name))
    return str(data.get("description") or "")


# ----------------------------------------------------------------------------- pages
def env_page(family: Family, by_slug: dict[str, Family]) -> str:
    cls = load(family.cls)
    summary, sections = docstring_sections(cls)
    fallback = by_slug.get(family.fallback) if family.fallback else None
    if fallback is not None:
        _, fallback_sections = docstring_sections(load(fallback.cls))
    scenario = family.gif_command.split("--config ", 1)[1].split()[0]
    lines = [
        f"# {family.title}",
        "",
        rst_to_myst(summary),
        "",
        f"![{family.slug}: one seeded episode](/_static/envs/{family.gif})",
        "",
        f"*One seeded episode of the ``{scenario}`` scenario under the oracle, made with* "
        f"``{family.gif_command}``.",
        "",
        *spaces_table(family),
        "",
    ]
    done = set()
    for name in SECTIONS:
        body = sections.get(name)
        if body is None and fallback is not None and name in fallback_sections:
            body = f"Per env, as for {{doc}}`{fallback.slug}`:\n\n" + fallback_sections[name]
            if name == "Action Space" and "Spaces" in sections:
                # A vector env's own "Spaces" section says how the batched spaces are made.
                body = sections["Spaces"] + "\n\n" + body
        if body is None:
            continue
        done.add(name)
        lines += [f"## {name}", "", rst_to_myst(body), ""]
        if name == "Arguments":
            config = load(family.config)
            lines += [
                f"The keywords are the fields of {{py:class}}`~{config.__module__}."
                f"{config.__qualname__}` (generated from the dataclass):",
                "",
                *config_table(config),
                "",
            ]
    for name, body in sections.items():  # sections of this env only (Autoreset, Limits, ...)
        if name not in done and name != "Spaces":
            lines += [f"## {name}", "", rst_to_myst(body), ""]
    if family.slug == "dispatch":
        lines += ["## Registered ids", "", "```{include} ../ids.md", "```", ""]
    for required in ("Arguments", "Version History"):
        if required not in done:
            logger.warning(f"{family.cls}: its docstring has no '## {required}' section")
    return "\n".join(lines)


def ids_page() -> str:
    from uav_dispatch.envs.registry import ENV_SPECS, PARALLEL_ENVS, SCENARIO_IDS

    scenario_of = {env_id: name for name, env_id in SCENARIO_IDS.items()}
    lines = [
        "| id | scenario | K UAVs | field | max episode steps | `make_vec` batched |",
        "|---|---|---:|---|---:|---|",
    ]
    for spec in ENV_SPECS:
        kwargs = spec["kwargs"]
        field = kwargs.get("field") or {}
        params = dict(field.get("params") or {})
        if field.get("kind") == "map":
            where = f"map ``{field.get('map')}``"
        elif params:
            where = f"{field.get('kind', 'uniform')} {params.get('height')}x{params.get('width')}"
        else:
            where = "the paper's 10x10, 20 obstacles"
        if field.get("regenerate"):
            where += ", new each episode"
        name = scenario_of.get(spec["id"])
        scenario = f"``{name}``: {read_scenario_description(name)}" if name else ""
        lines.append(
            f"| ``{spec['id']}`` | {cell(scenario)} | {kwargs.get('n_uavs', 3)} | {where} | "
            f"{spec['max_episode_steps']} | {'yes' if 'vector_entry_point' in spec else 'no'} |"
        )
    for module in PARALLEL_ENVS.values():
        lines.append(
            f"| ``{module}`` (PettingZoo) | "
            "``fleet/*`` scenarios | 3 | the paper's 10x10 | ``max_cycles`` | "
            "``fleet_v0.vector_env`` |"
        )
    return "\n".join(lines) + "\n"


def policies_page() -> str:
    """The registered dispatch and flight policies: name, class, the docstring's first line."""
    from uav_dispatch.policies import FLIGHT_POLICIES, POLICIES

    lines = []
    for title, table in (("dispatch env", POLICIES), ("fleet env (flight)", FLIGHT_POLICIES)):
        lines += [f"| {title} policy | class | what it does |", "|---|---|---|"]
        for name, factory in table.items():
            doc = (inspect.getdoc(factory) or "").split("\n\n")[0].replace("\n", " ")
            where = f"{factory.__module__}.{getattr(factory, '__qualname__', '')}"
            lines.append(f"| ``{name}`` | ``{where}`` | {cell(rst_to_myst(doc))} |")
        lines.append("")
    return "\n".join(lines)


def _option_row(action: argparse.Action) -> str:
    flags = ", ".join(f"``{s}``" for s in action.option_strings) or f"``{action.dest}``"
    if action.metavar and action.option_strings:
        flags += f" ``{action.metavar}``"
    elif action.choices and action.option_strings and not isinstance(action.choices, dict):
        flags += " ``{" + ",".join(map(str, action.choices)) + "}``"
    help_text = (action.help or "").replace("%(default)s", str(action.default))
    default = ""
    if action.default not in (None, False, argparse.SUPPRESS) and action.option_strings:
        default = f"``{action.default!r}``"
    return f"| {cell(flags)} | {cell(default)} | {cell(help_text)} |"


def _parser_section(parser: argparse.ArgumentParser, path: str, level: int) -> list[str]:
    lines = [f"{'#' * level} ``{path}``", ""]
    if parser.description:
        lines += [parser.description[0].upper() + parser.description[1:].rstrip(".") + ".", ""]
    lines += ["```text", parser.format_usage().strip(), "```", ""]
    rows = ["| option | default | what it does |", "|---|---|---|"]
    children = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            children += list(action.choices.items())
        elif not isinstance(action, argparse._HelpAction):
            rows.append(_option_row(action))
    if len(rows) > 2:
        lines += [*rows, ""]
    for name, child in children:
        lines += _parser_section(child, f"{path} {name}", min(level + 1, 4))
    return lines


def cli_page() -> str:
    from uav_dispatch.cli import build_parser

    parser = build_parser()
    lines = [
        "# CLI reference",
        "",
        "Generated from the argument parser (``uav_dispatch.cli.build_parser``) at each build; "
        "``uav-dispatch COMMAND --help`` prints the same. ``python -m uav_dispatch`` is the "
        "same command.",
        "",
        "The subcommands that compute (``demo``, ``bench``, ``evaluate``, ``evaluate-fleet``, "
        "``train``, ``report``, ``render``) share these conventions: ``--threads N`` sets "
        "numba's threads (1 to ``NUMBA_NUM_THREADS``, by default all of them; ``train`` "
        "defaults to 1 and sets torch's too); an ``--out`` folder that does not exist is "
        "created with its parents, and a path in the way is refused in one line before any "
        "work; bad arguments print one line and exit with code 2; progress bars are drawn only "
        "when stderr is a terminal. SIGINT and SIGTERM stop a command cleanly (exit code 130 / "
        "143): see {doc}`/evaluation` for ``--resume``.",
        "",
    ]
    lines += _parser_section(parser, "uav-dispatch", 2)
    return "\n".join(lines)


def _attr_doc(name: str, obj: Any, modules: Iterable[str]) -> str | None:
    """The ``#:`` comment that documents the data ``name`` where it is defined, or None."""
    import sys

    candidates = list(modules) + sorted(m for m in sys.modules if m.startswith("uav_dispatch"))
    for modname in candidates:
        module = sys.modules.get(modname)
        if module is None or getattr(module, name, None) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # a compiled or source-less module
            continue
        if ("", name) in docs:
            return "\n".join(docs["", name]).strip()
    return None


def nitpick_ignore_pattern() -> str:
    """The targets nitpicky does *not* check, as one regular expression.

    Checked: a public name and its members (``uav_dispatch.planner.Oracle.dispatch``), a public
    module, and any other name directly in a public module (``uav_dispatch.world.no_such``: a
    typo or a name missing from ``__all__``). Not checked: private submodules and what is in
    them (``uav_dispatch.sim.routes.engine_for``), numpy, typing and other packages (they have
    no page here, and no inventory can be fetched during the build).
    """
    import pkgutil

    names, submodules = set(), set()
    for modname in PUBLIC_MODULES:
        module = importlib.import_module(modname)
        names.update(f"{modname}.{name}" for name in module.__all__)
        for info in pkgutil.iter_modules(getattr(module, "__path__", [])):
            if f"{modname}.{info.name}" not in PUBLIC_MODULES:
                submodules.add(f"{modname}.{info.name}")

    def alternatives(items: Iterable[str]) -> str:
        return "|".join(sorted((re.escape(i) for i in items), key=len, reverse=True))

    checked = (
        rf"(?:{alternatives(names)})(?:\.\w+)*"
        rf"|(?!(?:{alternatives(submodules)})(?:\.|$))(?:{alternatives(PUBLIC_MODULES)})(?:\.\w+)?"
    )
    return rf"(?!(?:{checked})$).*"


#: A public name documented under another module's name -> that name (filled by
#: :func:`api_pages`): ``uav_dispatch.Oracle.dispatch`` resolves to
#: ``uav_dispatch.planner.Oracle.dispatch``.
ALIASES: dict[str, str] = {}


def _resolve_alias(app: Sphinx, env: Any, node: Any, contnode: Any) -> Any:
    """``missing-reference``: a reference through an alias resolves to the documented name."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    for alias, canonical in ALIASES.items():
        if target == alias or target.startswith(alias + "."):
            return env.get_domain("py").resolve_xref(
                env,
                node["refdoc"],
                app.builder,
                node["reftype"],
                canonical + target[len(alias) :],
                node,
                contnode,
            )
    return None


def api_pages() -> dict[str, str]:
    """Module name -> its page: every name of its ``__all__``, each object documented once."""
    documented: dict[int, str] = {}  # id(obj) -> the full name it is documented under
    pages: dict[str, str] = {}
    for modname in PUBLIC_MODULES:
        module = importlib.import_module(modname)
        lines = [
            f"# ``{modname}``",
            "",
            f"```{{eval-rst}}\n.. automodule:: {modname}\n   :no-members:\n```",
            "",
        ]
        for name in module.__all__:
            obj = getattr(module, name)
            full = f"{modname}.{name}"
            if inspect.ismodule(obj):
                lines += [f"- {{py:mod}}`{obj.__name__}`: [its page]({obj.__name__}.md)", ""]
                continue
            key = id(obj)
            if key in documented and not isinstance(obj, (str, int, float, bool, tuple)):
                lines += [f"- ``{name}``: see {{py:obj}}`{documented[key]}`", ""]
                ALIASES[full] = documented[key]
                continue
            if inspect.isclass(obj):
                directive = "autoclass"
                options = ["   :members:"]
                if obj.__bases__ != (object,):  # "Bases: object" says nothing
                    options.append("   :show-inheritance:")
                if not inspect.getdoc(obj):
                    logger.warning(f"{full}: a public class without a docstring")
            elif callable(obj):
                directive = "autofunction"
                options = []
                if not inspect.getdoc(obj):
                    logger.warning(f"{full}: a public function without a docstring")
            else:
                # A constant is documented by its ``#:`` comment where it is defined, under
                # the public name (so ``{py:data}`uav_dispatch.world.GENERATORS``` resolves).
                text = _attr_doc(name, obj, [modname])
                if text is None:
                    logger.warning(f"{full}: a public constant without a #: comment")
                    text = ""
                lines += ["```{eval-rst}", f".. py:data:: {name}", f"   :module: {modname}", ""]
                lines += [f"   {line}" if line else "" for line in text.splitlines()]
                lines += ["```", ""]
                documented[key] = full
                continue
            lines += ["```{eval-rst}", f".. {directive}:: {full}", *options, "```", ""]
            documented[key] = full
        pages[modname] = "\n".join(lines)
    return pages


def _draw(path: Path, field: Any, bases: Any = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uav_dispatch.render import draw_bases, draw_field

    figure, ax = plt.subplots(figsize=(2.4, 2.4), dpi=80)
    draw_field(ax, field, ticks=False)
    if bases is not None:
        draw_bases(ax, field, bases)
    figure.tight_layout(pad=0.1)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    figure.savefig(tmp)
    plt.close(figure)
    tmp.replace(path)


def gallery_page(draw_missing: bool = True) -> str:
    """Every shipped scenario and map: a picture (drawn when missing) and one line."""
    from uav_dispatch.envs import load_scenario, scenario_names
    from uav_dispatch.sim.config import FieldConfig
    from uav_dispatch.world import Field, map_names

    lines = [
        "# Scenarios and maps",
        "",
        "Every scenario shipped in ``uav_dispatch/scenarios/`` (load one by name with "
        "``uav-dispatch evaluate --config NAME`` or "
        "{py:func}`uav_dispatch.envs.load_scenario`) and every benchmark map shipped in "
        "``uav_dispatch/world/maps/`` (``Field.from_map(NAME)``). Pictures: the field as "
        "drawn by {py:func}`uav_dispatch.render.draw_field` (fixed fields; a regenerated one "
        "shows its first draw), bases as green squares.",
        "",
    ]
    groups = (
        ("Dispatch scenarios", [n for n in scenario_names() if "/" not in n]),
        ("Fleet scenarios", [n for n in scenario_names() if "/" in n]),
    )
    for heading, names in groups:
        lines += [f"## {heading}", "", *TABLE_HEAD]
        for name in names:
            picture = GALLERY / f"{name.replace('/', '-')}.png"
            if not picture.exists() and draw_missing:
                _, kwargs = load_scenario(name)
                field_kwargs = dict(kwargs.get("field") or {})
                field_kwargs.pop("oracle_cache", None)
                field = FieldConfig(**field_kwargs).sample()
                bases = kwargs.get("bases")
                cells = None
                if isinstance(bases, list):
                    cells = [b if isinstance(b, int) else b[0] * field.width + b[1] for b in bases]
                _draw(picture, field, cells)
            lines += _card(picture, f"``{name}``", read_scenario_description(name))
        lines += [""]
    lines += ["## Benchmark maps", "", *TABLE_HEAD]
    for name in map_names():
        picture = GALLERY / f"map-{name}.png"
        field = Field.from_map(name)
        if not picture.exists() and draw_missing:
            _draw(picture, field)
        line = f"{field.height}x{field.width}, {field.n_free:,} free cells"
        lines += _card(picture, f"``{name}``", line)
    lines += [
        "",
        'The maps come from the MovingAI benchmark sets (Sturtevant, "Benchmarks for '
        'Grid-Based Pathfinding", IEEE TCIAIG 4(2), 2012); sources, licences and citation are '
        "in ``uav_dispatch/world/maps/README.md``.",
    ]
    return "\n".join(lines) + "\n"


TABLE_HEAD = ["| picture | name | what it is |", "|---|---|---|"]


def _card(picture: Path, title: str, line: str) -> list[str]:
    rel = "/" + str(picture.relative_to(DOCS))
    return [f"| ![{title.strip('`')}]({rel}) | {title} | {cell(line)} |"]


# ----------------------------------------------------------------------------- Sphinx
def more_guides_page() -> str:
    """A toctree of the top-level pages that ``index.md`` does not list (a new guide such as
    ``docs/<topic>.md`` joins the site without editing the index)."""
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    listed = set()
    for block in re.findall(r"```\{toctree\}\n(.*?)```", index, flags=re.S):
        listed.update(line.strip() for line in block.splitlines() if line and line[0] != ":")
    pages = sorted(
        p.stem for p in DOCS.glob("*.md") if p.stem not in listed and p.stem not in ("index",)
    )
    lines = ["```{toctree}", ":hidden:", ":caption: More guides", ""]
    return "\n".join([*lines, *[f"/{page}" for page in pages], "```", ""]) if pages else ""


FIGURE_1 = DOCS / "_static" / "planner" / "figure1.png"


def figure_1(path: Path = FIGURE_1) -> None:
    """The paper's Figure 1 field with every cell's number and the shortest path 0 -> 15
    (drawn by the package itself, when missing)."""
    if path.exists():
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uav_dispatch import Field
    from uav_dispatch.planner import floyd_warshall, reconstruct_path, visibility_graph
    from uav_dispatch.render import draw_field, draw_paths, draw_target, draw_uavs

    field = Field.from_ascii(".@..\n..@@\n.@..\n....")
    _, nxt = floyd_warshall(visibility_graph(field))
    figure, ax = plt.subplots(figsize=(3.2, 3.2), dpi=100)
    draw_field(ax, field, ticks=False)
    draw_paths(ax, field, [reconstruct_path(nxt, 0, 15)])
    draw_uavs(ax, [(0.5, 0.5)])  # a UAV at the centre of cell 0
    draw_target(ax, field, 15)
    for cell in range(field.n_cells):
        row, col = divmod(cell, field.width)
        obstacle = not field.is_free(cell)
        ax.text(
            col + 0.1, row + 0.3, str(cell), fontsize=8, color="#bbbbbb" if obstacle else "#555555"
        )
    ax.set_title("the paper's Figure 1: shortest path 0 -> 15", fontsize=9)
    figure.tight_layout(pad=0.2)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    figure.savefig(tmp)
    plt.close(figure)
    tmp.replace(path)


def _write(path: Path, text: str) -> None:
    """Write only on change, so Sphinx rereads only pages whose source changed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def generate(app: Sphinx | None = None) -> None:
    """Write every generated page (also runnable without Sphinx: ``python docs/_ext/...``)."""
    by_slug = {f.slug: f for f in FAMILIES}
    for family in FAMILIES:
        if not (DOCS / "_static" / "envs" / family.gif).exists():
            logger.warning(f"docs/_static/envs/{family.gif} is missing: {family.gif_command}")
        _write(OUT / "envs" / f"{family.slug}.md", env_page(family, by_slug))
    _write(OUT / "ids.md", ids_page())
    _write(OUT / "policies.md", policies_page())
    _write(OUT / "cli.md", cli_page())
    for modname, text in api_pages().items():
        _write(OUT / "api" / f"{modname}.md", text)
    _write(OUT / "gallery.md", gallery_page())
    figure_1()
    _write(OUT / "more_guides.md", more_guides_page())


def _short_env_docstrings(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """An env class's docstring is Markdown (its page renders it): in the API reference it is
    reduced to its first line and a link to that page."""
    for family in FAMILIES:
        if obj is load(family.cls) and what == "class":
            first = lines[0] if lines else ""
            lines[:] = [first, "", f"The environment's page: :doc:`/generated/envs/{family.slug}`."]


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", _short_env_docstrings)
    app.connect("missing-reference", _resolve_alias)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


if __name__ == "__main__":
    generate()
