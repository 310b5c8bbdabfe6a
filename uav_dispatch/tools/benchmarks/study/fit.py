"""Fits of time against x (the paper's regressions) and the power law used to extrapolate.

Two different models, for two different jobs:

- :func:`fit_polynomial` is the paper's regression: ordinary least squares of seconds on a
  full polynomial in x (cubic in cells for scenario 2, a line for scenarios 3 and 4), with the
  coefficient of determination R^2 = 1 - SS_res / SS_tot. It is fitted to measured runs only.
- :func:`fit_scale` fits ``t = a * n^p`` with the exponent fixed by the engine's complexity
  (p = 3 for every all-pairs engine: the leading term of its cubic) to the engine's runs at its
  largest measured size, where the leading term dominates most (at small sizes fixed costs do:
  this project's kernel needs tens of milliseconds at 80 cells, so a fit through them would
  predict minutes at 900). It predicts the time of a run beyond the engine's budget; such rows
  are marked ``extrapolated``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["PolyFit", "fit_polynomial", "fit_scale", "format_polynomial", "r_squared"]

#: How many of the largest measured sizes the extrapolation scale is fitted to.
SCALE_POINTS = 1


@dataclass(frozen=True)
class PolyFit:
    """A least-squares polynomial fit.

    Attributes:
        coefficients: Highest power first (as :func:`numpy.polyval` takes them).
        r2: Coefficient of determination on the fitted points (``nan`` when y is constant).
        n_points: Number of points fitted.
    """

    coefficients: tuple[float, ...]
    r2: float
    n_points: int

    @property
    def degree(self) -> int:
        """Degree of the polynomial."""
        return len(self.coefficients) - 1

    def __call__(self, x: object) -> np.ndarray:
        """Evaluate the polynomial at ``x``."""
        return np.polyval(self.coefficients, np.asarray(x, dtype=np.float64))


def r_squared(y: Sequence[float] | np.ndarray, predicted: Sequence[float] | np.ndarray) -> float:
    """``1 - SS_res / SS_tot``; ``nan`` when ``y`` has no spread (R^2 is undefined there)."""
    y = np.asarray(y, dtype=np.float64)
    residual = float(np.sum((y - np.asarray(predicted, dtype=np.float64)) ** 2))
    total = float(np.sum((y - y.mean()) ** 2))
    if total == 0.0:
        return float("nan")
    return 1.0 - residual / total


def fit_polynomial(
    x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray, degree: int
) -> PolyFit | None:
    """Least-squares polynomial of ``degree`` through ``(x, y)``.

    x is scaled to [0, 1] for the solve (a cubic in 10,000 cells spans 12 orders of magnitude)
    and the coefficients are mapped back.

    Args:
        x: Abscissae (every repeat is a point; repeated x values are fine).
        y: Seconds.
        degree: Polynomial degree (>= 0).

    Returns:
        The fit, or ``None`` when there are fewer distinct x values than coefficients.

    Example:
        >>> fit = fit_polynomial([1, 2, 3, 4, 5], [3, 10, 29, 66, 127], 3)  # x^3 + 2
        >>> round(fit.coefficients[0], 6), round(float(fit(6)), 6), fit.r2
        (1.0, 218.0, 1.0)
    """
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x and y must be 1-D of the same length, got {x.shape} and {y.shape}")
    if np.unique(x).size < degree + 1:
        return None
    scale = float(np.max(np.abs(x))) or 1.0
    scaled = np.polyfit(x / scale, y, degree)
    powers = np.arange(degree, -1, -1)
    coefficients = scaled / scale**powers
    fit = PolyFit(tuple(float(c) for c in coefficients), 0.0, int(x.size))
    return PolyFit(fit.coefficients, r_squared(y, fit(x)), fit.n_points)


def fit_scale(
    n: Sequence[float] | np.ndarray, t: Sequence[float] | np.ndarray, power: float
) -> float:
    """The ``a`` of ``t = a * n^power`` from the runs at the largest ``n``.

    ``a`` is the geometric mean of ``t / n^power`` over the runs (every repeat) at the
    :data:`SCALE_POINTS` largest distinct ``n`` (small runs are dominated by fixed overheads,
    not by the leading term).

    Raises:
        ValueError: No runs, or a non-positive ``n`` or ``t``.

    Example:
        >>> round(fit_scale([10, 100, 1000, 1000], [0.5, 1.0, 900.0, 1100.0], 3) * 1e6, 3)
        0.995
    """
    n = np.asarray(n, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if n.size == 0 or n.shape != t.shape:
        raise ValueError("fit_scale needs at least one (n, t) pair of equal-length arrays")
    if (n <= 0).any() or (t <= 0).any():
        raise ValueError("fit_scale needs positive n and t")
    largest = np.unique(n)[-SCALE_POINTS:]
    keep = np.isin(n, largest)
    return float(np.exp(np.mean(np.log(t[keep]) - power * np.log(n[keep]))))


def format_polynomial(coefficients: Sequence[float], variable: str = "x") -> str:
    """``6e-10 x^3 + 3e-06 x^2 - 0.0074``: a polynomial as text (zero terms left out)."""
    degree = len(coefficients) - 1
    terms: list[str] = []
    for power, value in zip(range(degree, -1, -1), coefficients, strict=True):
        if value == 0.0 or not math.isfinite(value):
            continue
        magnitude = f"{abs(value):.3g}"
        name = "" if power == 0 else (f" {variable}" if power == 1 else f" {variable}^{power}")
        sign = "-" if value < 0 else "+"
        terms.append(f"{sign} {magnitude}{name}")
    if not terms:
        return "0"
    text = " ".join(terms)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]
