"""``incidents.sites``: config checks, the incident draw, and both simulators on site trees
against the float64 engine (every ETA, path and next hop a look-up of a site tree)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from uav_dispatch import Oracle, fleet_v0
from uav_dispatch.policies.flight import OracleFlightPolicy, run_episode
from uav_dispatch.sim.config import FieldConfig, IncidentConfig, ScenarioConfig, UavConfig
from uav_dispatch.sim.incidents import IncidentSampler
from uav_dispatch.sim.simulator import DispatchSimulator
from uav_dispatch.world.memory import MemoryLimitError

FIELD = {"kind": "uniform", "params": {"height": 24, "width": 26, "n_obstacles": 110}, "seed": 2}
SITES = {"count": 12, "seed": 4}
F32_RTOL = 2.0**-24 * 1.0001


def _incidents(**overrides: object) -> dict:
    return {"rate": 0.6, "n_incidents": 120, "service_time": 1.0, "sites": SITES, **overrides}


def test_site_config_round_trip_and_forms() -> None:
    config = IncidentConfig(sites={"count": 5, "seed": 1, "weights": "uniform"})
    assert IncidentConfig.from_dict(config.to_dict()) == config
    listed = IncidentConfig(sites=[[0, 0], 7])
    assert listed.sites is not None and listed.sites.cells == ((0, 0), 7)
    assert IncidentConfig().to_dict()["sites"] is None
    with pytest.raises(ValueError, match="exactly one of count and cells"):
        IncidentConfig(sites={"seed": 1})
    with pytest.raises(ValueError, match=r"incidents\.sites\.weights"):
        IncidentConfig(sites={"count": 3, "weights": "nearby"})
    with pytest.raises(TypeError, match=r"incidents\.sites must be a dict"):
        IncidentConfig(sites="everywhere")
    with pytest.raises(ValueError, match=r"unknown incidents.sites key\(s\) \[.radius.\]"):
        IncidentConfig(sites={"count": 3, "radius": 2})


def test_bad_sites_name_the_site_or_the_estimate() -> None:
    field = FieldConfig(**FIELD)
    blocked = int(np.flatnonzero(field.sample().obstacles.ravel())[0])
    row = blocked // 26
    with pytest.raises(ValueError, match=rf"sites.cells\[1\] = cell {blocked} \(row {row}"):
        ScenarioConfig(field=field, incidents={"sites": [0, blocked]})
    with pytest.raises(ValueError, match=r"sites.cells\[0\].*outside"):
        ScenarioConfig(field=field, incidents={"sites": [[30, 0]]})
    with pytest.raises(ValueError, match="more than the"):
        ScenarioConfig(field=field, incidents={"sites": {"count": 10_000}})
    # Refused from the count alone: nothing is drawn or allocated.
    with pytest.raises(MemoryLimitError, match=r"10000000000000 site trees.*needs \d"):
        ScenarioConfig(field=field, incidents={"sites": {"count": 10**13}})
    regenerate = {**FIELD, "regenerate": True}
    with pytest.raises(ValueError, match="need a fixed field"):
        ScenarioConfig(field=regenerate, incidents={"sites": {"count": 3}})


def test_incidents_land_on_sites_with_the_hotspot_weights() -> None:
    field = FieldConfig(**FIELD).sample()
    spot = [int(field.free_cells[40]), 4.0, 1.0]
    config = IncidentConfig(
        n_incidents=4000, background_weight=0.0, hotspots=[spot], sites={"count": 60, "seed": 0}
    )
    sampler = IncidentSampler(field, config)
    assert sampler.sites is not None and sampler.sites.size == 60
    cells = sampler.draw(np.random.default_rng(1)).cells
    r0, c0 = divmod(spot[0], field.width)
    rows, cols = np.divmod(sampler.sites, field.width)
    inside = set(sampler.sites[np.hypot(rows - r0, cols - c0) <= 4.0].tolist())
    assert inside and set(cells.tolist()) == inside  # only sites of the hotspot, all of them
    uniform = IncidentSampler(field, IncidentConfig(n_incidents=4000, sites=SITES))
    counts = np.unique(uniform.draw(np.random.default_rng(2)).cells, return_counts=True)[1]
    assert counts.size == SITES["count"] and counts.min() > 4000 / 12 * 0.7


def test_sampled_futures_land_on_sites_with_the_model_probabilities() -> None:
    # What a planner samples (rollout's futures) is the model the episodes are drawn from:
    # on the sites, with their weights. (It once drew free cells by the sites' weights.)
    field = FieldConfig(**FIELD).sample()
    spot = [int(field.free_cells[40]), 6.0, 3.0]
    config = IncidentConfig(background_weight=1.0, hotspots=[spot], sites={"count": 30, "seed": 5})
    sampler = IncidentSampler(field, config)
    assert sampler.sites is not None
    np.testing.assert_array_equal(sampler.cells, sampler.sites)
    assert sampler.probabilities.shape == (30,) and sampler.probabilities.sum() == pytest.approx(1)
    assert np.ptp(sampler.probabilities) > 0  # the hotspot's sites weigh more
    future = sampler.sample(np.random.default_rng(3), (500, 40))
    assert np.isin(future.cells, sampler.sites).all()
    index = {int(c): i for i, c in enumerate(sampler.sites.tolist())}
    counts = np.bincount([index[int(c)] for c in future.cells.ravel()], minlength=30)
    np.testing.assert_allclose(counts / counts.sum(), sampler.probabilities, atol=0.006)
    drawn = IncidentSampler(field, IncidentConfig(**{**config.to_dict(), "n_incidents": 20_000}))
    counts = np.bincount([index[int(c)] for c in drawn.draw(np.random.default_rng(4)).cells])
    np.testing.assert_allclose(counts / counts.sum(), sampler.probabilities, atol=0.006)
    anywhere = IncidentSampler(field, IncidentConfig(hotspots=[spot]))
    np.testing.assert_array_equal(anywhere.cells, field.free_cells)
    assert np.isin(anywhere.sample(np.random.default_rng(3), (4, 5)).cells, field.free_cells).all()


def test_dispatch_simulator_etas_and_paths_from_site_trees() -> None:
    uavs = UavConfig(n_uavs=4, bases="random", after_service="return")
    sim = DispatchSimulator(FieldConfig(**FIELD), uavs, IncidentConfig(**_incidents()))
    exact = Oracle(sim.field, engine="floyd_warshall", dtype=np.float64)
    assert sim.routes is not None and len(sim.routes.site_trees) == 1
    sim.reset(np.random.default_rng(3))
    assert set(sim.stream.cells.tolist()) <= set(sim.routes.site_trees[0].sites.tolist())
    decisions = 0
    while not sim.done:
        reference = exact.distances_from(sim.uav_cells, sim.incident)
        finite = np.isfinite(reference)
        np.testing.assert_array_equal(np.isfinite(sim._dist), finite)
        gap = np.abs(sim._dist[finite] - reference[finite])
        assert np.all(gap <= F32_RTOL * reference[finite])
        k = int(np.argmin(sim.etas))
        if finite[k]:
            cells, lengths = sim.routes.route(int(sim.uav_cells[k]), sim.incident)
            assert cells[0] == sim.uav_cells[k] and cells[-1] == sim.incident
            assert lengths[-1] == sim._dist[k]
        sim.decide(k)
        decisions += 1
    assert decisions == 120 and sim.metrics()["served"] > 0


def test_dispatch_env_with_sites_pickles_and_continues_identically() -> None:
    env = gym.make(
        "uav_dispatch/Dispatch-v0", field=FIELD, n_uavs=3, incidents=_incidents(n_incidents=40)
    )
    _, info = env.reset(seed=7)
    for _ in range(5):
        _, _, _, _, info = env.step(int(np.argmin(info["etas"])))
    copy = pickle.loads(pickle.dumps(env))
    info_copy = info
    for _ in range(35):
        a = env.step(int(np.argmin(info["etas"])))
        b = copy.step(int(np.argmin(info_copy["etas"])))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
        info, info_copy = a[4], b[4]
    assert a[4]["metrics"] == b[4]["metrics"]


def test_fleet_targets_are_tree_rows() -> None:
    free = FieldConfig(**FIELD).sample().free_cells
    bases = [int(free[0]), int(free[-1]), int(free[100])]
    env = fleet_v0.parallel_env(
        n_uavs=3, field=FIELD, bases=bases, incidents=_incidents(n_incidents=10)
    )
    metrics = run_episode(env, OracleFlightPolicy(), seed=0)
    assert metrics["served"] == 10 and metrics["blocked_moves"] == 0
    sim = env.sim
    exact = Oracle(sim.field, engine="floyd_warshall", dtype=np.float64)
    roots = sorted({*sim.routes.site_trees[0].sites.tolist(), *bases})
    for cell in roots:
        tree = sim.routes.tree(cell)
        assert tree is not None
        column, reference = sim.distance_column(cell), exact.distances_to(cell)
        finite = np.isfinite(reference)
        np.testing.assert_array_equal(np.isfinite(column), finite)
        assert np.all(np.abs(column[finite] - reference[finite]) <= F32_RTOL * reference[finite])
        hops = tree.next_hops(cell)
        for source in free[finite[free]][:40].tolist():
            assert hops[source] == (sim.path(source, cell)[1] if source != cell else cell)
