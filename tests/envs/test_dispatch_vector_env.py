"""Tests of ``DispatchVectorEnv``: step for step equal to ``SyncVectorEnv`` over single
``uav_dispatch/Dispatch-v0`` envs (its slow twin), the return-walk kernel against a scan of the
planned path, the batched oracle rule, spaces and bad input."""

from __future__ import annotations

import itertools
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

import uav_dispatch  # noqa: F401  (registers the ids)
from uav_dispatch import Field
from uav_dispatch.envs import dispatch_vector_env, load_scenario
from uav_dispatch.envs.dispatch_vector_env import DispatchVectorEnv
from uav_dispatch.envs.registry import ANYWHERE_IDS, ENV_SPECS
from uav_dispatch.planner.rule import soonest, soonest_rows
from uav_dispatch.policies.dispatch import OraclePolicy
from uav_dispatch.sim import batch, routes_for
from uav_dispatch.sim.simulator import episode_metrics, sorted_quantile, spawn_episode_generators

# A field split in two: UAVs on the other side cannot reach an incident (drops, masks).
SPLIT = """
....#....
....#....
....#....
"""
SMALL = {"kind": "uniform", "params": {"height": 9, "width": 9, "n_obstacles": 14}, "seed": 1}
CONFIGS: dict[str, dict[str, Any]] = {
    "default": {},
    "fixed-few-incidents": {"field": SMALL, "incidents": {"rate": 0.6, "n_incidents": 9}},
    "regenerated": {
        "n_uavs": 3,
        "field": {
            "kind": "uniform",
            "params": {"height": 8, "width": 8, "n_obstacles": 14},
            "regenerate": True,
        },
        "incidents": {"rate": 0.5, "n_incidents": 12, "service_time": 0.5},
    },
    "hotspots-fixed-bases": {
        "n_uavs": 3,
        "bases": [[1, 3], [7, 7], [4, 4]],
        "field": SMALL,
        "incidents": {
            "rate": 0.9,
            "n_incidents": 15,
            "hotspots": [{"cell": [2, 2], "radius": 2.0, "weight": 20.0}],
            "service_distribution": "exponential",
        },
    },
    "stay": {"after_service": "stay", "field": SMALL, "incidents": {"n_incidents": 11}},
    "speeds-no-eta": {
        "n_uavs": 4,
        "speeds": [0.5, 1.0, 1.5, 3.0],
        "oracle_features": False,
        "field": SMALL,
        "incidents": {"rate": 1.5, "n_incidents": 13, "service_distribution": "uniform"},
    },
    "split-field": {
        "n_uavs": 2,
        "field": {"kind": "ascii", "ascii": SPLIT},
        "incidents": {"rate": 0.4, "n_incidents": 8},
        "drop_penalty": 7.0,
        "reward_scale": 0.5,
    },
    # Demand sites: the kernel reads site trees and base trees instead of all pairs.
    "sites-fixed-bases": {
        "n_uavs": 3,
        "bases": [[1, 3], [7, 7], [4, 4]],
        "field": SMALL,
        "incidents": {
            "rate": 0.9,
            "n_incidents": 15,
            "hotspots": [{"cell": [2, 2], "radius": 2.0, "weight": 20.0}],
            "sites": {"count": 10, "seed": 2},
        },
    },
    "sites-stay": {
        "after_service": "stay",
        "field": SMALL,
        "incidents": {"n_incidents": 11, "sites": {"count": 6, "seed": 0, "weights": "uniform"}},
    },
    "sites-split-field": {
        "n_uavs": 2,
        "bases": [0, 8],
        "field": {"kind": "ascii", "ascii": SPLIT},
        "incidents": {"rate": 0.4, "n_incidents": 8, "sites": [[0, 1], [2, 7], [1, 6]]},
        "drop_penalty": 7.0,
    },
}


def _pair(
    kwargs: dict[str, Any],
    n: int,
    max_steps: int | None = None,
    mode: AutoresetMode = AutoresetMode.NEXT_STEP,
) -> tuple[Any, Any]:
    """The vector env and its twin, SyncVectorEnv over ``gymnasium.make`` single envs."""
    extra = {} if max_steps is None else {"max_episode_steps": max_steps}
    vec = gym.make_vec(
        "uav_dispatch/Dispatch-v0", num_envs=n, vectorization_mode="vector_entry_point",
        autoreset_mode=mode, **kwargs, **extra,
    )  # fmt: skip
    sync = gym.make_vec(
        "uav_dispatch/Dispatch-v0", num_envs=n, vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": mode}, **kwargs, **extra,
    )  # fmt: skip
    assert vec.metadata["autoreset_mode"] is sync.metadata["autoreset_mode"] is mode
    return vec, sync


