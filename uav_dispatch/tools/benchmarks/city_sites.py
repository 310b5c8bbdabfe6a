"""``uav-dispatch bench city --sites N``: the city scenarios on demand-site trees, beside
the same env with incidents anywhere and beside the paper's 60x60 field, in one run.

Per map, each part in a fresh subprocess (its peak resident memory its own):

- *cold*: the oracle's preparation and the site trees (sites and fixed bases, built in
  parallel, saved to the cache folder): seconds, trees per second, cache file size; skipped
  (reported as cached) when the cache folder already holds them, unless the folder is new;
- *loaded*: ``gymnasium.make`` of the map's v1 id plus the first ``reset`` with everything in
  the cache, peak RSS, then ``Dispatch-v0`` decisions per second with the oracle policy through
  ``gymnasium.make`` (single) and ``DispatchVectorEnv`` with its oracle actions (N envs), and
  ``fleet_v0`` steps per second with the oracle flight policy (single) and
  ``fleet_v0.vector_env`` agent-steps per second with pre-drawn random actions (N fleets);
- the same map's v0 id (incidents anywhere, an exact search per decision) and the fleet
  scenario without sites, single env, as the peers (a short measurement: they are slow);
- the paper's 60x60 field (``Dispatch-Paper60x60-v0`` and ``fleet/paper_60x60``), single and
  vector, measured the same way.

Timings on a shared machine vary: compare the ratios of one run, and read the load average
printed beside them.
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from uav_dispatch import fleet_v0
from uav_dispatch.envs.config import DispatchConfig
from uav_dispatch.envs.registry import SCENARIO_IDS, without_sites
from uav_dispatch.envs.scenarios import load_fleet_scenario, load_scenario
from uav_dispatch.planner.site_trees import site_trees_path
from uav_dispatch.policies import OracleFlightPolicy, OraclePolicy
from uav_dispatch.sim.config import UavConfig
from uav_dispatch.sim.routes import routes_for_config, use_demand_sites
from uav_dispatch.tools.machine import run_isolated
from uav_dispatch.world.atomic import user_cache_dir

#: Map -> (dispatch scenario, fleet scenario).
SCENARIOS = {
    "Berlin_1_256": ("berlin", "fleet/berlin"),
    "Paris_1_256": ("paris", "fleet/paris"),
    "den520d": ("den520d", "fleet/den520d"),
}
SMALL = ("paper_60x60", "fleet/paper_60x60")
#: (what, key, limit, unit, at most?): the issue's targets for Berlin with 2,000 sites.
SITE_TARGETS = (
    ("Dispatch-Berlin, oracle policy, single", "Berlin_1_256.dispatch_single", 10_000, "/s", False),
    ("DispatchVectorEnv N=64", "Berlin_1_256.dispatch_vector", 200_000, "/s", False),
    ("fleet/berlin 20 UAVs oracle flight, single", "Berlin_1_256.fleet_single", 2_000, "/s", False),
    ("fleet_v0.vector_env N=16, agent-steps", "Berlin_1_256.fleet_vector", 200_000, "/s", False),
    ("preparation cold", "Berlin_1_256.cold.total_s", 300.0, "s", True),
    ("preparation loaded", "Berlin_1_256.load_s", 5.0, "s", True),
    ("peak RSS (loaded, all four envs)", "Berlin_1_256.peak_rss_gb", 2.0, "GB", True),
    ("cache file", "Berlin_1_256.cold.file_mb", 1000.0, "MB", True),
)


def _with_sites(kwargs: dict[str, Any], n_sites: int, cache: str) -> dict[str, Any]:
    out = copy.deepcopy(kwargs)
    out["incidents"] = {**out["incidents"], "sites": {**out["incidents"]["sites"],
                        "count": n_sites}}  # fmt: skip
    out["field"] = {**out["field"], "oracle_cache": cache}
    return out


def _rate(step: Callable[[], int], seconds: float) -> float:
    """Units per second of ``step`` (it returns how many units it did) over ``seconds``."""
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        count += step()
    return count / (time.perf_counter() - start)


def prepare_cold(name: str, n_sites: int, cache: str) -> dict[str, Any]:
    """The oracle and the trees of map ``name`` built into ``cache`` (what is already there
    is loaded instead: ``cached`` says so)."""
    dispatch, fleet = SCENARIOS[name]
    out: dict[str, Any] = {"map": name}
    folder = Path(cache)
    before = set(folder.glob("*-sites-*.npz")) if folder.is_dir() else set()
    start = time.perf_counter()
    config = DispatchConfig.from_dict(_with_sites(load_scenario(dispatch)[1], n_sites, cache))
    field = config.field.build()
    routes = routes_for_config(config.field, field)  # prepares and saves the oracle
    routes.oracle.prepare()
    out["oracle_s"] = time.perf_counter() - start
    sites = config.incidents.sites.cells_on(field)
    built = time.perf_counter()
    demand = use_demand_sites(routes, sites, config.uavs, cache)
    out["trees_s"] = time.perf_counter() - built
    (trees,) = demand.site_trees
    new = set(folder.glob("*-sites-*.npz")) - before
    out["cached"] = not new
    out["roots"] = int(trees.sites.size)
    out["trees_per_s"] = trees.sites.size / out["trees_s"]
    out["trees_mb"] = trees.nbytes / 1e6
    # This map's file of this tree set (the folder may hold other maps' and site sets').
    saved = site_trees_path(folder, field, trees.sites)
    out["file_mb"] = saved.stat().st_size / 1e6 if saved.is_file() else float("nan")
    out["total_s"] = out["oracle_s"] + out["trees_s"]
    # The fleet scenario's roots (its own bases) may differ: built here too, not timed.
    kw = load_fleet_scenario(fleet)[1]
    uavs = UavConfig(kw["n_uavs"], kw.get("speeds", 1.0), kw.get("bases", "random"))
    use_demand_sites(routes, sites, uavs, cache)
    return out


def measure_loaded(
    name: str, n_sites: int, cache: str, duration: float, num_envs: int, fleets: int
) -> dict[str, Any]:
    """Everything from the cache: the v1 envs on ``name``, single and vector."""
    dispatch, fleet = SCENARIOS[name]
    kwargs = _with_sites(load_scenario(dispatch)[1], n_sites, cache)
    env_id = SCENARIO_IDS[dispatch]
    start = time.perf_counter()
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    out: dict[str, Any] = {"map": name, "load_s": time.perf_counter() - start}
    out["dispatch_single"] = _dispatch_rate(env, duration)
    out["dispatch_vector"] = _dispatch_vector_rate(env_id, kwargs, num_envs, duration)
    _, fleet_kwargs = load_fleet_scenario(fleet)
    fleet_kwargs = _with_sites(fleet_kwargs, n_sites, cache)
    out["fleet_single"] = _fleet_rate(fleet_kwargs, duration)
    out["fleet_vector"] = _fleet_vector_rate(fleet_kwargs, fleets, duration)
    out["fleet_vector_threads"] = _fleet_vector_rate(fleet_kwargs, fleets, duration, None)
    return out


def measure_anywhere(name: str, duration: float) -> dict[str, Any]:
    """The peers: the v0 id (incidents anywhere) and the fleet scenario without sites."""
    dispatch, fleet = SCENARIOS[name]
    kwargs = without_sites(load_scenario(dispatch)[1])
    env = gym.make("uav_dispatch/Dispatch-v0", **kwargs)
    env.reset(seed=0)
    out: dict[str, Any] = {"map": name, "dispatch_single": _dispatch_rate(env, duration)}
    out["fleet_single"] = _fleet_rate(without_sites(load_fleet_scenario(fleet)[1]), duration)
    return out


def measure_small(duration: float, num_envs: int, fleets: int) -> dict[str, Any]:
    """The paper's 60x60 field, the same measurements (Floyd-Warshall tables)."""
    dispatch, fleet = SMALL
    env_id = SCENARIO_IDS[dispatch]
    env = gym.make(env_id)
    env.reset(seed=0)
    _, fleet_kwargs = load_fleet_scenario(fleet)
    return {
        "dispatch_single": _dispatch_rate(env, duration),
        "dispatch_vector": _dispatch_vector_rate(env_id, {}, num_envs, duration),
        "fleet_single": _fleet_rate(fleet_kwargs, duration),
        "fleet_vector": _fleet_vector_rate(fleet_kwargs, fleets, duration),
        "fleet_vector_threads": _fleet_vector_rate(fleet_kwargs, fleets, duration, None),
    }


