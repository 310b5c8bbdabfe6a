"""``uav-dispatch bench state`` and ``bench hindsight``: the measurement runs and bad options
are refused before any work."""

from __future__ import annotations

import pytest

from uav_dispatch.cli import main
from uav_dispatch.tools.benchmarks.state import measure_state


def test_state_round_trip_is_measured_beside_a_step() -> None:
    result = measure_state("tiny", duration=0.05)
    assert set(result) == {"env_round_trip", "sim_round_trip", "step_with_sim_restore"}
    assert all(0 < seconds < 0.1 for seconds in result.values())
    # The env's round trip contains the simulator's.
    assert result["env_round_trip"] > 0.5 * result["sim_round_trip"]


@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "hindsight", "--time-limit", "0"],
        ["bench", "hindsight", "--episodes", "0"],
        ["bench", "state", "--config", "fleet/tiny"],
        ["bench", "state", "--duration", "0"],
    ],
)
def test_bad_options_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert capsys.readouterr().err.strip()