def _assert_same(got: Any, want: Any, where: str) -> None:
    """Equal values, dtypes and (for info dicts) keys and ``_key`` masks."""
    if isinstance(want, dict):
        assert set(got) == set(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for key in want:
            if isinstance(want[key], dict):
                _assert_same(got[key], want[key], f"{where}.{key}")
        for key in want:
            if isinstance(want[key], dict) or key.startswith("_"):
                continue
            mask = want[f"_{key}"]
            np.testing.assert_array_equal(got[f"_{key}"], mask, err_msg=f"{where}._{key}")
            g, w = np.asarray(got[key]), np.asarray(want[key])
            if w.dtype != object:
                assert g.dtype == w.dtype, f"{where}.{key}: dtype {g.dtype} != {w.dtype}"
            for i in np.flatnonzero(mask):
                np.testing.assert_equal(g[i], w[i], err_msg=f"{where}.{key}[{i}]")
        return
    got, want = np.asarray(got), np.asarray(want)
    assert got.dtype == want.dtype, f"{where}: dtype {got.dtype} != {want.dtype}"
    np.testing.assert_array_equal(got, want, err_msg=where)


def _run_equivalence(kwargs: dict[str, Any], n: int, steps: int, seed: int, **kw: Any) -> int:
    """Step both with the same actions (random, and the oracle's every third step); returns
    how many episodes ended."""
    vec, sync = _pair(kwargs, n, kw.get("max_steps"), kw.get("mode", AutoresetMode.NEXT_STEP))
    k = vec.unwrapped.single_action_space.n
    rng = np.random.default_rng(seed)
    got, want = vec.reset(seed=seed), sync.reset(seed=seed)
    _assert_same(got[0], want[0], "reset obs")
    _assert_same(got[1], want[1], "reset info")
    ended = 0
    for t in range(steps):
        np.testing.assert_array_equal(
            vec.unwrapped.action_masks(), np.stack(sync.call("action_masks"))
        )
        if t % 3 == 2:
            actions = vec.unwrapped.oracle_actions()
            policy = OraclePolicy()
            single = [policy.act(None, {"etas": want[-1]["etas"][i]}) for i in range(n)]
            np.testing.assert_array_equal(actions, single)
        else:
            actions = rng.integers(0, k, n)
        got, want = vec.step(actions), sync.step(actions)
        for name, g, w in zip(
            ("obs", "reward", "terminated", "truncated"), got, want, strict=False
        ):
            _assert_same(g, w, f"step {t} {name}")
        _assert_same(got[4], want[4], f"step {t} info")
        ended += int(np.sum(want[2] | want[3]))
    vec.close()
    sync.close()
    return ended


@pytest.mark.parametrize("name", list(CONFIGS))
def test_trajectories_equal_single_envs(name: str) -> None:
    kwargs = CONFIGS[name]
    n_incidents = kwargs.get("incidents", {}).get("n_incidents", 50)
    steps = 3 * n_incidents + 5  # several autoresets per env
    ended = _run_equivalence(kwargs, n=3, steps=steps, seed=11)
    assert ended >= 6  # every env went through at least two episodes


def test_truncation_equals_time_limit() -> None:
    ended = _run_equivalence(CONFIGS["fixed-few-incidents"], n=2, steps=25, seed=4, max_steps=4)
    assert ended >= 10


@pytest.mark.parametrize("name", ["fixed-few-incidents", "regenerated", "split-field"])
def test_same_step_autoreset_equals_sync(name: str) -> None:
    mode = AutoresetMode.SAME_STEP
    ended = _run_equivalence(CONFIGS[name], n=3, steps=30, seed=5, max_steps=7, mode=mode)
    assert ended >= 9


def test_autoreset_mode_is_checked() -> None:
    assert DispatchVectorEnv(2, autoreset_mode="SameStep").autoreset_mode is AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match="autoreset_mode"):
        DispatchVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)


