"""``summary.md``: the study's fits next to the paper's, the memory record and the caveats."""

from __future__ import annotations

import math

import numpy as np

from uav_dispatch.tools.benchmarks.study.engines import ENGINES
from uav_dispatch.tools.benchmarks.study.fit import PolyFit, fit_scale, format_polynomial
from uav_dispatch.tools.benchmarks.study.report import (
    engines_in,
    fits_for,
    measured,
    medians,
    model_name,
)
from uav_dispatch.tools.benchmarks.study.scenarios import PAPER_FIT_SCENARIO2, Scenario
from uav_dispatch.tools.machine import machine_markdown

__all__ = ["summary_markdown"]

#: The memory a user has, for "the largest field each engine handles".
MEMORY_LIMIT_BYTES = 8e9
#: Engines whose memory is reported (one per measured run; the pipelines share their run).
MEMORY_ENGINES = ("fw", "dijkstra", "scipy", "python")


def _seconds(value: float) -> str:
    """Seconds for the tables: ``1,234``, ``0.0123``, ``45.7 µs``."""
    if value >= 100:
        return f"{value:,.0f}"
    return f"{value:.3g}" if value >= 1e-3 else f"{value * 1e6:.3g} µs"


def _with_unit(value: float) -> str:
    text = _seconds(value)
    return text if text.endswith("µs") else text + " s"


def _r2(fit: PolyFit | None) -> str:
    if fit is None:
        return "n/a"
    return "undefined (no spread)" if math.isnan(fit.r2) else f"{fit.r2:.4g}"


def _median_table(scn: Scenario, rows: list[dict]) -> list[str]:
    engines = engines_in(rows)
    lines = [
        "| x | free cells | " + " | ".join(engines) + " |",
        "|---" * (len(engines) + 2) + "|",
    ]
    table = {engine: medians(rows, engine) for engine in engines}
    for point in scn.points:
        n_free = sorted({r["n_free"] for r in rows if r["x"] == point.x})
        cells = [f"{point.x:,}", "/".join(f"{n:,}" for n in n_free)]
        for engine in engines:
            value = table[engine].get(point.x)
            if value is None:
                cells.append("")
            else:
                seconds, extrapolated, _ = value
                cells.append(("~" if extrapolated else "") + _seconds(seconds))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append(
        "\nMedian seconds over the repeats; `~`: at least one repeat there is extrapolated "
        "(the engine's own `t = a n^p` fit, beyond its time budget: see the CSV's "
        "`extrapolated` column)."
    )
    return lines


def _fit_table(scn: Scenario, rows: list[dict]) -> list[str]:
    lines = ["| engine | model | fit (seconds) | R² | measured runs |", "|---|---|---|---|---|"]
    for engine, models in fits_for(scn, rows).items():
        for model, fit in models.items():
            text = "too few measured sizes" if fit is None else format_polynomial(fit.coefficients)
            runs = len(measured(rows, engine))
            lines.append(f"| {engine} | {model} | {text} | {_r2(fit)} | {runs} |")
    paper = format_polynomial(PAPER_FIT_SCENARIO2) if scn.name == "scenario2" else "not given"
    lines.append(
        f"| **paper** | {'cubic in cells' if scn.degree == 3 else 'linear'} | "
        f"{paper} | {scn.paper_r2:g} | |"
    )
    return lines


def _scenario2_notes(scn: Scenario, rows: list[dict]) -> list[str]:
    notes = [
        '- The paper lists 80x80 as "6100" grids: a typo for 6,400 (80 x 80), which is what '
        "ran here. A 10x10 field cannot hold 100 obstacles and a free cell: it has the "
        "paper's own 10x10 setting (scenario 1), 20 obstacles.",
        "- The paper's conclusion prints a different fit (6e-10 x^3 + 3e-3 x^2 - 0.0074 x, "
        "R² = 0.9995) than its section IV (compared here); the x^2 term of 3e-3 would mean "
        "~11 hours at 3,600 cells, so section IV's is taken as the intended one.",
        "- x is all cells, as in the paper; the planners here work over free cells only, so "
        "the cubic in free cells is the better-founded model (both are given).",
    ]
    notes += _speedups(rows)
    paper = PolyFit(PAPER_FIT_SCENARIO2, scn.paper_r2, 0)
    ours = medians(rows, "fw_pipeline")
    for x in (3600, 10000):
        if x in ours:
            seconds, extrapolated, _ = ours[x]
            mark = " (extrapolated)" if extrapolated else ""
            predicted = float(paper(x))
            notes.append(
                f"- {x:,} cells: the paper's fit predicts {predicted:,.1f} s; this project's "
                f"field -> dispatch pipeline took {_with_unit(seconds)}{mark}, "
                f"{predicted / seconds:,.0f}x less (different machine and language)."
            )
    return notes


