"""Tests of the gym-free simulator: kernels, fleet timelines, incident stream, episodes."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_dispatch import Field
from uav_dispatch.sim import (
    DispatchSimulator,
    FieldConfig,
    Hotspot,
    IncidentConfig,
    IncidentSampler,
    UavConfig,
    UavTimelines,
    incident_weights,
    kernels,
    routes_for,
    spawn_episode_generators,
)

CORRIDOR = Field.from_ascii(".......")  # 1 x 7, every cell sees every other
# A wall with a gap on the right: flights from the bottom-left to the top-left go around it.
WALL = Field.from_ascii(
    """
    ........
    ######..
    ........
    """
)
SPLIT = Field.from_ascii(
    """
    ...#...
    ...#...
    """
)


def _fleet(
    field: Field, bases: list[int], speeds: list[float], after: str = "return"
) -> UavTimelines:
    return UavTimelines(routes_for(field), np.array(bases), np.array(speeds), after)  # type: ignore[arg-type]


def _assign(fleet: UavTimelines, k: int, target: int, t: float, service: float) -> float:
    """Decide at time ``t``: give ``target`` to UAV ``k`` as the simulator does."""
    cells, ready = fleet.ready_state(t)
    distance = fleet.routes.oracle.distance(int(cells[k]), target)
    return fleet.assign(k, target, int(cells[k]), float(ready[k]), distance, service)


# ---------------------------------------------------------------------- kernels vs twins
def _ready_state_twin(t, free_cell, free_time, bases, plans):
    """Numpy reference of kernels.ready_state; ``plans[k]`` is (cells, times) or None."""
    cells, ready, stop = free_cell.copy(), np.maximum(free_time, t), np.full(free_cell.size, -1)
    home = np.zeros(free_cell.size, dtype=bool)
    for k, plan in enumerate(plans):
        if free_time[k] > t or plan is None:
            continue
        wp_cells, times = plan
        j = int(np.searchsorted(times, t, side="left"))
        if j < len(times) - 1 or (j == len(times) - 1 and times[j] > t):
            cells[k], ready[k], stop[k] = wp_cells[j], max(times[j], t), j
        else:
            cells[k], ready[k], home[k] = bases[k], t, True
    return cells, ready, stop, home


def test_ready_state_kernel_matches_numpy_twin():
    rng = np.random.default_rng(0)
    for _ in range(200):
        k = int(rng.integers(1, 6))
        bases = rng.integers(0, 50, k)
        free_cell = rng.integers(0, 50, k)
        free_time = rng.uniform(0, 10, k)
        plans, width = [], 6
        plan_cells = np.zeros((k, width), dtype=np.int64)
        plan_times = np.zeros((k, width))
        plan_len = np.zeros(k, dtype=np.int64)
        for i in range(k):
            n = int(rng.integers(0, width + 1))
            if n < 2:
                plans.append(None)
                continue
            times = free_time[i] + np.cumsum(np.r_[0, rng.uniform(0.1, 2, n - 1)])
            cells = np.r_[free_cell[i], rng.integers(0, 50, n - 2), bases[i]]
            plan_cells[i, :n], plan_times[i, :n], plan_len[i] = cells, times, n
            plans.append((cells, times))
        t = float(rng.choice([rng.uniform(0, 15), free_time[0], plan_times[0, 1]]))
        want_cells, want_ready, want_stop, home = _ready_state_twin(
            t, free_cell, free_time, bases, plans
        )
        stop = np.zeros(k, dtype=np.int64)
        fc, ft, pending = free_cell.copy(), free_time.copy(), plan_len > 0
        cells, ready, missing = kernels.ready_state(
            t, fc, ft, bases, plan_cells, plan_times, plan_len, pending, stop
        )
        assert missing == 0
        np.testing.assert_array_equal(cells, want_cells)
        np.testing.assert_array_equal(ready, want_ready)
        np.testing.assert_array_equal(stop, want_stop)
        np.testing.assert_array_equal(fc[home], bases[home])
        assert (plan_len[home] == 0).all() and not pending[home].any()
    # A pending return without a plan yet is reported, not guessed.
    stop = np.zeros(1, dtype=np.int64)
    args = (np.array([4]), np.array([1.0]), np.array([0]), np.zeros((1, 2), np.int64))
    _, _, missing = kernels.ready_state(
        2.0, *args, np.zeros((1, 2)), np.zeros(1, np.int64), np.array([True]), stop
    )
    assert missing == 1 and stop[0] == -2


def test_etas_and_features_kernels_match_numpy():
    rng = np.random.default_rng(1)
    row = rng.uniform(0, 20, 30).astype(np.float32)
    row[[3, 7]] = np.inf
    index = rng.permutation(30)
    cells = rng.integers(0, 30, 5)
    ready = rng.uniform(5, 9, 5)
    speeds = rng.uniform(0.5, 2, 5)
    distance = kernels.gather_distances(row, index, cells)
    want = row[index[cells]].astype(np.float64)
    np.testing.assert_array_equal(distance, want)
    etas = ready + distance / speeds
    xy = rng.uniform(0, 1, (30, 2))
    t, tau = 6.0, 4.0
    ready[0] = t
    feats = (xy, cells, np.maximum(ready, t), etas, t, tau, speeds / speeds.max())
    vector, idle, mask = kernels.decision_features(*feats, True, 11, 0.25)
    per = vector[:-3].reshape(5, 6)
    wait = np.maximum(ready, t) - t
    np.testing.assert_allclose(per[:, :2], xy[cells], rtol=1e-6)
    np.testing.assert_allclose(per[:, 2], wait / (wait + tau), rtol=1e-6)
    np.testing.assert_array_equal(idle, wait <= 0)
    np.testing.assert_array_equal(mask, np.isfinite(etas) if np.isfinite(etas).any() else True)
    eta = np.where(np.isfinite(etas), (etas - t) / (etas - t + tau), -1.0)
    np.testing.assert_allclose(per[:, 5], eta, rtol=1e-6)
    np.testing.assert_allclose(vector[-3:], [*xy[11], 0.25], rtol=1e-6)
    vector, _, mask = kernels.decision_features(
        *feats[:3], np.full(5, np.inf), *feats[4:], False, -1, 1.0
    )
    assert vector.shape == (5 * 5 + 3,) and mask.all()  # nobody can reach: all allowed
    np.testing.assert_array_equal(vector[-3:], [0.0, 0.0, 1.0])


def test_path_lengths_kernel_matches_field_path_length():
    routes = routes_for(WALL)
    for source, target in [(16, 0), (17, 5), (23, 1), (3, 3)]:
        cells, cumulative = routes.route(source, target)
        assert cumulative[0] == 0.0 and np.all(np.diff(cumulative) >= 0)
        assert cumulative[-1] == pytest.approx(WALL.path_length(cells), rel=1e-6)
        assert cumulative[-1] == routes.oracle.distance(source, target)
        for i in range(len(cells)):
            assert cumulative[i] == pytest.approx(WALL.path_length(cells[: i + 1]), rel=1e-6)


def test_routes_distances_are_the_oracle_values_and_cached_per_field():
    field = Field.random(12, 12, 25, seed=3)
    routes = routes_for(field)
    assert routes_for(Field(np.array(field.obstacles))) is routes  # equal grid, same cache
    free = field.free_cells
    for target in free[::17]:
        got = routes.distances(free, int(target))
        want = [routes.oracle.distance(int(s), int(target)) for s in free]
        np.testing.assert_array_equal(got, want)


# ---------------------------------------------------------------------- fleet
def test_position_interpolates_along_the_path_and_states_follow():
    fleet = _fleet(CORRIDOR, [0], [2.0], "stay")
    arrival = _assign(fleet, 0, 6, t=1.0, service=1.0)
    assert arrival == pytest.approx(1.0 + 6 / 2)
    assert fleet.state_at(0, 1.0) == "flying"
    assert fleet.position_at(0, 2.0) == pytest.approx((0.5 + 2.0, 0.5))
    assert fleet.position_at(0, 3.5) == pytest.approx((0.5 + 5.0, 0.5))
    assert fleet.state_at(0, 4.5) == "serving"
    assert fleet.position_at(0, 4.5) == pytest.approx((6.5, 0.5))
    assert fleet.state_at(0, 5.5) == "idle"
    assert fleet.position_at(0, 9.0) == pytest.approx((6.5, 0.5))  # stays
    assert fleet.flight_path(0, 2.0) == [0, 6]
    np.testing.assert_allclose(fleet.flight_path_xy(0, 2.0), [[2.5, 0.5], [6.5, 0.5]])
    np.testing.assert_allclose(fleet.flight_path_xy(0, 5.5), [[6.5, 0.5]])


def test_position_follows_corners_of_an_obstacle_path():
    routes = routes_for(WALL)
    path = routes.oracle.path(16, 0)
    assert len(path) > 2  # around the wall
    fleet = _fleet(WALL, [16], [1.0], "stay")
    arrival = _assign(fleet, 0, 0, t=0.0, service=0.0)
    assert arrival == pytest.approx(WALL.path_length(path))
    for i, cell in enumerate(path):
        when = WALL.path_length(path[: i + 1])
        assert fleet.position_at(0, min(when, arrival - 1e-9)) == pytest.approx(
            WALL.cell_center(cell), abs=1e-6
        )
    # Half way along the first segment:
    a, b = np.array(WALL.cell_center(path[0])), np.array(WALL.cell_center(path[1]))
    half = np.linalg.norm(b - a) / 2
    assert fleet.position_at(0, half) == pytest.approx(tuple((a + b) / 2))


def test_return_versus_stay():
    stay = _fleet(CORRIDOR, [0], [1.0], "stay")
    back = _fleet(CORRIDOR, [0], [1.0], "return")
    for fleet in (stay, back):
        assert _assign(fleet, 0, 4, t=0.0, service=1.0) == pytest.approx(4.0)
    # Service ends at 5; the returning UAV flies home (4 cells) by 9.
    assert back.state_at(0, 6.0) == "returning"
    assert back.position_at(0, 6.0) == pytest.approx((3.5, 0.5))
    assert back.state_at(0, 9.5) == "idle" and back.position_at(0, 9.5) == (0.5, 0.5)
    assert stay.state_at(0, 6.0) == "idle" and stay.position_at(0, 6.0) == (4.5, 0.5)
    cells, ready = back.ready_state(10.0)
    assert (cells[0], ready[0]) == (0, 10.0)  # home, idle now
    assert back.position_at(0, 10.0) == (0.5, 0.5) and back.state_at(0, 10.0) == "idle"
    cells, ready = stay.ready_state(10.0)
    assert (cells[0], ready[0]) == (4, 10.0)


def test_interrupted_return_becomes_free_at_the_next_waypoint():
    routes = routes_for(WALL)
    base, incident = 0, 16  # the return 16 -> 0 goes around the wall
    fleet = _fleet(WALL, [base], [1.0], "return")
    arrival = _assign(fleet, 0, incident, t=0.0, service=1.0)
    home = routes.oracle.path(incident, base)
    lengths = [WALL.path_length(home[: i + 1]) for i in range(len(home))]
    end = arrival + 1.0
    # Just after passing the first waypoint: free at the second one, when it gets there.
    t = end + lengths[1] + 0.01
    cells, ready = fleet.ready_state(t)
    assert cells[0] == home[2]
    assert ready[0] == pytest.approx(end + lengths[2])
    assert fleet.state_at(0, t) == "returning"
    # Sent to the top-right corner: it flies on to that waypoint, then straight there.
    target = 7
    distance = routes.oracle.distance(int(cells[0]), target)
    arrival2 = fleet.assign(0, target, int(cells[0]), float(ready[0]), distance, 0.5)
    assert arrival2 == pytest.approx(end + lengths[2] + distance)
    assert fleet.position_at(0, float(ready[0])) == pytest.approx(WALL.cell_center(home[2]))
    assert fleet.state_at(0, float(ready[0]) + 1e-6) == "flying"


def test_busy_uav_becomes_free_at_its_last_incident():
    fleet = _fleet(CORRIDOR, [0], [1.0], "return")
    _assign(fleet, 0, 3, t=0.0, service=2.0)  # arrives 3, free at 5
    cells, ready = fleet.ready_state(1.0)
    assert (cells[0], ready[0]) == (3, 5.0)
    _assign(fleet, 0, 6, t=1.0, service=1.0)  # from 3 at 5: arrives 8, free at 9
    cells, ready = fleet.ready_state(2.0)
    assert (cells[0], ready[0]) == (6, 9.0)
    assert fleet.state_at(0, 4.0) == "serving" and fleet.state_at(0, 6.0) == "flying"


# ---------------------------------------------------------------------- incidents
def test_poisson_arrival_rate():
    config = IncidentConfig(rate=0.8, n_incidents=20_000)
    stream = IncidentSampler(CORRIDOR, config).draw(np.random.default_rng(5))
    gaps = np.diff(np.r_[0.0, stream.times])
    mean, n = 1 / 0.8, gaps.size
    assert abs(gaps.mean() - mean) < 4 * mean / np.sqrt(n)  # exponential: sd = mean
    assert gaps.std() == pytest.approx(mean, rel=0.05)
    assert np.all(np.diff(stream.times) >= 0)
    assert set(np.unique(stream.cells)) <= set(CORRIDOR.free_cells.tolist())


def test_hotspot_weighting_shifts_incidents():
    field = Field.random(20, 20, 40, seed=1)
    hot = IncidentConfig(n_incidents=4000, hotspots=(Hotspot(cell=(4, 4), radius=3, weight=20),))
    weights = incident_weights(field, hot)
    rows, cols = np.divmod(field.free_cells, field.width)
    disc = np.hypot(rows - 4, cols - 4) <= 3
    np.testing.assert_array_equal(weights, np.where(disc, 21.0, 1.0))
    share = weights[disc].sum() / weights.sum()
    in_disc = set(field.free_cells[disc].tolist())
    rng = np.random.default_rng(2)
    cells = IncidentSampler(field, hot).draw(rng).cells
    frac = np.isin(cells, list(in_disc)).mean()
    assert abs(frac - share) < 4 * np.sqrt(share * (1 - share) / cells.size)
    uniform = IncidentSampler(field, IncidentConfig(n_incidents=4000)).draw(rng).cells
    assert np.isin(uniform, list(in_disc)).mean() < frac / 3


def test_service_time_distributions():
    rng = np.random.default_rng(3)
    for kind in ("constant", "exponential", "uniform"):
        config = IncidentConfig(n_incidents=5000, service_time=2.0, service_distribution=kind)
        service = IncidentSampler(CORRIDOR, config).draw(rng).service
        assert service.mean() == pytest.approx(2.0, rel=0.06)
        assert (service >= 0).all()
    assert (service <= 4.0).all()


# ---------------------------------------------------------------------- episodes
def _simulator(field: FieldConfig, n_uavs=2, **incidents) -> DispatchSimulator:
    return DispatchSimulator(field, UavConfig(n_uavs=n_uavs), IncidentConfig(**incidents))


def test_dropped_incidents_on_a_disconnected_field():
    field = FieldConfig(kind="ascii", ascii=SPLIT.to_ascii())
    sim = DispatchSimulator(field, UavConfig(n_uavs=1, bases=(0,)), IncidentConfig(n_incidents=40))
    sim.reset(np.random.default_rng(0))
    right = set(np.flatnonzero(SPLIT.components == SPLIT.components[6]).tolist())
    drops = 0
    while not sim.done:
        before = list(sim.timelines.legs[0])
        unreachable = sim.incident in right
        assert np.isinf(sim.etas[0]) == unreachable
        outcome = sim.decide(0)
        assert outcome.served == (not unreachable)
        if unreachable:
            drops += 1
            assert sim.timelines.legs[0] == before  # nothing queued on it
    metrics = sim.metrics()
    assert drops > 0 and metrics["dropped"] == drops
    assert metrics["served"] + metrics["dropped"] == metrics["n_incidents"] == 40


def test_incident_stream_depends_on_the_seed_not_on_decisions():
    runs = []
    for policy in ("oracle", "last"):
        sim = _simulator(FieldConfig(), n_uavs=3, rate=0.5, n_incidents=60)
        sim.reset(np.random.default_rng(11))
        seen = []
        while not sim.done:
            seen.append((sim.time, sim.incident))
            sim.decide(int(np.argmin(sim.etas)) if policy == "oracle" else 2)
        runs.append((seen, sim.timelines.bases.copy(), sim.metrics()["mean_response_time"]))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] < runs[1][2]


def test_spawn_draws_three_numbers_whatever_the_config():
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    spawn_episode_generators(a)
    b.integers(0, 2**63 - 1, size=3, dtype=np.int64)
    assert a.random() == b.random()


def test_regenerated_field_depends_on_the_rng():
    config = FieldConfig(params={"height": 12, "width": 12, "n_obstacles": 30}, regenerate=True)
    fields = []
    for seed in (0, 0, 1):
        sim = _simulator(config)
        sim.reset(np.random.default_rng(seed))
        fields.append(sim.field)
    assert fields[0] == fields[1] and fields[0] != fields[2]


def test_simulator_pickles_without_the_distance_tables():
    sim = _simulator(FieldConfig(), n_uavs=3, rate=0.5, n_incidents=30)
    sim.reset(np.random.default_rng(0))
    for _ in range(10):
        sim.decide(int(np.argmin(sim.etas)))
    blob = pickle.dumps(sim)
    assert len(blob) < 200_000
    copy = pickle.loads(blob)
    while not sim.done:
        k = int(np.argmin(sim.etas))
        assert sim.decide(k) == copy.decide(k)
    assert sim.metrics() == copy.metrics()


# ---------------------------------------------------------------------- properties
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(2, 7), st.integers(2, 7)),
    n_uavs=st.integers(1, 3),
    after=st.sampled_from(["return", "stay"]),
    rate=st.floats(0.05, 3.0),
)
def test_decision_invariants_hold_on_random_fields(seed, shape, n_uavs, after, rate):
    rng = np.random.default_rng(seed)
    n_obstacles = int(rng.integers(0, shape[0] * shape[1] - n_uavs + 1))
    params = {"height": shape[0], "width": shape[1], "n_obstacles": n_obstacles}
    speeds = tuple(float(s) for s in rng.uniform(0.5, 2.0, n_uavs))
    sim = DispatchSimulator(
        FieldConfig(params=params, seed=seed % 1000),
        UavConfig(n_uavs=n_uavs, speeds=speeds, after_service=after),
        IncidentConfig(rate=rate, n_incidents=15, service_distribution="exponential"),
    )
    sim.reset(rng)
    oracle, field = sim.routes.oracle, sim.field
    while not sim.done:
        t, target, cells, ready = sim.time, sim.incident, sim.uav_cells, sim.ready_times
        assert (ready >= t).all()
        distance = np.array([oracle.distance(int(c), target) for c in cells])
        np.testing.assert_array_equal(sim.etas, ready + distance / sim.speeds)
        for k in np.flatnonzero(ready == t):  # free now: it is at that cell
            assert sim.timelines.position_at(int(k), t) == pytest.approx(
                field.cell_center(cells[k])
            )
        k = int(rng.integers(0, n_uavs))
        outcome = sim.decide(k)
        assert outcome.served == np.isfinite(distance[k])
        if outcome.served:
            assert outcome.response_time == pytest.approx(ready[k] - t + distance[k] / speeds[k])
    metrics = sim.metrics()
    assert metrics["served"] + metrics["dropped"] == 15


def test_oracle_cache_folder_prepares_each_field_once(tmp_path, monkeypatch):
    from uav_dispatch.planner import Oracle
    from uav_dispatch.sim import routes as routes_module
    from uav_dispatch.sim.config import FieldConfig

    config = FieldConfig(
        kind="uniform",
        params={"height": 40, "width": 40, "n_obstacles": 200},
        seed=3,
        regenerate=False,
        engine="visibility_search",
        oracle_cache=str(tmp_path / "oracles"),
    )
    field = config.build()
    routes_module.routes_for.cache_clear()
    first = routes_module.routes_for_config(config, field)
    (saved,) = (tmp_path / "oracles").glob("*-visibility_search.npz")
    assert first.oracle.is_prepared
    # A second process (the per-process cache cleared) loads the file instead of preparing.
    routes_module.routes_for.cache_clear()
    monkeypatch.setattr(Oracle, "prepare", lambda self: pytest.fail("prepared again"))
    second = routes_module.routes_for_config(config, field)
    cells, target = field.free_cells[:5], int(field.free_cells[-1])
    np.testing.assert_array_equal(
        second.distances(cells, target), first.oracle.distances_from(cells, target)
    )
    assert saved.stat().st_size > 0 and not list((tmp_path / "oracles").glob(".*tmp*"))
    routes_module.routes_for.cache_clear()