def test_reset_seeds_env_i_with_seed_plus_i() -> None:
    vec = DispatchVectorEnv(num_envs=3, config=CONFIGS["fixed-few-incidents"])
    obs, info = vec.reset(seed=20)
    single = gym.make("uav_dispatch/Dispatch-v0", **CONFIGS["fixed-few-incidents"])
    for i in range(3):
        want, want_info = single.reset(seed=20 + i)
        np.testing.assert_array_equal(obs[i], want)
        np.testing.assert_array_equal(info["etas"][i], want_info["etas"])
    # A list of seeds, one per env; the same seed twice gives the same episode.
    obs, _ = vec.reset(seed=[5, 5, 6])
    np.testing.assert_array_equal(obs[0], obs[1])
    assert not np.array_equal(obs[0], obs[2])


def test_scenario_ids_make_vec() -> None:
    for spec in ENV_SPECS:
        if spec["id"] in ANYWHERE_IDS.values():
            assert "vector_entry_point" not in spec  # no all-pairs table: sync stays default
            continue
        assert spec["vector_entry_point"].endswith(":DispatchVectorEnv")
    env_id, _ = load_scenario("tiny")
    for scenario_id in ("uav_dispatch/Dispatch-Tiny-v0", "uav_dispatch/Dispatch-Hotspots-v0"):
        vec = gym.make_vec(scenario_id, num_envs=2, vectorization_mode="vector_entry_point")
        assert isinstance(vec.unwrapped, DispatchVectorEnv)
        assert vec.unwrapped.max_episode_steps == gym.spec(scenario_id).max_episode_steps
        vec.reset(seed=0)
        vec.step(vec.unwrapped.oracle_actions())
    assert env_id == "uav_dispatch/Dispatch-v0"


def test_spaces_and_metadata() -> None:
    vec = DispatchVectorEnv(num_envs=4, config=CONFIGS["speeds-no-eta"])
    single = gym.make("uav_dispatch/Dispatch-v0", **CONFIGS["speeds-no-eta"])
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.observation_space == batch_space(single.observation_space, 4)
    assert vec.action_space == batch_space(single.action_space, 4)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, info = vec.reset(seed=0)
    assert obs in vec.observation_space
    assert vec.action_masks().shape == (4, 4)
    np.testing.assert_array_equal(vec.action_masks(), info["action_mask"])
    actions = vec.action_space.sample()
    assert vec.step(actions)[0].shape == (4, 4 * 5 + 3)


def test_oracle_policy_on_batches() -> None:
    vec = DispatchVectorEnv(num_envs=5, config=CONFIGS["split-field"])
    _, info = vec.reset(seed=3)
    policy = OraclePolicy()
    for _ in range(20):
        batched = policy.act_batch(None, info)
        rows = [policy.act(None, {"etas": info["etas"][i]}) for i in range(5)]
        np.testing.assert_array_equal(batched, rows)
        np.testing.assert_array_equal(vec.oracle_actions(), rows)
        _, _, _, _, info = vec.step(batched)


def test_soonest_rows_equals_soonest() -> None:
    rng = np.random.default_rng(0)
    for _ in range(300):
        k = int(rng.integers(1, 6))
        etas = rng.choice([0.5, 1.0, 1.0 + 1e-6, 2.0, 1e6, np.inf], size=(4, k))
        for rtol in (0.0, 1e-5):
            want = [soonest(row, rtol) for row in etas]
            want = [0 if w is None else w for w in want]
            np.testing.assert_array_equal(soonest_rows(etas, rtol), want)
            assert [batch.soonest_row(row, rtol) for row in etas] == want  # the kernel's
    with pytest.raises(ValueError, match=r"\(N, K\)"):
        soonest_rows(np.zeros(3))


def _return_state_twin(t: float, path: list[int], start: float, speed: float, total: float,
                       width: int) -> tuple[int, float, bool, float]:  # fmt: skip
    """Slow twin of ``batch.return_state``: plan the return as ``UavTimelines`` does (all
    waypoint times, the last pinned to the table distance) and scan it."""
    lengths = [0.0]
    for a, b in itertools.pairwise(path):
        dr, dc = b // width - a // width, b % width - a % width
        lengths.append(lengths[-1] + math.sqrt(dr * dr + dc * dc))
    lengths[-1] = total
    times = [start + length / speed for length in lengths]
    j = 0
    while j < len(times) and times[j] < t:
        j += 1
    if j < len(times) - 1 or (j == len(times) - 1 and times[j] > t):
        return path[j], max(times[j], t), False, 0.0
    return path[-1], t, True, times[-1]


