"""``uav_dispatch.fleet_v0``: PettingZoo API, determinism, exact blocking, the oracle flight
policy, rewards, bad input, rendering, pickling, configs and an SB3 training smoke test."""

from __future__ import annotations

import math
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test

from uav_dispatch import fleet_v0
from uav_dispatch.envs.fleet_config import FleetEnvConfig
from uav_dispatch.envs.registry import PARALLEL_ENVS, without_sites
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.policies.dispatch import NearestIdlePolicy, OraclePolicy
from uav_dispatch.policies.flight import (
    OracleFlightPolicy,
    RandomFlightPolicy,
    StraightLineFlightPolicy,
    run_episode,
)
from uav_dispatch.sim import flight
from uav_dispatch.sim.flight import LATTICE, segment_blocked_reference
from uav_dispatch.sim.scenario_files import SCENARIOS_DIR

CONFIGS = SCENARIOS_DIR / "fleet"
SMALL = {
    "field": {"kind": "uniform", "params": {"height": 8, "width": 8, "n_obstacles": 10}},
    "n_uavs": 3,
    "incidents": {"rate": 0.5, "n_incidents": 6, "service_time": 0.5},
    "max_cycles": 120,
}
VARIANTS = {
    "continuous": {},
    "discrete": {"action_type": "discrete"},
    "small_patch": {"patch_size": 1, "n_neighbors": 0, "waypoint_obs": False},
    "separation": {"min_separation": 1.0, "n_neighbors": 4, "speeds": [1.0, 2.0, 0.5]},
    "regenerated_field": {
        "field": {"kind": "rooms", "params": {"height": 10, "width": 10}, "regenerate": True}
    },
}
#: Diagonal obstacles touching at corners: diagonal moves meet corners exactly.
CORNERS = """
    .....
    .@.@.
    ..@..
    .@.@.
    .....
"""


def make(**overrides) -> fleet_v0.FleetEnv:
    return fleet_v0.parallel_env(**{**SMALL, **overrides})


# ---------------------------------------------------------------------- PettingZoo API
@pytest.mark.parametrize("variant", VARIANTS)
def test_parallel_api(variant: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(make(**VARIANTS[variant]), num_cycles=150)


@pytest.mark.parametrize("variant", ["continuous", "discrete", "separation"])
def test_aec_api(variant: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        api_test(fleet_v0.env(**{**SMALL, **VARIANTS[variant]}), num_cycles=150)


def test_spaces_are_cached_and_the_layout_is_documented() -> None:
    env = make(patch_size=3, n_neighbors=2)
    assert env.observation_space("uav_1") is env.observation_space("uav_1")
    assert env.action_space("uav_0") is env.action_space("uav_0")
    assert env.observation_space("uav_0").shape == (12 + 2 + 9 + 6,)
    with pytest.raises(ValueError, match="unknown agent 'uav_9'"):
        env.observation_space("uav_9")
    raw = fleet_v0.raw_env(**SMALL)
    assert raw.unwrapped is not raw and isinstance(raw.unwrapped, fleet_v0.FleetEnv)


def test_observation_features_on_a_hand_made_map() -> None:
    env = fleet_v0.parallel_env(
        field={"kind": "ascii", "ascii": "....\n.@..\n...."},
        n_uavs=2,
        bases=[[0, 0], [2, 3]],
        patch_size=3,
        n_neighbors=2,
    )
    obs, _ = env.reset(seed=0)
    o = obs["uav_0"]
    np.testing.assert_allclose(o[:4], [0.5 / 4, 0.5 / 3, 0.5, 0.5])
    assert o[4:6].tolist() == [0, 0] and o[6] == 1 and o[7:12].tolist() == [0, 0, 0, 0, 0]
    assert o[12:14].tolist() == [0, 0]  # at home: the waypoint is where it is
    # 3 x 3 patch around (0, 0): the row above and the column left are outside.
    assert o[14:23].tolist() == [1, 1, 1, 1, 0, 0, 1, 0, 1]
    np.testing.assert_allclose(o[23:], [3 / 4, 2 / 4, 1, 0, 0, 0])  # one neighbour, padded


# ---------------------------------------------------------------------- determinism
def _trace(env, seed: int, episodes: int = 2) -> list:
    rng = np.random.default_rng(seed + 1)
    out = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed if episode == 0 else None)
        out.append([o.copy() for o in obs.values()])
        while env.agents:
            values = rng.uniform(-1, 1, (len(env.agents), 2)).astype(np.float32)
            actions = dict(zip(env.agents, values, strict=True))
            obs, rew, term, trunc, infos = env.step(actions)
            out.append(([o.copy() for o in obs.values()], rew, term, trunc))
        out.append(next(iter(infos.values()))["metrics"])
    return out


def test_whole_episodes_are_deterministic() -> None:
    kwargs = {**SMALL, "min_separation": 0.8, "max_cycles": 200}
    a = _trace(fleet_v0.parallel_env(**kwargs), seed=7)
    b = _trace(fleet_v0.parallel_env(**kwargs), seed=7)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_equal(x, y)
    c = _trace(fleet_v0.parallel_env(**kwargs), seed=8)
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(a[1:5], c[1:5], strict=True))


