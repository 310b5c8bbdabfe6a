"""The study's measurement loop: repeats x points x engine groups, within time budgets.

Each engine group has a budget per scenario: a run predicted to take longer than
``per_run_s``, or one that would take the group's measured seconds in this scenario past
``total_s``, is not made; its rows are extrapolated instead (``extrapolated=True``) from the
engine's own ``t = a n^p`` fit (:func:`~uav_dispatch.tools.benchmarks.study.fit.fit_scale`)
to its measured runs in
the same scenario. The prediction behind that decision comes from the same fit, or, before the
engine has a run in the scenario, from a *calibration*: the engine on the small fields of
scenario 2 (10x10, 20x20, ...), while each run is predicted under :data:`CALIBRATION_RUN_S`.
Calibration runs are kept and written to ``calibration.csv``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from tqdm import tqdm

from uav_dispatch.planner import free_visibility_graph
from uav_dispatch.tools.benchmarks.study.engines import (
    ENGINES,
    GROUPS,
    NEEDS_WEIGHTS,
    Measurement,
    run_group,
)
from uav_dispatch.tools.benchmarks.study.fit import fit_scale
from uav_dispatch.tools.benchmarks.study.scenarios import Case, Point, make_case, scenario

__all__ = ["CSV_COLUMNS", "Budget", "Study", "budgets_for"]

CSV_COLUMNS = (
    "scenario",
    "engine",
    "x",
    "repeat",
    "seed",
    "seconds",
    "n_free",
    "extrapolated",
    "n_cells",
    "n_obstacles",
    "n_sources",
    "eta",
    "uav",
    "peak_rss_bytes",
    "rss_increase_bytes",
    "input_bytes",
)
#: A calibration run is made only while it is predicted to take at most this many seconds,
#: and the calibration of one group stops after this many seconds in all.
CALIBRATION_RUN_S = 3.0
CALIBRATION_TOTAL_S = 6.0
#: Budget decisions trust only runs at least this long: shorter ones measure fixed costs,
#: and a cubic through them overestimates larger runs many times over. An engine with no such
#: run yet is run (the sizes grow step by step, so that first informative run is affordable).
MIN_INFORMATIVE_S = 0.25
#: An engine's first run in a scenario on more free cells than this needs a calibration first
#: (the Python loop takes ~2 s at 300 free cells, ~40 s at 800).
CALIBRATE_ABOVE_N = 400


@dataclass(frozen=True)
class Budget:
    """Time budget of one engine group in one scenario.

    Attributes:
        per_run_s: No run predicted to take longer than this.
        total_s: Measured seconds of the group in the scenario (all repeats together).
        max_n: No run on more free cells than this (``None``: no limit).
    """

    per_run_s: float
    total_s: float
    max_n: int | None = None

    def scaled(self, factor: float) -> Budget:
        """The budget with both times multiplied by ``factor``."""
        return replace(self, per_run_s=self.per_run_s * factor, total_s=self.total_s * factor)


# Sized so that the default study (3 repeats) takes about 13 minutes on an idle 2-core
# machine: scipy needs ~45 s per 60x60 run and the Python loop ~1.5 s at 20x20 (300 cells).
_DEFAULT = {
    "scenario2": {
        # max_n: the all-pairs (6 bytes per pair) and dense (4 bytes per pair) tables stay
        # under about 1 GB; beyond, those engines are extrapolated and marked so.
        "fw": Budget(120, 300, max_n=13_000),
        "dijkstra": Budget(30, 20, max_n=16_000),
        "search": Budget(120, 400),
        "scipy": Budget(60, 90),
        "python": Budget(5, 15),
    },
    "scenario3": {
        "fw": Budget(60, 120),
        "dijkstra": Budget(30, 20),
        "search": Budget(30, 60),
        "scipy": Budget(60, 90),
        "python": Budget(5, 15),
    },
}
_DEFAULT["scenario4"] = _DEFAULT["scenario3"]
# --quick: under a minute for CI; no scipy above 900 free cells.
_QUICK = {
    "fw": Budget(10, 20),
    "dijkstra": Budget(5, 5),
    "search": Budget(5, 10),
    "scipy": Budget(5, 5, max_n=900),
    "python": Budget(2, 3),
}


def budgets_for(name: str, quick: bool = False, scale: float = 1.0) -> dict[str, Budget]:
    """The budget of every engine group in scenario ``name``, times ``scale``."""
    table = _QUICK if quick else _DEFAULT[name]
    return {group: budget.scaled(scale) for group, budget in table.items()}


def _row(
    scn_name: str,
    point: Point,
    repeat: int,
    seed: int,
    n_free: int,
    engine: str,
    seconds: float,
    measurement: Measurement | None = None,
) -> dict:
    """One CSV row; ``measurement`` is ``None`` for an extrapolated row."""
    row = {
        "scenario": scn_name,
        "engine": engine,
        "x": point.x,
        "repeat": repeat,
        "seed": seed,
        "seconds": seconds,
        "n_free": n_free,
        "extrapolated": measurement is None,
        "n_cells": point.n_cells,
        "n_obstacles": point.n_obstacles,
        "n_sources": point.n_sources,
    }
    if measurement is not None:
        row.update(
            eta=measurement.eta,
            uav=measurement.uav,
            peak_rss_bytes=measurement.peak_rss_bytes,
            rss_increase_bytes=measurement.rss_increase_bytes,
            input_bytes=measurement.input_bytes,
        )
    return row


def _scale_of(engine: str, rows: list[dict], min_seconds: float = 0.0) -> float | None:
    """``a`` of ``t = a n^p`` from the engine's measured rows that took at least
    ``min_seconds`` (``None``: no such row, or an engine that is never extrapolated)."""
    power = ENGINES[engine].power
    mine = [
        r
        for r in rows
        if r["engine"] == engine and not r["extrapolated"] and r["seconds"] >= min_seconds
    ]
    if power is None or not mine:
        return None
    n = [r["n_free"] for r in mine]
    t = [max(r["seconds"], 1e-9) for r in mine]
    return fit_scale(n, t, power)


class Study:
    """Runs scenarios with one configuration; calibrations are shared between scenarios.

    Args:
        repeats: Repeats per point (each with its own field seed).
        seed: Field seed of repeat 0.
        quick: The small CI variant of every scenario and its budgets.
        budget_scale: Multiplies every time budget.
        progress: Show a tqdm progress bar on stderr.
    """

    def __init__(
        self,
        repeats: int = 3,
        seed: int = 0,
        quick: bool = False,
        budget_scale: float = 1.0,
        progress: bool = True,
    ) -> None:
        if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
            raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if not (math.isfinite(budget_scale) and budget_scale > 0):
            raise ValueError(f"budget scale must be positive and finite, got {budget_scale!r}")
        self.repeats = repeats
        self.seed = seed
        self.quick = quick
        self.budget_scale = budget_scale
        self.progress = progress
        self.calibration: dict[str, list[dict]] = {}

    # ------------------------------------------------------------------ calibration
    def calibrate(self, group: str, budget: Budget) -> list[dict]:
        """The group's calibration rows (computed once): small scenario 2 fields, cheap runs."""
        if group in self.calibration:
            return self.calibration[group]
        lead = GROUPS[group]
        rows: list[dict] = []
        spent = 0.0
        for point in scenario("scenario2").points:
            scale = _scale_of(lead, rows, MIN_INFORMATIVE_S)
            n_free = point.n_cells - point.n_obstacles
            power = ENGINES[lead].power  # not None whenever scale is not None
            predicted = 0.0 if scale is None or power is None else scale * n_free**power
            over_n = budget.max_n is not None and n_free > budget.max_n
            if over_n or predicted > CALIBRATION_RUN_S or spent + predicted > CALIBRATION_TOTAL_S:
                break
            case = make_case(point, 0, self.seed, 1)
            rows += self._measure("calibration", case, group)
            spent += next(r["seconds"] for r in rows[::-1] if r["engine"] == lead)
        self.calibration[group] = rows
        return rows

    def _measure(self, scn_name: str, case: Case, group: str, weights=None) -> list[dict]:
        if group in NEEDS_WEIGHTS and weights is None:
            weights = _weights(case)
        return [
            _row(
                scn_name,
                case.point,
                case.repeat,
                case.seed,
                case.field.n_free,
                m.engine,
                m.seconds,
                m,
            )
            for m in run_group(group, case, weights)
        ]

    # ------------------------------------------------------------------ the loop
    def predict(
        self,
        engine: str,
        n_free: int,
        rows: list[dict],
        budget: Budget,
        min_seconds: float = 0.0,
        calibrate: bool = True,
    ) -> float | None:
        """Predicted seconds of ``engine`` on ``n_free`` cells.

        From the engine's runs in ``rows`` (the scenario so far) that took at least
        ``min_seconds``, or else (when ``calibrate``) from its calibration. ``None`` when there
        is no such run or the engine is never extrapolated.
        """
        power = ENGINES[engine].power
        if power is None:
            return None
        scale = _scale_of(engine, rows, min_seconds)
        if scale is None and calibrate:
            calibration = self.calibrate(ENGINES[engine].group, budget)
            scale = _scale_of(engine, calibration, min_seconds)
        return None if scale is None else scale * n_free**power

    def run(self, name: str) -> list[dict]:
        """Measure scenario ``name``; returns every row (measured and extrapolated), sorted."""
        scn = scenario(name, quick=self.quick)
        budgets = budgets_for(name, self.quick, self.budget_scale)
        rows: list[dict] = []
        pending: list[tuple[str, Point, int, int, int]] = []
        spent = dict.fromkeys(GROUPS, 0.0)
        max_k = max(p.n_sources for p in scn.points)
        total = self.repeats * len(scn.points) * len(GROUPS)
        with tqdm(total=total, desc=name, disable=not self.progress, leave=False) as bar:
            for repeat in range(self.repeats):
                for index in scn.order():
                    case = make_case(scn.points[index], repeat, self.seed, max_k)
                    weights = None
                    for group, budget in budgets.items():
                        bar.set_postfix_str(f"x={case.point.x} {group}")
                        n = case.field.n_free
                        if not self._affordable(group, n, rows, budget, spent[group]):
                            pending.append((group, case.point, repeat, case.seed, n))
                            bar.update()
                            continue
                        if group in NEEDS_WEIGHTS and weights is None:
                            weights = _weights(case)
                        new = self._measure(name, case, group, weights)
                        spent[group] += next(
                            r["seconds"] for r in new if r["engine"] == GROUPS[group]
                        )
                        rows += new
                        bar.update()
                    del weights
        rows += self._extrapolate(name, pending, rows, budgets)
        order = {engine: i for i, engine in enumerate(ENGINES)}
        return sorted(rows, key=lambda r: (order[r["engine"]], r["x"], r["repeat"]))

    def _affordable(
        self, group: str, n: int, rows: list[dict], budget: Budget, spent: float
    ) -> bool:
        if budget.max_n is not None and n > budget.max_n:
            return False
        lead = GROUPS[group]
        # A first run on a large field needs a prediction (scipy or the Python loop could take
        # minutes to hours there); a first run on a small one is simply made.
        first = not any(r["engine"] == lead for r in rows)
        calibrate = first and n > CALIBRATE_ABOVE_N
        predicted = self.predict(lead, n, rows, budget, MIN_INFORMATIVE_S, calibrate)
        if predicted is None:
            return True
        return predicted <= budget.per_run_s and spent + predicted <= budget.total_s

    def _extrapolate(
        self, name: str, pending: list, rows: list[dict], budgets: dict[str, Budget]
    ) -> list[dict]:
        out = []
        for group, point, repeat, seed, n_free in pending:
            for engine in (e for e in ENGINES.values() if e.group == group):
                seconds = self.predict(engine.name, n_free, rows, budgets[group])
                if seconds is not None:
                    out.append(_row(name, point, repeat, seed, n_free, engine.name, seconds))
        return out


def _weights(case: Case) -> np.ndarray:
    return free_visibility_graph(case.field, dtype=np.float64)
