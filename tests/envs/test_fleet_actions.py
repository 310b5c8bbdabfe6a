"""The fleet env's input checks: bools are not headings, a malformed action names its agent,
a ``dt`` at which no move could happen and a render size beyond memory are refused."""

from __future__ import annotations

import numpy as np
import pytest

from uav_dispatch import fleet_v0
from uav_dispatch.world import memory
from uav_dispatch.world.memory import MemoryLimitError

SMALL = {
    "field": {"kind": "uniform", "params": {"height": 8, "width": 8, "n_obstacles": 10}},
    "n_uavs": 3,
    "incidents": {"rate": 0.5, "n_incidents": 6, "service_time": 0.5},
    "max_cycles": 20,
}


def started(**overrides) -> fleet_v0.FleetEnv:
    env = fleet_v0.parallel_env(**{**SMALL, **overrides})
    env.reset(seed=0)
    return env


@pytest.mark.parametrize(
    "bad", [True, np.bool_(False), np.array(True), 2.0, "3", None, [1, 2], np.array([1])]
)
def test_discrete_actions_reject_non_integers_naming_the_agent(bad: object) -> None:
    env = started(action_type="discrete")
    actions = {"uav_0": 1, "uav_1": bad, "uav_2": 16}
    with pytest.raises(TypeError, match=r"actions\['uav_1'\] must be an integer heading"):
        env.step(actions)


def test_discrete_integers_of_any_kind_are_headings() -> None:
    a, b = started(action_type="discrete"), started(action_type="discrete")
    for _ in range(5):
        plain = a.step({"uav_0": 3, "uav_1": 16, "uav_2": 0})
        typed = b.step({"uav_0": np.int8(3), "uav_1": np.array(16), "uav_2": np.uint64(0)})
        for got, want in zip(typed, plain, strict=True):
            assert got.keys() == want.keys()
        assert all(np.array_equal(typed[0][k], plain[0][k]) for k in plain[0])
    with pytest.raises(ValueError, match=r"actions\['uav_2'\]=17 is outside Discrete\(17\)"):
        a.step({"uav_0": 0, "uav_1": 0, "uav_2": 17})


@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (0.5, ValueError),
        ([0.1, [0.2]], TypeError),
        ("up", TypeError),
        ([0.1, 0.2, 0.3], ValueError),
    ],
)
def test_continuous_mixed_lists_name_the_agent(bad: object, error: type[Exception]) -> None:
    env = started()
    with pytest.raises(error, match=r"actions\['uav_2'\]"):
        env.step({"uav_0": [0.1, 0.2], "uav_1": np.zeros(2), "uav_2": bad})


def test_a_dt_that_blocks_every_move_is_refused() -> None:
    with pytest.raises(ValueError, match=r"dt=1e\+06: a step of speed \* dt = 1e\+06 cells"):
        fleet_v0.parallel_env(**SMALL, dt=1e6)
    diagonal = float(np.hypot(8, 8))  # speed 1: the step is dt cells
    assert fleet_v0.parallel_env(**SMALL, dt=diagonal).config.dt == diagonal
    with pytest.raises(ValueError, match=r"longer than the 8x8 field's diagonal \(11\.3 cells\)"):
        fleet_v0.parallel_env(**SMALL, dt=diagonal * 1.001)


def test_render_sizes_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match=r"render_size 70000x10: .* 65535 pixels a side"):
        fleet_v0.parallel_env(**SMALL, render_size=(70000, 10))
    monkeypatch.setattr(memory, "available_bytes", lambda: 100 * 1024**2)
    fleet_v0.parallel_env(**SMALL, render_size=(2000, 2000))  # 38.1 MiB
    with pytest.raises(MemoryLimitError, match=r"render_size 4000x4000 needs 152\.6 MiB"):
        fleet_v0.parallel_env(**SMALL, render_size=(4000, 4000))
