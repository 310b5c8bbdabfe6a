"""The package's one YAML reader: safe, strict about duplicate keys, errors with file and line.

Every YAML file the package reads (scenarios, training configs, a run's ``config.yaml``) and
every YAML value on the command line (``--env-kwarg``) goes through :func:`load_yaml` or
:func:`parse_yaml`:

* safe loading only: a tag that would build a Python object (``!!python/object:...``) is an
  error, as in ``yaml.safe_load``;
* a key given twice in one mapping is an error naming both lines (PyYAML keeps the last one
  silently, so a copy-paste slip would change a config unnoticed);
* numbers follow the YAML 1.2 core schema, not PyYAML's YAML 1.1 rules: ``1e-3`` and
  ``5e6`` are floats; integers are decimal (``0`` or no leading zero), ``0o17`` or ``0x1f``,
  so ``010``, ``1:30`` (YAML 1.1: 8 and 90) and ``1_000`` stay strings, which the configs
  then refuse by name; an integer of more than :data:`MAX_INT_DIGITS` digits is an error;
* bounded: a document over :data:`MAX_YAML_BYTES`, nested deeper than :data:`MAX_DEPTH`
  (checked while the document is composed: no ``RecursionError``) or whose aliases expand
  to more than :data:`MAX_EXPANDED_NODES` nodes (a "billion laughs" bomb) is an error, found
  before any object is built; a file must be a regular file (no FIFO, device or folder);
* every error is a ``ValueError`` whose message starts with ``file:line:column``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml

from uav_dispatch.world.files import read_input_file

#: The largest YAML document read (scenarios and configs are a few kB; a field given inline
#: as rows of a 512 x 512 grid is about 0.5 MB).
MAX_YAML_BYTES = 4 * 1024 * 1024
#: The deepest nesting of collections (the package's files nest 4 levels).
MAX_DEPTH = 64
#: The most nodes a document may hold with every alias expanded.
MAX_EXPANDED_NODES = 1_000_000
#: The most digits of an integer (20: every 64-bit integer).
MAX_INT_DIGITS = 20

#: YAML 1.2 core schema integers (decimal without a leading zero, 0o octal, 0x hex).
_INT_12 = re.compile(r"^(?:[-+]?(?:0|[1-9][0-9]*)|0o[0-7]+|0x[0-9a-fA-F]+)$")
#: YAML 1.2 core schema floats with a dot or an exponent, and the infinities and NaN.
_FLOAT_12 = re.compile(
    r"^[-+]?(?:\.[0-9]+(?:[eE][-+]?[0-9]+)?|[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?"
    r"|[0-9]+[eE][-+]?[0-9]+|\.(?:inf|Inf|INF))$|^\.(?:nan|NaN|NAN)$"
)


class StrictSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicate keys, reads numbers as YAML 1.2 does and
    bounds nesting and alias expansion (see the module docstring)."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        # Counted here, as the parser composes: a deep document fails at its first level too
        # many, long before Python's recursion limit.
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {MAX_DEPTH} levels",
                    self.peek_event().start_mark,
                )  # fmt: skip
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        text = str(self.construct_scalar(node))
        digits = text.lstrip("+-")
        if len(digits) > MAX_INT_DIGITS:
            raise yaml.constructor.ConstructorError(
                None, None, f"integer of {len(digits)} digits (at most {MAX_INT_DIGITS})",
                node.start_mark,
            )  # fmt: skip
        sign = -1 if text.startswith("-") else 1
        if digits.startswith("0o"):
            return int(digits[2:], 8)
        if digits.startswith("0x"):
            return int(digits[2:], 16)
        return sign * int(digits)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Node] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    f"while reading a mapping (first {key!r} on line {first.start_mark.line + 1})",
                    node.start_mark,
                    f"duplicate key {key!r}",
                    key_node.start_mark,
                )
            seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


# The YAML 1.1 int and float resolvers (octal 010, sexagesimal 1:30, 1_000) are replaced by
# the YAML 1.2 core schema's.
StrictSafeLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if not tag.endswith((":int", ":float"))]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
StrictSafeLoader.add_implicit_resolver("tag:yaml.org,2002:int", _INT_12, list("-+0123456789"))
StrictSafeLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+.0123456789"))
StrictSafeLoader.add_constructor("tag:yaml.org,2002:int", StrictSafeLoader.construct_yaml_int)


def _expanded_size(root: yaml.Node) -> int:
    """The nodes of a composed document with every alias expanded (shared nodes counted at
    each use), computed once per node: stops as soon as it passes the cap."""
    sizes: dict[int, int] = {}
    # Iterative post-order walk (the depth is bounded, but no recursion is needed).
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in sizes:
            continue
        children: list[yaml.Node] = []
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [part for pair in node.value for part in pair]
        if not done:
            stack.append((node, True))
            stack.extend((child, False) for child in children if id(child) not in sizes)
            continue
        total = 1 + sum(sizes.get(id(child), 1) for child in children)
        if total > MAX_EXPANDED_NODES:
            return total
        sizes[id(node)] = total
    return sizes[id(root)]


def _message(error: yaml.YAMLError, source: str) -> str:
    """``source:line:col: problem`` of a PyYAML error (one line)."""
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    problem = getattr(error, "problem", None) or str(error)
    context = getattr(error, "context", None)
    if isinstance(error, yaml.constructor.ConstructorError) and "tag" in str(problem):
        problem = f"{problem} (only plain YAML data is read: no Python tags)"
    where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else source
    text = f"{where}: not valid YAML: {problem}" + (f" ({context})" if context else "")
    return " ".join(text.split())


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """The data of a YAML document given as text; ``source`` names it in errors.

    Raises:
        ValueError: Not valid YAML, a duplicate key, an unsafe tag, too large, too deep or
            too many aliases (``source:line:col``).
    """
    if len(text) > MAX_YAML_BYTES:
        raise ValueError(f"{source}: {len(text)} characters, over the {MAX_YAML_BYTES} read")
    loader = StrictSafeLoader(text)  # a SafeLoader subclass: safe
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = _expanded_size(node)
        if size > MAX_EXPANDED_NODES:
            mark = node.start_mark
            raise ValueError(
                f"{source}:{mark.line + 1}:{mark.column + 1}: not valid YAML here: its aliases "
                f"expand to more than {MAX_EXPANDED_NODES} values"
            )
        return loader.construct_document(node)
    except yaml.YAMLError as error:
        raise ValueError(_message(error, source)) from None
    finally:
        loader.dispose()


def load_yaml(path: str | os.PathLike[str]) -> Any:
    """The data of a YAML file (UTF-8).

    Raises:
        OSError: The file cannot be read (missing, a folder, no permission).
        ValueError: Not a regular file (a FIFO, a device), over :data:`MAX_YAML_BYTES`, not
            UTF-8, not valid YAML, a duplicate key, an unsafe tag, too deep or too many
            aliases; the message names the file and the line.
    """
    path = Path(path)
    data = read_input_file(path, "YAML file", MAX_YAML_BYTES)
    try:
        text = data.decode("utf-8-sig")  # a leading byte-order mark is allowed
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise ValueError(f"{path}:{line}: not valid YAML: the file is not UTF-8 text") from None
    return parse_yaml(text, str(path))