def _dispatch_rate(env: Any, duration: float) -> float:
    policy = OraclePolicy()
    state: dict[str, Any] = {}

    def decide() -> int:
        if "info" not in state:
            _, state["info"] = env.reset(seed=1)
            policy.reset(env)
        _, _, terminated, truncated, state["info"] = env.step(policy.act(None, state["info"]))
        if terminated or truncated:
            del state["info"]
        return 1

    decide()
    return _rate(decide, duration)


def _dispatch_vector_rate(env_id: str, kwargs: dict[str, Any], n: int, duration: float) -> float:
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    vec.reset(seed=0)
    inner: Any = vec.unwrapped  # DispatchVectorEnv

    def step() -> int:
        vec.step(inner.oracle_actions())
        return n

    step()
    rate = _rate(step, duration)
    vec.close()
    return rate


def _fleet_rate(kwargs: dict[str, Any], duration: float) -> float:
    fleet = fleet_v0.parallel_env(**kwargs)
    flight = OracleFlightPolicy()
    obs: dict[str, Any] = {}

    def fly() -> int:
        if not fleet.agents:
            obs["o"], obs["i"] = fleet.reset(seed=0)
            flight.reset(fleet, 0)
        obs["o"], _, _, _, obs["i"] = fleet.step(flight.act(obs["o"], obs["i"]))
        return 1

    fly()
    return _rate(fly, duration)


