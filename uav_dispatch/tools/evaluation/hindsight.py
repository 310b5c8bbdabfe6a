"""The ``hindsight`` policy in ``uav-dispatch evaluate``: its time limit and its plans file.

``--hindsight-time-limit S`` sets the solver's seconds per episode of every ``hindsight``
policy of the run; the output folder gets ``hindsight/plans.jsonl``, one JSON object per
episode (``seed``, ``actions``, ``value``, ``lower_bound``, ``status``, ``seconds``: the
evaluation contract), whose ``actions`` replayed from ``reset(seed=seed)`` give exactly
``value`` (checked as the episode is played: :meth:`~uav_dispatch.policies.hindsight_replay.
HindsightPolicy.episode_record`).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from uav_dispatch.policies.dispatch import DispatchPolicy
from uav_dispatch.policies.hindsight_replay import (
    DEFAULT_TIME_LIMIT,
    PLAN_KEYS,
    HindsightPolicy,
    check_time_limit,
)
from uav_dispatch.tools.io import write_text

#: Where the plans go inside the output folder.
PLANS_FILE = Path("hindsight") / "plans.jsonl"


def add_hindsight_argument(parser: argparse.ArgumentParser) -> None:
    """``--hindsight-time-limit S``."""
    parser.add_argument(
        "--hindsight-time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT,
        metavar="S",
        help=f"seconds per episode for the hindsight solver (> 0; default {DEFAULT_TIME_LIMIT:g})",
    )


def apply_time_limit(
    policies: Sequence[DispatchPolicy], seconds: object, progress: bool = False
) -> None:
    """Set the solver's time limit (and progress bar) of every hindsight policy; the limit is
    checked even when there is none, so that a bad flag is named whatever the policies."""
    limit = check_time_limit(seconds, "--hindsight-time-limit")
    for policy in policies:
        if isinstance(policy, HindsightPolicy):
            policy.time_limit = limit
            policy.progress = progress


def plan_lines(plans: Iterable[Mapping[str, Any]]) -> str:
    """The ``plans.jsonl`` text: one object per plan, keys in contract order."""
    return "".join(json.dumps({key: plan[key] for key in PLAN_KEYS}) + "\n" for plan in plans)


def write_plans(folder: Path, plans: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Write ``folder/hindsight/plans.jsonl`` atomically when there are plans."""
    if not plans:
        return []
    path = folder / PLANS_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    return [write_text(path, plan_lines(plans))]
