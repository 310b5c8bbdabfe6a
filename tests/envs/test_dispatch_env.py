"""Tests of ``uav_dispatch/Dispatch-v0``: API checks, determinism, oracle semantics, configs."""

from __future__ import annotations

import ast
import importlib.util
import pickle
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uav_dispatch
from uav_dispatch import Field
from uav_dispatch.envs import ENV_IDS, ENV_SPECS, DispatchConfig, DispatchEnv, load_scenario
from uav_dispatch.envs.registry import ANYWHERE_IDS, CITY_IDS, SCENARIO_IDS, SITE_IDS, without_sites
from uav_dispatch.sim.scenario_files import SCENARIOS_DIR

CONFIGS_DIR = SCENARIOS_DIR
CONFIGS = sorted(CONFIGS_DIR.glob("*.yaml"))
TINY = CONFIGS_DIR / "tiny.yaml"
INFO_KEYS = {
    "etas",
    "action_mask",
    "incident",
    "uav_cells",
    "ready_times",
    "speeds",
    "time",
    "idle",
}
METRIC_KEYS = {
    "response_times",
    "mean_response_time",
    "p50_response_time",
    "p90_response_time",
    "served",
    "dropped",
    "n_incidents",
}
HAS_RENDER = importlib.util.find_spec("uav_dispatch.render") is not None


def _env_id_params() -> list:
    """Every registered id (each shipped scenario has one); the city maps in the slow tier,
    the demand-site ones (2,000 trees each: minutes of CPU) in a test of their own below."""
    slow = pytest.mark.slow  # seconds to prepare each city map's oracle
    ids = [i for i in ENV_IDS if i not in SITE_IDS]
    return [pytest.param(i, id=i, marks=[slow] if i in CITY_IDS else []) for i in ids]


def _make_cases() -> list:
    return [pytest.param(*p.values, {}, id=p.id, marks=p.marks) for p in _env_id_params()]


def _oracle(info: dict) -> int:
    return int(np.argmin(info["etas"]))


def _straight_line(env: gym.Env, info: dict) -> int:
    """Nearest UAV by straight-line distance between cell centres (ignores obstacles)."""
    width = env.unwrapped.field.width
    rows, cols = np.divmod(info["uav_cells"], width)
    row, col = divmod(info["incident"], width)
    return int(np.argmin(info["ready_times"] + np.hypot(rows - row, cols - col) / info["speeds"]))


def _episode(env: gym.Env, seed: int, policy) -> tuple[list, dict]:
    obs, info = env.reset(seed=seed)
    trace, done = [(obs, None, info)], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(info))
        trace.append((obs, reward, info))
        done = terminated or truncated
    return trace, info.get("metrics", {})


# ---------------------------------------------------------------------- API checkers
@pytest.mark.parametrize(("env_id", "kwargs"), _make_cases())
def test_gymnasium_and_sb3_env_checkers(env_id: str, kwargs: dict):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    # Made outside the strict block: gymnasium.make warns that a v0 city id has a v1 (kept on
    # purpose: the v0 ids keep incidents anywhere); the checkers must raise no warning.
    env, twin = gym.make(env_id, **kwargs), gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=not HAS_RENDER)
        sb3_check_env(twin.unwrapped, warn=True)
    env.close()
    twin.close()


