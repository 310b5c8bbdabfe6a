"""Assertions shared by the test modules."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import pytest

from uav_dispatch import Field, Oracle


def check_path(
    field: Field,
    oracle: Oracle,
    source: int,
    target: int,
    expected: float,
    sees: Callable[[int, int], bool],
    rtol: float,
    atol: float,
) -> None:
    """``oracle.path(source, target)`` is a shortest path of length ``expected``: it starts
    and ends right, consecutive cells differ and see each other (``sees``), and its length
    is ``expected``; ``None`` exactly when ``expected`` is infinite."""
    path = oracle.path(source, target)
    if math.isinf(expected):
        assert path is None
        return
    assert path is not None and path[0] == source and path[-1] == target
    for a, b in itertools.pairwise(path):
        assert a != b and sees(a, b)
    assert field.path_length(path) == pytest.approx(expected, rel=rtol, abs=atol)