def test_oracle_episodes_are_deterministic_and_never_touch_global_random_state() -> None:
    state = np.random.get_state()
    env = make(max_cycles=400)
    first = run_episode(env, OracleFlightPolicy(), seed=3)
    second = run_episode(make(max_cycles=400), OracleFlightPolicy(), seed=3)
    assert first == second
    assert np.array_equal(np.random.get_state()[1], state[1])


# ---------------------------------------------------------------------- exact blocking
actions_2d = st.tuples(
    st.one_of(st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0]), st.floats(-1, 1)),
    st.one_of(st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0]), st.floats(-1, 1)),
)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    steps=st.lists(st.lists(actions_2d, min_size=3, max_size=3), min_size=5, max_size=40),
    dt=st.sampled_from([0.5, 1.0, 0.37]),
)
def test_made_moves_are_clear_and_blocked_moves_really_touch(seed, steps, dt) -> None:
    env = fleet_v0.parallel_env(
        field={"kind": "ascii", "ascii": CORNERS}, n_uavs=3, dt=dt, min_separation=0.5
    )
    env.reset(seed=seed)
    obstacles, sim = env.field.obstacles, env.sim
    for step in steps:
        if not env.agents:
            break
        before = sim.pos.copy()
        env.step(dict(zip(env.agents, np.array(step, np.float32), strict=True)))
        for k in range(3):
            moved = not np.array_equal(before[k], sim.pos[k])
            if sim.motion[k, 1]:  # blocked: the requested segment meets an obstacle or border
                assert not moved and segment_blocked_reference(
                    obstacles, *before[k], *sim.request[k]
                )
            elif moved:
                assert np.array_equal(sim.pos[k], sim.request[k])
                assert not segment_blocked_reference(obstacles, *before[k], *sim.pos[k])
        rows, cols = sim.pos[:, 1] // LATTICE, sim.pos[:, 0] // LATTICE
        assert not obstacles[rows, cols].any()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), headings=st.lists(st.integers(0, 16), min_size=30, max_size=30))
def test_discrete_moves_are_checked_exactly_too(seed, headings) -> None:
    env = fleet_v0.parallel_env(
        field={"kind": "ascii", "ascii": CORNERS}, n_uavs=1, action_type="discrete"
    )
    env.reset(seed=seed)
    sim = env.sim
    for heading in headings:
        before = sim.pos[0].copy()
        env.step({"uav_0": np.int64(heading)})
        segment = (*before, *sim.request[0])
        assert bool(sim.motion[0, 1]) == segment_blocked_reference(env.field.obstacles, *segment)


