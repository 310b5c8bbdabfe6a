"""``uav-dispatch bench city``: the exact oracle on 256x256 city maps, beside its peers.

Per map (each in a fresh subprocess, so that its peak resident memory is its own):

- preparation of the ``visibility_search`` engine, cold (numba kernels compiled beforehand on
  a small field, so compilation is not counted) and loaded from its saved file;
- ``Oracle.dispatch`` latency, a new random target each call (the path included), median and
  p99 over ``--incidents`` calls, for K = 10 and K = 100 UAVs at random free cells;
- peers measured in the same run where they fit the memory budget: scipy's Dijkstra over the
  sparse visibility graph from the same targets (the peer a user would write; its distances
  are compared with the engine's), and the dense single-target engine (``dijkstra``).

Then the paper's 60x60 field (preparation and dispatch, against Floyd-Warshall) and the two
environments on Berlin with incidents anywhere (``Dispatch-v0`` decisions per second with the
oracle policy, ``fleet_v0`` steps per second with the oracle flight policy). Then, with
``--sites N`` (default 2,000; 0 skips it), the city scenarios on demand-site trees beside the
same envs with incidents anywhere and beside the 60x60 field
(:mod:`uav_dispatch.tools.benchmarks.city_sites`); ``--sites-only`` runs that part alone.
Targets are printed with PASS/FAIL; the machine record and its load average come with the
numbers.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from uav_dispatch import fleet_v0
from uav_dispatch.envs.registry import without_sites
from uav_dispatch.envs.scenarios import load_fleet_scenario, load_scenario
from uav_dispatch.planner import Oracle
from uav_dispatch.planner.visibility_search import VisibilityTable
from uav_dispatch.policies import OracleFlightPolicy, OraclePolicy
from uav_dispatch.tools.benchmarks.city_sites import run_sites_bench, sites_markdown
from uav_dispatch.tools.io import write_json, write_text
from uav_dispatch.tools.machine import machine_info, machine_markdown, run_isolated
from uav_dispatch.world import Field

MAPS = ("Berlin_1_256", "Paris_1_256", "den520d")
QUICK_MAPS = ("random-64-64-20",)
ENGINE = "visibility_search"
#: Bytes a peer may allocate (its graph or table) before it is skipped.
DEFAULT_PEER_BUDGET = 4 * 1024**3
#: Targets each peer is timed on (full single-source searches: seconds each on a city map).
PEER_TARGETS = 5
#: (what, key, limit, unit): the targets checked against the measurements.
TARGETS = (
    ("Berlin_1_256 preparation, cold", "Berlin_1_256.prepare_s", 20.0, "s"),
    ("Berlin_1_256 preparation, loaded", "Berlin_1_256.load_s", 2.0, "s"),
    ("Berlin_1_256 peak RSS", "Berlin_1_256.peak_rss_gb", 1.0, "GB"),
    ("Berlin_1_256 dispatch K=10 median", "Berlin_1_256.k10.median_ms", 20.0, "ms"),
    ("Berlin_1_256 dispatch K=10 p99", "Berlin_1_256.k10.p99_ms", 100.0, "ms"),
    ("den520d preparation, cold", "den520d.prepare_s", 20.0, "s"),
    ("den520d preparation, loaded", "den520d.load_s", 2.0, "s"),
    ("den520d peak RSS", "den520d.peak_rss_gb", 1.0, "GB"),
    ("den520d dispatch K=10 median", "den520d.k10.median_ms", 20.0, "ms"),
    ("den520d dispatch K=10 p99", "den520d.k10.p99_ms", 100.0, "ms"),
    ("paper 60x60 preparation", "paper_60x60.prepare_s", 0.5, "s"),
    ("paper 60x60 dispatch K=10 median", "paper_60x60.k10.median_ms", 2.0, "ms"),
)
#: (what, key, minimum): throughput targets.
RATE_TARGETS = (
    ("Dispatch-v0 on Berlin, oracle policy", "env.dispatch_decisions_per_s", 1000.0),
    ("fleet_v0 on Berlin, 20 UAVs, oracle flight", "env.fleet_steps_per_s", 1000.0),
)


def _field(name: str) -> Field:
    if name == "paper_60x60":
        return Field.random(60, 60, 100, seed=0)
    return Field.from_map(name)


def _warm_up() -> None:
    """Compile (or load from the numba cache) every kernel a measurement runs."""
    small = Field.random(24, 24, 60, seed=1)
    oracle = Oracle(small, engine=ENGINE).prepare()
    cells = small.free_cells
    oracle.dispatch(cells[:3], int(cells[-1]))
    oracle.next_hops(int(cells[-1]))


def _main_component_cells(field: Field) -> np.ndarray:
    labels = field.components[field.free_cells]
    values, counts = np.unique(labels, return_counts=True)
    return field.free_cells[labels == values[counts.argmax()]]


def _latencies(oracle: Oracle, uavs: np.ndarray, targets: np.ndarray) -> dict[str, float]:
    seconds = np.empty(targets.size)
    for i, target in enumerate(targets.tolist()):
        start = time.perf_counter()
        decision = oracle.dispatch(uavs, target)
        seconds[i] = time.perf_counter() - start
        if decision.uav is None:
            raise RuntimeError(f"no UAV reaches target {target} in the main component")
    return {
        "median_ms": float(np.median(seconds) * 1e3),
        "p99_ms": float(np.percentile(seconds, 99) * 1e3),
        "calls": int(targets.size),
    }


def measure_map(name: str, incidents: int, seed: int) -> dict[str, Any]:
    """The engine on one map (run in its own process by :func:`run_city_bench`)."""
    _warm_up()
    field = _field(name)
    start = time.perf_counter()
    oracle = Oracle(field, engine=ENGINE).prepare()
    prepare_s = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{name}.npz"
        oracle.save(path)
        size = path.stat().st_size
        start = time.perf_counter()
        loaded = Oracle.load(path)
        load_s = time.perf_counter() - start
    rng = np.random.default_rng(seed)
    cells = _main_component_cells(field)
    targets = rng.choice(cells, size=min(incidents, cells.size), replace=False)
    result: dict[str, Any] = {
        "map": name,
        "n_free": int(field.n_free),
        "prepare_s": prepare_s,
        "load_s": load_s,
        "saved_mb": size / 1e6,
        "table_mb": oracle.table_bytes() / 1e6,
    }
    for k in (10, 100):
        uavs = rng.choice(cells, size=k, replace=False)
        result[f"k{k}"] = _latencies(loaded, uavs, targets)
    start = time.perf_counter()
    loaded.next_hops(int(targets[0]))
    result["tree_s"] = time.perf_counter() - start
    return result


def _sparse_edges(table: VisibilityTable) -> int:
    runs = table.runs.astype(np.int64)
    return int((runs[:, 2] - runs[:, 1] + 1).sum() - table.rows.size)


def _sparse_graph(field: Field, table: VisibilityTable) -> Any:
    """The visibility graph over the free cells as a scipy CSR matrix (centre distances)."""
    from scipy.sparse import csr_matrix  # an optional extra (bench, test)

    runs = table.runs.astype(np.int64)
    lengths = runs[:, 2] - runs[:, 1] + 1
    owner = np.repeat(np.arange(table.rows.size), np.diff(table.offsets))
    run_of = np.repeat(np.arange(runs.shape[0]), lengths)
    starts = np.cumsum(lengths) - lengths
    cols = runs[run_of, 1] + (np.arange(run_of.size) - starts[run_of])
    seen = table.compact[runs[run_of, 0] * field.width + cols]
    source = np.repeat(owner, lengths)
    keep = seen != source
    source, seen = source[keep], seen[keep]
    weight = np.hypot(table.rows[source] - table.rows[seen], table.cols[source] - table.cols[seen])
    m = table.rows.size
    return csr_matrix((weight, (source, seen)), shape=(m, m))


def measure_peers(name: str, seed: int, budget: int) -> dict[str, Any]:
    """scipy's sparse Dijkstra and the dense engine on one map, where they fit ``budget``."""
    from scipy.sparse.csgraph import dijkstra  # an optional extra (bench, test)

    _warm_up()
    field = _field(name)
    oracle = Oracle(field, engine=ENGINE)
    table = VisibilityTable(field.obstacles)  # the same runs the engine prepares
    rng = np.random.default_rng(seed + 1)
    targets = rng.choice(_main_component_cells(field), size=PEER_TARGETS, replace=False)
    rows = oracle.free_index[targets]
    out: dict[str, Any] = {"map": name, "edges": _sparse_edges(table)}
    needed = out["edges"] * 12 * 2  # float64 data + int32 indices, and scipy's own copy
    if needed > budget:
        out["scipy"] = {"skipped": f"needs ~{needed / 1024**3:.1f} GiB > budget"}
    else:
        start = time.perf_counter()
        graph = _sparse_graph(field, table)
        build_s = time.perf_counter() - start
        seconds, worst = [], 0.0
        for row, target in zip(rows.tolist(), targets.tolist(), strict=True):
            start = time.perf_counter()
            dist = dijkstra(graph, directed=False, indices=row)
            seconds.append(time.perf_counter() - start)
            ours = oracle.free_distances_to(target)
            finite = np.isfinite(dist)
            assert np.array_equal(finite, np.isfinite(ours)), "reachability differs from scipy"
            rel = np.abs(dist[finite] - ours[finite]) / np.maximum(dist[finite], 1.0)
            worst = max(worst, float(rel.max()))
        out["scipy"] = {"build_s": build_s, "median_s": float(np.median(seconds)),
                        "max_rel_diff": worst}  # fmt: skip
        del graph
    dense = Oracle(field, engine="dijkstra", max_table_bytes=2**62)
    if dense.table_bytes() > budget:
        out["dense"] = {"skipped": f"needs {dense.table_bytes() / 1024**3:.1f} GiB > budget"}
    else:
        start = time.perf_counter()
        dense.prepare()
        prepare_s = time.perf_counter() - start
        seconds = []
        for target in targets.tolist():
            start = time.perf_counter()
            dense.free_distances_to(target)
            seconds.append(time.perf_counter() - start)
        out["dense"] = {"prepare_s": prepare_s, "median_s": float(np.median(seconds))}
    return out


