"""Planner benchmark: this project's kernels against scipy and the paper's loop.

One run, on the paper's fields (``Field.random(s, s, 100, seed)``; 20 obstacles on 10x10),
times:

- Floyd-Warshall, distances only and with successors, against
  ``scipy.sparse.csgraph.floyd_warshall`` (and with ``return_predecessors=True``) on the same
  free-cell weight matrix (float32 for this project, float64 for scipy, which converts to
  float64 anyway), and the paper's Figure 4 triple loop in plain Python at 10x10 and 20x20;
- the visibility graph build (the planner's free-cell float32 matrix, and the all-cells
  float64 ``visibility_graph``) on 60x60;
- the single-target engine (``dense_dijkstra`` on the 60x60 free-cell matrix);
- ``Oracle.dispatch`` with 1,000 UAVs once the distance table exists (median of 2,000 calls,
  each with its validation, gather and path);
- the 100x100 field through the Oracle (visibility, neighbour lists and distances-only
  Floyd-Warshall: the Oracle recovers hops from distances) in a fresh subprocess, with the peak
  resident memory of that step; :func:`compare_successor_free` times it against the stage
  with the successor table (``Oracle(..., successors=True)``) in one process.

Seconds are medians over ``--repeats`` runs after a warm-up that compiles (or loads) every
numba kernel; a work whose first run takes over :data:`SLOW_RUN_S` runs once (the "runs"
column). Ratios against scipy come from the same run. Relaxations per second are n^3 / s for
the all-pairs engines and n^2 / s for dense Dijkstra, n being the free cells.

Usage::

    uav-dispatch bench planner --out results/planner.md     # ~4 minutes on an idle 2-core box
    uav-dispatch bench planner --quick                       # < 30 s, small sizes only
    python -m uav_dispatch.tools.benchmarks.planner --out results/planner.json
"""

from __future__ import annotations

import importlib
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from uav_dispatch import Field, Oracle
from uav_dispatch.planner import (
    dense_dijkstra,
    floyd_warshall,
    free_visibility_graph,
    visibility_graph,
)
from uav_dispatch.planner.floyd_warshall import floyd_warshall_inplace, initial_successors
from uav_dispatch.planner.reference import floyd_warshall_python
from uav_dispatch.tools.benchmarks.study.engines import prepare_stages
from uav_dispatch.tools.benchmarks.study.scenarios import paper_obstacles
from uav_dispatch.tools.io import write_json, write_text
from uav_dispatch.tools.machine import machine_info, machine_markdown, run_isolated
from uav_dispatch.tools.options import out_file

# The kernels themselves (the package exports only the validated entry points).
_fw = importlib.import_module("uav_dispatch.planner.floyd_warshall")

__all__ = [
    "Row",
    "compare_successor_free",
    "floyd_warshall_lines",
    "oracle_step",
    "planner_markdown",
    "run_planner_bench",
    "time_median",
]

#: A work whose first run takes longer than this is not repeated.
SLOW_RUN_S = 5.0
DEFAULT_REPEATS = 5
DISPATCH_UAVS = 1000
DISPATCH_CALLS = 2000
SEED = 0


@dataclass(frozen=True)
class Row:
    """One line of the table.

    Attributes:
        key: Identifier for the targets (``"fw_dist/60"``).
        work: What was timed.
        engine: ``this project``, ``scipy`` or ``python``.
        field: The field (``60x60, 100 obstacles``).
        n: Vertices the kernel works on (free cells).
        runs: Timed runs behind the median.
        seconds: Median seconds.
        relaxations_per_s: n^3 / s (all pairs) or n^2 / s (Dijkstra); ``None`` otherwise.
        vs_scipy: scipy's seconds for the same output / these seconds (> 1: faster).
    """

    key: str
    work: str
    engine: str
    field: str
    n: int
    runs: int
    seconds: float
    relaxations_per_s: float | None = None
    vs_scipy: float | None = None


def time_median(function: Callable[[], object], repeats: int) -> tuple[float, int]:
    """Median seconds of up to ``repeats`` calls (one if the first takes > :data:`SLOW_RUN_S`)."""
    times: list[float] = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
        if times[0] > SLOW_RUN_S:
            break
    return statistics.median(times), len(times)


