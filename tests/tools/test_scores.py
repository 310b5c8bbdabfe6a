"""Normalised scores (regret vs hindsight, share of the greedy-to-hindsight gap closed) against
independent computations, and their place in the evaluation's summary and table."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from uav_dispatch.tools.evaluation import evaluate as ev
from uav_dispatch.tools.evaluation import scores


def synthetic(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-episode means: hindsight <= policy-ish <= oracle, greedy optimal on some."""
    rng = np.random.default_rng(seed)
    hindsight = rng.uniform(2.0, 4.0, n)
    gap = rng.exponential(0.5, n) * (rng.random(n) < 0.7)  # 30 % of episodes: greedy optimal
    oracle = hindsight + gap
    policy = hindsight + gap * rng.uniform(0.2, 0.9, n) + rng.normal(0, 0.05, n)
    return oracle, policy, hindsight


def test_gap_closed_is_the_ratio_of_means_not_a_mean_of_ratios():
    oracle, policy, hindsight = synthetic(30)
    expected = (oracle.mean() - policy.mean()) / (oracle.mean() - hindsight.mean())
    assert scores.gap_closed(oracle, policy, hindsight) == pytest.approx(expected, rel=1e-12)
    # The per-episode ratio is undefined where greedy is optimal, and a different number.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = (oracle - policy) / (oracle - hindsight)
    assert not np.isfinite(ratios).all()
    assert scores.gap_closed(oracle, policy, hindsight) != pytest.approx(
        np.nanmean(ratios[np.isfinite(ratios)])
    )
    assert scores.gap_closed(oracle, oracle, hindsight) == 0.0
    assert scores.gap_closed(oracle, hindsight, hindsight) == pytest.approx(1.0)
    # Episodes without a finite mean drop out of all three samples together.
    o, p, h = (
        np.append(a, b)
        for a, b in zip((oracle, policy, hindsight), (9.0, np.nan, 1.0), strict=True)
    )
    assert scores.gap_closed(o, p, h) == pytest.approx(expected, rel=1e-12)
    assert math.isnan(scores.gap_closed(hindsight, policy, hindsight))  # no gap at all


def test_bootstrap_interval_equals_an_explicit_loop_and_is_reproducible():
    oracle, policy, hindsight = synthetic(12)
    share, low, high = scores.gap_closed_interval(oracle, policy, hindsight, resamples=500, seed=7)
    # Independent twin: the same index draw, then plain Python sums per resample.
    draws = np.random.default_rng(7).integers(0, 12, size=(500, 12))
    shares = []
    for row in draws.tolist():
        mo = sum(oracle[i] for i in row) / 12
        mp = sum(policy[i] for i in row) / 12
        mh = sum(hindsight[i] for i in row) / 12
        if mo - mh > 0:
            shares.append((mo - mp) / (mo - mh))
    assert len(shares) >= 0.95 * 500
    assert (low, high) == pytest.approx(tuple(np.percentile(shares, [2.5, 97.5])), rel=1e-9)
    assert low < share < high
    again = scores.gap_closed_interval(oracle, policy, hindsight, resamples=500, seed=7)
    assert again == (share, low, high)


def test_bootstrap_interval_agrees_with_scipy():
    stats = pytest.importorskip("scipy.stats")
    oracle, policy, hindsight = synthetic(40, seed=11)

    def statistic(o, p, h, axis=-1):
        mo, mp, mh = o.mean(axis=axis), p.mean(axis=axis), h.mean(axis=axis)
        return (mo - mp) / (mo - mh)

    reference = stats.bootstrap(
        (oracle, policy, hindsight), statistic, paired=True, vectorized=True,
        n_resamples=20000, method="percentile", random_state=np.random.default_rng(1),
    ).confidence_interval  # fmt: skip
    _, low, high = scores.gap_closed_interval(oracle, policy, hindsight, resamples=20000)
    width = reference.high - reference.low
    assert low == pytest.approx(reference.low, abs=0.05 * width)
    assert high == pytest.approx(reference.high, abs=0.05 * width)