# ---------------------------------------------------------------------- oracle flight
ORACLE_FIELDS = {
    "uniform": {
        "field": {"kind": "uniform", "params": {"height": 16, "width": 16, "n_obstacles": 60}}
    },
    "city": {"field": {"kind": "city", "params": {"height": 20, "width": 20}, "seed": 1}},
    "rooms_stay": {
        "field": {"kind": "rooms", "params": {"height": 16, "width": 16}, "seed": 2},
        "after_service": "stay",
        "speeds": [1.0, 1.7, 0.6],
        "dt": 0.3,
    },
    "walled_off": {
        "field": {"kind": "ascii", "ascii": "....@...\n....@...\n....@...\n....@..."},
        "bases": [0, 1, 2],
        "incidents": {"rate": 1.0, "n_incidents": 12, "service_time": 0.0},
    },
}


@pytest.mark.parametrize("name", ORACLE_FIELDS)
def test_oracle_flight_reaches_every_reachable_incident_along_the_planner(name: str) -> None:
    kwargs = {**SMALL, "incidents": {"rate": 0.4, "n_incidents": 15}, "max_cycles": 3000}
    env = fleet_v0.parallel_env(**{**kwargs, **ORACLE_FIELDS[name]})
    for seed in (0, 1):
        metrics = run_episode(env, OracleFlightPolicy(), seed=seed)
        sim = env.sim
        components = env.field.components
        reachable = np.isin(components[sim.stream.cells], components[sim.bases])
        assert metrics["served"] == reachable.sum() and metrics["unfinished"] == 0
        assert metrics["dropped"] == (~reachable).sum()
        assert metrics["blocked_moves"] == 0
        flown, planned, residual = (
            np.array(metrics[k]) for k in ("leg_flown", "leg_planner", "leg_residual")
        )
        np.testing.assert_allclose(flown + residual, planned, rtol=1e-5, atol=1e-5)
        assert (residual <= env.config.arrival_radius + 1e-9).all()
    if name == "walled_off":
        assert metrics["dropped"] > 0


