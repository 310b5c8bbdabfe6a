"""Policy specs with options: ``"name:KEY=VALUE,KEY=VALUE"`` (``"rollout:M=8,H=10"``).

:func:`make_policy <uav_dispatch.policies.dispatch.make_policy>` hands the text after
``"name:"`` to the policy's scheme factory, which reads its options with
:func:`parse_options`. A comma-separated list of specs (the evaluation CLI's ``--policies``)
is split with :func:`split_specs`, which keeps a spec's own ``KEY=VALUE`` options together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any


def split_specs(text: str) -> list[str]:
    """Split ``"oracle,rollout:M=8,H=10,coverage"`` into ``["oracle", "rollout:M=8,H=10",
    "coverage"]``: a piece with ``=`` but no ``:`` continues the spec before it (plain policy
    names never hold ``=``)."""
    specs: list[str] = []
    for piece in (p.strip() for p in text.split(",")):
        if not piece:
            continue
        if specs and "=" in piece and ":" not in piece and ":" in specs[-1]:
            specs[-1] = f"{specs[-1]},{piece}"
        else:
            specs.append(piece)
    return specs


def parse_options(text: str, accepted: Mapping[str, tuple[type, float]], spec: str) -> dict:
    """The ``KEY=VALUE`` options of a spec, converted and checked.

    Args:
        text: The text after ``"name:"`` (``"M=8,H=10"``); empty: no option.
        accepted: Key -> ``(int or float, minimum)``; a value must be finite and ``>=``
            its minimum.
        spec: The whole spec, for messages.

    Returns:
        Key -> value for the keys given.

    Raises:
        ValueError: A malformed option, an unknown or repeated key, a bad value.
    """
    options: dict[str, Any] = {}
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        key, sep, value = (s.strip() for s in item.partition("="))
        known = ", ".join(f"{k}=<{t.__name__} >= {m:g}>" for k, (t, m) in accepted.items())
        if not sep or key not in accepted:
            raise ValueError(f"policy {spec!r}: bad option {item!r}; accepted: {known}")
        if key in options:
            raise ValueError(f"policy {spec!r}: option {key} given twice")
        kind, minimum = accepted[key]
        try:
            number = kind(value)
        except ValueError:
            raise ValueError(
                f"policy {spec!r}: {key} must be {'an integer' if kind is int else 'a number'}, "
                f"got {value!r}"
            ) from None
        if not (math.isfinite(number) and number >= minimum):
            raise ValueError(
                f"policy {spec!r}: {key} must be finite and >= {minimum:g}, got {value}"
            )
        options[key] = number
    return options