def _field(size: int):
    return Field.random(size, size, paper_obstacles(size), seed=SEED)


def _label(field) -> str:
    return f"{field.height}x{field.width}, {field.n_obstacles} obstacles"


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _warm_up() -> None:
    from scipy.sparse.csgraph import floyd_warshall as scipy_floyd_warshall

    field = Field.random(8, 8, 6, seed=SEED)
    weights = free_visibility_graph(field)
    for symmetric in (False, True):
        floyd_warshall(weights, successors=False, symmetric=symmetric)
        floyd_warshall(weights, symmetric=symmetric)
    # An 8x8 field runs the serial compiles; the big fields run the parallel ones, which would
    # otherwise compile inside the first timed run (6.65 s at 40x40 from a cold cache).
    for kernel, extra in ((_fw._fw_blocked, ()), (_fw._fw_symmetric, (True,))):
        for nxt in (np.empty((0, 0), np.int16), initial_successors(weights)):
            kernel(weights.copy(), nxt, _fw.TILE, _fw.CHUNK, *extra)
    dense_dijkstra(weights, 0)
    scipy_floyd_warshall(weights.astype(np.float64), return_predecessors=True)
    oracle = Oracle(field, engine="floyd_warshall")
    oracle.dispatch(field.free_cells[:3], int(field.free_cells[4]))
    oracle.next_hops(int(field.free_cells[4]))


#: Row key -> the scipy row with the same output it is compared with.
_SCIPY_TWIN = {
    "fw_dist": "scipy_dist",
    "fw_sym": "scipy_dist",
    "fw_succ": "scipy_pred",
    "fw_sym_succ": "scipy_pred",
    "scipy_dist": "scipy_dist",
    "scipy_pred": "scipy_pred",
    "python": "scipy_pred",
}


def _fw_works(w32: np.ndarray, w64: np.ndarray, scipy: bool, python: bool) -> dict:
    """key -> (work, engine, call) of the all-pairs engines on one field."""
    from scipy.sparse.csgraph import floyd_warshall as sfw

    ours, both = "this project", "Floyd-Warshall, distances + "
    works = {
        "fw_dist": (
            "Floyd-Warshall, distances",
            ours,
            lambda: floyd_warshall(w32, successors=False),
        ),
        # The visibility graph is undirected: the kernel the Oracle runs without successors.
        "fw_sym": (
            "Floyd-Warshall, distances, symmetric kernel",
            ours,
            lambda: floyd_warshall(w32, successors=False, symmetric=True),
        ),
        "fw_succ": (both + "successors", ours, lambda: floyd_warshall(w32)),
        "fw_sym_succ": (
            both + "successors, symmetric kernel",
            ours,
            lambda: floyd_warshall(w32, symmetric=True),
        ),
    }
    if scipy:
        works["scipy_dist"] = ("Floyd-Warshall, distances", "scipy", lambda: sfw(w64))
        works["scipy_pred"] = (
            both + "predecessors",
            "scipy",
            lambda: sfw(w64, return_predecessors=True),
        )
    if python:
        works["python"] = (
            "paper's Figure 4 loop, distances + intermediates",
            "python",
            lambda: floyd_warshall_python(w64),
        )
    return works


