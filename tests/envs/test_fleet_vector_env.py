"""``fleet_v0.vector_env``: env ``i`` of the batch replays a ``parallel_env`` seeded ``s + i``
step for step (its slow, obviously correct twin), the batch kernel's table reads against the
geometric twins of ``sim/flight.py``, seeding, autoreset and bad input."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numba as nb
import numpy as np
import pytest

from uav_dispatch import fleet_v0
from uav_dispatch.envs.scenarios import load_fleet_scenario
from uav_dispatch.planner.threads import get_threads, max_threads, set_threads
from uav_dispatch.policies.flight import OracleFlightPolicy
from uav_dispatch.sim import flight, flight_batch
from uav_dispatch.sim.flight import LATTICE
from uav_dispatch.sim.flight_batch import PARALLEL_MIN_AGENTS
from uav_dispatch.sim.routes import routes_for
from uav_dispatch.sim.scenario_files import SCENARIOS_DIR
from uav_dispatch.world import Field

SMALL: dict[str, Any] = {
    "n_uavs": 3,
    "speeds": [1.0, 1.5, 2.0],
    "field": {
        "kind": "uniform",
        "params": {"height": 10, "width": 10, "n_obstacles": 15},
        "seed": 1,
    },
    "incidents": {"rate": 0.5, "n_incidents": 8, "service_time": 0.5},
    "max_cycles": 60,
    "arrival_radius": 1.5,
}
CONFIGS: dict[str, dict[str, Any]] = {
    "continuous": SMALL,
    "discrete, conflicts, stay": {
        **SMALL, "action_type": "discrete", "min_separation": 1.0, "after_service": "stay",
    },
    "no waypoint, no neighbours, K=1": {
        **SMALL, "n_uavs": 1, "speeds": 1.0, "waypoint_obs": False, "n_neighbors": 0,
        "patch_size": 3,
    },
    "regenerated rooms, K=4": {
        "n_uavs": 4,
        "field": {"kind": "rooms", "params": {"height": 12, "width": 12}, "regenerate": True},
        "incidents": {"rate": 0.4, "n_incidents": 6, "service_distribution": "exponential"},
        "max_cycles": 50,
        "arrival_radius": 2.0,
    },
    # Demand sites: the kernel reads the site and base trees (table rows by their own map).
    "sites, fixed bases": {
        **SMALL, "bases": [0, 45, 99],
        "incidents": {**SMALL["incidents"], "sites": {"count": 9, "seed": 1}},
    },
    "sites, discrete, stay": {
        **SMALL, "bases": [[0, 0], [9, 9], [5, 2]], "action_type": "discrete",
        "after_service": "stay",
        "incidents": {**SMALL["incidents"], "sites": {"count": 5, "seed": 3, "weights": "uniform"}},
    },
}  # fmt: skip


def _stack(env: Any, values: dict[str, Any]) -> np.ndarray:
    return np.stack([values[agent] for agent in env.possible_agents])


def compare(
    kwargs: dict[str, Any],
    num_envs: int,
    steps: int,
    seed: int = 5,
    policy: str = "random",
    parallel: bool = False,
) -> dict[str, int]:
    """Step a vector env and ``num_envs`` parallel envs with the same actions; assert every
    output equal (bitwise), resetting the singles where the batch autoresets. Returns counts
    of what happened (so a test can check the run covered arrivals, ends, ...)."""
    vec = fleet_v0.vector_env(num_envs=num_envs, parallel=parallel, **kwargs)
    assert vec.batch.parallel == parallel
    obs, _ = vec.reset(seed=seed)
    singles = [fleet_v0.parallel_env(**kwargs) for _ in range(num_envs)]
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    pilots = [OracleFlightPolicy() for _ in singles]
    for env, pilot in zip(singles, pilots, strict=True):
        pilot.reset(env)
    infos_single: list[dict[str, Any]] = [{} for _ in singles]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], _stack(env, single_obs[i]))
    rng = np.random.default_rng(seed)
    counts = {"resets": 0, "terminated": 0, "arrivals": 0, "conflicts": 0, "served": 0}
    k = vec.n_agents
    for step in range(steps):
        if policy == "oracle":
            chosen = [
                pilot.act(o, inf)
                for pilot, o, inf in zip(pilots, single_obs, infos_single, strict=True)
            ]
            actions = np.array([_stack(env, a) for env, a in zip(singles, chosen, strict=True)])
        elif vec.discrete:
            actions = rng.integers(0, 17, (num_envs, k))
        else:
            actions = rng.uniform(-1, 1, (num_envs, k, 2)).astype(np.float32)
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        for i, env in enumerate(singles):
            where = f"step {step}, env {i}"
            so, sr, st, su, si = env.step(dict(zip(env.possible_agents, actions[i], strict=True)))
            counts["arrivals"] += int(env.sim.motion[:, flight.ARRIVED].sum())
            counts["conflicts"] += int(env.sim.motion[:, flight.CONFLICT].sum())
            ended = bool(infos) and bool(infos["_final_obs"][i])
            seen = infos["final_obs"][i] if ended else obs[i]
            np.testing.assert_array_equal(seen, _stack(env, so), err_msg=where)
            np.testing.assert_array_equal(rewards[i], _stack(env, sr), err_msg=where)
            agent = env.possible_agents[0]
            assert (terminated[i], truncated[i]) == (st[agent], su[agent]), where
            assert ended == (not env.agents), where
            single_obs[i], infos_single[i] = so, si
            if ended:
                metrics = si[agent]["metrics"]
                assert repr(infos["final_info"][i]["metrics"]) == repr(metrics), where
                counts["resets"] += 1
                counts["terminated"] += int(terminated[i])
                counts["served"] += metrics["served"]
                single_obs[i], infos_single[i] = env.reset()
                pilots[i].reset(env)
                np.testing.assert_array_equal(obs[i], _stack(env, single_obs[i]), err_msg=where)
    return counts


@pytest.mark.parametrize("policy", ["random", "oracle"])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_batch_replays_the_single_env(name: str, policy: str) -> None:
    counts = compare(CONFIGS[name], num_envs=3, steps=130, policy=policy)
    assert counts["resets"] >= 3  # across resets
    if policy == "oracle":
        assert counts["arrivals"] > 0 and counts["served"] > 0
    if "conflicts" in name:
        assert counts["conflicts"] > 0


def test_batch_replays_the_oracle_pilot_to_termination() -> None:
    """The oracle pilot serves every incident: terminations, queues, busy dispatches."""
    kwargs = {**SMALL, "incidents": {"rate": 2.0, "n_incidents": 8, "service_time": 1.0}}
    counts = compare({**kwargs, "max_cycles": 200}, num_envs=2, steps=150, policy="oracle")
    assert counts["terminated"] >= 2 and counts["served"] >= 16


@pytest.mark.slow  # compiling the parallel kernel from a cold cache takes a while
@pytest.mark.parametrize("name", list(CONFIGS))
def test_parallel_batch_replays_the_single_env(name: str) -> None:
    counts = compare(CONFIGS[name], num_envs=5, steps=130, policy="oracle", parallel=True)
    assert counts["resets"] >= 5 and counts["arrivals"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["random", "oracle"])
@pytest.mark.parametrize("name", ["paper_60x60", "city_discrete", "rooms_hotspots", "tiny"])
def test_batch_replays_shipped_scenarios(name: str, policy: str) -> None:
    _, kwargs = load_fleet_scenario(SCENARIOS_DIR / "fleet" / f"{name}.yaml")
    kwargs = {**kwargs, "max_cycles": min(kwargs.get("max_cycles", 500), 150)}
    counts = compare(kwargs, num_envs=3, steps=320, seed=11, policy=policy)
    assert counts["resets"] >= 3


# ---------------------------------------------------------------------- kernel vs twins
def _field_and_tables() -> tuple[Field, np.ndarray, np.ndarray, np.ndarray]:
    field = Field.from_ascii(
        """
        ..@.........
        ..@..@......
        ............
        .@@.........
        .....@......
        @...........
        .......@@...
        ............
        """
    )
    oracle = routes_for(field, "floyd_warshall").oracle
    free = field.free_cells
    table = np.stack([oracle.free_distances_to(int(c)) for c in free]).astype(np.float32)
    hops = np.stack([oracle.next_hops(int(c)) for c in free]).astype(np.int32)
    return field, table, hops, oracle.free_index


def _free_points(field: Field, rng: np.random.Generator, n: int) -> list[tuple[int, int]]:
    """Random lattice points strictly inside the free region (cell edges and corners often)."""
    grid = field.obstacles.astype(np.uint8)
    points: list[tuple[int, int]] = []
    while len(points) < n:
        cell = int(rng.choice(field.free_cells))
        row, col = divmod(cell, field.width)
        offsets = rng.choice([0, LATTICE // 2, LATTICE // 4, 1, LATTICE - 1], 2)
        px, py = col * LATTICE + int(offsets[0]), row * LATTICE + int(offsets[1])
        if flight.segment_blocked(grid, px, py, px, py):
            continue
        points.append((px, py))
    return points


def test_entry_table_matches_the_reference_entry() -> None:
    field, table, _, compact = _field_and_tables()
    grid = field.obstacles.astype(np.uint8)
    counts = flight_batch.closed_counts(grid)
    rng = np.random.default_rng(0)
    for px, py in _free_points(field, rng, 150):
        target = int(rng.choice(field.free_cells))
        column = np.full(field.n_cells, np.inf)
        column[field.free_cells] = table[compact[target]].astype(np.float64)
        got, cell = flight_batch.entry_table(grid, counts, px, py, table, compact, compact[target])
        assert got == pytest.approx(
            flight.entry_reference(field.obstacles, px, py, column), abs=1e-9
        )
        assert (got, cell) == flight.entry(grid, px, py, column)


def test_closed_counts_reads_blocks() -> None:
    field, *_ = _field_and_tables()
    counts = flight_batch.closed_counts(field.obstacles)
    rng = np.random.default_rng(3)
    height, width = field.shape
    for _ in range(300):
        r0, c0 = rng.integers(-2, [height + 1, width + 1])
        r1, c1 = r0 + rng.integers(0, 5), c0 + rng.integers(0, 5)
        want = any(
            not (0 <= r < height and 0 <= c < width) or field.obstacles[r, c]
            for r in range(r0, r1 + 1)
            for c in range(c0, c1 + 1)
        )
        assert flight_batch.rect_closed(counts, r0, r1, c0, c1) == want


@pytest.mark.parametrize("size", [1, 3, 7])
def test_fill_patch_padded_matches_the_reference_patch(size: int) -> None:
    field, *_ = _field_and_tables()
    padded = flight_batch.padded_grid(field.obstacles, size // 2)
    for row in range(field.height):
        for col in range(field.width):
            got = np.full(size * size, 9.0, np.float32)
            flight_batch.fill_patch_padded(padded, row, col, size, got, 0)
            want = flight.patch_reference(field.obstacles, row, col, size)
            np.testing.assert_array_equal(got, want)


def _segment_ends(
    field: Field, rng: np.random.Generator, n: int
) -> list[tuple[int, int, int, int]]:
    """Segments from free points to free points, cell centres, lattice lines and points
    outside the field: long and short, steep and flat, axis-parallel and single points."""
    height, width = field.shape
    points = _free_points(field, rng, 2 * n)
    ends = []
    for i in range(n):
        x0, y0 = points[2 * i]
        kind = i % 6
        if kind == 0:
            x1, y1 = points[2 * i + 1]
        elif kind == 1:  # a short move
            x1, y1 = (
                x0 + int(rng.integers(-LATTICE, LATTICE)),
                y0 + int(rng.integers(-LATTICE, LATTICE)),
            )
        elif kind == 2:  # along a lattice line, through corners
            x1, y1 = (x0 // LATTICE) * LATTICE, int(rng.integers(-1, height + 2)) * LATTICE
            x0 = x1 if rng.random() < 0.5 else x0
        elif kind == 3:  # exact diagonals through corners
            t = int(rng.integers(-8, 9)) * LATTICE
            x0, y0 = (x0 // LATTICE) * LATTICE, (y0 // LATTICE) * LATTICE
            x1, y1 = x0 + t, y0 + t * int(rng.choice([-1, 1]))
        elif kind == 4:  # to a point outside the field
            x1 = int(rng.integers(-2 * LATTICE, (width + 2) * LATTICE))
            y1 = int(rng.choice([-LATTICE // 3, (height + 1) * LATTICE, y0]))
        else:  # a point, or the same column
            x1, y1 = (x0, y0) if rng.random() < 0.5 else (x0, points[2 * i + 1][1])
        ends.append((x0, y0, x1, y1))
    return ends


def test_segment_blocked_counts_matches_the_sweep_and_the_reference() -> None:
    field, *_ = _field_and_tables()
    grid = field.obstacles.astype(np.uint8)
    counts = flight_batch.closed_counts(grid)
    rng = np.random.default_rng(4)
    blocked = 0
    for i, (x0, y0, x1, y1) in enumerate(_segment_ends(field, rng, 3000)):
        got = flight_batch.segment_blocked_counts(counts, x0, y0, x1, y1)
        assert got == flight.segment_blocked(grid, x0, y0, x1, y1), (x0, y0, x1, y1)
        if i < 300:  # the exact-fraction twin is slow
            assert got == flight.segment_blocked_reference(field.obstacles, x0, y0, x1, y1)
        blocked += got
    assert 300 < blocked < 2700  # both answers are common


def test_track_table_matches_track_waypoint() -> None:
    field, table, hops, compact = _field_and_tables()
    grid = field.obstacles.astype(np.uint8)
    counts = flight_batch.closed_counts(grid)
    rng = np.random.default_rng(2)
    for px, py in _free_points(field, rng, 150):
        target = int(rng.choice(field.free_cells))
        column = np.full(field.n_cells, np.inf)
        column[field.free_cells] = table[compact[target]].astype(np.float64)
        _, start = flight.entry(grid, px, py, column)
        w = int(rng.choice(field.free_cells)) if rng.random() < 0.5 else start
        replan = bool(rng.random() < 0.2)
        trow = compact[target]
        want = flight.track_waypoint(
            grid, px, py, w, replan, start, target, hops[trow].astype(np.int64), 1.0
        )
        got = flight_batch.track_table(
            counts, field.width, px, py, w, replan, start, target, hops, trow, 1.0
        )
        assert got == want


def test_moves_and_neighbours_match_the_single_kernels() -> None:
    """advance_counts and fill_neighbors_at against flight.advance / fill_neighbors on
    random fleets (blocked moves, arrivals, conflicts, ties of equal distances)."""
    field, *_ = _field_and_tables()
    grid = field.obstacles.astype(np.uint8)
    counts = flight_batch.closed_counts(grid)
    rng = np.random.default_rng(5)
    k = 7
    step = rng.uniform(0.3, 2.5, k)
    for _ in range(200):
        pos = np.array(_free_points(field, rng, k), np.int64)
        pos[1] = pos[0] if rng.random() < 0.3 else pos[1]  # a tie of neighbours
        actions = rng.uniform(-1.2, 1.2, (k, 2))
        active, seeking = rng.random(k) < 0.8, rng.random(k) < 0.5
        goal = pos + rng.integers(-LATTICE, LATTICE, (k, 2))
        runs = []
        for kernel, world in ((flight.advance, grid), (flight_batch.advance_counts, counts)):
            p, out, request, totals = (
                pos.copy(),
                np.ones((k, 6)),
                np.zeros((k, 2), np.int64),
                np.ones((k, 4)),
            )
            pairs = kernel(
                world, p, actions, step, active, goal, seeking, 1.0, 0.7, out, request, totals
            )
            runs.append((pairs, p, out, request, totals))
        assert runs[0][0] == runs[1][0]
        for want, got in zip(runs[0][1:], runs[1][1:], strict=True):
            np.testing.assert_array_equal(got, want)
        count = int(rng.choice([1, 4, k + 1]))  # k + 1: zero-padded
        for j in range(k):
            want = np.ones(3 * count)
            flight.fill_neighbors(pos, j, count, 60.0 * LATTICE, want)
            for keyed in (True, False):
                got = np.ones(3 * count)
                flight_batch.fill_neighbors_at(pos, j, count, 60.0 * LATTICE, got, 0, keyed)
                np.testing.assert_array_equal(got, want)


def test_neighbours_without_allocation_match_the_single_kernel() -> None:
    """fill_neighbors_at against flight.fill_neighbors where most distances tie (points
    on a 3 x 3 lattice of cells, repeats included), for fleets of 1 to 70 UAVs and counts
    from 0 to K + 1 (zero-padded)."""
    rng = np.random.default_rng(11)
    for k in (1, 2, 3, 5, 10, 63, 64, 70):
        for _ in range(30 if k < 63 else 4):
            pos = rng.integers(0, 3, (k, 2)) * LATTICE + LATTICE // 2
            for count in sorted({0, 1, 2, 3, 4, 5, k - 1, k, k + 1} - {-1}):  # 4 | 5: paths
                for j, keyed in itertools.product(range(k), (True, False)):
                    want, got = np.ones(3 * count), np.ones(3 * count)
                    flight.fill_neighbors(pos, j, count, 3.0 * LATTICE, want)
                    flight_batch.fill_neighbors_at(pos, j, count, 3.0 * LATTICE, got, 0, keyed)
                    where = f"K={k} j={j} count={count} keyed={keyed}"
                    np.testing.assert_array_equal(got, want, err_msg=where)


def test_keyed_neighbours_at_the_edge_of_exact_squares() -> None:
    """The integer keys against flight.fill_neighbors on the largest field they serve
    (63 x 63: squares just below 2**53), with UAVs at opposite corners and ties; the limit
    itself (64 x 64, wider fields, 1,024 UAVs) goes to the float scan."""
    side = 63 * LATTICE
    assert flight_batch.exact_squares(63, 63, 1023)
    assert not flight_batch.exact_squares(64, 64, 10)
    assert not flight_batch.exact_squares(90, 30, 10)
    assert flight_batch.exact_squares(80, 30, 10)
    assert not flight_batch.exact_squares(10, 10, 1024)
    assert not flight_batch.exact_squares(2000, 1, 2)
    rng = np.random.default_rng(3)
    for _ in range(200):
        k = int(rng.integers(2, 12))
        pos = rng.choice([0, 1, side // 2, side - 1, side], (k, 2)).astype(np.int64)
        for j, count in itertools.product(range(k), range(5)):
            want, got = np.ones(3 * count), np.ones(3 * count)
            flight.fill_neighbors(pos, j, count, 1.0, want)
            flight_batch.fill_neighbors_at(pos, j, count, 1.0, got, 0, True)
            np.testing.assert_array_equal(got, want)


@nb.njit
def _libm_hypot(dx: float, dy: float) -> float:  # pragma: no cover - compiled
    # The kernels' hypot (libm's); Python's math.hypot is another algorithm.
    return math.hypot(dx, dy)


def test_hypot_within_is_hypot_compared() -> None:
    """hypot_within(dx, dy, r) == (hypot(dx, dy) <= r) with libm's hypot, where it matters:
    r at the length itself and one float either side, at the square root of the sum where that
    differs from hypot in the last bit, far inside and outside, lattice and unit-disc sizes."""
    rng = np.random.default_rng(13)
    checked = differ = 0
    for scale in (1.0, 60.0 * LATTICE, 256.0 * LATTICE):
        for _ in range(4000):
            dx, dy = (float(v) for v in np.round(rng.uniform(-scale, scale, 2)))
            if scale == 1.0:
                dx, dy = (float(v) for v in rng.uniform(-1.2, 1.2, 2))
            length = _libm_hypot(dx, dy)
            root = math.sqrt(dx * dx + dy * dy)
            differ += root != length
            for r in (length, np.nextafter(length, 0.0), np.nextafter(length, np.inf), root,
                      0.5 * length, 2.0 * length, 1.0, 0.0):  # fmt: skip
                r = float(r)
                assert flight_batch.hypot_within(dx, dy, r) == (length <= r), (dx, dy, r)
                checked += 1
    assert differ > 0 and checked == 3 * 4000 * 8  # the last-bit cases were met


# ---------------------------------------------------------------------- API
def test_seeding_and_autoreset() -> None:
    vec = fleet_v0.vector_env(num_envs=3, **SMALL)
    first, _ = vec.reset(seed=[7, 8, 9])
    again, infos = fleet_v0.vector_env(num_envs=3, **SMALL).reset(seed=7)
    np.testing.assert_array_equal(first, again)
    assert infos == {} and first.shape == (3, 3, vec.single._n_features)
    assert not np.array_equal(first[0], first[1])  # envs differ
    actions = np.zeros((3, 3, 2), np.float32)
    for step in range(1, SMALL["max_cycles"] + 1):
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        assert rewards.shape == (3, 3) and terminated.shape == truncated.shape == (3,)
        assert bool(infos) == (step == SMALL["max_cycles"])
    assert truncated.all() and infos["_final_obs"].all()
    assert infos["final_info"][0]["metrics"]["steps"] == SMALL["max_cycles"]
    # SAME_STEP: the returned observation is the next episode's first, at the new bases.
    assert not np.array_equal(obs, infos["final_obs"])
    assert vec.batch.state["counters"][:, flight_batch.STEPS].tolist() == [0, 0, 0]


def test_copy_false_returns_the_buffer() -> None:
    vec = fleet_v0.vector_env(num_envs=2, copy=False, **SMALL)
    obs, _ = vec.reset(seed=0)
    again, *_ = vec.step(np.zeros((2, 3, 2)))
    assert obs is again


@pytest.mark.parametrize("name", ["continuous", "no waypoint, no neighbours, K=1"])
def test_the_kernel_writes_every_output_entry(name: str) -> None:
    # vector_env hands the kernel new, uninitialised arrays: a stale entry must never leak.
    results = []
    for fill in (np.nan, 0.0):
        vec = fleet_v0.vector_env(num_envs=3, **CONFIGS[name])
        vec.reset(seed=3)
        rng = np.random.default_rng(0)
        shape = vec.action_shape
        out = []
        for _ in range(2 * CONFIGS[name]["max_cycles"]):  # across the autoresets
            actions = rng.integers(0, 17, shape) if vec.discrete else rng.uniform(-1, 1, shape)
            obs = np.full_like(vec._obs, fill)
            rewards = np.full((3, vec.n_agents), fill)
            ends = [np.full(3, bool(fill == 0.0)) for _ in range(2)]
            vec.batch.step(vec._parse_actions(actions), obs, rewards, *ends)
            assert not np.isnan(obs).any() and not np.isnan(rewards).any()
            out.append((obs, rewards, *ends))
            done = np.flatnonzero(ends[0] | ends[1])
            if done.size:
                vec._autoreset(done, obs)
        results.append(out)
    for poisoned, clean in zip(*results, strict=True):
        for a, b in zip(poisoned, clean, strict=True):
            np.testing.assert_array_equal(a, b)


def test_copy_true_returns_new_arrays() -> None:
    vec = fleet_v0.vector_env(num_envs=2, **SMALL)
    obs, _ = vec.reset(seed=0)
    first = vec.step(np.zeros((2, 3, 2)))[:4]
    second = vec.step(np.zeros((2, 3, 2)))[:4]
    assert obs is not vec._obs and first[0] is not vec._obs
    for a, b in zip(first, second, strict=True):
        assert not np.shares_memory(a, b)


def _state(vec: Any) -> dict[str, np.ndarray]:
    return {name: array.copy() for name, array in vec.batch.state.items()}


BAD_CONTINUOUS = [
    (np.zeros((2, 3)), ValueError, r"shape \(2, 3, 2\)"),
    (np.zeros((2, 3, 2), bool), TypeError, "dtype bool"),
    (np.array([[["a", "b"]] * 3] * 2), TypeError, "real velocity"),
    ([[[0, 0]] * 3, [[0, 0], [0]]], TypeError, "dtype object"),
    (
        np.where(np.arange(12).reshape(2, 3, 2) == 9, np.nan, 0.0),
        ValueError,
        r"env 1, agent 'uav_1'.*not finite",
    ),
    (
        np.where(np.arange(12).reshape(2, 3, 2) == 4, 1.5, 0.0),
        ValueError,
        r"env 0, agent 'uav_2'.*outside Box",
    ),
    (
        np.where(np.arange(12).reshape(2, 3, 2) == 11, -np.inf, 0.0),
        ValueError,
        r"env 1, agent 'uav_2'.*not finite",
    ),
]
BAD_DISCRETE = [
    (np.ones((2, 3), bool), TypeError, "a bool is not a heading"),
    (np.ones((2, 3)), TypeError, "integer headings"),
    (np.ones((2, 3, 2), int), ValueError, r"shape \(2, 3\)"),
    (
        np.array([[0, 1, 2], [3, 17, 0]]),
        ValueError,
        r"env 1, agent 'uav_1'.*outside Discrete\(17\)",
    ),
    (np.array([[0, -1, 2], [3, 4, 0]]), ValueError, r"env 0, agent 'uav_1'"),
]


@pytest.mark.parametrize(("actions", "error", "match"), BAD_CONTINUOUS + BAD_DISCRETE)
def test_bad_actions_raise_before_the_kernel(actions: Any, error: type, match: str) -> None:
    discrete = any(actions is bad[0] for bad in BAD_DISCRETE)
    vec = fleet_v0.vector_env(
        num_envs=2, **{**SMALL, "action_type": "discrete" if discrete else "continuous"}
    )
    vec.reset(seed=0)
    before = _state(vec)
    with pytest.raises(error, match=match):
        vec.step(actions)
    for name, array in _state(vec).items():
        np.testing.assert_array_equal(array, before[name], err_msg=name)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        fleet_v0.vector_env(num_envs=0, **SMALL)
    with pytest.raises(TypeError, match="num_envs must be an integer"):
        fleet_v0.vector_env(num_envs=True, **SMALL)
    with pytest.raises(ValueError, match="takes no dispatcher"):
        fleet_v0.vector_env(num_envs=2, dispatcher=lambda info: 0, **SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        fleet_v0.vector_env(num_envs=2, **SMALL).step(np.zeros((2, 3, 2)))
    with pytest.raises(TypeError, match="seed must be"):
        fleet_v0.vector_env(num_envs=2, **SMALL).reset(seed=[1, 2, 3])
    with pytest.raises(TypeError, match="parallel must be True, False or None"):
        fleet_v0.vector_env(num_envs=2, parallel="yes", **SMALL)
    big = {
        **SMALL,
        "field": {"kind": "uniform", "params": {"height": 12, "width": 12, "n_obstacles": 9}},
    }
    with pytest.raises(ValueError, match="engine"):
        fleet_v0.vector_env(num_envs=2, **{**big, "field": {**big["field"], "engine": "dijkstra"}})


def test_the_default_steps_on_threads_from_the_measured_batch_size() -> None:
    assert flight_batch.step_batch_parallel.targetoptions.get("parallel")
    assert not flight_batch.step_batch.targetoptions.get("parallel")
    before = get_threads()
    try:
        set_threads(max_threads())
        big = fleet_v0.vector_env(num_envs=-(-PARALLEL_MIN_AGENTS // 3), **SMALL)
        small = fleet_v0.vector_env(num_envs=PARALLEL_MIN_AGENTS // 3 - 1, **SMALL)
        assert big.batch.uses_threads() == (max_threads() > 1)
        assert not small.batch.uses_threads()
        set_threads(1)  # decided at every step, not at construction
        assert not big.batch.uses_threads()
        assert fleet_v0.vector_env(num_envs=2, parallel=True, **SMALL).batch.uses_threads()
        assert not fleet_v0.vector_env(num_envs=90, parallel=False, **SMALL).batch.uses_threads()
    finally:
        set_threads(before)