def _fleet_vector_rate(
    kwargs: dict[str, Any], n: int, duration: float, parallel: bool | None = False
) -> float | str:
    """Agent-steps per second; ``parallel=False`` by default: on a machine whose cores are
    busy with other work the threaded kernel waits for its threads (measured on Berlin, N = 16,
    K = 20, load 8: 19,700 agent-steps/s threaded against 571,000 serial)."""
    try:
        vec = fleet_v0.vector_env(num_envs=n, parallel=parallel, **kwargs)
    except ValueError as error:  # random bases with sites: no tree for the way home
        return f"refused: {error}"
    vec.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = vec.action_shape
    if vec.discrete:
        space: Any = vec.action_space("uav_0")  # Discrete(17)
        high = int(space.n)
        actions = [rng.integers(0, high, size=shape) for _ in range(64)]
    else:
        actions = [rng.uniform(-1, 1, size=shape).astype(np.float32) for _ in range(64)]
    k = shape[1]
    state = {"i": 0}

    def step() -> int:
        vec.step(actions[state["i"] % 64])
        state["i"] += 1
        return n * k

    step()
    rate = _rate(step, duration)
    vec.close()
    return rate


def run_sites_bench(
    maps: tuple[str, ...], n_sites: int, cache: str | None, duration: float,
    num_envs: int = 64, fleets: int = 16,
) -> dict[str, Any]:  # fmt: skip
    """Every part, each in its own subprocess; the JSON-able results (keys by map)."""
    folder = str(Path(cache) if cache else user_cache_dir())
    module = __name__
    results: dict[str, Any] = {"sites": n_sites, "cache": folder, "load": {}}
    for name in maps:
        print(f"[bench city --sites] {name}: cold ...", flush=True)
        entry: dict[str, Any] = {}
        cold = run_isolated(f"{module}:prepare_cold", {"name": name, "n_sites": n_sites,
                            "cache": folder})  # fmt: skip
        cold["peak_rss_gb"] = cold.pop("process_peak_rss_bytes") / 1e9
        entry["cold"] = cold
        results["load"][f"{name} cold"] = os.getloadavg()[0]
        print(f"[bench city --sites] {name}: loaded ...", flush=True)
        loaded = run_isolated(f"{module}:measure_loaded", {"name": name, "n_sites": n_sites,
                              "cache": folder, "duration": duration, "num_envs": num_envs,
                              "fleets": fleets})  # fmt: skip
        entry.update(loaded)
        entry["peak_rss_gb"] = entry.pop("process_peak_rss_bytes") / 1e9
        results["load"][f"{name} loaded"] = os.getloadavg()[0]
        print(f"[bench city --sites] {name}: incidents anywhere ...", flush=True)
        anywhere = run_isolated(f"{module}:measure_anywhere", {"name": name,
                                "duration": duration})  # fmt: skip
        anywhere.pop("process_peak_rss_bytes")
        entry["anywhere"] = anywhere
        results[name] = entry
    print("[bench city --sites] paper 60x60 ...", flush=True)
    small = run_isolated(f"{module}:measure_small", {"duration": duration, "num_envs": num_envs,
                         "fleets": fleets})  # fmt: skip
    small.pop("process_peak_rss_bytes")
    results["paper_60x60"] = small
    results["num_envs"], results["fleets"] = num_envs, fleets
    results["load_average"] = list(os.getloadavg())
    return results


