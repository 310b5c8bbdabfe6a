"""The engines the timing study runs, and exactly what each one's seconds include.

Every engine answers the paper's question for one field: which of the K UAVs reaches the
target first. All-pairs engines also produce path information (successors, predecessors or the
paper's matrix of intermediate vertices), as the paper's Figure 4 does.

What each engine's seconds include is its :attr:`Engine.timed` text (listed in every
summary).

scipy and python are handed the weight matrix (built outside their timing), like ``fw``;
only the ``*_pipeline`` engines include building it. Every engine works over the free cells
only (obstacle cells have no edges), which is why denser fields are faster here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

import uav_dispatch.planner.oracle as oracle_module
from uav_dispatch import Oracle
from uav_dispatch.planner import free_visibility_graph
from uav_dispatch.planner.reference import floyd_warshall_python
from uav_dispatch.tools.benchmarks.study.scenarios import Case, Point, make_case
from uav_dispatch.tools.machine import PeakMemory
from uav_dispatch.world import Field

__all__ = [
    "ENGINES",
    "GROUPS",
    "Engine",
    "Measurement",
    "prepare_stages",
    "run_group",
    "time_calls",
    "warm_up",
]


@dataclass(frozen=True)
class Engine:
    """An engine's place in the study.

    Attributes:
        name: The engine's name in the CSV.
        group: Engines measured by one run (they share a budget).
        power: Exponent of ``t = a n^power`` used to extrapolate it beyond its budget
            (``None``: never extrapolated). 3 for all-pairs; 2 for dense Dijkstra (n settled
            vertices each scan a row of n); 2.5 for its pipeline, dominated by the visibility
            build (n^2 pairs, each walking O(sqrt n) strips).
        label: Legend text.
        timed: What its seconds include.
    """

    name: str
    group: str
    power: float | None
    label: str
    timed: str


ENGINES: dict[str, Engine] = {
    e.name: e
    for e in (
        Engine(
            "fw",
            "fw",
            3,
            "Floyd-Warshall (this project)",
            "the `floyd_warshall_inplace` call inside `Oracle.prepare()` (float32 distances and "
            "successors over the free cells) plus the first `Oracle.dispatch` call",
        ),
        Engine(
            "fw_pipeline",
            "fw",
            3,
            "field -> dispatch via Floyd-Warshall",
            "the same run end to end: `Oracle(field, engine='floyd_warshall')`, its "
            "visibility graph, Floyd-Warshall and the dispatch answer",
        ),
        Engine(
            "dispatch",
            "fw",
            None,
            "dispatch query on the table",
            "`Oracle.dispatch` once the all-pairs table exists (median of 5 calls): the "
            "gather over the K UAVs plus the chosen UAV's path",
        ),
        Engine(
            "dijkstra",
            "dijkstra",
            2,
            "single-target dense Dijkstra",
            "the first dispatch of `Oracle(field, engine='dijkstra')`: one dense Dijkstra "
            "from the target over the visibility graph, the gather over K, the path",
        ),
        Engine(
            "dijkstra_pipeline",
            "dijkstra",
            2.5,
            "field -> dispatch via Dijkstra",
            "that run end to end: visibility graph, Dijkstra, dispatch answer",
        ),
        Engine(
            "search",
            "search",
            1.5,
            "field -> dispatch via exact visibility search",
            "`Oracle(field, engine='visibility_search')` end to end: its preparation (the "
            "per-cell visibility runs; landmark trees on 8,192+ free cells) and the first "
            "dispatch (one A* from the target)",
        ),
        Engine(
            "search_dispatch",
            "search",
            None,
            "dispatch query, exact visibility search",
            "`Oracle.dispatch` on the prepared search engine, a new target each call (median "
            "of 5 calls): one A* toward the K UAVs plus the chosen UAV's path",
        ),
        Engine(
            "scipy",
            "scipy",
            3,
            "scipy floyd_warshall (+predecessors)",
            "`scipy.sparse.csgraph.floyd_warshall(W, return_predecessors=True)` on the "
            "float64 free-cell weight matrix, plus the gather over K",
        ),
        Engine(
            "python",
            "python",
            3,
            "plain Python triple loop (paper's Figure 4)",
            "`floyd_warshall_python(W)`: the paper's Figure 4 in plain Python (distances and "
            "intermediate vertices) on the same matrix, plus the gather over K",
        ),
    )
}
#: Group -> the engine whose time is the run's cost (what a budget is charged).
GROUPS: dict[str, str] = {
    "fw": "fw_pipeline",
    "dijkstra": "dijkstra_pipeline",
    "search": "search",
    "scipy": "scipy",
    "python": "python",
}
#: Extra dispatch calls timed for the ``dispatch`` engine's median.
DISPATCH_CALLS = 5


@dataclass(frozen=True)
class Measurement:
    """One engine's measured run on one case.

    Attributes:
        engine: Engine name.
        seconds: Wall-clock seconds (``time.perf_counter``).
        eta: Arrival time of the chosen UAV (``inf``: none can reach the target).
        uav: Index of the chosen UAV, or ``None``.
        peak_rss_bytes: Peak resident set of the process during the run.
        rss_increase_bytes: Peak minus the resident set just before the run.
        input_bytes: Bytes of the weight matrix the engine was handed (0 for pipelines).
    """

    engine: str
    seconds: float
    eta: float
    uav: int | None
    peak_rss_bytes: int
    rss_increase_bytes: int
    input_bytes: int = 0


@contextmanager
def time_calls(module: object, name: str) -> Iterator[list[float]]:
    """Time every call of ``module.name`` inside the block (the list fills as calls end).

    If ``module`` has no attribute ``name`` nothing is patched and the list stays empty.
    """
    original: Callable | None = getattr(module, name, None)
    spent: list[float] = []
    if original is None:
        yield spent
        return

    def timed(*args: object, **kwargs: object) -> object:
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent.append(time.perf_counter() - start)

    setattr(module, name, timed)
    try:
        yield spent
    finally:
        setattr(module, name, original)


def prepare_stages(field: Field) -> tuple[Oracle, float, float, PeakMemory]:
    """``Oracle(field, engine="floyd_warshall").prepare()``, timed by stage.

    Returns ``(oracle, prepare_s, visibility_s, memory)``: the whole ``prepare`` call, the
    visibility build inside it (the ``free_visibility_graph`` call the Oracle makes, timed
    where it makes it) and the peak memory of the step. Everything in ``prepare`` beyond the
    visibility build (successor set-up, the kernel, any post-processing) is the Oracle's
    Floyd-Warshall stage. Should the Oracle stop calling ``free_visibility_graph`` by that
    name, the build is timed separately on the same field instead.
    """
    with time_calls(oracle_module, "free_visibility_graph") as builds, PeakMemory() as memory:
        start = time.perf_counter()
        oracle = Oracle(field, engine="floyd_warshall").prepare()
        prepare = time.perf_counter() - start
    if len(builds) == 1:
        return oracle, prepare, builds[0], memory

    start = time.perf_counter()
    free_visibility_graph(field)
    return oracle, prepare, min(time.perf_counter() - start, prepare), memory


def _choose(etas: np.ndarray) -> tuple[int | None, float]:
    best = int(np.argmin(etas))
    eta = float(etas[best])
    return (best if np.isfinite(eta) else None), eta


def _fw_group(case: Case, weights: np.ndarray | None) -> list[Measurement]:
    start = time.perf_counter()
    oracle, prepare, visibility, memory = prepare_stages(case.field)
    prepared = time.perf_counter()
    decision = oracle.dispatch(case.sources, case.target)
    done = time.perf_counter()
    queries = [done - prepared]
    for _ in range(DISPATCH_CALLS - 1):
        begin = time.perf_counter()
        oracle.dispatch(case.sources, case.target)
        queries.append(time.perf_counter() - begin)
    mem = (memory.peak, memory.increase)
    answer = (decision.eta, decision.uav)
    return [
        Measurement("fw", prepare - visibility + queries[0], *answer, *mem),
        Measurement("fw_pipeline", done - start, *answer, *mem),
        Measurement("dispatch", float(np.median(queries)), *answer, *mem),
    ]


def _dijkstra_group(case: Case, weights: np.ndarray | None) -> list[Measurement]:
    with PeakMemory() as memory:
        start = time.perf_counter()
        oracle = Oracle(case.field, engine="dijkstra")
        oracle.prepare()
        prepared = time.perf_counter()
        decision = oracle.dispatch(case.sources, case.target)
        done = time.perf_counter()
    mem = (memory.peak, memory.increase)
    answer = (decision.eta, decision.uav)
    return [
        Measurement("dijkstra", done - prepared, *answer, *mem),
        Measurement("dijkstra_pipeline", done - start, *answer, *mem),
    ]


def _search_group(case: Case, weights: np.ndarray | None) -> list[Measurement]:
    with PeakMemory() as memory:
        start = time.perf_counter()
        oracle = Oracle(case.field, engine="visibility_search").prepare()
        decision = oracle.dispatch(case.sources, case.target)
        done = time.perf_counter()
    # Further dispatches to other targets (the first one's search is cached for its target).
    free = case.field.free_cells
    others = free[np.linspace(0, free.size - 1, DISPATCH_CALLS + 2).astype(int)[1:-1]]
    queries = []
    for target in others.tolist():
        begin = time.perf_counter()
        oracle.dispatch(case.sources, target)
        queries.append(time.perf_counter() - begin)
    mem = (memory.peak, memory.increase)
    answer = (decision.eta, decision.uav)
    return [
        Measurement("search", done - start, *answer, *mem),
        Measurement("search_dispatch", float(np.median(queries)), *answer, *mem),
    ]


def _compact(case: Case) -> tuple[np.ndarray, int]:
    index = np.full(case.field.n_cells, -1, dtype=np.int64)
    index[case.field.free_cells] = np.arange(case.field.n_free)
    return index[case.sources], int(index[case.target])


def _scipy_group(case: Case, weights: np.ndarray | None) -> list[Measurement]:
    from scipy.sparse.csgraph import floyd_warshall as scipy_floyd_warshall

    assert weights is not None
    rows, column = _compact(case)
    with PeakMemory() as memory:
        start = time.perf_counter()
        dist, _ = scipy_floyd_warshall(weights, directed=True, return_predecessors=True)
        uav, eta = _choose(dist[rows, column])
        done = time.perf_counter()
    del dist
    return [
        Measurement("scipy", done - start, eta, uav, memory.peak, memory.increase, weights.nbytes)
    ]


def _python_group(case: Case, weights: np.ndarray | None) -> list[Measurement]:
    assert weights is not None
    rows, column = _compact(case)
    with PeakMemory() as memory:
        start = time.perf_counter()
        dist, _ = floyd_warshall_python(weights)
        etas = [dist[r][column] for r in rows.tolist()]
        uav, eta = _choose(np.asarray(etas))
        done = time.perf_counter()
    del dist
    return [
        Measurement("python", done - start, eta, uav, memory.peak, memory.increase, weights.nbytes)
    ]


_RUNNERS: dict[str, Callable[[Case, np.ndarray | None], list[Measurement]]] = {
    "fw": _fw_group,
    "dijkstra": _dijkstra_group,
    "search": _search_group,
    "scipy": _scipy_group,
    "python": _python_group,
}
#: Groups that are handed the float64 free-cell weight matrix.
NEEDS_WEIGHTS = frozenset({"scipy", "python"})


def run_group(group: str, case: Case, weights: np.ndarray | None = None) -> list[Measurement]:
    """Run one engine group on ``case``; ``weights`` is the float64 free-cell matrix for the
    groups in :data:`NEEDS_WEIGHTS`.

    Raises:
        ValueError: Unknown group, or a group that needs ``weights`` called without them.
    """
    if group not in _RUNNERS:
        raise ValueError(f"unknown engine group {group!r}; choose one of {', '.join(_RUNNERS)}")
    if group in NEEDS_WEIGHTS and weights is None:
        raise ValueError(f"engine group {group!r} needs the weight matrix")
    return _RUNNERS[group](case, weights)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel the study times, on a tiny field."""
    case = make_case(Point(1, 6, 4, 2), 0, 0, 2)
    weights = free_visibility_graph(case.field, dtype=np.float64)
    for group in _RUNNERS:
        run_group(group, case, weights)