def test_obstacle_image_observation_passes_the_checkers():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ENV_IDS[0], obstacle_image=True, image_scale=4, oracle_features=False)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Dict)
    assert space["image"].shape == (3, 40, 40) and space["image"].dtype == np.uint8
    assert space["vector"].shape == (3 * 5 + 3,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    obs, info = env.reset(seed=0)
    image = obs["image"]
    field = env.unwrapped.field
    np.testing.assert_array_equal(image[0, ::4, ::4] == 255, field.obstacles)
    row, col = divmod(info["incident"], field.width)
    assert image[2, row * 4, col * 4] == 255 and image[2].sum() == 255 * 16


def test_registry_table_matches_gymnasium_and_env_modules():
    assert tuple(spec["id"] for spec in ENV_SPECS) == ENV_IDS
    for env_id in ENV_IDS:
        assert env_id in gym.registry and env_id.startswith("uav_dispatch/")
        assert gym.spec(env_id).max_episode_steps is not None
    env = gym.make("uav_dispatch:uav_dispatch/Dispatch-v0")
    assert isinstance(env.unwrapped, DispatchEnv)
    # Every gymnasium.Env class in envs/*_env.py has a row, and every row points at one.
    gym_classes = set()
    for path in Path(uav_dispatch.envs.__file__).parent.glob("*_env.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            bases = [ast.unparse(b) for b in getattr(node, "bases", [])]
            if isinstance(node, ast.ClassDef) and {"gym.Env", "gymnasium.Env"} & set(bases):
                gym_classes.add(f"uav_dispatch.envs.{path.stem}:{node.name}")
    assert gym_classes == {spec["entry_point"] for spec in ENV_SPECS}


def test_every_shipped_dispatch_scenario_is_registered_with_its_kwargs():
    assert sorted(SCENARIO_IDS) == sorted(p.stem for p in CONFIGS)
    for name, env_id in SCENARIO_IDS.items():
        file_id, kwargs = load_scenario(name)
        spec = gym.spec(env_id)
        assert file_id == "uav_dispatch/Dispatch-v0" and spec.kwargs == kwargs
        # One step per incident: the time limit never cuts the scenario's stream short.
        assert spec.max_episode_steps >= kwargs["incidents"]["n_incidents"]
        # Every registered config is valid (cheap: no site tree is built here).
        DispatchConfig.from_dict(kwargs)
    # The v0 city ids: the same scenario with incidents anywhere, no cache folder.
    for name, env_id in ANYWHERE_IDS.items():
        kwargs = gym.spec(env_id).kwargs
        assert "sites" not in kwargs["incidents"] and "oracle_cache" not in kwargs["field"]
        assert kwargs == without_sites(load_scenario(name)[1])
        assert gym.spec(SCENARIO_IDS[name]).kwargs["incidents"]["sites"]["count"] == 2000


@pytest.mark.slow  # prepares the oracle of each 256x256 map
@pytest.mark.parametrize("env_id", SITE_IDS)
def test_city_site_ids_with_a_few_sites_pass_the_checkers(env_id: str):
    kwargs = gym.spec(env_id).kwargs
    incidents = {**kwargs["incidents"], "sites": {"count": 12, "seed": 0}}
    env = gym.make(env_id, incidents=incidents)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    runs = [_episode(gym.make(env_id, incidents=incidents), seed, _oracle)[0] for seed in (3, 3)]
    _assert_same_trace(runs[0], runs[1])


# ---------------------------------------------------------------------- determinism
def _assert_same_trace(a: list, b: list) -> None:
    assert len(a) == len(b)
    for (obs_a, rew_a, info_a), (obs_b, rew_b, info_b) in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert rew_a == rew_b
        assert info_a.keys() == info_b.keys()
        for key in info_a:
            np.testing.assert_equal(info_a[key], info_b[key])


@pytest.mark.parametrize("env_id", _env_id_params())
def test_same_seed_same_trajectory_different_seed_differs(env_id: str):
    runs = []
    for seed in (7, 7, 8):
        counter = iter(range(10**6))
        runs.append(
            _episode(gym.make(env_id), seed, lambda info, c=counter: next(c) % len(info["etas"]))[0]
        )
    _assert_same_trace(runs[0], runs[1])
    assert not np.array_equal(runs[0][0][0], runs[2][0][0])


def test_golden_episode_of_the_tiny_scenario():
    # Pins the random streams (bases, incidents) and the simulation: a change shows up here.
    env_id, kwargs = load_scenario(TINY)
    env = gym.make(env_id, **kwargs)
    trace, metrics = _episode(env, 0, _oracle)
    assert env.unwrapped.sim.timelines.bases.tolist() == [11, 31]
    first = [(round(info["time"], 6), info["incident"]) for _, _, info in trace[:4]]
    assert first == [(2.612458, 3), (5.617875, 55), (7.921542, 55), (10.895349, 40)]
    assert metrics["mean_response_time"] == pytest.approx(2.674059241104806, rel=1e-9)
    assert metrics["assigned_per_uav"] == [4, 6] and metrics["served"] == 10


def test_incident_sequence_is_the_same_under_different_policies():
    env_id, kwargs = load_scenario(TINY)
    env = gym.make(env_id, **kwargs)
    sequences = []
    for policy in (_oracle, lambda info: 0, lambda info: int(info["incident"]) % 2):
        trace, _ = _episode(env, 3, policy)
        sequences.append([(info["time"], info["incident"]) for _, _, info in trace])
    assert sequences[0] == sequences[1] == sequences[2]


def test_pickled_env_continues_identically():
    env_id, kwargs = load_scenario(TINY)
    env = gym.make(env_id, **kwargs)
    _, info = env.reset(seed=5)
    for _ in range(4):
        _, _, _, _, info = env.step(_oracle(info))
    copy = pickle.loads(pickle.dumps(env))
    info_copy = info
    done = False
    while not done:
        a = env.step(_oracle(info))
        b = copy.step(_oracle(info_copy))
        _assert_same_trace([(a[0], a[1], a[4])], [(b[0], b[1], b[4])])
        info, info_copy, done = a[4], b[4], a[2] or a[3]
    assert a[4]["metrics"] == b[4]["metrics"]


# ---------------------------------------------------------------------- oracle semantics
@pytest.mark.parametrize("name", ["paper_10x10", "city"])
def test_info_etas_are_ready_plus_planner_distance_over_speed(name: str):
    env_id, kwargs = load_scenario(CONFIGS_DIR / f"{name}.yaml")
    env = gym.make(env_id, **kwargs)
    oracle = env.unwrapped.oracle
    trace, metrics = _episode(env, 0, _oracle)
    first = trace[0][2]
    assert first["idle"].all()
    distance = np.array([oracle.distance(int(c), first["incident"]) for c in first["uav_cells"]])
    assert _oracle(first) == int(np.argmin(distance / first["speeds"]))
    for _, _, info in trace[:-1]:
        assert info.keys() >= INFO_KEYS
        cells, target = info["uav_cells"], info["incident"]
        distance = np.array([oracle.distance(int(c), target) for c in cells])
        np.testing.assert_array_equal(info["etas"], info["ready_times"] + distance / info["speeds"])
        np.testing.assert_array_equal(info["action_mask"], np.isfinite(info["etas"]))
        np.testing.assert_array_equal(info["idle"], info["ready_times"] <= info["time"])
        assert (info["ready_times"] >= info["time"]).all()
        assert oracle.dispatch(cells, target, info["speeds"], info["ready_times"]).uav == _oracle(
            info
        )
    rewards = [reward for _, reward, _ in trace[1:]]
    assert metrics["response_times"] == pytest.approx([-r for r in rewards])


def test_terminal_step_has_metrics_and_an_all_true_mask():
    env = gym.make(ENV_IDS[0])
    trace, metrics = _episode(env, 1, _oracle)
    final = trace[-1][2]
    assert final.keys() >= INFO_KEYS and metrics.keys() >= METRIC_KEYS
    assert final["action_mask"].all() and np.isinf(final["etas"]).all() and final["incident"] == -1
    assert env.unwrapped.action_masks().all()
    n = env.unwrapped.config.incidents.n_incidents
    assert metrics["n_incidents"] == n == len(trace) - 1
    assert metrics["served"] + metrics["dropped"] == n
    assert len(metrics["response_times"]) == metrics["served"]
    times = np.array(metrics["response_times"])
    assert metrics["mean_response_time"] == pytest.approx(times.mean())
    assert metrics["p90_response_time"] == pytest.approx(np.percentile(times, 90))
    times = [info["time"] for _, _, info in trace]
    assert times == sorted(times)


@pytest.mark.parametrize("name", ["tiny", "paper_10x10", "city"])
def test_oracle_is_not_worse_than_straight_line_nearest(name: str):
    env_id, kwargs = load_scenario(CONFIGS_DIR / f"{name}.yaml")
    env = gym.make(env_id, **kwargs)
    diff = []
    for seed in range(4):
        oracle = _episode(env, seed, _oracle)[1]["mean_response_time"]
        nearest = _episode(env, seed, lambda info: _straight_line(env, info))[1]
        diff.append(oracle - nearest["mean_response_time"])
    # Both are greedy; under queueing greedy-exact can lose an episode. Paired seeds: the
    # oracle's mean excess must stay within two standard errors of zero.
    diff = np.array(diff)
    assert diff.mean() <= 2 * diff.std(ddof=1) / np.sqrt(diff.size) + 1e-9


def test_oracle_beats_straight_line_where_walls_mislead():
    # UAV 0 sits just below a wall that only opens on the far right; UAV 1 is farther in a
    # straight line but on the incidents' side of the wall (incidents near the top-left).
    field = Field.from_ascii(
        """
        ............
        ............
        ###########.
        ............
        """
    )
    kwargs = {
        "field": {"kind": "ascii", "ascii": field.to_ascii()},
        "n_uavs": 2,
        "bases": [[3, 0], [0, 8]],
        "incidents": {
            "rate": 0.02,
            "n_incidents": 30,
            "hotspots": [{"cell": [0, 0], "radius": 1.5, "weight": 1.0}],
            "background_weight": 0.0,
        },
    }
    env = gym.make(ENV_IDS[0], **kwargs)
    oracle = _episode(env, 0, _oracle)[1]["mean_response_time"]
    nearest = _episode(env, 0, lambda info: _straight_line(env, info))[1]["mean_response_time"]
    assert oracle < 0.6 * nearest


def test_dropped_incident_reward_and_mask_on_a_disconnected_field():
    kwargs = {
        "field": {"kind": "ascii", "ascii": "...#...\n...#..."},
        "n_uavs": 2,
        "bases": [0, 4],
        "drop_penalty": 7.0,
        "incidents": {"n_incidents": 30},
    }
    env = gym.make(ENV_IDS[0], **kwargs)
    _, info = env.reset(seed=0)
    dropped, done = 0, False
    while not done:
        reach = np.isfinite(info["etas"])
        assert reach.sum() == 1 and (info["action_mask"] == reach).all()
        unreachable = int(np.flatnonzero(~reach)[0])
        _, reward, terminated, truncated, info = env.step(unreachable)
        assert reward == -7.0 and info["dropped"]
        dropped, done = dropped + 1, terminated or truncated
    assert info["metrics"]["dropped"] == dropped == 30 and info["metrics"]["served"] == 0


# ---------------------------------------------------------------------- rendering
@pytest.mark.skipif(not HAS_RENDER, reason="uav_dispatch.render (part B) is not there yet")
def test_render_rgb_array_shape():
    env = gym.make(ENV_IDS[0], render_mode="rgb_array", render_size=(160, 120))
    _, info = env.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = env.step(_oracle(info))
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_uav": 3}, ValueError, r"unknown DispatchConfig key\(s\) \['n_uav'\].*n_uavs"),
        ({"incidents": {"rate": -1.0}}, ValueError, "incidents.rate"),
        ({"incidents": {"rates": 1.0}}, ValueError, r"unknown incidents key.*'rates'"),
        ({"n_uavs": 0}, ValueError, "n_uavs"),
        ({"n_uavs": 2.5}, TypeError, "n_uavs"),
        ({"n_uavs": 81}, ValueError, "n_uavs=81 is more than the 80 free cells"),
        ({"after_service": "fly"}, ValueError, "after_service must be one of"),
        ({"field": {"kind": "maze"}}, ValueError, "field.kind"),
        ({"field": {"params": {"hieght": 5}}}, ValueError, r"field.params.*'hieght'"),
        ({"field": "big"}, TypeError, "field must be a dict"),
        ({"speeds": [1.0, 0.0, 1.0]}, ValueError, r"speeds\[1\]"),
        ({"speeds": [1.0, 2.0]}, ValueError, "speeds has 2 entries for n_uavs=3"),
        ({"bases": [[0, 0], [0, 2], [99, 0]]}, ValueError, r"bases\[2\]=\(99, 0\) is outside"),
        ({"n_uavs": 1, "bases": [15]}, ValueError, r"bases\[0\]=15 \(row 1, col 5\) is an obst"),
        ({"incidents": {"hotspots": [{"cell": [20, 0]}]}}, ValueError, r"hotspots\[0\].cell"),
        ({"drop_penalty": float("nan")}, ValueError, "drop_penalty must be finite"),
        ({"oracle_features": 1}, TypeError, "oracle_features"),
    ],
)
def test_bad_configs_raise_naming_the_option(kwargs: dict, error: type, match: str):
    field = DispatchConfig().field.sample()
    assert field.obstacles.flat[15]  # the base-on-obstacle case relies on it
    with pytest.raises(error, match=match):
        gym.make(ENV_IDS[0], **kwargs)