def test_interval_is_nan_when_the_episodes_cannot_bound_it():
    # Two episodes, greedy optimal on one: a quarter of the resamples have no gap.
    share, low, high = scores.gap_closed_interval([3.0, 2.0], [2.5, 2.0], [2.0, 2.0])
    assert share == pytest.approx(0.5) and math.isnan(low) and math.isnan(high)
    assert all(math.isnan(x) for x in scores.gap_closed_interval([2.0], [2.0], [1.0])[1:])
    with pytest.raises(ValueError, match="confidence"):
        scores.gap_closed_interval([2.0], [2.0], [1.0], confidence=1.5)
    with pytest.raises(ValueError, match="one length"):
        scores.gap_closed([1.0, 2.0], [1.0], [1.0])


def test_hindsight_scores_per_policy():
    oracle, policy, hindsight = synthetic(20)
    table = scores.hindsight_scores({"oracle": oracle, "p": policy, "hindsight": hindsight})
    assert table["hindsight"]["hindsight_regret"] == 0.0
    assert table["hindsight"]["gap_closed"] == pytest.approx(1.0)
    assert table["hindsight"]["gap_closed_ci95_low"] == pytest.approx(1.0)
    assert table["oracle"]["gap_closed"] == 0.0 == table["oracle"]["gap_closed_ci95_high"]
    assert table["oracle"]["hindsight_regret"] == pytest.approx(np.mean(oracle - hindsight))
    mean, low, high = ev.mean_interval(policy - hindsight)
    row = table["p"]
    assert (
        row["hindsight_regret"],
        row["hindsight_regret_ci95_low"],
        row["hindsight_regret_ci95_high"],
    ) == (mean, low, high)
    assert row["gap_closed_ci95_low"] < row["gap_closed"] < row["gap_closed_ci95_high"]
    # Without oracle: regret only; without hindsight: nothing.
    alone = scores.hindsight_scores({"p": policy, "hindsight": hindsight})["p"]
    assert alone["hindsight_regret"] == mean and math.isnan(alone["gap_closed"])
    assert all(math.isnan(v) for v in scores.hindsight_scores({"p": policy})["p"].values())


def _result(name: str, episode: int, value: float) -> ev.EpisodeResult:
    return ev.EpisodeResult(
        policy=name, episode=episode, seed=episode, n_incidents=2, served=2, dropped=0,
        mean_response_time=value, p50_response_time=value, p90_response_time=value,
        episode_return=-2 * value, steps=2, response_times=(value, value),
    )  # fmt: skip


def test_summary_table_and_csv_carry_the_scores(tmp_path):
    oracle, policy, hindsight = synthetic(8)
    names = ("oracle", "p", "hindsight")
    episodes = tuple(
        _result(name, i, float(values[i]))
        for i in range(8)
        for name, values in zip(names, (oracle, policy, hindsight), strict=True)
    )
    result = ev.Evaluation(
        "uav_dispatch/Dispatch-v0", {}, None, names, tuple(range(8)), episodes, 0.0
    )
    rows = {row["policy"]: row for row in result.summary()}
    expected = scores.gap_closed_interval(oracle, policy, hindsight)
    assert (rows["p"]["gap_closed"], rows["p"]["gap_closed_ci95_low"]) == expected[:2]
    assert rows["p"]["regret"] == pytest.approx(np.mean(policy - oracle))
    table = ev.format_table(result)
    assert "gap closed" in table and "vs hindsight" in table
    assert f"{expected[0]:.3f}" in table.splitlines()[3]
    written = ev.write_outputs(result, tmp_path / "out")
    with open(written[1], newline="") as handle:
        summary = list(csv.DictReader(handle))
    assert list(summary[0]) == list(ev.SUMMARY_FIELDS)
    assert float(summary[1]["gap_closed"]) == pytest.approx(expected[0])
    plain = ev.Evaluation("e", {}, None, ("oracle",), (0,), episodes[:1], 0.0)
    assert "gap closed" not in ev.format_table(plain)
