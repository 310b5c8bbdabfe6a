"""The study's per-scenario outputs: raw CSV, fitted polynomials (JSON) and the plot (PNG).

Every file is written atomically (:mod:`uav_dispatch.tools.io`). Fits use measured rows only; an
extrapolated row is a prediction of the engine's own power law and is never fitted again.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from uav_dispatch.tools.benchmarks.study.engines import ENGINES
from uav_dispatch.tools.benchmarks.study.fit import PolyFit, fit_polynomial, format_polynomial
from uav_dispatch.tools.benchmarks.study.run import CSV_COLUMNS
from uav_dispatch.tools.benchmarks.study.scenarios import PAPER_FIT_SCENARIO2, Scenario
from uav_dispatch.tools.io import save_figure, write_csv, write_json

__all__ = [
    "engines_in",
    "fits_for",
    "measured",
    "medians",
    "model_name",
    "plot_scenario",
    "write_scenario",
]

#: Colour and marker of each engine in the plots.
STYLE = {
    "fw": ("tab:blue", "o"),
    "fw_pipeline": ("tab:cyan", "s"),
    "dispatch": ("tab:gray", "*"),
    "dijkstra": ("tab:green", "^"),
    "dijkstra_pipeline": ("tab:olive", "v"),
    "search": ("tab:purple", "X"),
    "search_dispatch": ("tab:pink", "h"),
    "scipy": ("tab:orange", "D"),
    "python": ("tab:red", "P"),
}


def measured(rows: Iterable[dict], engine: str) -> list[dict]:
    """The engine's measured (not extrapolated) rows."""
    return [r for r in rows if r["engine"] == engine and not r["extrapolated"]]


def engines_in(rows: Iterable[dict]) -> list[str]:
    """Engines present in ``rows``, in :data:`ENGINES` order."""
    present = {r["engine"] for r in rows}
    return [name for name in ENGINES if name in present]


def medians(rows: Iterable[dict], engine: str) -> dict[int, tuple[float, bool, int]]:
    """x -> (median seconds, whether any repeat there is extrapolated, measured repeats)."""
    by_x: dict[int, list[dict]] = {}
    for row in rows:
        if row["engine"] == engine:
            by_x.setdefault(row["x"], []).append(row)
    out = {}
    for x, group in sorted(by_x.items()):
        seconds = float(np.median([r["seconds"] for r in group]))
        n_measured = sum(not r["extrapolated"] for r in group)
        out[x] = (seconds, n_measured < len(group), n_measured)
    return out


def fits_for(scn: Scenario, rows: list[dict]) -> dict[str, dict[str, PolyFit | None]]:
    """engine -> model name -> fit, over measured rows: the scenario's polynomial in x (cubic
    in cells for scenario 2, a line otherwise) and, for scenario 2, also a cubic in free cells.
    The dispatch query gets no cubic (it is a gather over the K UAVs, not a function of the
    field size)."""
    out: dict[str, dict[str, PolyFit | None]] = {}
    for engine in engines_in(rows):
        if ENGINES[engine].power is None and scn.degree == 3:
            continue  # a K-entry gather does not grow with the field: no cubic to fit
        mine = measured(rows, engine)
        x = [r["x"] for r in mine]
        t = [r["seconds"] for r in mine]
        models = {model_name(scn): fit_polynomial(x, t, scn.degree) if mine else None}
        if scn.name == "scenario2":
            n_free = [r["n_free"] for r in mine]
            models["cubic in free cells"] = fit_polynomial(n_free, t, 3) if mine else None
        out[engine] = models
    return out


def model_name(scn: Scenario) -> str:
    """The name of the scenario's fitted model: ``cubic in cells`` or ``linear in <x>``."""
    return "cubic in cells" if scn.degree == 3 else f"linear in {scn.x_label.split(' ')[0]}"


