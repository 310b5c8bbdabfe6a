"""The package's one YAML reader: safe, strict about duplicate keys, errors with file and line.

Every YAML file the package reads (scenarios, training configs, a run's ``config.yaml``) and
every YAML value on the command line (``--env-kwarg``) goes through :func:`load_yaml` or
:func:`parse_yaml`:

* safe loading only: a tag that would build a Python object (``!!python/object:...``) is an
  error, as in ``yaml.safe_load``;
* a key given twice in one mapping is an error naming both lines (PyYAML keeps the last one
  silently, so a copy-paste slip would change a config unnoticed);
* numbers in exponent notation without a dot or sign (``1e-3``, ``5e6``) are floats, as in
  YAML 1.2 (PyYAML's YAML 1.1 rules read them as strings);
* every error is a ``ValueError`` whose message starts with ``file:line:column``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml

#: YAML 1.2 floats that YAML 1.1 does not have: an exponent without a dot or a sign.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


class StrictSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicate keys and reads ``1e-3`` as a float."""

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


StrictSafeLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789"))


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
        ValueError: Not valid YAML, a duplicate key or an unsafe tag (``source:line:col``).
    """
    try:
        return yaml.load(text, Loader=StrictSafeLoader)  # a SafeLoader subclass: safe
    except yaml.YAMLError as error:
        raise ValueError(_message(error, source)) from None


def load_yaml(path: str | os.PathLike[str]) -> Any:
    """The data of a YAML file (UTF-8).

    Raises:
        OSError: The file cannot be read (missing, a folder, no permission).
        ValueError: Not UTF-8, not valid YAML, a duplicate key or an unsafe tag; the message
            names the file and the line.
    """
    path = Path(path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")  # a leading byte-order mark is allowed
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise ValueError(f"{path}:{line}: not valid YAML: the file is not UTF-8 text") from None
    return parse_yaml(text, str(path))
