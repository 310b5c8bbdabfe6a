"""Limits of the scenario configs: float precision of the clock, finite rewards, moves that
can happen, sizes checked against memory before allocation, int and float weights mixed."""

from __future__ import annotations

import math
import re

import gymnasium
import numpy as np
import pytest

import uav_dispatch  # noqa: F401  (registers the env ids)
from uav_dispatch.envs.config import MAX_REWARD, DispatchConfig
from uav_dispatch.envs.fleet_config import FleetEnvConfig
from uav_dispatch.sim.config import (
    TIME_RESOLUTION,
    FlightConfig,
    IncidentConfig,
    ScenarioConfig,
    expected_end,
)
from uav_dispatch.sim.incidents import incident_weights
from uav_dispatch.world import memory
from uav_dispatch.world.memory import MemoryLimitError

FIELD = {"kind": "uniform", "params": {"height": 10, "width": 10, "n_obstacles": 10}}


# ---------------------------------------------------------------------- numbers
def test_integer_and_float_weights_mix() -> None:
    spots = [[[2, 2], 2, 5.5], {"cell": 7, "radius": 1.5, "weight": 3}]
    mixed = ScenarioConfig(field=FIELD, incidents={"background_weight": 1, "hotspots": spots})
    floats = ScenarioConfig(
        field=FIELD,
        incidents={
            "background_weight": 1.0,
            "hotspots": [[[2, 2], 2.0, 5.5], {"cell": 7, "radius": 1.5, "weight": 3.0}],
        },
    )
    assert mixed.incidents == floats.incidents
    assert type(mixed.incidents.background_weight) is float
    field = mixed.field.sample()
    weights = incident_weights(field, mixed.incidents)
    assert weights.dtype == np.float64
    assert np.array_equal(weights, incident_weights(field, floats.incidents))
    # Independent count: the cells within radius 2 of (2, 2) get 1 + 5.5.
    rows, cols = np.divmod(field.free_cells, field.width)
    near = np.hypot(rows - 2, cols - 2) <= 2
    assert np.all(weights[near & (np.abs(field.free_cells - 7) > 2)] >= 6.5)
    env = gymnasium.make("uav_dispatch/Dispatch-v0", field=FIELD, incidents=mixed.incidents)
    env.reset(seed=0)
    assert np.isfinite(env.step(0)[1])


def test_a_rate_whose_clock_swallows_flight_times_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"incidents\.rate=1e-300 .* t=5e\+301") as caught:
        ScenarioConfig(incidents={"rate": 1e-300})
    assert "float64 times are" in str(caught.value)
    end = expected_end(IncidentConfig(rate=1e-300))
    assert end + 1.0 == end  # the reason: a flight of one time unit would not register


@pytest.mark.parametrize("rate", [1e-7, 1e-3, 0.2, 1e6])
def test_rates_that_resolve_flight_times_are_accepted(rate: float) -> None:
    config = ScenarioConfig(incidents={"rate": rate})
    end = expected_end(config.incidents)
    assert abs((end + 1.0) - end - 1.0) <= TIME_RESOLUTION


def test_the_resolution_limit_counts_speed_and_service_time() -> None:
    ScenarioConfig(incidents={"rate": 1e-7})
    with pytest.raises(ValueError, match=r"fastest speed"):
        ScenarioConfig(incidents={"rate": 1e-7}, speeds=1e3)  # one cell in 1e-3
    with pytest.raises(ValueError, match=r"service_time=1e\+300"):
        ScenarioConfig(incidents={"service_time": 1e300})


def test_reward_scale_is_bounded_so_rewards_stay_finite() -> None:
    with pytest.raises(ValueError, match=r"reward_scale=1e\+308") as caught:
        DispatchConfig(reward_scale=1e308)
    most = float(re.search(r"use at most (\S+)$", str(caught.value)).group(1))
    DispatchConfig(reward_scale=most * 0.99)
    with pytest.raises(ValueError, match="reward_scale"):
        DispatchConfig(reward_scale=most * 1.01)
    with pytest.raises(ValueError, match=r"drop_penalty=1e\+21"):
        DispatchConfig(drop_penalty=1e21)
    env = gymnasium.make("uav_dispatch/Dispatch-v0", reward_scale=most * 0.99)
    env.reset(seed=1)
    rewards = [env.step(0)[1] for _ in range(5)]
    assert all(math.isfinite(r) and abs(r) <= MAX_REWARD for r in rewards)
    assert np.isfinite(np.float32(sum(rewards)))


# ---------------------------------------------------------------------- fleet moves
def test_a_step_longer_than_the_field_diagonal_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"dt=1e\+06: .* diagonal \(14\.1 cells\)"):
        FlightConfig(field=FIELD, dt=1e6)
    diagonal = math.hypot(10, 10)
    FlightConfig(field=FIELD, dt=diagonal / 2, speeds=2.0)
    with pytest.raises(ValueError, match=r"diagonal"):
        FlightConfig(field=FIELD, dt=diagonal / 2 * 1.001, speeds=[1.0, 1.0, 2.0])