def test_return_kernels_match_twin() -> None:
    field = Field.from_ascii(
        """
        ..........
        .######...
        .#....#...
        ......#...
        """
    )
    routes = routes_for(field, "floyd_warshall")
    oracle = routes.oracle
    compact, free = oracle.free_index, field.free_cells
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(300):
        cell, base = (int(c) for c in rng.choice(free, 2, replace=False))
        route = routes.route(cell, base)
        assert route is not None
        path = route[0].tolist()
        hop = np.where(oracle.next_hops(base)[free] >= 0, compact[oracle.next_hops(base)[free]], -1)
        total = float(routes.distances(np.array([cell]), base)[0])
        start, speed = float(rng.uniform(0, 5)), float(rng.choice([0.5, 1.0, 2.0]))
        times = [start, start + total / speed, float(rng.uniform(start, start + 2 * total))]
        cells, when = np.zeros(16, dtype=np.int64), np.zeros(16)
        args = (cell, start, base, speed, total, hop, compact, free, 10)
        n = batch.plan_return(*args, cells, when)
        assert cells[:n].tolist() == path
        short = len(path) - 1
        assert batch.plan_return(*args, cells[:short].copy(), when[:short].copy()) == -1
        for t in times:
            want = _return_state_twin(t, path, start, speed, total, 10)
            assert batch.return_state(t, *args) == want
            assert batch.scan_plan(t, cells, when, n) == want
            checked += 1
    assert checked == 900


def test_bad_actions_name_the_env_and_run_nothing() -> None:
    vec = DispatchVectorEnv(num_envs=3, config=CONFIGS["fixed-few-incidents"])
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros(3, dtype=np.int64))
    obs, _ = vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        vec.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        vec.step(0)
    with pytest.raises(TypeError, match="integer"):
        vec.step(np.array([0.0, 1.0, 2.0]))
    with pytest.raises(TypeError, match="integer"):
        vec.step(np.array([True, False, True]))
    with pytest.raises(ValueError, match=r"actions\[2\]=3 \(env 2\)"):
        vec.step([0, 1, 3])
    with pytest.raises(ValueError, match=r"actions\[0\]=-1 \(env 0\)"):
        vec.step([-1, 1, 1])
    # int64 arrays (what policies pass) take a one-reduction range test: the same errors.
    for bad, i in (([0, 1, 3], 2), ([0, -1, 0], 1), ([np.iinfo(np.int64).min, 0, 0], 0)):
        with pytest.raises(ValueError, match=rf"actions\[{i}\]=-?\d+ \(env {i}\)"):
            vec.step(np.array(bad, dtype=np.int64))
    # Nothing ran: the next valid step is the first decision's.
    single = gym.make("uav_dispatch/Dispatch-v0", **CONFIGS["fixed-few-incidents"])
    single.reset(seed=0)
    got = vec.step([1, 0, 0])[0][0]
    np.testing.assert_array_equal(got, single.step(1)[0])
    assert obs.shape == (3, 3 * 6 + 3)


def test_bad_construction() -> None:
    for bad in (0, -2, True, 2.0):
        with pytest.raises(ValueError, match="num_envs"):
            DispatchVectorEnv(num_envs=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="does not render"):
        DispatchVectorEnv(num_envs=2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="obstacle_image"):
        DispatchVectorEnv(num_envs=2, obstacle_image=True)
    with pytest.raises(ValueError, match="floyd_warshall"):
        DispatchVectorEnv(num_envs=2, field={**SMALL, "engine": "dijkstra"})
    with pytest.raises(ValueError, match="max_episode_steps"):
        DispatchVectorEnv(num_envs=2, max_episode_steps=0)
    with pytest.raises(ValueError, match="n_uavs"):
        DispatchVectorEnv(num_envs=2, n_uavs=0)
    vec = DispatchVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match="one per env"):
        vec.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="reset options"):
        vec.reset(options={"bad": 1})
    with pytest.raises(NotImplementedError, match="does not render"):
        vec.render()


def test_sync_twin_is_really_sync() -> None:
    # The twin must be gymnasium's SyncVectorEnv over wrapped single envs, not ourselves.
    _, sync = _pair({}, 2)
    assert isinstance(sync, SyncVectorEnv)
    assert type(sync.envs[0].unwrapped).__name__ == "DispatchEnv"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_60x60", "hotspots", "paper_10x10"])
