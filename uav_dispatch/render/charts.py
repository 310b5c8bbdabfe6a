"""Charts of plain numbers (no field): response-time distributions of several policies."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uav_dispatch.render import style


def plot_response_times(
    names: Sequence[str],
    samples: Sequence[Sequence[float]],
    means: Sequence[tuple[float, float, float]],
    *,
    title: str = "",
    ylabel: str = "response time",
) -> Figure:
    """Box plots of response times per policy, each with a mean and its interval beside it.

    Args:
        names: Policy names, one per box.
        samples: Response times of each policy (every served incident).
        means: ``(mean, low, high)`` per policy; ``nan`` bounds draw the mean alone and a
            ``nan`` mean draws nothing.
        title: Axes title.
        ylabel: Y axis label.

    Returns:
        A headless matplotlib ``Figure`` (save it with ``savefig``).
    """
    if not len(names) == len(samples) == len(means):
        raise ValueError("names, samples and means must have one entry per policy")
    figure = Figure(figsize=(1.6 + 1.4 * len(names), 4.2), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    positions = np.arange(1, len(names) + 1)
    data = [np.asarray(s, dtype=float) if len(s) else np.array([np.nan]) for s in samples]
    ax.boxplot(
        data,
        positions=positions,
        widths=0.5,
        flierprops={"markersize": 2, "alpha": 0.4},
        medianprops={"color": "black"},
    )
    for x, (mean, low, high) in zip(positions, means, strict=True):
        if math.isfinite(mean):
            err = [[mean - low], [high - mean]] if math.isfinite(low) else None
            ax.errorbar(x + 0.33, mean, yerr=err, fmt="D", color=style.TARGET_COLOR, capsize=4)
    ax.set_xticks(positions, list(names), rotation=15)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    return figure