def test_a_step_below_the_lattice_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"dt=1e-12: .* never move"):
        FleetEnvConfig(field=FIELD, dt=1e-12)
    FleetEnvConfig(field=FIELD, dt=1e-6)


def test_the_fleet_clock_must_resolve_a_step() -> None:
    FleetEnvConfig(field=FIELD, max_cycles=10**9)  # t = 5e8: steps of 0.5 still register
    with pytest.raises(ValueError, match=r"max_cycles=1000000000000000000 with dt=0\.5"):
        FleetEnvConfig(field=FIELD, max_cycles=10**18)
    end = 10.0**18 * 0.5
    assert end + 0.5 == end  # the reason


# ---------------------------------------------------------------------- sizes
@pytest.fixture
def small_machine(monkeypatch: pytest.MonkeyPatch) -> int:
    """The machine has 64 MiB available."""
    monkeypatch.setattr(memory, "available_bytes", lambda: 64 * 1024**2)
    return 64 * 1024**2


def test_n_incidents_is_checked_against_memory(small_machine: int) -> None:
    IncidentConfig(n_incidents=100_000)  # 12.2 MiB
    with pytest.raises(MemoryLimitError, match=r"incidents\.n_incidents=1000000.* 122\.1 MiB"):
        IncidentConfig(n_incidents=1_000_000)
    with pytest.raises(ValueError, match=r"90% of the 64\.0 MiB this machine has available"):
        IncidentConfig(n_incidents=10**10)


def test_image_scale_is_checked_against_memory(small_machine: int) -> None:
    DispatchConfig(field=FIELD, obstacle_image=True, image_scale=200)  # 2000x2000 pixels
    with pytest.raises(MemoryLimitError, match=r"image_scale=1000 .* 10000x10000 pixels"):
        DispatchConfig(field=FIELD, obstacle_image=True, image_scale=1000)
    DispatchConfig(field=FIELD, image_scale=10**5)  # no image: nothing allocated


def test_a_huge_field_fails_before_allocation(small_machine: int) -> None:
    huge = {"kind": "uniform", "params": {"height": 100_000, "width": 100_000, "n_obstacles": 0}}
    with pytest.raises(MemoryLimitError, match=r"field 100000x100000"):
        ScenarioConfig(field=huge)
    city = {"kind": "city", "params": {"height": 5000, "width": 5000}}
    with pytest.raises(MemoryLimitError, match=r"field 5000x5000"):
        ScenarioConfig(field=city)


def test_patch_size_is_bounded_by_the_field(small_machine: int) -> None:
    FleetEnvConfig(field=FIELD, patch_size=19)
    with pytest.raises(ValueError, match=r"patch_size=21 is wider than .* = 19"):
        FleetEnvConfig(field=FIELD, patch_size=21)
    with pytest.raises(MemoryLimitError, match=r"n_neighbors=100000000"):
        FleetEnvConfig(field=FIELD, n_neighbors=10**8)


def test_the_flight_distance_tables_are_checked(small_machine: int) -> None:
    # 400x400 = 160,000 cells x 16 B per UAV: 20 UAVs need 48.8 MiB, 24 need 58.6 MiB.
    big = {"kind": "uniform", "params": {"height": 400, "width": 400, "n_obstacles": 0}}
    FlightConfig(field=big, n_uavs=20)
    with pytest.raises(MemoryLimitError, match=r"n_uavs=24 on the 400x400 field.* 58\.6 MiB"):
        FlightConfig(field=big, n_uavs=24)


def test_an_unreadable_map_path_names_the_key(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"field\.path '.*' cannot be read: Is a directory"):
        ScenarioConfig(field={"kind": "movingai", "path": str(tmp_path)})
    with pytest.raises(ValueError, match=r"cannot be read: No such file or directory"):
        ScenarioConfig(field={"kind": "movingai", "path": str(tmp_path / "none.map")})


def test_a_huge_speed_is_blamed_on_speeds_not_the_rate() -> None:
    for speeds in (1e308, [1.0, 1e308, 1.0]):
        with pytest.raises(ValueError, match=r"^speeds: the fastest speed, 1e\+308") as caught:
            ScenarioConfig(speeds=speeds)
        assert "incidents.rate=" not in str(caught.value)


def test_bases_as_a_numpy_array_are_accepted_like_speeds() -> None:
    import numpy as np

    from uav_dispatch.sim.config import UavConfig

    listed = UavConfig(n_uavs=2, bases=[3, 5], speeds=[1.0, 2.0])
    arrays = UavConfig(n_uavs=2, bases=np.array([3, 5]), speeds=np.array([1.0, 2.0]))
    assert arrays.bases == listed.bases == (3, 5) and arrays.speeds == listed.speeds
    assert UavConfig(n_uavs=2, bases=np.array([[0, 3], [0, 5]])).bases == ((0, 3), (0, 5))
    with pytest.raises(ValueError, match=r"shape \(1, 1, 2\)"):
        UavConfig(n_uavs=1, bases=np.zeros((1, 1, 2), dtype=int))