def test_scenarios_equal_single_envs_exhaustive(name: str) -> None:
    _, kwargs = load_scenario(name)
    steps = 2 * kwargs["incidents"]["n_incidents"] + 7
    assert _run_equivalence(kwargs, n=6, steps=steps, seed=2) >= 6


def test_sorted_quantile_is_numpys_median_and_percentile() -> None:
    # The metrics of every episode end (single and vector env) use it: it must be numpy's
    # float, not a close one.
    rng = np.random.default_rng(3)
    for n in [*range(1, 40), 199, 200, 201]:
        for _ in range(20):
            values = rng.exponential(3.0, n) if n % 3 else rng.integers(0, 5, n) * 0.1
            ordered = np.sort(values)
            assert sorted_quantile(ordered, 0.5) == float(np.median(values))
            assert sorted_quantile(ordered, 0.9) == float(np.percentile(values, 90))


def test_returns_longer_than_the_plan_buffer(monkeypatch: pytest.MonkeyPatch) -> None:
    # Two stored waypoints: most returns overflow and are walked at every decision instead.
    monkeypatch.setattr(dispatch_vector_env, "PLAN_WAYPOINTS", 2)
    walls = "\n".join(["..........", ".########.", "..........", ".########.", ".........."])
    kwargs = {
        "n_uavs": 2,
        "bases": [[0, 0], [4, 0]],
        "field": {"kind": "ascii", "ascii": walls},  # returns go around the walls
        "incidents": {"rate": 0.15, "n_incidents": 12, "service_time": 0.5},
    }
    vec = DispatchVectorEnv(3, **kwargs)
    vec.reset(seed=8)
    overflowed = 0
    for _ in range(40):
        vec.step(np.zeros(3, dtype=np.int64))
        overflowed += int((vec._episode[13] == -1).sum())
    assert overflowed > 0  # the fallback walk really runs
    assert _run_equivalence(kwargs, n=3, steps=40, seed=8) >= 6


def test_episode_generators_equal_spawn_episode_generators() -> None:
    for seed in (0, 1, 12345, 2**40 + 7):
        fast = dispatch_vector_env.episode_generators(np.random.default_rng(seed))
        slow = spawn_episode_generators(np.random.default_rng(seed))
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_array_equal(a.random(50), b.random(50))
            assert a.bit_generator.state == b.bit_generator.state


def test_full_episode_metrics_equal_episode_metrics() -> None:
    # The batched metrics of episodes that served every incident, against the per-episode
    # function (its slow twin), value for value and type for type.
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 9, 128, 129, 200, 513):
        for k in (1, 3, 8):
            rows = 512 if (n, k) == (200, 8) else int(rng.integers(1, 6))  # the bench's batch
            response = rng.exponential(4.0, (rows, n))
            if n > 2:
                response[0, :2] = response[0, 2]  # ties
            flown = rng.uniform(0.0, 30.0, (rows, n))
            assigned = rng.integers(0, k, (rows, n))
            got = dispatch_vector_env.full_episode_metrics(response, flown, assigned, k)
            for j in range(rows):
                want = episode_metrics(response[j], flown[j], assigned[j], k)
                assert list(got) == list(want)
                for key, value in want.items():
                    assert got[key][j] == value, (n, k, key)
                    assert type(got[key][j]) is type(value), (n, k, key)


def test_metrics_mix_full_and_dropping_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    # A one-cell pocket no base reaches: some episodes drop its incidents (the per-env
    # fallback), the others serve all (the batched path) at the same step; the info equals
    # SyncVectorEnv's at every episode end.
    pocket = "\n".join([".........", ".........", ".......##", ".......#."])
    kwargs = {
        "n_uavs": 2,
        "bases": [[0, 0], [1, 4]],
        "field": {"kind": "ascii", "ascii": pocket},
        "incidents": {"rate": 0.5, "n_incidents": 8},
    }
    kinds: list[bool] = []
    metrics = DispatchVectorEnv._metrics

    def spy(self: DispatchVectorEnv, ended: np.ndarray) -> dict[str, Any]:
        kinds.extend(np.isfinite(self._logs[0][ended]).all(axis=1).tolist())
        return metrics(self, ended)

    monkeypatch.setattr(DispatchVectorEnv, "_metrics", spy)
    assert _run_equivalence(kwargs, n=5, steps=40, seed=3) == 20
    assert sum(kinds) >= 5 and len(kinds) - sum(kinds) >= 2  # both paths ran
