"""``uav-dispatch bench soak``: the growth verdict (fast) and a short soak (slow tier)."""

from __future__ import annotations

import pytest

from uav_dispatch.cli import main
from uav_dispatch.tools.benchmarks import soak


def test_growth_is_measured_from_the_first_reading_after_warm_up():
    phase = soak.SoakPhase("x", 1000, 0.1)
    phase.readings = [(100, 1000), (500, 1004), (1000, 1009)]
    assert phase.baseline == (100, 1000)
    assert phase.growth == pytest.approx(0.9) and phase.passed
    phase.readings[-1] = (1000, 1010)
    assert phase.growth == pytest.approx(1.0) and not phase.passed
    assert soak._checkpoints(1000, 0.1) == [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]


def test_bad_sizes_are_one_line_errors(capsys):
    assert main(["bench", "soak", "--steps", "5"]) == 2
    assert "--steps must be an integer >= 10" in capsys.readouterr().err


@pytest.mark.slow
def test_short_soak_stays_flat(capsys):
    # Half of each phase is warm-up here: the dispatch env's caches fill over its first steps.
    assert soak.run_soak(60_000, 12_000, warmup=0.5) == 0
    printed = capsys.readouterr().out
    assert printed.count("PASS") == 2 and "step     60000: RSS" in printed