def test_oracle_flight_from_off_centre_positions_first_reaches_a_visible_centre() -> None:
    env = make(
        field={"kind": "city", "params": {"height": 16, "width": 16}, "seed": 4},
        max_cycles=2000,
        incidents={"rate": 0.3, "n_incidents": 10},
    )
    observations, infos = env.reset(seed=5)
    wander = RandomFlightPolicy(seed=0)
    wander.reset(env)
    for _ in range(15):
        observations, _, _, _, infos = env.step(wander.act(observations, infos))
    sim, oracle = env.sim, OracleFlightPolicy()
    oracle.reset(env)
    assert (sim.pos % LATTICE != LATTICE // 2).any()  # they are off the centres now
    for k in range(3):
        waypoints = oracle.plan(k)
        first = waypoints[0]
        assert not segment_blocked_reference(env.field.obstacles, *sim.pos[k], *first)
        length = math.hypot(*(first - sim.pos[k])) / LATTICE
        column = env.oracle.distances_to(int(sim.targets[k]))
        start = int(first[1] // LATTICE * env.field.width + first[0] // LATTICE)
        assert length + column[start] == pytest.approx(sim.phi[k], rel=1e-9)
    blocked_before = sim.totals[:, 2].copy()
    while env.agents:
        observations, _, _, _, infos = env.step(oracle.act(observations, infos))
    assert np.array_equal(sim.totals[:, 2], blocked_before)
    assert infos["uav_0"]["metrics"]["unfinished"] == 0


def test_waypoint_feature_follows_the_planner() -> None:
    env = make(field={"kind": "city", "params": {"height": 16, "width": 16}, "seed": 4})
    observations, infos = env.reset(seed=1)
    policy = OracleFlightPolicy()
    policy.reset(env)
    sim, width = env.sim, env.field.width
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
        for k, agent in enumerate(env.possible_agents):
            w, target = int(sim.waypoint[k]), int(sim.targets[k])
            centre = np.array([w % width, w // width]) * LATTICE + LATTICE // 2
            assert not segment_blocked_reference(env.field.obstacles, *sim.pos[k], *centre)
            while w != target:  # the waypoint lies on a planner path to the target
                w = int(sim.hops[k, w])
                assert w >= 0
            delta = (centre - sim.pos[k]) / LATTICE
            expected = delta / max(1.0, float(np.hypot(*delta)))
            np.testing.assert_allclose(observations[agent][12:14], expected, atol=1e-6)


def test_straight_line_flight_gets_blocked_where_the_oracle_does_not() -> None:
    env = make(field={"kind": "city", "params": {"height": 16, "width": 16}, "seed": 4})
    assert run_episode(env, StraightLineFlightPolicy(), seed=0)["blocked_moves"] > 0


# ---------------------------------------------------------------------- rewards
def test_shaping_telescopes_to_zero_and_bonuses_count_arrivals() -> None:
    kwargs = {**SMALL, "gamma": 1.0, "blocked_penalty": 0.0, "max_cycles": 1000}
    env = fleet_v0.parallel_env(**kwargs, arrival_bonus=0.0)
    observations, infos = env.reset(seed=2)
    policy = OracleFlightPolicy()
    policy.reset(env)
    totals = dict.fromkeys(env.agents, 0.0)
    while env.agents:
        observations, rewards, terms, _, infos = env.step(policy.act(observations, infos))
        for agent, reward in rewards.items():
            totals[agent] += reward
    assert all(terms.values())  # terminal potential 0 and a start at home: sum Phi-steps = 0
    np.testing.assert_allclose(list(totals.values()), 0.0, atol=1e-6)


def test_blocked_moves_and_conflicts_are_penalised() -> None:
    env = fleet_v0.parallel_env(
        field={"kind": "ascii", "ascii": "...\n..."},
        n_uavs=2,
        bases=[0, 1],
        min_separation=1.5,
        blocked_penalty=2.0,
        conflict_penalty=3.0,
        gamma=1.0,
    )
    env.reset(seed=0)
    _, rewards, *_ = env.step(
        {"uav_0": np.array([-1, 0], np.float32), "uav_1": np.array([0, 0], np.float32)}
    )
    # uav_0 hits the border (blocked); both are 1 cell apart (< 1.5): in conflict.
    assert rewards == {"uav_0": -5.0, "uav_1": -3.0}


# ---------------------------------------------------------------------- dispatchers
def test_dispatch_policies_from_baselines_plug_in() -> None:
    default = run_episode(make(max_cycles=600), OracleFlightPolicy(), seed=4)
    env = make(max_cycles=600, dispatcher=OraclePolicy())
    assert run_episode(env, OracleFlightPolicy(), seed=4) == default  # the same rule
    for dispatcher in (NearestIdlePolicy(), lambda info: 2):
        env = make(max_cycles=600, dispatcher=dispatcher)
        metrics = run_episode(env, OracleFlightPolicy(), seed=4)
        assert metrics["served"] + metrics["dropped"] == metrics["n_incidents"]
    assert set(env.sim.inc_uav[env.sim.inc_uav >= 0].tolist()) == {2}  # the lambda's choice


def test_dispatcher_sees_the_dispatch_env_keys() -> None:
    seen = []

    def spy(info):
        seen.append(info)
        return int(np.argmin(info["etas"]))

    run_episode(make(max_cycles=300, dispatcher=spy), OracleFlightPolicy(), seed=0)
    keys = {"etas", "action_mask", "incident", "uav_cells", "ready_times", "speeds", "time", "idle"}
    assert seen and all(info.keys() == keys for info in seen)
    assert all((info["ready_times"] >= info["time"]).all() for info in seen)


# ---------------------------------------------------------------------- bad input
BAD_ACTIONS = [
    ({"uav_0": np.zeros(3, np.float32)}, ValueError, r"actions\['uav_0'\] must have shape \(2,\)"),
    ({"uav_0": np.array([np.nan, 0], np.float32)}, ValueError, "not finite"),
    ({"uav_0": np.array([1.5, 0], np.float32)}, ValueError, r"outside Box\(-1, 1"),
    ({"uav_0": "north"}, TypeError, "numeric array"),
    ({"uav_7": np.zeros(2, np.float32)}, ValueError, r"unknown agent\(s\) \['uav_7'\]"),
]


@pytest.mark.parametrize(("patch", "error", "match"), BAD_ACTIONS)
def test_bad_actions_raise_naming_the_agent(patch, error, match) -> None:
    env = make()
    env.reset(seed=0)
    actions = {a: np.zeros(2, np.float32) for a in env.agents}
    actions.update(patch)
    with pytest.raises(error, match=match):
        env.step(actions)


def test_bad_discrete_actions_and_missing_agents() -> None:
    env = make(action_type="discrete")
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"actions\['uav_1'\] must be an integer heading"):
        env.step({"uav_0": 0, "uav_1": 1.0, "uav_2": 0})
    with pytest.raises(ValueError, match=r"actions\['uav_2'\]=17 is outside Discrete\(17\)"):
        env.step({"uav_0": 0, "uav_1": 0, "uav_2": 17})
    with pytest.raises(ValueError, match=r"missing actions for agent\(s\) \['uav_2'\]"):
        env.step({"uav_0": 0, "uav_1": 0})
    with pytest.raises(TypeError, match="actions must be a dict"):
        env.step([0, 0, 0])


def test_stepping_outside_an_episode_raises() -> None:
    env = make(max_cycles=1)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({})
    env.reset(seed=0)
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert env.agents == []
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step({})


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_uav": 3}, ValueError, r"unknown FleetEnvConfig key\(s\) \['n_uav'\]"),
        ({"incidents": {"rate": -1.0}}, ValueError, "incidents.rate must be > 0"),
        ({"n_uavs": 0}, ValueError, "n_uavs must be >= 1"),
        ({"dt": 0.0}, ValueError, "dt must be > 0"),
        ({"patch_size": 4}, ValueError, "patch_size must be odd"),
        ({"action_type": "joystick"}, ValueError, "action_type must be one of"),
        ({"gamma": 1.5}, ValueError, r"gamma must be in \(0, 1\]"),
        ({"speeds": [1.0, float("inf"), 1.0]}, ValueError, r"speeds\[1\] must be finite"),
        ({"arrival_radius": 0}, ValueError, "arrival_radius must be > 0"),
        ({"waypoint_obs": 1}, TypeError, "waypoint_obs must be true or false"),
        (
            {"field": {"kind": "ascii", "ascii": "....\n...."}, "bases": [0, 1, 99]},
            ValueError,
            r"bases\[2\]=99 is outside the 2x4 field",
        ),
        ({"render_mode": "ascii"}, ValueError, "render_mode must be one of"),
        ({"dispatcher": 3}, TypeError, "dispatcher must have an act"),
        ({"config": "tiny"}, TypeError, "config must be a FleetEnvConfig or a dict"),
    ],
)
def test_bad_configs_raise_naming_the_key(kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        make(**kwargs)


def test_a_dispatcher_returning_nonsense_is_named() -> None:
    env = make(dispatcher=lambda info: 99, incidents={"rate": 5.0, "n_incidents": 3})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"returned UAV 99: expected 0\.\.2"):
        for _ in range(20):
            env.step({a: np.zeros(2, np.float32) for a in env.agents})


# ---------------------------------------------------------------------- rendering, pickling
def test_render_modes() -> None:
    env = make(render_mode="rgb_array", render_size=(96, 80))
    env.reset(seed=0)
    env.step({a: np.ones(2, np.float32) for a in env.agents})
    frame = env.render()
    assert frame.shape == (80, 96, 3) and frame.dtype == np.uint8
    human = make(render_mode="human", render_size=(64, 64))  # headless: shows nothing, runs
    human.reset(seed=0)
    human.step({a: np.zeros(2, np.float32) for a in human.agents})
    human.close()
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert make().render() is None


def test_pickled_env_continues_identically() -> None:
    env = make()
    env.reset(seed=1)
    actions = {a: np.array([0.5, -0.25], np.float32) for a in env.agents}
    for _ in range(5):
        env.step(actions)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        a, b = env.step(actions), clone.step(actions)
        np.testing.assert_equal(a[:4], b[:4])


# ---------------------------------------------------------------------- registry and configs
def test_registry_lists_the_fleet_env_module() -> None:
    import importlib

    assert PARALLEL_ENVS == {"uav_dispatch/Fleet-v0": "uav_dispatch.fleet_v0"}
    module = importlib.import_module(PARALLEL_ENVS["uav_dispatch/Fleet-v0"])
    assert module is fleet_v0 and {"env", "parallel_env", "raw_env"} <= set(module.__all__)


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.stem)
def test_fleet_scenario_files_load(path: Path) -> None:
    env_id, kwargs = load_fleet_scenario(path)
    assert env_id in PARALLEL_ENVS
    config = FleetEnvConfig.from_dict(kwargs)
    assert FleetEnvConfig.from_dict(config.to_dict()) == config


