"""What a training run reports: the oracle's reference return, learning curves, comparisons.

The learning curve of a dispatch run plots the return per decision (one decision per
incident: minus its response time, or minus the drop penalty) of the training episodes
(monitor CSVs, rolling mean) and of the ``EvalCallback`` evaluations (mean and standard
deviation over their episodes), with the oracle's on the same axis. A fleet run plots the
return per agent and episode (SuperSuit makes every agent a monitored slot) against the oracle
flight policy's.
"""

from __future__ import annotations

import csv
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from uav_dispatch.policies.dispatch import DispatchPolicy
from uav_dispatch.policies.learned import SB3Policy
from uav_dispatch.sim.yaml_io import load_yaml
from uav_dispatch.tools.evaluation.evaluate import evaluate, format_table, write_outputs
from uav_dispatch.tools.evaluation.fleet import compare_fleet, evaluate_fleet, format_fleet_table
from uav_dispatch.tools.io import save_figure
from uav_dispatch.tools.training.config import TrainSpec
from uav_dispatch.tools.training.envs import EVAL_SEED_OFFSET

#: Seed of the first comparison episode: apart from the training and evaluation resets.
COMPARE_SEED = 20_000
#: Baselines a dispatch model is compared with (besides the oracle, the reference).
DISPATCH_BASELINES = ("oracle", "nearest_straight_line", "nearest_idle", "random")
#: Episodes of the rolling mean of the training curve.
WINDOW = 50


def oracle_reference(spec: TrainSpec, episodes: int = 10) -> dict[str, Any]:
    """The oracle's mean episode return (and per step) on evaluation-seeded episodes."""
    seed = spec.seed + EVAL_SEED_OFFSET
    if spec.is_fleet:
        rows = evaluate_fleet(spec.env_kwargs, ["oracle_flight"], episodes, seed)
        returns = [r["agent_return"] for r in rows]
        steps = [r["steps"] for r in rows]
        policy = "oracle_flight"
    else:
        result = evaluate(spec.env_id, spec.env_kwargs, ["oracle"], episodes, seed)
        returns = [e.episode_return for e in result.episodes]
        steps = [e.steps for e in result.episodes]
        policy = "oracle"
    return {
        "policy": policy,
        "episodes": episodes,
        "seed": seed,
        "episode_return": float(np.mean(returns)),
        "return_per_step": float(np.mean(np.asarray(returns) / np.asarray(steps))),
        "per": "agent" if spec.is_fleet else "episode",
    }


def read_monitor(folder: Path) -> dict[str, np.ndarray]:
    """Every ``*.monitor.csv`` in ``folder``: episodes ordered by wall time, with ``r``, ``l``,
    ``t`` and ``steps`` (cumulative length over all envs: an estimate of the timestep)."""
    rows = []
    for path in sorted(Path(folder).glob("*monitor.csv")):
        with path.open(encoding="utf-8") as handle:
            next(handle)  # the JSON header line
            rows += [(float(r["r"]), int(r["l"]), float(r["t"])) for r in csv.DictReader(handle)]
    rows.sort(key=lambda row: row[2])
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    return {"r": data[:, 0], "l": data[:, 1], "t": data[:, 2], "steps": np.cumsum(data[:, 1])}


def read_evaluations(path: Path) -> dict[str, np.ndarray] | None:
    """``EvalCallback``'s ``evaluations.npz`` (``timesteps``, ``results``, ``ep_lengths``)."""
    if not Path(path).is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: np.asarray(data[key]) for key in ("timesteps", "results", "ep_lengths")}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        # numpy's own words ("allow_pickle=False", a missing key's repr) mean nothing here.
        reason = "an entry is missing" if isinstance(error, KeyError) else "damaged or not numpy"
        raise ValueError(f"{path}: not an EvalCallback evaluations file ({reason})") from None


def _rolling(values: np.ndarray, window: int) -> np.ndarray:
    if values.size == 0:
        return values
    kernel = np.ones(min(window, values.size))
    return np.convolve(values, kernel, "valid") / kernel.size