def test_bad_actions_and_step_before_reset():
    env = DispatchEnv()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(0)
    env.reset(seed=0)
    for action, error in [(3, ValueError), (-1, ValueError), (1.0, TypeError), (True, TypeError)]:
        with pytest.raises(error, match="action"):
            env.step(action)
    env.step(np.int64(1))
    env.step(np.array(2))
    with pytest.raises(ValueError, match="render_mode"):
        DispatchEnv(render_mode="rgb")


# ---------------------------------------------------------------------- configs and YAML
@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_scenario_files_round_trip(path: Path):
    env_id, kwargs = load_scenario(path)
    assert env_id in ENV_IDS
    config = DispatchConfig.from_dict(kwargs)
    assert DispatchConfig.from_dict(config.to_dict()) == config
    import yaml

    assert DispatchConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict()))) == config


def test_load_scenario_rejects_bad_files(tmp_path: Path):
    bad_key = tmp_path / "a.yaml"
    bad_key.write_text("env: x\nkwargs: {}\n")
    with pytest.raises(ValueError, match=r"unknown scenario key.*'env'"):
        load_scenario(bad_key)
    bad_value = tmp_path / "b.yaml"
    bad_value.write_text("kwargs:\n  incidents: {rate: 0}\n")
    with pytest.raises(ValueError, match=r"b.yaml: incidents.rate must be > 0"):
        load_scenario(bad_value)
    not_mapping = tmp_path / "c.yaml"
    not_mapping.write_text("- 1\n")
    with pytest.raises(ValueError, match="mapping"):
        load_scenario(not_mapping)


