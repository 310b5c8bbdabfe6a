"""Normalised scores of an evaluation: regret against the hindsight optimum and the share of the
greedy-to-hindsight gap a policy closes.

Every policy is played on the same seeded episodes, so the per-episode mean response times
``J[policy][i]`` are paired samples. With ``hindsight`` (the episode's clairvoyant optimum) and
``oracle`` (the greedy rule) among the policies:

- the **hindsight regret** of a policy is the mean over episodes of ``J[policy][i] -
  J[hindsight][i]``, with a two-sided 95 % Student t interval over the paired differences
  (:func:`mean_interval`);
- the **share of the gap closed** is ``(mean(J_oracle) - mean(J_policy)) / (mean(J_oracle) -
  mean(J_hindsight))``: a ratio of the episodes' *means*, never a mean of per-episode ratios
  (greedy is optimal on some episodes, whose ratio would be 0 / 0). 0 is greedy, 1 is the
  optimum, a negative share is worse than greedy. Its interval is a paired percentile
  bootstrap: episodes are resampled with replacement (the same episodes for all three
  policies, and for every policy of the table), from a fixed seed, so the interval is
  reproducible (:func:`gap_closed_interval`).

Only numpy; the tests check both against independent computations (scipy's t quantiles and
bootstrap, and an explicit loop).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

#: The policy whose value is the optimum (the clairvoyant plan of each episode).
HINDSIGHT = "hindsight"
#: The greedy rule the gap is measured from.
GREEDY = "oracle"
#: Bootstrap resamples of the gap-share interval, and the seed of their draw.
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
#: Columns the scores add to ``summary.csv``, in order.
SCORE_FIELDS = (
    "hindsight_regret",
    "hindsight_regret_ci95_low",
    "hindsight_regret_ci95_high",
    "gap_closed",
    "gap_closed_ci95_low",
    "gap_closed_ci95_high",
)
SCORE_INTERVAL = (
    "hindsight_regret: two-sided 95% Student t interval of the paired differences; "
    "gap_closed = (mean J_oracle - mean J_policy) / (mean J_oracle - mean J_hindsight) over "
    f"the episodes' means, 95% paired percentile bootstrap ({BOOTSTRAP_RESAMPLES} resamples "
    f"of the episodes, seed {BOOTSTRAP_SEED})"
)

# Student t 0.975 quantiles for 1..30 degrees of freedom (scipy.stats.t.ppf, 6 decimals).
_T975 = (12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004,
         2.262157, 2.228139, 2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905,
         2.109816, 2.100922, 2.093024, 2.085963, 2.079614, 2.073873, 2.068658, 2.063899,
         2.059539, 2.055529, 2.051831, 2.048407, 2.045230, 2.042272)  # fmt: skip
_Z975 = 1.959963984540054


def t_quantile_975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom (``df >= 1``).

    A table up to 30, then the Cornish-Fisher expansion (error below 1e-7), so no scipy.
    """
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = _Z975
    terms = (
        (z**3 + z) / 4,
        (5 * z**5 + 16 * z**3 + 3 * z) / 96,
        (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384,
        (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160,
    )
    return z + sum(g / df ** (i + 1) for i, g in enumerate(terms))


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean of the finite values and its 95 % t interval.

    ``nan`` for the mean when no value is finite, and for the bounds with fewer than two.
    """
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan, math.nan
    half = t_quantile_975(x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, mean - half, mean + half


def _paired(*samples: Sequence[float]) -> tuple[np.ndarray, ...]:
    """The samples as float64 arrays of one length, restricted to the episodes where every
    one is finite (an episode that served nothing has no mean response time)."""
    arrays = [np.asarray(s, dtype=np.float64) for s in samples]
    if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1:
        raise ValueError(
            f"paired samples must be 1-D and of one length, got shapes {[a.shape for a in arrays]}"
        )
    keep = np.logical_and.reduce([np.isfinite(a) for a in arrays])
    return tuple(a[keep] for a in arrays)


def gap_closed(
    oracle: Sequence[float], policy: Sequence[float], hindsight: Sequence[float]
) -> float:
    """``(mean(oracle) - mean(policy)) / (mean(oracle) - mean(hindsight))`` over the episodes
    where all three are finite; ``nan`` when that gap is not positive (greedy optimal on
    every episode) or no episode is left."""
    o, p, h = _paired(oracle, policy, hindsight)
    if o.size == 0:
        return math.nan
    gap = float(o.mean() - h.mean())
    if not gap > 0:
        return math.nan
    return float(o.mean() - p.mean()) / gap


def bootstrap_indices(n: int, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED):
    """int64 ``(resamples, n)``: episode indices drawn with replacement, from ``seed``."""
    if n < 1 or resamples < 1:
        raise ValueError(f"need n >= 1 and resamples >= 1, got n={n}, resamples={resamples}")
    return np.random.default_rng(seed).integers(0, n, size=(resamples, n))


def gap_closed_interval(
    oracle: Sequence[float],
    policy: Sequence[float],
    hindsight: Sequence[float],
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = 0.95,
) -> tuple[float, float, float]:
    """``(share, low, high)``: :func:`gap_closed` and its paired percentile bootstrap interval.

    Each resample draws the episodes with replacement (one draw of indices shared by the
    three samples) and takes the share of its means. A resample without a positive gap
    (only episodes where greedy is optimal) has no share; when more than ``1 - confidence``
    of the resamples have none, the episodes cannot bound the share and the interval is
    ``nan``, otherwise it is taken over the resamples that have one. Fewer than two episodes:
    ``nan`` bounds.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    share = gap_closed(oracle, policy, hindsight)
    o, p, h = _paired(oracle, policy, hindsight)
    if o.size < 2 or math.isnan(share):
        return share, math.nan, math.nan
    index = bootstrap_indices(o.size, resamples, seed)
    mo, mp, mh = (a[index].mean(axis=1) for a in (o, p, h))
    gap = mo - mh
    valid = gap > 0
    if valid.mean() < confidence:
        return share, math.nan, math.nan
    shares = (mo[valid] - mp[valid]) / gap[valid]
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(shares, [tail, 100 - tail])
    return share, float(low), float(high)


def hindsight_scores(means: Mapping[str, Sequence[float]]) -> dict[str, dict[str, float]]:
    """The :data:`SCORE_FIELDS` of every policy, from its per-episode mean response times.

    Args:
        means: Policy name -> its mean response time on each episode (the same episodes, in
            the same order, for every policy).

    Returns:
        Policy name -> the score columns: the hindsight regret when :data:`HINDSIGHT` is among
        the policies, the gap share when :data:`GREEDY` is too; ``nan`` otherwise.
    """
    nan3 = (math.nan,) * 3
    hindsight = means.get(HINDSIGHT)
    oracle = means.get(GREEDY)
    scores = {}
    for name, values in means.items():
        regret, share = nan3, nan3
        if hindsight is not None:
            p, h = _paired(values, hindsight)
            regret = mean_interval(p - h)
            if oracle is not None:
                share = gap_closed_interval(oracle, values, hindsight)
        scores[name] = dict(zip(SCORE_FIELDS, (*regret, *share), strict=True))
    return scores


def _number(x: float, width: int) -> str:
    return f"{x:{width}.3f}" if math.isfinite(x) else f"{'-':>{width}}"


def _interval(low: float, high: float) -> str:
    return f"[{_number(low, 0)}, {_number(high, 0)}]" if math.isfinite(low) else "n/a"


def score_header() -> str:
    """The printed table's header of the score columns (after the regret's)."""
    return f"{'vs hindsight':>13} {'95% CI':<20}{'gap closed':>11} {'95% CI':<20}"


def score_cells(row: Mapping[str, float]) -> str:
    """One summary row's score columns, aligned with :func:`score_header`."""
    return (
        f"{_number(row['hindsight_regret'], 13)} "
        f"{_interval(row['hindsight_regret_ci95_low'], row['hindsight_regret_ci95_high']):<20}"
        f"{_number(row['gap_closed'], 11)} "
        f"{_interval(row['gap_closed_ci95_low'], row['gap_closed_ci95_high']):<20}"
    )