def measure_small(seed: int) -> dict[str, Any]:
    """The paper's 60x60 field: the engine's preparation and dispatch against Floyd-Warshall."""
    result = measure_map("paper_60x60", 1000, seed)
    _warm_up()
    start = time.perf_counter()
    Oracle(_field("paper_60x60"), engine="floyd_warshall").prepare()
    result["floyd_warshall_prepare_s"] = time.perf_counter() - start
    return result


def _rate(step: Callable[[], None], seconds: float) -> float:
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step()
        count += 1
    return count / (time.perf_counter() - start)


def measure_envs(duration: float) -> dict[str, Any]:
    """Decisions per second of ``Dispatch-v0`` and steps per second of ``fleet_v0`` on Berlin,
    both under their oracle policies (the first episode's setup is not counted)."""
    env_id, kwargs = load_scenario("berlin")
    env = gym.make(env_id, **without_sites(kwargs))  # incidents anywhere: the exact search
    policy = OraclePolicy()
    state: dict[str, Any] = {}

    def decide() -> None:
        if "info" not in state:
            _, state["info"] = env.reset(seed=0)
            policy.reset(env)
        _, _, terminated, truncated, state["info"] = env.step(policy.act(None, state["info"]))
        if terminated or truncated:
            del state["info"]

    decide()
    dispatch_rate = _rate(decide, duration)
    _, fleet_kwargs = load_fleet_scenario("fleet/berlin")
    fleet = fleet_v0.parallel_env(**without_sites(fleet_kwargs))
    flight = OracleFlightPolicy()
    obs: dict[str, Any] = {}

    def fly() -> None:
        if not fleet.agents:
            obs["o"], obs["i"] = fleet.reset(seed=0)
            flight.reset(fleet)
        obs["o"], _, _, _, obs["i"] = fleet.step(flight.act(obs["o"], obs["i"]))

    fly()
    return {"dispatch_decisions_per_s": dispatch_rate, "fleet_steps_per_s": _rate(fly, duration)}