def test_config_defaults_are_not_shared_and_are_frozen():
    a, b = DispatchConfig(), DispatchConfig()
    assert a == b and a.field is not b.field
    with pytest.raises(AttributeError):
        a.n_uavs = 4  # type: ignore[misc]
    assert hash(a) == hash(b)


@pytest.mark.parametrize("size", [(0, 64), (64,), (64.0, 64), "512x512", (True, 64)])
def test_bad_render_size_is_refused(size) -> None:
    with pytest.raises(ValueError, match="render_size"):
        DispatchEnv(render_size=size)
    from uav_dispatch import fleet_v0

    with pytest.raises(ValueError, match="render_size"):
        fleet_v0.parallel_env(render_size=size)


def test_the_exact_search_engine_runs_the_same_episodes_as_floyd_warshall():
    # hotspots has fixed bases: with the search engine their trees are warmed and used.
    _, kwargs = load_scenario("hotspots")
    runs = []
    for engine in ("floyd_warshall", "visibility_search"):
        field = {**kwargs["field"], "engine": engine}
        env = gym.make("uav_dispatch/Dispatch-v0", **{**kwargs, "field": field})
        trace, metrics = _episode(env, 5, _oracle)
        runs.append(([info["incident"] for _, _, info in trace], metrics))
    (incidents_fw, fw), (incidents_search, search) = runs
    assert incidents_fw == incidents_search
    assert search["assigned_per_uav"] == fw["assigned_per_uav"]
    assert search["mean_response_time"] == pytest.approx(fw["mean_response_time"], rel=1e-6)