def _fmt(value: Any, digits: int = 0) -> str:
    if isinstance(value, str):
        return value
    return f"{value:,.{digits}f}"


def sites_markdown(results: dict[str, Any]) -> str:
    """The results as Markdown tables."""
    n, f = results["num_envs"], results["fleets"]
    lines = [
        f"Demand sites: {results['sites']:,} per map (plus the fixed bases), cache "
        f"`{results['cache']}`.",
        "",
        "| map | trees | cold: oracle + trees | trees/s | trees in memory | file | load + reset "
        "| peak RSS |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    maps = [m for m in SCENARIOS if m in results]
    for name in maps:
        r = results[name]
        c = r["cold"]
        cold = "cached" if c.get("cached") else f"{c['oracle_s']:.1f} + {c['trees_s']:.1f} s"
        rate = "-" if c.get("cached") else f"{c['trees_per_s']:.2f}"
        lines.append(
            f"| {name} | {c['roots']:,} | {cold} | {rate} | {c['trees_mb']:.0f} MB "
            f"| {c['file_mb']:.0f} MB | {r['load_s']:.2f} s | {r['peak_rss_gb']:.2f} GB |"
        )
    lines += [
        "",
        f"| env | Dispatch-v0 decisions/s, single | vector N={n} | fleet_v0 steps/s, single "
        f"| vector N={f}, agent-steps/s (serial; default threads) |",
        "|---|---:|---:|---:|---:|",
    ]
    for name in maps:
        r = results[name]
        lines.append(
            f"| {name}, sites | {_fmt(r['dispatch_single'])} | {_fmt(r['dispatch_vector'])} "
            f"| {_fmt(r['fleet_single'])} | {_fmt(r['fleet_vector'])}; "
            f"{_fmt(r['fleet_vector_threads'])} |"
        )
        a = r["anywhere"]
        lines.append(
            f"| {name}, anywhere (v0) | {_fmt(a['dispatch_single'], 1)} | - "
            f"| {_fmt(a['fleet_single'], 1)} | - |"
        )
    s = results["paper_60x60"]
    lines.append(
        f"| paper 60x60 | {_fmt(s['dispatch_single'])} | {_fmt(s['dispatch_vector'])} "
        f"| {_fmt(s['fleet_single'])} | {_fmt(s['fleet_vector'])}; "
        f"{_fmt(s['fleet_vector_threads'])} |"
    )
    lines += ["", "| target | measured | status |", "|---|---|---|"]
    for what, key, limit, unit, at_most in SITE_TARGETS:
        value: Any = results
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        cached = results.get("Berlin_1_256", {}).get("cold", {}).get("cached", False)
        if ".cold." in key and "total_s" in key and cached:
            value = "cached (not measured in this run)"
        if not isinstance(value, (int, float)):
            lines.append(f"| {what} | {value} | not run |")
            continue
        ok = value <= limit if at_most else value >= limit
        sign = "<=" if at_most else ">="
        lines.append(f"| {what} {sign} {limit:,g} {unit} | {value:,.3g} {unit} "
                     f"| {'PASS' if ok else 'FAIL'} |")  # fmt: skip
    load = ", ".join(f"{x:.2f}" for x in results["load_average"])
    lines += ["", f"Load average at the end (1, 5, 15 min): {load}"]
    return "\n".join(lines)