def _lookup(results: dict[str, Any], key: str) -> float:
    value: Any = results
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            return math.nan
        value = value[part]
    return float(value)


def evaluate_targets(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """``(target, measured, PASS/FAIL/not run)`` rows."""
    rows = []
    for what, key, limit, unit in TARGETS:
        value = _lookup(results, key)
        verdict = "not run" if math.isnan(value) else ("PASS" if value <= limit else "FAIL")
        rows.append((f"{what} <= {limit:g} {unit}", f"{value:.3g} {unit}", verdict))
    for what, key, minimum in RATE_TARGETS:
        value = _lookup(results, key)
        verdict = "not run" if math.isnan(value) else ("PASS" if value >= minimum else "FAIL")
        rows.append((f"{what} >= {minimum:,.0f}/s", f"{value:,.0f}/s", verdict))
    return rows


def run_city_bench(
    quick: bool = False,
    incidents: int = 1000,
    seed: int = 0,
    budget: int = DEFAULT_PEER_BUDGET,
    duration: float = 5.0,
    sites: int = 0,
    cache: str | None = None,
    sites_only: bool = False,
    site_maps: tuple[str, ...] = MAPS,
) -> dict[str, Any]:
    """Every measurement, each map in its own subprocess; the JSON-able results.

    ``sites`` > 0 adds the demand-site part (:func:`run_sites_bench`, trees in ``cache``,
    default the user cache folder) on ``site_maps``; ``sites_only`` skips everything else.
    """
    maps = () if sites_only else (QUICK_MAPS if quick else MAPS)
    results: dict[str, Any] = {"quick": quick, "incidents": incidents, "seed": seed}
    module = __name__
    for name in maps:
        print(f"[bench city] {name}: engine ...", flush=True)
        run = run_isolated(f"{module}:measure_map", {"name": name, "incidents": incidents,
                           "seed": seed})  # fmt: skip
        run["peak_rss_gb"] = run.pop("process_peak_rss_bytes") / 1e9
        results[name] = run
        print(f"[bench city] {name}: peers ...", flush=True)
        peers = run_isolated(f"{module}:measure_peers", {"name": name, "seed": seed,
                             "budget": budget})  # fmt: skip
        peers["peak_rss_gb"] = peers.pop("process_peak_rss_bytes") / 1e9
        results[f"{name}.peers"] = peers
    if not quick and not sites_only:
        print("[bench city] paper 60x60 ...", flush=True)
        results["paper_60x60"] = run_isolated(f"{module}:measure_small", {"seed": seed})
        print("[bench city] environments on Berlin ...", flush=True)
        results["env"] = run_isolated(f"{module}:measure_envs", {"duration": duration})
    if sites > 0 and not quick:
        results["sites"] = run_sites_bench(site_maps, sites, cache, duration)
    results["targets"] = evaluate_targets(results) if not sites_only else []
    results["machine"] = machine_info()
    results["load_average"] = list(os.getloadavg())
    return results


def city_markdown(results: dict[str, Any]) -> str:
    """The results as Markdown tables (the engine's tables only where its maps ran: not
    with ``--sites-only``)."""
    names = [n for n in (*MAPS, *QUICK_MAPS, "paper_60x60") if n in results]
    lines = [] if not names else [
        "| map | free cells | prepare (cold) | load | saved | peak RSS | K=10 median / p99 "
        "| K=100 median / p99 | one full tree |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]  # fmt: skip
    for name in names:
        r = results[name]
        rss = f"{r['peak_rss_gb']:.2f} GB" if "peak_rss_gb" in r else "-"
        lines.append(
            f"| {name} | {r['n_free']:,} | {r['prepare_s']:.2f} s | {r['load_s']:.3f} s "
            f"| {r['saved_mb']:.0f} MB | {rss} "
            f"| {r['k10']['median_ms']:.2f} / {r['k10']['p99_ms']:.2f} ms "
            f"| {r['k100']['median_ms']:.2f} / {r['k100']['p99_ms']:.2f} ms "
            f"| {r['tree_s'] * 1e3:,.0f} ms |"
        )
    if names:
        lines += ["", "| map | peer | build / prepare | per target | note |"]
        lines.append("|---|---|---:|---:|---|")
    for name in names:
        peers = results.get(f"{name}.peers", {})
        for peer, label in (("scipy", "scipy sparse Dijkstra"), ("dense", "dense engine")):
            p = peers.get(peer)
            if p is None:
                continue
            if "skipped" in p:
                lines.append(f"| {name} | {label} | - | - | skipped: {p['skipped']} |")
                continue
            build = p.get("build_s", p.get("prepare_s", math.nan))
            note = f"max rel. diff {p['max_rel_diff']:.1e}" if "max_rel_diff" in p else ""
            lines.append(f"| {name} | {label} | {build:.2f} s | {p['median_s']:.3f} s | {note} |")
    if "paper_60x60" in results:
        fw = results["paper_60x60"]["floyd_warshall_prepare_s"]
        lines.append(f"\nFloyd-Warshall preparation on the paper's 60x60 field: {fw:.2f} s.")
    if "env" in results:
        env = results["env"]
        lines.append(
            f"\nBerlin: Dispatch-v0 {env['dispatch_decisions_per_s']:,.0f} decisions/s (oracle "
            f"policy); fleet_v0 {env['fleet_steps_per_s']:,.0f} steps/s (20 UAVs, oracle flight)."
        )
    if results["targets"]:
        lines += ["", "| target | measured | status |", "|---|---|---|"]
        lines += [f"| {a} | {b} | {c} |" for a, b, c in results["targets"]]
    if "sites" in results:
        lines += ["", sites_markdown(results["sites"])]  # with its own load line
        lines += ["", machine_markdown(results["machine"])]
        return "\n".join(lines).lstrip("\n")
    load = ", ".join(f"{x:.2f}" for x in results["load_average"])
    lines += ["", f"Load average at the end (1, 5, 15 min): {load}", "",
              machine_markdown(results["machine"])]  # fmt: skip
    return "\n".join(lines)


def write_city_result(results: dict[str, Any], out: Path) -> Path:
    """``.json`` or ``.md`` by the suffix of ``out``, written atomically."""
    if out.suffix == ".json":
        return write_json(out, results)
    return write_text(out, city_markdown(results) + "\n")