def plot_learning_curve(run_dir: Path, reference: dict[str, Any] | None, title: str = ""):
    """The run's learning curve as a headless matplotlib ``Figure`` (see the module doc)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    per_step = reference is None or reference.get("per") == "episode"
    figure = Figure(figsize=(6.4, 3.8), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    train = read_monitor(run_dir / "monitor")
    y = train["r"] / train["l"] if per_step else train["r"]
    if y.size:
        window = min(WINDOW, y.size)
        ax.plot(
            train["steps"][window - 1 :],
            _rolling(y, window),
            lw=1.2,
            label=f"training (rolling mean of {window} episodes)",
        )
    evals = read_evaluations(run_dir / "eval" / "evaluations.npz")
    if evals is not None and evals["timesteps"].size:
        value = evals["results"] / evals["ep_lengths"] if per_step else evals["results"]
        mean, std = value.mean(axis=1), value.std(axis=1)
        ax.errorbar(
            evals["timesteps"],
            mean,
            yerr=std,
            fmt="o-",
            ms=3,
            lw=1,
            capsize=2,
            label="evaluation (deterministic, mean ± sd)",
        )
    if reference is not None:
        level = reference["return_per_step"] if per_step else reference["episode_return"]
        ax.axhline(level, color="black", ls="--", lw=1, label=f"{reference['policy']} (reference)")
        zoom(ax, level)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(_reward_label(run_dir) if per_step else "return per agent and episode")
    ax.set_title(title or run_dir.name, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return figure


def zoom(ax, level: float) -> None:
    """Keep the oracle's level readable: early returns far below it leave the axes (they are
    many times worse) instead of squashing the curves near it."""
    if level < 0 and ax.get_ylim()[0] < 3 * level:
        ax.set_ylim(bottom=3 * level)
        ax.annotate(
            "early evaluations below the axis",
            (0.01, 0.02),
            xycoords="axes fraction",
            fontsize=7,
            color="gray",
        )


def _reward_label(run_dir: Path) -> str:
    """The y label of a dispatch curve, with the reward scale the run trained with."""
    try:
        config = load_yaml(run_dir / "config.yaml")
        kwargs = config.get("env_kwargs") or {}
    except (OSError, ValueError, AttributeError):
        return "return per decision"
    scale, drop = kwargs.get("reward_scale", 1.0), kwargs.get("drop_penalty", 100.0)
    return f"return per decision\n(-{scale:g} x response time, -{drop:g} per drop)"


def write_learning_curve(run_dir: Path, reference: dict[str, Any] | None) -> Path:
    """``run_dir / "learning_curve.png"``, atomically."""
    return save_figure(
        plot_learning_curve(run_dir, reference), run_dir / "learning_curve.png", dpi=110
    )


def compare_run(
    run_dir: Path, spec: TrainSpec, episodes: int, seed: int = COMPARE_SEED
) -> tuple[list[dict[str, Any]], str]:
    """Compare the run's model with the baselines into ``run_dir / "evaluation"``, on the
    env it was trained on (``spec.env_kwargs``: the response times do not depend on the
    reward scale).

    Returns:
        The summary rows (one per policy, as in ``summary.csv``) and the table as text.
    """
    model = run_dir / "model.zip"
    out = run_dir / "evaluation"
    if spec.is_fleet:
        summary = compare_fleet(
            spec.env_kwargs, ["oracle_flight", "straight_line", f"sb3:{model}"], episodes, seed, out
        )
        return summary, format_fleet_table(summary)

    policies: list[str | DispatchPolicy] = [*DISPATCH_BASELINES, SB3Policy(model)]
    result = evaluate(spec.env_id, spec.env_kwargs, policies, episodes, seed)
    write_outputs(result, out, {"model": str(model), "scenario": spec.scenario})
    return result.summary(), format_table(result)


def load_summary(path: Path) -> list[dict[str, Any]]:
    """A ``summary.json``'s rows (``None`` for non-finite numbers, as written)."""
    return json.loads(Path(path).read_text(encoding="utf-8"))["summary"]


def fmt(value: Any, digits: int = 2) -> str:
    """A number for a Markdown table (``-`` when missing or not finite)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)
