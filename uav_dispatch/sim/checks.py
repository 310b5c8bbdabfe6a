"""Small validators shared by the configuration dataclasses.

Each returns the cleaned value or raises ``TypeError`` / ``ValueError`` whose message starts
with the dotted name of the offending option (``incidents.rate``), so that a bad YAML file or
``gymnasium.make`` keyword is reported with the key to fix.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from numbers import Integral, Real
from typing import Any, get_args

import numpy as np


def check_keys(values: Mapping[str, Any], valid: Iterable[str], owner: str) -> None:
    """Raise ``ValueError`` listing the keys of ``values`` that are not in ``valid``.

    The VMAS ``check_kwargs_consumed`` idea: a typo in a config must not be silently ignored.
    """
    if not isinstance(values, Mapping):
        raise TypeError(f"{owner} must be a mapping (dict), got {type(values).__name__}")
    bad_type = [key for key in values if not isinstance(key, str)]
    if bad_type:
        raise TypeError(f"{owner} keys must be strings, got {bad_type!r}")
    valid = list(valid)
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown {owner} key(s) {unknown}; valid keys: {sorted(valid)}")


def check_int(value: object, name: str, minimum: int | None = None) -> int:
    """An integer (not a bool), optionally at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_real(
    value: object, name: str, minimum: float | None = None, strict: bool = False
) -> float:
    """A finite real number (not a bool); ``> minimum`` if ``strict`` else ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number}")
    if minimum is not None:
        if strict and number <= minimum:
            raise ValueError(f"{name} must be > {minimum}, got {number}")
        if not strict and number < minimum:
            raise ValueError(f"{name} must be >= {minimum}, got {number}")
    return number


def check_bool(value: object, name: str) -> bool:
    """A real ``bool`` (YAML ``true``/``false``), not a truthy number or string."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be true or false, got {type(value).__name__} {value!r}")
    return bool(value)


def check_literal(value: object, literal: Any, name: str) -> str:
    """One of the values of a ``typing.Literal`` type."""
    allowed = get_args(literal)
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    return value


def check_optional_str(value: object, name: str) -> str | None:
    """``None`` or a string."""
    if value is not None and not isinstance(value, str):
        raise TypeError(f"{name} must be a string or null, got {type(value).__name__}")
    return value


def check_cell_spec(value: object, name: str) -> int | tuple[int, int]:
    """A cell given as an index or as ``(row, col)``: returns an ``int`` or a pair of ints."""
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a cell index or a (row, col) pair, got {value!r}")
        return (check_int(value[0], f"{name}[0]"), check_int(value[1], f"{name}[1]"))
    return check_int(value, name)


def resolve_cell(spec: int | tuple[int, int], shape: tuple[int, int], name: str) -> int:
    """The cell index of a cell spec on a grid of ``shape``; ``ValueError`` outside the grid."""
    height, width = shape
    if isinstance(spec, tuple):
        row, col = spec
        if not (0 <= row < height and 0 <= col < width):
            raise ValueError(f"{name}=({row}, {col}) is outside the {height}x{width} field")
        return row * width + col
    if not 0 <= spec < height * width:
        raise ValueError(
            f"{name}={spec} is outside the {height}x{width} field "
            f"(valid indices 0..{height * width - 1})"
        )
    return spec


def freeze(value: Any) -> Any:
    """Lists to tuples, recursively (hashable, immutable config values)."""
    if isinstance(value, (list, tuple)):
        return tuple(freeze(item) for item in value)
    return value


def thaw(value: Any) -> Any:
    """Tuples back to lists, recursively: plain YAML/JSON data for ``to_dict``."""
    if isinstance(value, tuple):
        return [thaw(item) for item in value]
    return value