def _fits_json(scn: Scenario, fits: dict[str, dict[str, PolyFit | None]]) -> dict:
    engines = {}
    for engine, models in fits.items():
        engines[engine] = {
            model: None
            if fit is None
            else {
                "coefficients_highest_power_first": list(fit.coefficients),
                "polynomial": format_polynomial(fit.coefficients),
                "r2": fit.r2,
                "n_points": fit.n_points,
            }
            for model, fit in models.items()
        }
    paper: dict[str, object] = {"r2": scn.paper_r2}
    if scn.name == "scenario2":
        paper["coefficients_highest_power_first"] = list(PAPER_FIT_SCENARIO2)
        paper["polynomial"] = format_polynomial(PAPER_FIT_SCENARIO2)
    return {"scenario": scn.name, "x": scn.x_label, "engines": engines, "paper": paper}


def plot_scenario(scn: Scenario, rows: list[dict], fits: dict) -> object:
    """A Figure 6-8 style plot: every run of every engine against x, fits drawn, extrapolated
    points hollow, log y when the times span more than two decades."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11, 5), dpi=110)
    ax = figure.add_subplot()
    xs = np.linspace(min(r["x"] for r in rows), max(r["x"] for r in rows), 200)
    for engine in engines_in(rows):
        colour, marker = STYLE[engine]
        mine = [r for r in rows if r["engine"] == engine]
        for extrapolated in (False, True):
            part = [r for r in mine if r["extrapolated"] == extrapolated]
            if part:
                ax.scatter(
                    [r["x"] for r in part],
                    [r["seconds"] for r in part],
                    marker=marker,
                    s=28,
                    facecolors="none" if extrapolated else colour,
                    edgecolors=colour,
                    label=ENGINES[engine].label + (" (extrapolated)" if extrapolated else ""),
                )
        fit = fits.get(engine, {}).get(model_name(scn))
        if fit is not None:
            # Over the measured sizes only: beyond them a cubic fit can turn anywhere.
            top = max((r["x"] for r in measured(mine, engine)), default=xs[-1])
            _draw_curve(ax, xs[xs <= top], fit(xs[xs <= top]), colour, "-")
    if scn.name == "scenario2":
        paper = PolyFit(PAPER_FIT_SCENARIO2, scn.paper_r2, 0)
        _draw_curve(ax, xs, paper(xs), "black", "--", label="paper's fit (Figure 6)")
    times = np.array([r["seconds"] for r in rows if r["seconds"] > 0])
    if times.size and times.max() / times.min() > 100:
        ax.set_yscale("log")
    ax.set_xlabel(scn.x_label)
    ax.set_ylabel("time (s)")
    figure_no = {"scenario2": 6, "scenario3": 7, "scenario4": 8}[scn.name]
    ax.set_title(f"{scn.name}: {scn.title} (cf. the paper's Figure {figure_no})")
    ax.grid(True, which="both", alpha=0.3)
    # Outside the axes: inside, it hides points of one engine or another in every scenario.
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    figure.tight_layout()
    return figure


def _draw_curve(ax, xs: np.ndarray, ys: np.ndarray, colour: str, style: str, **kw) -> None:
    # Fitted polynomials can dip below zero at small x, which a log axis cannot show.
    keep = ys > 0
    ax.plot(xs[keep], ys[keep], style, color=colour, linewidth=1, **kw)


def write_scenario(out: Path, scn: Scenario, rows: list[dict]) -> dict[str, Path]:
    """Write ``<scenario>.csv``, ``<scenario>_fits.json`` and ``<scenario>.png`` into ``out``."""
    fits = fits_for(scn, rows)
    paths = {
        "csv": write_csv(out / f"{scn.name}.csv", rows, CSV_COLUMNS),
        "fits": write_json(out / f"{scn.name}_fits.json", _fits_json(scn, fits)),
    }
    paths["png"] = save_figure(plot_scenario(scn, rows, fits), out / f"{scn.name}.png")
    return paths