def test_scenario_file_errors_name_the_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("kwargs:\n  n_uavs: 2\n  speed: 3\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"bad.yaml: unknown FleetEnvConfig key\(s\) \['speed'\]"):
        load_fleet_scenario(bad)


# ---------------------------------------------------------------------- training smoke test
def test_ppo_trains_through_supersuit_vector_envs() -> None:
    supersuit = pytest.importorskip("supersuit")
    sb3 = pytest.importorskip("stable_baselines3")
    env = make(n_uavs=2, max_cycles=64, incidents={"rate": 0.5, "n_incidents": 4})
    vec = supersuit.pettingzoo_env_to_vec_env_v1(env)
    vec = supersuit.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    # PPO(seed=...) would call vec.seed(), which SuperSuit's ConcatVecEnv lacks: seed the
    # envs through their reset instead (learn() then resets them unseeded, continuing).
    vec.venv.reset(seed=0)
    model = sb3.PPO(
        "MlpPolicy",
        vec,
        n_steps=128,
        batch_size=128,
        n_epochs=2,
        device="cpu",
        policy_kwargs={"net_arch": [32]},
    )
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (4, 2) and np.isfinite(action).all()
    vec.close()


@pytest.mark.slow  # prepares the oracle of a 256x256 map
@pytest.mark.parametrize("sites", [None, 16], ids=["anywhere", "16-sites"])
@pytest.mark.parametrize("name", ["fleet/berlin", "fleet/paris", "fleet/den520d"])
def test_city_map_fleet_scenarios_pass_the_parallel_api_test(name: str, sites: int | None) -> None:
    _, kwargs = load_fleet_scenario(name)
    # The shipped 2,000 site trees are the benchmark's (minutes of CPU): a few sites here.
    kwargs = without_sites(kwargs)
    if sites is not None:
        kwargs["incidents"]["sites"] = {"count": sites, "seed": 0}
    env = fleet_v0.parallel_env(**kwargs)
    parallel_api_test(env, num_cycles=60)
    # With velocity commands the oracle flight policy flies its legs without a blocked move
    # (with 16 headings it only approximates the planner's segments).
    observations, infos = env.reset(seed=0)
    policy = OracleFlightPolicy()
    policy.reset(env, 0)
    for _ in range(400):
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
    sim = env.unwrapped.sim
    assert sim.totals[:, flight.FLOWN].sum() > 0
    if env.unwrapped.config.action_type == "continuous":
        assert sim.totals[:, flight.BLOCKED_MOVES].sum() == 0