def uptime() -> str:
    """The machine's ``uptime`` line (load averages), or ``""`` where it cannot be read."""
    try:
        done = subprocess.run(["uptime"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout.strip()


def _fw_size(size: int, repeats: int, with_scipy: bool, with_python: bool) -> list[Row]:
    """The all-pairs rows of one field: this project, scipy, the Python loop, same matrix."""
    field = _field(size)
    w32 = free_visibility_graph(field)
    w64 = free_visibility_graph(field, dtype=np.float64)
    n, label = w32.shape[0], _label(field)
    timed = {}
    for key, (work, engine, call) in _fw_works(w32, w64, with_scipy, with_python).items():
        _log(f"  {key} {size}x{size} (n = {n}) ...")
        timed[key] = (work, engine, *time_median(call, repeats))
    rows = []
    for key, (work, engine, seconds, runs) in timed.items():
        twin = timed.get(_SCIPY_TWIN[key])
        ratio = twin[2] / seconds if twin else None
        if ratio is not None and engine == "this project":
            _log(f"  {key} {size}x{size}: {ratio:.1f}x scipy ({uptime()})")
        rows.append(
            Row(f"{key}/{size}", work, engine, label, n, runs, seconds, n**3 / seconds, ratio)
        )
    return rows


#: Targets of the paper's field (symmetric kernel against scipy), by row key.
FW_RATIO_TARGETS = {"fw_sym": 35.0, "fw_sym_succ": 25.0}


def floyd_warshall_lines(size: int = 60, repeats: int = 3) -> list[tuple[str, float, str]]:
    """Floyd-Warshall on the paper's ``size`` x ``size`` field against scipy in one run, as
    ``(what, seconds, verdict)`` lines for ``uav-dispatch bench env``: this project's kernels
    (general and symmetric, distances and with successors; median of ``repeats``) with their
    ratio to scipy and, for the symmetric ones, the target; scipy's rows (one run each at
    60x60, about 35 s) as the peer."""
    _warm_up()
    rows = _fw_size(size, repeats, with_scipy=True, with_python=False)
    lines = []
    for row in rows:
        what = f"{row.work}, {row.engine}, {row.field} (n = {row.n:,}) [s]"
        key = row.key.split("/")[0]
        ratio = row.vs_scipy
        if row.engine == "scipy" or ratio is None:
            lines.append((what, row.seconds, f"peer, {row.runs} run(s)"))
            continue
        verdict = f"{ratio:.1f}x scipy"
        target = FW_RATIO_TARGETS.get(key)
        if target is not None:
            verdict += f"; target {target:.0f}x: " + ("ok" if ratio >= target else "below")
        lines.append((what, row.seconds, verdict))
    return lines


def _visibility_rows(size: int, repeats: int) -> list[Row]:
    field = _field(size)
    label = _label(field)
    free, runs = time_median(lambda: free_visibility_graph(field), repeats)
    full, full_runs = time_median(lambda: visibility_graph(field), repeats)
    return [
        Row(
            f"visibility_free/{size}",
            "visibility graph, free cells, float32 (the planner's)",
            "this project",
            label,
            field.n_free,
            runs,
            free,
        ),
        Row(
            f"visibility_all/{size}",
            "visibility graph, all cells, float64 (`visibility_graph`)",
            "this project",
            label,
            field.n_cells,
            full_runs,
            full,
        ),
    ]


def _dijkstra_row(size: int, repeats: int) -> Row:
    field = _field(size)
    weights = free_visibility_graph(field)
    n = weights.shape[0]
    targets = iter(np.random.default_rng(SEED).integers(0, n, size=10 * max(repeats, 21)))
    seconds, runs = time_median(
        lambda: dense_dijkstra(weights, int(next(targets))), max(repeats, 21)
    )
    return Row(
        f"dijkstra/{size}",
        "single-target dense Dijkstra (one target, all sources)",
        "this project",
        _label(field),
        n,
        runs,
        seconds,
        n**2 / seconds,
    )


def _dispatch_row(size: int) -> Row:
    field = _field(size)
    oracle = Oracle(field, engine="floyd_warshall").prepare()
    rng = np.random.default_rng([SEED, 1])
    uavs = rng.choice(field.free_cells, size=DISPATCH_UAVS, replace=False).astype(np.int64)
    targets = rng.choice(field.free_cells, size=64).astype(np.int64).tolist()
    times = []
    for call in range(DISPATCH_CALLS):
        start = time.perf_counter_ns()
        oracle.dispatch(uavs, targets[call % len(targets)])
        times.append(time.perf_counter_ns() - start)
    return Row(
        f"dispatch/{size}",
        f"`Oracle.dispatch`, {DISPATCH_UAVS:,} UAVs (table ready)",
        "this project",
        _label(field),
        field.n_free,
        DISPATCH_CALLS,
        statistics.median(times) / 1e9,
    )


def oracle_step(size: int, obstacles: int, seed: int) -> dict:
    """Run in a fresh process: ``Oracle(field, engine="floyd_warshall").prepare()`` on one field.

    Returns the seconds of the whole ``prepare``, of the visibility build inside it and of the
    rest (the Oracle's Floyd-Warshall stage: neighbour lists + distances), and the peak resident
    memory of the ``prepare`` step (the whole process, and its increase over the resident set
    before it).
    """
    _warm_up()
    field = Field.random(size, size, obstacles, seed=seed)
    oracle, prepare, visibility, memory = prepare_stages(field)
    uavs = field.free_cells[:DISPATCH_UAVS].astype(np.int64)
    decision = oracle.dispatch(uavs, int(field.free_cells[-1]))
    return {
        "field": _label(field),
        "n_free": field.n_free,
        "visibility_s": visibility,
        "floyd_warshall_s": prepare - visibility,
        "prepare_s": prepare,
        "peak_rss_bytes": memory.peak,
        "rss_before_bytes": memory.before,
        "rss_increase_bytes": memory.increase,
        "memory_method": memory.method,
        "dispatch_ok": decision.uav is not None,
    }


def _timed(call: Callable[[Field], object], field: Field) -> tuple[float, float, object]:
    """Wall seconds and CPU seconds (``time.process_time``, all threads) of one call, and its
    result."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = call(field)
    return time.perf_counter() - wall, time.process_time() - cpu, result


def _with_successors(field: Field) -> None:
    """The Oracle's Floyd-Warshall stage with the successor table (``successors=True``):
    visibility, the symmetric kernel with successors, and one target's next-hop column."""
    dist = free_visibility_graph(field)
    nxt = initial_successors(dist)
    floyd_warshall_inplace(dist, nxt, symmetric=True)
    np.asarray(nxt[:, 0], dtype=np.int64)


def _successor_free(field: Field) -> Oracle:
    """The Oracle as it is now: distances only, then one target's hops and one path."""
    oracle = Oracle(field, engine="floyd_warshall", successors=False).prepare()
    target = int(field.free_cells[0])
    oracle.next_hops(target)
    oracle.path(int(field.free_cells[-1]), target)
    return oracle


def _query_seconds(oracle: Oracle) -> tuple[float, float]:
    """Seconds of one more target's hop row (a recovery pass, no cache hit) and of one path
    toward a target with no cached row."""
    free = oracle.field.free_cells
    start = time.perf_counter()
    oracle.next_hops(int(free[1]))
    middle = time.perf_counter()
    oracle.path(int(free[-2]), int(free[3]))
    return middle - start, time.perf_counter() - middle


def compare_successor_free(sizes: Sequence[int] = (60, 100)) -> list[dict]:
    """The paper's fields through the Oracle's Floyd-Warshall engine, with the successor
    table and distances only with hop recovery (the default above
    ``SUCCESSOR_TABLE_MAX_FREE``), in the same process, one after the other; wall and CPU
    seconds, their ratios and ``uptime`` beside each size."""
    _warm_up()
    out = []
    for size in sizes:
        field = _field(size)
        before = _timed(_with_successors, field)
        load_mid = uptime()
        after = _timed(_successor_free, field)
        oracle = after[2]
        assert isinstance(oracle, Oracle)
        hops_s, path_s = _query_seconds(oracle)
        row = {
            "field": _label(field),
            "n_free": field.n_free,
            "successors_wall_s": before[0],
            "successors_cpu_s": before[1],
            "successor_free_wall_s": after[0],
            "successor_free_cpu_s": after[1],
            "wall_ratio": before[0] / after[0],
            "cpu_ratio": before[1] / after[1],
            "next_hops_s": hops_s,
            "path_s": path_s,
            "uptime": [load_mid, uptime()],
        }
        _log(f"  successor-free {size}x{size}: {row}")
        out.append(row)
    return out


def _big_row(result: dict) -> Row:
    n = int(result["n_free"])
    return Row(
        "oracle/100",
        "`Oracle.prepare()`: visibility + distances-only Floyd-Warshall",
        "this project",
        result["field"],
        n,
        1,
        float(result["prepare_s"]),
        n**3 / float(result["floyd_warshall_s"]),
    )


# --------------------------------------------------------------------------- targets
def _get(rows: Sequence[Row], key: str) -> Row | None:
    return next((row for row in rows if row.key == key), None)


def _status(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _fw_target(row: Row | None, min_ratio: float, max_s: float | None) -> tuple | None:
    if row is None or row.vs_scipy is None:
        return None
    ok = row.vs_scipy >= min_ratio and (max_s is None or row.seconds <= max_s)
    return f"{row.vs_scipy:.1f}x scipy, {row.seconds:.2f} s", ok


def _symmetric_target(
    rows: Sequence[Row], symmetric_key: str, general_key: str, min_ratio: float
) -> tuple | None:
    """A Floyd-Warshall target, measured on the symmetric kernel (the field's graph is
    undirected, and the Oracle runs that kernel); the general kernel's ratio goes beside it."""
    symmetric = _fw_target(_get(rows, symmetric_key), min_ratio, None)
    general = _get(rows, general_key)
    if symmetric is None or general is None or general.vs_scipy is None:
        return symmetric
    text = f"{symmetric[0]} (symmetric kernel; general kernel {general.vs_scipy:.1f}x)"
    return text, symmetric[1]


def _time_target(row: Row | None, limit: float, show_field: bool = False) -> tuple | None:
    if row is None:
        return None
    return _seconds(row.seconds) + (f" ({row.field})" if show_field else ""), row.seconds < limit


def evaluate_targets(rows: Sequence[Row], big: dict | None) -> list[tuple[str, str, str]]:
    """``(target, measured, PASS/FAIL/not run)`` for each planner target (``docs/DESIGN.md``,
    "Targets")."""
    # The dispatch query is a gather over the UAVs: any field measures it (--quick: 40x40).
    dispatch = next((r for r in rows if r.key.startswith("dispatch/")), None)
    big_result = None
    if big:
        seconds, peak = float(big["prepare_s"]), int(big["peak_rss_bytes"])
        big_result = f"{seconds:.1f} s, peak {peak / 1e9:.2f} GB", seconds < 40 and peak < 1.5e9
    checks = {
        "FW 60x60 distances: >= 35x scipy": _symmetric_target(
            rows, "fw_sym/60", "fw_dist/60", FW_RATIO_TARGETS["fw_sym"]
        ),
        "FW 60x60 with successors: >= 25x scipy with predecessors": _symmetric_target(
            rows, "fw_sym_succ/60", "fw_succ/60", FW_RATIO_TARGETS["fw_sym_succ"]
        ),
        "100x100 via the Oracle: < 40 s and peak memory < 1.5 GB": big_result,
        "visibility 60x60 < 0.5 s": _time_target(_get(rows, "visibility_free/60"), 0.5),
        f"dispatch {DISPATCH_UAVS:,} UAVs < 100 µs": _time_target(dispatch, 100e-6, True),
        "single-target 60x60 < 20 ms": _time_target(_get(rows, "dijkstra/60"), 20e-3),
    }
    return [
        (target, "", "not run") if result is None else (target, result[0], _status(result[1]))
        for target, result in checks.items()
    ]


# --------------------------------------------------------------------------- output
def _seconds(value: float) -> str:
    if value < 1e-3:
        return f"{value * 1e6:.1f} µs"
    if value < 1:
        return f"{value * 1e3:.1f} ms"
    return f"{value:.2f} s"


def planner_markdown(result: dict) -> str:
    """The benchmark as Markdown: the table, the targets, the 100x100 step, the machine."""
    lines = [
        "## Planner benchmark" + (" (--quick)" if result["quick"] else ""),
        "",
        "| work | engine | field | n | runs | seconds | relaxations/s | vs scipy |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for row in (Row(**r) for r in result["rows"]):
        rate = "" if row.relaxations_per_s is None else f"{row.relaxations_per_s:.3g}"
        ratio = "" if row.vs_scipy is None else f"{row.vs_scipy:.3g}x"
        lines.append(
            f"| {row.work} | {row.engine} | {row.field} | {row.n:,} | {row.runs} "
            f"| {_seconds(row.seconds)} | {rate} | {ratio} |"
        )
    lines += [
        "",
        "n: free cells (the vertices every engine works on). Relaxations/s: n³/s for "
        "all-pairs (for the 100x100 row, n³ / the Floyd-Warshall stage: `prepare` minus "
        "the visibility build), n²/s for "
        "Dijkstra. vs scipy: scipy's seconds for the same output (distances, or distances + "
        "path information) divided by the row's, measured in this run.",
        "",
        "### Targets",
        "",
        "| target | measured | status |",
        "|---|---|---|",
    ]
    lines += [f"| {t} | {m} | {s} |" for t, m, s in result["targets"]]
    # The ratios come from one run on a possibly shared machine: its load goes beside them.
    loads = result.get("uptime") or {}
    if loads:
        lines += ["", "Load (`uptime`) during the run:", ""]
        lines += [f"- {when}: `{line}`" for when, line in loads.items()]
    big = result.get("oracle_100")
    if big:
        lines += [
            "",
            "### 100x100 through the Oracle (fresh subprocess)",
            "",
            f"- {big['field']}, {big['n_free']:,} free cells: visibility graph "
            f"{big['visibility_s']:.2f} s, the rest (neighbour lists, distances-only "
            f"symmetric Floyd-Warshall) {big['floyd_warshall_s']:.2f} s, "
            "`Oracle.prepare()` in all "
            f"{big['prepare_s']:.2f} s.",
            f"- Peak resident memory of the step: {big['peak_rss_bytes'] / 1e6:,.0f} MB "
            f"for the whole process ({big['rss_before_bytes'] / 1e6:,.0f} MB before it, "
            f"+{big['rss_increase_bytes'] / 1e6:,.0f} MB); measured as "
            f"{big['memory_method']}. The child's lifetime peak (`os.wait4` ru_maxrss) "
            f"was {big['process_peak_rss_bytes'] / 1e6:,.0f} MB.",
        ]
    lines += ["", "### Machine", "", machine_markdown(result["machine"]), ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- the run
def run_planner_bench(quick: bool = False, repeats: int = DEFAULT_REPEATS) -> dict:
    """Run the benchmark; returns ``{"rows", "targets", "oracle_100", "machine", "quick"}``.

    Args:
        quick: Small sizes only (10x10 .. 30x30 all-pairs, dispatch on 40x40), no scipy at
            60x60 and no 100x100 run: under 30 s, for CI.
        repeats: Runs per work (the median is reported).
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    _log("warming up (numba compiles or loads its kernels) ...")
    _warm_up()
    rows: list[Row] = []
    loads = {"start": uptime()}
    for size in (10, 20, 30) if quick else (10, 20, 40, 60):
        rows += _fw_size(size, repeats, with_scipy=True, with_python=size <= 20)
    loads["after Floyd-Warshall"] = uptime()
    _log("visibility, single-target and dispatch ...")
    rows += _visibility_rows(60, repeats)
    rows.append(_dijkstra_row(60, repeats))
    rows.append(_dispatch_row(40 if quick else 60))
    big = None
    if not quick:
        _log("100x100 through the Oracle in a fresh subprocess ...")
        big = run_isolated(
            f"{__name__}:oracle_step", {"size": 100, "obstacles": 100, "seed": SEED}, timeout=1200
        )
        rows.append(_big_row(big))
    loads["end"] = uptime()
    return {
        "uptime": loads,
        "quick": quick,
        "repeats": repeats,
        "rows": [asdict(row) for row in rows],
        "targets": evaluate_targets(rows, big),
        "oracle_100": big,
        "machine": machine_info(),
    }


def write_result(result: dict, out: str | Path) -> Path:
    """Write the result atomically as Markdown (``.md``) or JSON (``.json``)."""
    path = Path(out)
    if path.suffix == ".json":
        return write_json(path, result)
    return write_text(path, planner_markdown(result))


def check_out(out: str | Path | None, overwrite: bool = False) -> Path | None:
    """Validate ``--out`` before any work: a ``.md`` or ``.json`` file, not an existing one
    unless ``overwrite``; its folder is created if missing
    (:func:`~uav_dispatch.tools.options.out_file`)."""
    if out is None:
        return None
    return out_file(out, (".md", ".json"), overwrite=overwrite)