def _speedups(rows: list[dict]) -> list[str]:
    """This project's Floyd-Warshall against scipy and the Python loop at their largest
    common measured size (medians of measured repeats only)."""
    notes = []
    ours = medians(measured(rows, "fw"), "fw")
    for other in ("scipy", "python"):
        theirs = medians(measured(rows, other), other)
        common = sorted(set(ours) & set(theirs))
        if common:
            x = common[-1]
            ratio = theirs[x][0] / ours[x][0]
            notes.append(
                f"- At {x:,} cells (largest size both measured) `fw` took "
                f"{_with_unit(ours[x][0])} and `{other}` {_with_unit(theirs[x][0])}: "
                f"{ratio:,.1f}x."
            )
    return notes


def _trend_notes(scn: Scenario, rows: list[dict]) -> list[str]:
    """Scenarios 3 and 4: how much each engine's time changes from the first x to the last."""
    first, last = scn.points[0].x, scn.points[-1].x
    notes = []
    for engine in engines_in(rows):
        table = medians(rows, engine)
        if first in table and last in table and not table[first][1] and not table[last][1]:
            t0, t1 = table[first][0], table[last][0]
            spread = max(v[0] for v in table.values()) / min(v[0] for v in table.values())
            notes.append(
                f"- {engine}: {_with_unit(t0)} at x = {first:,}, {_with_unit(t1)} at "
                f"x = {last:,} ({(t1 / t0 - 1) * 100:+.0f} %; max/min of the medians "
                f"{spread:.2f})."
            )
    return notes


def _obstacle_effect(scn: Scenario, rows: list[dict]) -> list[str]:
    """Scenario 3: what the data say about obstacles, and why it differs from the paper."""
    free = sorted({r["n_free"] for r in rows})
    ratio = (free[0] / free[-1]) ** 3
    text = (
        f"Every engine here works over the free cells only ({free[-1]:,} down to "
        f"{free[0]:,}), so more obstacles means less work: an O(n^3) engine should take "
        f"{ratio:.2f}x as long on the densest field as on the emptiest. "
    )
    fit = fits_for(scn, rows).get("fw", {}).get(model_name(scn))
    if fit is not None and fit.coefficients[0] < 0 and fit.r2 > 0.5:
        text += (
            f"The data show it: the time of this project's Floyd-Warshall (`fw`) falls by "
            f"{-fit.coefficients[0] * 1000:.3g} s per 1,000 obstacles (R² = {fit.r2:.3g}). "
        )
    else:
        text += "At this noise level the `fw` data show no clear trend (see its R²). "
    text += (
        "The paper's flat line (R² = 0.0532) comes from a planner that runs Floyd-Warshall "
        "over all cells, obstacle cells included: its n does not change with the obstacle "
        "count, so neither does its time. The disagreement is about what n is, not about "
        "Floyd-Warshall."
    )
    return [text]


def _interpretation(scn: Scenario, rows: list[dict]) -> list[str]:
    if scn.name == "scenario3":
        return [*_obstacle_effect(scn, rows), *_trend_notes(scn, rows)]
    if scn.name == "scenario4":
        return [
            "Floyd-Warshall computes all pairs whatever the number of UAVs; the dispatch "
            "step after it is a gather of K table entries (the `dispatch` column, "
            "microseconds). The single-target engine answers the same question with one "
            "Dijkstra from the target, also independent of K. So every engine's time should "
            "be flat in K, and an R² near 0 (the paper: 7e-5) is what flat looks like: the "
            "line explains none of the run-to-run noise.",
            *_trend_notes(scn, rows),
        ]
    return _scenario2_notes(scn, rows)


def _memory_rows(all_rows: list[dict]) -> list[str]:
    lines = [
        "| engine | largest measured run (free cells) | peak RSS (MB) | increase + input "
        "(MB) | bytes per free cell² | largest field in 8 GB (computed) | its time there "
        "(extrapolated) |",
        "|---|---|---|---|---|---|---|",
    ]
    for engine in MEMORY_ENGINES:
        runs = [r for r in measured(all_rows, engine) if r.get("peak_rss_bytes")]
        if not runs:
            continue
        top = max(runs, key=lambda r: (r["n_free"], r["rss_increase_bytes"]))
        n = top["n_free"]
        used = top["rss_increase_bytes"] + top["input_bytes"]
        per_cell2 = used / n**2
        baseline = top["peak_rss_bytes"] - top["rss_increase_bytes"]
        fits, when = "n/a (no measurable increase)", ""
        if per_cell2 > 0:
            n_max = math.sqrt(max(MEMORY_LIMIT_BYTES - baseline, 0) / per_cell2)
            side = math.isqrt(int(n_max) + 100)
            fits = f"{n_max:,.0f} free cells (~{side}x{side} with 100 obstacles)"
            power = ENGINES[engine].power or 3
            scale = fit_scale([r["n_free"] for r in runs], [r["seconds"] for r in runs], power)
            when = _with_unit(scale * n_max**power)
        lines.append(
            f"| {engine} | {n:,} | {top['peak_rss_bytes'] / 1e6:,.0f} | {used / 1e6:,.1f} "
            f"| {per_cell2:.1f} | {fits} | {when} |"
        )
    return lines


