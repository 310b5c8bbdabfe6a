"""The timing study: the paper's scenarios 2-4 (Figures 6-8) reproduced and fitted.

For each scenario it writes into the output folder (atomically):

- ``<scenario>.csv``: every run of every engine (``scenario, engine, x, repeat, seed,
  seconds, n_free, extrapolated`` and the field, the dispatch answer and the memory of the run);
- ``<scenario>_fits.json``: the fitted polynomials with R^2 (cubic in cells and in free cells
  for scenario 2, a line for scenarios 3 and 4) beside the paper's;
- ``<scenario>.png``: time against x for every engine in the style of Figures 6-8;

and for the whole run ``summary.md`` (fits against the paper's, memory, the largest field per
engine within 8 GB, the machine), ``machine.json`` and, when an engine needed a calibration,
``calibration.csv``. See :mod:`~uav_dispatch.tools.benchmarks.study.engines` for what each
engine's seconds include and :mod:`~uav_dispatch.tools.benchmarks.study.run` for the time
budgets and the extrapolation beyond them.

Usage::

    uav-dispatch bench full --out results/           # docs/benchmarks.md: planner + scenarios
    uav-dispatch bench all --out results/            # ~13 minutes on an idle 2-core machine
    uav-dispatch bench scenario3 --repeats 5 --out results/
    uav-dispatch bench all --quick --out /tmp/quick   # < 1 minute (CI)
    python -m uav_dispatch.tools.benchmarks.study.timing all --out results/
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from pathlib import Path

from uav_dispatch.tools.benchmarks.study.engines import warm_up
from uav_dispatch.tools.benchmarks.study.report import write_scenario
from uav_dispatch.tools.benchmarks.study.run import CSV_COLUMNS, Study, budgets_for
from uav_dispatch.tools.benchmarks.study.scenarios import SCENARIOS, scenario
from uav_dispatch.tools.benchmarks.study.summary import summary_markdown
from uav_dispatch.tools.distributed import check_address, check_workers, run_episodes
from uav_dispatch.tools.io import claim_folder, mark_written, write_csv, write_json, write_text
from uav_dispatch.tools.machine import PeakMemory, machine_info

__all__ = [
    "DEFAULT_REPEATS",
    "QUICK_REPEATS",
    "check_folder",
    "resolve_scenarios",
    "run_study",
]

DEFAULT_REPEATS = 3
#: ``--quick`` runs each point once unless told otherwise.
QUICK_REPEATS = 1


def resolve_scenarios(what: str) -> tuple[str, ...]:
    """``"all"`` or one scenario name -> the scenario names to run.

    Raises:
        ValueError: Unknown name.
    """
    if what == "all":
        return SCENARIOS
    if what not in SCENARIOS:
        raise ValueError(f"unknown scenario {what!r}; choose one of {', '.join(SCENARIOS)}, all")
    return (what,)


def check_folder(out: str | Path, overwrite: bool = False) -> Path:
    """The output folder, created if missing and marked as this command's; the study adds
    its files to it (:func:`uav_dispatch.tools.io.claim_folder`: a folder another command or
    a person wrote is refused unless ``overwrite``).

    Raises:
        ValueError: ``out`` exists and is not a folder, or is not this command's.
    """
    return claim_folder(out, overwrite=overwrite)


def _config(names: Sequence[str], study: Study, elapsed: float, workers: int = 1) -> dict[str, str]:
    budgets = budgets_for(names[0], study.quick, study.budget_scale)
    budget_text = "; ".join(
        f"{group} {b.per_run_s:g} s per run, {b.total_s:g} s in all"
        + (f", at most {b.max_n} free cells" if b.max_n else "")
        for group, b in budgets.items()
    )
    seeds = f"{study.seed}..{study.seed + study.repeats - 1}"
    return {
        "scenarios": ", ".join(names) + (" (--quick: smaller grids)" if study.quick else ""),
        "repeats": f"{study.repeats} (field seed = {seeds}, one per repeat)",
        f"time budgets per scenario ({names[0]}; scale {study.budget_scale:g})": budget_text,
        "wall time of the study": f"{elapsed:.0f} s",
        **(_workers_note(workers) if workers > 1 else {}),
    }


def _workers_note(workers: int) -> dict[str, str]:
    return {
        "workers": f"{workers} Ray workers, one scenario each, sharing the machine's cores "
        "and memory bandwidth: their timings disturb each other (the published study is serial)"
    }


def _study_worker(study: Study, warm: bool) -> Study:
    """A worker's study: in a Ray worker (``warm``) a copy of the driver's, warmed up there,
    without a progress bar (workers' bars would garble one another)."""
    if warm:
        warm_up()
        study.progress = False
    return study


def _run_scenario(study: Study, name: str) -> tuple[list[dict], dict[str, list[dict]]]:
    """One scenario's rows and the calibrations the study holds after it."""
    return study.run(name), dict(study.calibration)


def run_study(
    names: Sequence[str],
    out: str | Path,
    repeats: int = DEFAULT_REPEATS,
    seed: int = 0,
    quick: bool = False,
    budget_scale: float = 1.0,
    progress: bool = True,
    workers: int = 1,
    address: str | None = None,
    overwrite: bool = False,
) -> dict[str, Path]:
    """Run the scenarios ``names`` and write their files into ``out``; returns the paths.

    Args:
        names: Scenario names (see :func:`resolve_scenarios`).
        out: Output folder (created if missing).
        repeats: Repeats per point, each on its own field seed.
        seed: Field seed of repeat 0.
        quick: The small CI variant (under a minute).
        budget_scale: Multiplies every engine's time budget.
        progress: Show a progress bar on stderr.
        workers: Scenarios run on this many Ray workers at once (1: serially, the default
            and the published study's; more: see :mod:`uav_dispatch.tools.distributed`).
        address: Ray cluster address (``None``: a local Ray when ``workers > 1``).
        overwrite: Write into ``out`` even when another command or a person wrote it.

    Raises:
        ValueError: Bad arguments, before anything runs.
    """
    names = [n for what in names for n in resolve_scenarios(what)]
    workers, address = check_workers(workers), check_address(address)
    study = Study(repeats, seed, quick, budget_scale, progress)
    folder = check_folder(out, overwrite)
    start = time.perf_counter()
    warm_up()
    machine = machine_info()
    results = {}
    paths: dict[str, Path] = {}
    calibrations: dict[str, list[dict]] = {}
    setup = functools.partial(_study_worker, study, workers > 1)
    runs = run_episodes(names, workers, address, setup=setup, work=_run_scenario)
    for name, (rows, calibrated) in zip(names, runs, strict=True):
        for group, group_rows in calibrated.items():
            calibrations.setdefault(group, group_rows)
        scn = scenario(name, quick=quick)
        results[scn] = rows
        for kind, path in write_scenario(folder, scn, rows).items():
            paths[f"{name}.{kind}"] = path
        print(f"{name}: {len(rows)} rows -> {folder / name}.csv/.png/_fits.json", flush=True)
    calibration = [row for rows in calibrations.values() for row in rows]
    if calibration:
        paths["calibration"] = write_csv(folder / "calibration.csv", calibration, CSV_COLUMNS)
    with PeakMemory() as probe:
        pass
    config = _config(names, study, time.perf_counter() - start, workers)
    text = summary_markdown(results, machine, config, probe.method)
    paths["summary"] = write_text(folder / "summary.md", text)
    paths["machine"] = write_json(folder / "machine.json", machine)
    mark_written(folder, [path.name for path in paths.values()])
    print(f"summary -> {paths['summary']}")
    return paths
