"""The coverage-aware dispatch rule: its cover term against a brute-force twin, the oracle at
weight 0, options and bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uav_dispatch.envs  # noqa: F401 (registers the envs)
from uav_dispatch.policies.coverage import CoveragePolicy
from uav_dispatch.policies.dispatch import OraclePolicy, make_policy
from uav_dispatch.policies.specs import split_specs
from uav_dispatch.sim.incidents import incident_weights

HOTSPOTS = "uav_dispatch/Dispatch-Hotspots-v0"


def slow_covers(env, info) -> np.ndarray:
    """The expected next response after each choice, cell by cell with oracle.distance."""
    base = env.unwrapped
    oracle, incidents = base.oracle, base.config.incidents
    # The incident model from its definition: the hotspot weights of every free cell, or of
    # the demand sites only.
    weights = incident_weights(base.field, incidents)
    cells = base.field.free_cells
    if incidents.sites is not None:
        sites = incidents.sites.cells_on(base.field)
        weights = weights[np.searchsorted(cells, sites)]
        cells = sites
    t_next = info["time"] + 1.0 / incidents.rate
    k_count = len(info["etas"])
    covers = np.full(k_count, np.inf)
    for k in range(k_count):
        if not math.isfinite(info["etas"][k]):
            continue
        at = list(info["uav_cells"])
        ready = list(info["ready_times"])
        at[k], ready[k] = info["incident"], info["etas"][k] + incidents.service_time
        total = mass = 0.0
        for c, w in zip(cells.tolist(), weights.tolist(), strict=True):
            answers = [
                max(ready[j] - t_next, 0.0) + oracle.distance(at[j], c) / info["speeds"][j]
                for j in range(k_count)
            ]
            if w > 0 and math.isfinite(min(answers)):
                total += w * min(answers)
                mass += w
        covers[k] = total / mass
    return covers


def test_covers_equal_a_brute_force_twin():
    env = gym.make(HOTSPOTS)
    policy = CoveragePolicy()
    obs, info = env.reset(seed=4)
    policy.reset(env, seed=4)
    for step in range(40):
        if step in (0, 26):  # the first decision, and one with busy and returning UAVs
            fast = policy.covers(info)
            np.testing.assert_allclose(fast, slow_covers(env, info), rtol=1e-5)
        obs, _, _, _, info = env.step(policy.act(obs, info))


def test_covers_on_demand_sites_read_the_trees_and_equal_the_twin():
    # Incidents at 25 sites (hotspot-weighted): the next incident is drawn from the sites, and
    # the flight times come from the site trees (float32, hence the tolerance).
    params = {"height": 24, "width": 26, "n_obstacles": 110}
    field = {"kind": "uniform", "params": params, "seed": 2}
    incidents = {
        "rate": 0.6, "n_incidents": 60, "service_time": 1.0, "background_weight": 1.0,
        "hotspots": [[300, 6.0, 4.0]], "sites": {"count": 25, "seed": 4},
    }  # fmt: skip
    env = gym.make("uav_dispatch/Dispatch-v0", field=field, n_uavs=4, incidents=incidents)
    policy = CoveragePolicy()
    obs, info = env.reset(seed=2)
    policy.reset(env, seed=2)
    assert policy._site_rows is not None and policy.points.size == 25
    differ = 0
    for step in range(50):
        if step in (0, 12, 37):
            np.testing.assert_allclose(policy.covers(info), slow_covers(env, info), rtol=1e-6)
        choice = policy.act(obs, info)
        differ += choice != OraclePolicy().act(obs, info)
        obs, _, _, _, info = env.step(choice)
    assert differ > 0


@pytest.mark.parametrize("env_id", [HOTSPOTS, "uav_dispatch/Dispatch-Tiny-v0"])
def test_weight_zero_is_the_oracle_and_positive_weight_differs(env_id):
    env = gym.make(env_id)
    zero, oracle, weighted = CoveragePolicy(weight=0.0), OraclePolicy(), CoveragePolicy()
    obs, info = env.reset(seed=1)
    for policy in (zero, oracle, weighted):
        policy.reset(env, seed=1)
    differ = 0
    done = False
    while not done:
        choice = oracle.act(obs, info)
        assert zero.act(obs, info) == choice
        differ += weighted.act(obs, info) != choice
        obs, _, terminated, truncated, info = env.step(choice)
        done = terminated or truncated
    if env_id == HOTSPOTS:
        assert differ > 0


def test_only_reachable_uavs_are_chosen():
    env = gym.make(HOTSPOTS)
    policy = CoveragePolicy(weight=50.0)
    obs, info = env.reset(seed=0)
    policy.reset(env, seed=0)
    info = {**info, "etas": np.where(np.arange(5) == 3, info["etas"], np.inf)}
    assert policy.act(obs, info) == 3
    assert np.isinf(policy.covers(info)[[0, 1, 2, 4]]).all()


def test_specs_and_bad_input():
    assert make_policy("coverage").weight == 2.0
    policy = make_policy("coverage:weight=0.5")
    assert policy.weight == 0.5 and policy.name == "coverage:weight=0.5"
    assert split_specs("oracle, rollout:M=8,H=10,coverage:weight=1,random") == [
        "oracle", "rollout:M=8,H=10", "coverage:weight=1", "random",
    ]  # fmt: skip
    for spec, message in [
        ("coverage:weight=-1", "weight must be finite and >= 0"),
        ("coverage:weight=nan", "finite"),
        ("coverage:weight=x", "must be a number"),
        ("coverage:w=1", "bad option 'w=1'"),
        ("coverage:weight=1,weight=2", "given twice"),
    ]:
        with pytest.raises(ValueError, match=message):
            make_policy(spec)
    with pytest.raises(TypeError, match="number"):
        CoveragePolicy(weight=True)
    with pytest.raises(ValueError, match="coverage"):
        make_policy("nope")