def _memory_section(all_rows: list[dict], method: str) -> list[str]:
    lines = [
        "## Memory",
        "",
        f"Method: peak resident set of the process during each run, "
        f"{method}; the increase is that peak minus the resident set just before the run, "
        "plus the weight matrix an engine was handed (scipy, Python). Bytes per free "
        "cell² = that total / n_free² at the engine's largest measured run; the largest "
        "field within 8 GB (8e9 bytes, minus the interpreter's resident set) is computed "
        "from it, not measured; the time it would take there comes from the engine's own "
        "`t = a n^p` fit. The floor for this project's Floyd-Warshall is 6 bytes (float32 "
        "distances computed in place of the weights, int16 successors). A small run's "
        "increase can read 0: memory freed by earlier runs stays resident and is reused.",
        "",
    ]
    fw = [r for r in measured(all_rows, "fw") if r["scenario"] == "scenario2"]
    if fw:
        lines += [
            "| field | free cells | peak RSS (MB, median) | increase (MB, median) |",
            "|---|---|---|---|",
        ]
        for x in sorted({r["x"] for r in fw}):
            at = [r for r in fw if r["x"] == x]
            side = math.isqrt(x)
            peak = np.median([r["peak_rss_bytes"] for r in at]) / 1e6
            increase = np.median([r["rss_increase_bytes"] for r in at]) / 1e6
            lines.append(f"| {side}x{side} | {at[0]['n_free']:,} | {peak:,.0f} | {increase:,.1f} |")
        lines.append("")
    return [*lines, *_memory_rows(all_rows), ""]


def _agreement(all_rows: list[dict]) -> str:
    answers: dict[tuple, list[float]] = {}
    for row in all_rows:
        if not row["extrapolated"] and row.get("eta") is not None:
            key = (row["scenario"], row["x"], row["repeat"])
            answers.setdefault(key, []).append(float(row["eta"]))
    bad = [
        key
        for key, etas in answers.items()
        if not (all(math.isinf(e) for e in etas) or np.ptp(etas) <= 1e-4 * max(map(abs, etas)))
    ]
    if not bad:
        return (
            f"All measured engines gave the same arrival time of the chosen UAV in every one "
            f"of the {len(answers)} measured cases (relative tolerance 1e-4: float32 tables)."
        )
    return f"**Engines disagreed** on the dispatch answer in {len(bad)} cases: {bad[:5]}"


def _engine_table() -> list[str]:
    lines = ["| engine | seconds include | extrapolated as |", "|---|---|---|"]
    for engine in ENGINES.values():
        model = "never" if engine.power is None else f"a n_free^{engine.power:g}"
        lines.append(f"| {engine.name} | {engine.timed} | {model} |")
    lines.append(
        "\nscipy and the Python loop are handed the weight matrix (built outside their "
        "timing), like `fw`; only the `*_pipeline` engines include building it. Every engine "
        "works over the free cells only: obstacle cells have no edges.\n"
    )
    return lines


def _load_note(machine: dict) -> list[str]:
    load, cores = machine.get("load_average_1m"), machine.get("usable_cores")
    if isinstance(load, (int, float)) and isinstance(cores, int) and load > 0.5 * cores:
        return [
            f"**The machine was busy** when the study started (1-minute load average {load} on "
            f"{cores} cores): other work competed for the cores, so these timings are "
            "pessimistic and noisier than on an idle machine.",
            "",
        ]
    return []


def summary_markdown(
    results: dict[Scenario, list[dict]], machine: dict, config: dict, memory_method: str
) -> str:
    """The whole ``summary.md`` for the scenarios of one run."""
    all_rows = [row for rows in results.values() for row in rows]
    parts = ["# Timing study: the paper's scenarios 2-4", ""]
    parts += [f"- {key}: {value}" for key, value in config.items()]
    parts += ["", "## What each engine's seconds include", "", *_engine_table()]
    for scn, rows in results.items():
        parts += [f"## {scn.name}: {scn.title}", "", f"![{scn.name}]({scn.name}.png)", ""]
        parts += [*_median_table(scn, rows), "", *_fit_table(scn, rows), ""]
        parts += [*_interpretation(scn, rows), ""]
    parts += _memory_section(all_rows, memory_method)
    parts += ["## Cross-check", "", _agreement(all_rows), ""]
    parts += ["## Machine", "", *_load_note(machine), machine_markdown(machine), ""]
    return "\n".join(parts)
