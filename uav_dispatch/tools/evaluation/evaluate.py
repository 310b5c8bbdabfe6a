"""``uav-dispatch evaluate``: run dispatch policies on the same seeded episodes and compare.

Episode ``i`` is reset with seed ``seed + i`` for every policy. The env's field and incident
stream depend only on that seed, so the policies face identical episodes (paired samples):
the regret of a policy is the per-episode difference of its mean response time from the
oracle's, averaged, with its own interval.

Intervals are two-sided 95 % Student t intervals over episodes (of the per-episode mean
response time, and of the paired per-episode differences for the regret).

Python API: :func:`evaluate` returns an :class:`Evaluation` (plain dataclasses, no pandas);
:func:`write_outputs` writes ``results.csv``, ``summary.csv``, ``summary.json`` and
``response_times.png``, each atomically.

The command checks ``--out`` before any episode runs, appends every finished episode to
``<out>.progress.jsonl`` (:mod:`uav_dispatch.tools.evaluation.progress`), writes the files into
a temporary folder that then replaces ``--out`` as a whole
(:func:`uav_dispatch.tools.io.staged_folder`), and deletes the progress file. Interrupted
(SIGINT, SIGTERM, an error, SIGKILL), the progress file stays and ``--resume`` continues it.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import functools
import math
import platform
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numba
import numpy as np
from tqdm import tqdm

import uav_dispatch
from uav_dispatch.envs.config import check_dispatch_kwargs
from uav_dispatch.envs.registry import make_env, registered_kwargs
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.dispatch import BASELINES, DispatchPolicy, make_policy
from uav_dispatch.policies.specs import split_specs
from uav_dispatch.render.charts import plot_response_times
from uav_dispatch.sim.scenario_files import resolve_scenario
from uav_dispatch.sim.yaml_io import parse_yaml
from uav_dispatch.tools.distributed import (
    RAY_ADDRESS_HELP,
    check_address,
    check_worker_options,
    check_workers,
)
from uav_dispatch.tools.distributed import run_episodes as run_tasks
from uav_dispatch.tools.evaluation.hindsight import (
    add_hindsight_argument,
    apply_time_limit,
    write_plans,
)
from uav_dispatch.tools.evaluation.progress import EpisodeLog, progress_path
from uav_dispatch.tools.evaluation.scores import (  # noqa: F401 (t_quantile_975: public here)
    HINDSIGHT,
    SCORE_FIELDS,
    SCORE_INTERVAL,
    hindsight_scores,
    mean_interval,
    score_cells,
    score_header,
    t_quantile_975,
)
from uav_dispatch.tools.io import (
    check_output_folder,
    output_lock,
    save_figure,
    staged_folder,
    write_csv,
    write_json,
)
from uav_dispatch.tools.options import MAX_EPISODES, check_count
from uav_dispatch.tools.signals import interruption, with_hint
from uav_dispatch.tools.threads import add_threads_argument, set_threads

DESCRIPTION = "run policies on the same seeded episodes and compare"
#: The policy whose mean response time the regret is measured against.
REFERENCE = "oracle"
DEFAULT_POLICIES = ",".join(BASELINES)
#: Per-episode columns of ``results.csv``, in order.
EPISODE_FIELDS = (
    "policy",
    "episode",
    "seed",
    "n_incidents",
    "served",
    "dropped",
    "mean_response_time",
    "p50_response_time",
    "p90_response_time",
    "episode_return",
    "steps",
)
#: Columns of ``summary.csv``, in order.
SUMMARY_FIELDS = (
    "policy",
    "episodes",
    "mean_response_time",
    "ci95_low",
    "ci95_high",
    "p50_response_time",
    "p90_response_time",
    "served",
    "dropped",
    "n_incidents",
    "drop_rate",
    "mean_return",
    "regret",
    "regret_ci95_low",
    "regret_ci95_high",
    *SCORE_FIELDS,
)
INTERVAL = "two-sided 95% Student t interval over episodes (paired differences for regret)"


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """The metrics of one policy on one episode (the env's ``info["metrics"]``)."""

    policy: str
    episode: int
    seed: int
    n_incidents: int
    served: int
    dropped: int
    mean_response_time: float
    p50_response_time: float
    p90_response_time: float
    episode_return: float
    steps: int
    response_times: tuple[float, ...]
    #: The ``hindsight/plans.jsonl`` record of a policy that has one (the hindsight plan).
    plan: Mapping[str, Any] | None = None

    def row(self) -> dict[str, Any]:
        """The ``results.csv`` row."""
        return {name: getattr(self, name) for name in EPISODE_FIELDS}

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> EpisodeResult:
        """The result of a progress-file record (:meth:`record` read back)."""
        fields: dict[str, Any] = {f.name: record.get(f.name) for f in dataclasses.fields(cls)}
        fields["response_times"] = tuple(float(t) for t in fields["response_times"])
        return cls(**fields)

    def record(self) -> dict[str, Any]:
        """Every field, for the progress file."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Everything one evaluation produced; :meth:`summary` aggregates it per policy.

    Attributes:
        env_id: The env evaluated.
        env_kwargs: Keyword arguments given to ``gymnasium.make``.
        config: The env's resolved config as plain data (``env.unwrapped.config``).
        policies: Policy names, in order.
        seeds: Reset seed of each episode (the same for every policy).
        episodes: One result per policy and episode, episode-major.
        wall_seconds: Time the episodes took.
    """

    env_id: str
    env_kwargs: Mapping[str, Any]
    config: Any
    policies: tuple[str, ...]
    seeds: tuple[int, ...]
    episodes: tuple[EpisodeResult, ...]
    wall_seconds: float

    def of(self, policy: str) -> list[EpisodeResult]:
        """The episodes of one policy, in seed order."""
        return [e for e in self.episodes if e.policy == policy]

    def summary(self) -> list[dict[str, Any]]:
        """One ``summary.csv`` row per policy (see :data:`SUMMARY_FIELDS`)."""
        reference = self.of(REFERENCE) if REFERENCE in self.policies else None
        scores = hindsight_scores(
            {name: [e.mean_response_time for e in self.of(name)] for name in self.policies}
        )
        return [{**self._summarise(name, reference), **scores[name]} for name in self.policies]

    def _summarise(self, name: str, reference: list[EpisodeResult] | None) -> dict[str, Any]:
        runs = self.of(name)
        mean, low, high = mean_interval([e.mean_response_time for e in runs])
        times = np.concatenate([np.asarray(e.response_times, dtype=float) for e in runs])
        p50, p90 = np.percentile(times, [50, 90]).tolist() if times.size else (math.nan,) * 2
        served = sum(e.served for e in runs)
        dropped = sum(e.dropped for e in runs)
        n_incidents = sum(e.n_incidents for e in runs)
        regret = (math.nan,) * 3
        if reference is not None:
            gaps = [
                a.mean_response_time - b.mean_response_time
                for a, b in zip(runs, reference, strict=True)
            ]
            regret = mean_interval(gaps)
        return dict(
            zip(
                SUMMARY_FIELDS[: -len(SCORE_FIELDS)],
                (name, len(runs), mean, low, high, p50, p90, served, dropped, n_incidents,
                 dropped / n_incidents if n_incidents else math.nan,
                 float(np.mean([e.episode_return for e in runs])), *regret),
                strict=True,
            )
        )  # fmt: skip


def _resolve_policies(policies: Sequence[str | DispatchPolicy]) -> list[DispatchPolicy]:
    if isinstance(policies, str):
        policies = split_specs(policies)
    made = [make_policy(p) if isinstance(p, str) else p for p in policies]
    if not made:
        raise ValueError("no policy given")
    for policy in made:
        if not isinstance(policy, DispatchPolicy):
            raise TypeError(f"policy {policy!r} is neither a name nor a DispatchPolicy")
    names = [p.name for p in made]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be unique, got {names}")
    return made


def check_policies(env: Any, policies: Sequence[Any]) -> None:
    """Run every policy's ``check(env)`` (a learned policy's spaces against the env's), so a
    policy that cannot play ``env`` fails before the first episode of any policy runs."""
    for policy in policies:
        check = getattr(policy, "check", None)
        if callable(check):
            check(env)


def _check_count(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def evaluate(
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    policies: Sequence[str | DispatchPolicy],
    episodes: int,
    seed: int = 0,
    *,
    progress: bool = False,
    workers: int = 1,
    address: str | None = None,
    log: EpisodeLog | None = None,
) -> Evaluation:
    """Run every policy on episodes seeded ``seed, seed + 1, ...`` of one env.

    Args:
        env_id: A registered env id (``"uav_dispatch/Dispatch-v0"``).
        env_kwargs: Keyword arguments for ``gymnasium.make`` (e.g. from ``load_scenario``).
        policies: Names for :func:`~uav_dispatch.policies.dispatch.make_policy`, or policy objects.
        episodes: Episodes per policy (>= 1).
        seed: Seed of episode 0 (>= 0).
        progress: Show a tqdm progress bar on stderr.
        workers: Episodes run on this many Ray workers (1: here, serially); the results are
            the same (see :mod:`uav_dispatch.tools.distributed`).
        address: Ray cluster address (``None``: a local Ray when ``workers > 1``).
        log: Record each finished episode there, and take the episodes it already holds
            instead of playing them again (a resumed run).

    Returns:
        The :class:`Evaluation`.

    Raises:
        ValueError, TypeError: Bad arguments, raised before any episode runs.
    """

    episodes = _check_count(episodes, "episodes", 1)
    check_count(episodes, "episodes", 1, MAX_EPISODES)  # the seeds are kept as a tuple
    seed = _check_count(seed, "seed", 0)
    made = _resolve_policies(policies)
    workers, address = check_workers(workers, "workers"), check_address(address)
    kwargs = dict(env_kwargs or {})
    # The passive checker only inspects the first steps; the env has its own check_env tests.
    env = make_env(env_id, disable_env_checker=True, **kwargs)
    try:
        check_policies(env, made)  # a model that does not fit fails before the first episode
        return _run(env, env_id, kwargs, made, episodes, seed, progress, log, (workers, address))
    finally:
        env.close()


def _run(env, env_id, kwargs, policies, episodes, seed, progress, log, spread) -> Evaluation:
    seeds = tuple(seed + i for i in range(episodes))
    start = time.perf_counter()
    bar = tqdm(
        total=episodes * len(policies), desc="evaluate", unit="episode", file=sys.stderr,
        disable=not progress, dynamic_ncols=True,
    )  # fmt: skip
    # (episode, policy) -> result: first what the progress log holds (a resumed run), then one
    # task per missing pair (workers > 1: each worker builds its own env), logged as it ends.
    done: dict[tuple[int, int], EpisodeResult] = {}
    todo = []
    for i, episode_seed in enumerate(seeds):
        for p, policy in enumerate(policies):
            kept = _logged(log, policy, i, episode_seed)
            if kept is None:
                todo.append((i, episode_seed, p))
            else:
                done[i, p] = kept
    if spread[0] == 1:
        setup = functools.partial(tuple, (env, policies))
    else:
        setup = functools.partial(_episode_state, env_id, kwargs, policies)
    with bar:
        bar.update(len(done))
        played = run_tasks(todo, *spread, setup=setup, work=_task)
        for (i, _, p), result in zip(todo, played, strict=True):
            if log is not None:
                result = EpisodeResult.from_record(log.append(result.record()))
            done[i, p] = result
            bar.update(1)
    results = [done[i, p] for i in range(episodes) for p in range(len(policies))]
    return Evaluation(
        env_id=env_id,
        env_kwargs=kwargs,
        config=_plain_config(getattr(env.unwrapped, "config", None)),
        policies=tuple(p.name for p in policies),
        seeds=seeds,
        episodes=tuple(results),
        wall_seconds=time.perf_counter() - start,
    )


def _episode_state(env_id: str, kwargs: Mapping[str, Any], policies: Sequence[DispatchPolicy]):
    """A Ray worker's env and policies."""
    return make_env(env_id, disable_env_checker=True, **kwargs), policies


def _logged(log: EpisodeLog | None, policy: DispatchPolicy, index: int, seed: int):
    """The result the progress log holds for this policy and episode, or ``None``. Played
    or read back, it is the same: reset and policy are seeded per episode, and floats
    survive JSON exactly."""
    record = None if log is None else log.get(policy.name, index)
    if record is None or record["seed"] != seed:
        return None
    return EpisodeResult.from_record(record)


def _task(state: tuple[Any, Sequence[DispatchPolicy]], task: tuple[int, int, int]):
    """Policy ``p`` on episode ``index`` seeded ``seed``: ``task = (index, seed, p)``."""
    env, policies = state
    index, seed, p = task
    return _episode(env, policies[p], index, seed)


def _episode(env, policy: DispatchPolicy, index: int, seed: int) -> EpisodeResult:
    obs, info = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        total += float(reward)
        steps += 1
        done = terminated or truncated
    if "metrics" not in info:
        raise RuntimeError(
            f"{env.spec.id if env.spec else env}: the episode ended after {steps} steps without "
            "info['metrics'] (a time limit below the incident count?)"
        )
    m = info["metrics"]
    episode_record = getattr(policy, "episode_record", None)
    return EpisodeResult(
        policy=policy.name,
        episode=index,
        seed=seed,
        n_incidents=int(m["n_incidents"]),
        served=int(m["served"]),
        dropped=int(m["dropped"]),
        mean_response_time=float(m["mean_response_time"]),
        p50_response_time=float(m["p50_response_time"]),
        p90_response_time=float(m["p90_response_time"]),
        episode_return=total,
        steps=steps,
        response_times=tuple(float(t) for t in m["response_times"]),
        plan=None if episode_record is None else episode_record(m),
    )


def _plain_config(config: Any) -> Any:
    if config is None:
        return None
    return config.to_dict() if hasattr(config, "to_dict") else config


def versions() -> dict[str, str]:
    """Library and platform versions recorded beside every result."""
    return {
        "uav_dispatch": uav_dispatch.__version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def plot_results(result: Evaluation):
    """Per policy: a box plot of every served incident's response time, and the mean of the
    episode means with its 95 % interval (red); returns a headless matplotlib ``Figure``."""
    rows = result.summary()
    return plot_response_times(
        result.policies,
        [[t for e in result.of(name) for t in e.response_times] for name in result.policies],
        [(r["mean_response_time"], r["ci95_low"], r["ci95_high"]) for r in rows],
        title=f"{result.env_id}, {len(result.seeds)} episodes: boxes over all incidents, "
        "red: mean with 95% t interval",
    )


def write_outputs(
    result: Evaluation, out: str | Path, extra: Mapping[str, Any] | None = None
) -> list[Path]:
    """Write the result files into folder ``out`` (created if needed), each atomically.

    Args:
        result: The evaluation.
        out: The folder.
        extra: More entries for ``summary.json`` (the CLI adds the config file and command).

    Returns:
        The paths written.
    """

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    document = {
        "env_id": result.env_id,
        "env_kwargs": result.env_kwargs,
        "config": result.config,
        "policies": list(result.policies),
        "episodes": len(result.seeds),
        "seeds": list(result.seeds),
        "interval": INTERVAL,
        "reference_policy": REFERENCE if REFERENCE in result.policies else None,
        "score_interval": SCORE_INTERVAL if HINDSIGHT in result.policies else None,
        "summary": summary,
        "wall_seconds": result.wall_seconds,
        "versions": versions(),
        **(extra or {}),
    }
    return [
        write_csv(folder / "results.csv", (e.row() for e in result.episodes), EPISODE_FIELDS),
        write_csv(folder / "summary.csv", summary, SUMMARY_FIELDS),
        write_json(folder / "summary.json", document),
        save_figure(plot_results(result), folder / "response_times.png", dpi=110),
        *write_plans(folder, [e.plan for e in result.episodes if e.plan is not None]),
    ]


def format_table(result: Evaluation) -> str:
    """The summary as an aligned text table."""

    def number(x: float, width: int = 8) -> str:
        return f"{x:{width}.3f}" if math.isfinite(x) else f"{'-':>{width}}"

    def interval(low: float, high: float) -> str:
        return f"[{number(low, 0)}, {number(high, 0)}]" if math.isfinite(low) else "n/a"

    scored = HINDSIGHT in result.policies
    header = (
        f"{'policy':<24}{'mean RT':>9} {'95% CI':<20}{'p90':>9}{'served':>8}{'dropped':>8}"
        f"{'regret':>9} {'95% CI':<20}"
    )
    if scored:
        header += score_header()
    lines = [header, "-" * len(header)]
    for row in result.summary():
        lines.append(
            f"{row['policy']:<24}{number(row['mean_response_time'], 9)} "
            f"{interval(row['ci95_low'], row['ci95_high']):<20}"
            f"{number(row['p90_response_time'], 9)}{row['served']:>8}{row['dropped']:>8}"
            f"{number(row['regret'], 9)} "
            f"{interval(row['regret_ci95_low'], row['regret_ci95_high']):<20}"
            + (score_cells(row) if scored else "")
        )
    lines.append(f"{len(result.seeds)} episodes (seeds {result.seeds[0]}..{result.seeds[-1]}).")
    lines.append(f"CI: {INTERVAL}; p90 over all served incidents; regret: vs {REFERENCE}.")
    if scored:
        lines.append(f"vs hindsight, gap closed: {SCORE_INTERVAL}.")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the evaluate options to its subcommand parser."""
    parser.add_argument(
        "--config",
        required=True,
        help="a shipped scenario (paper_60x60, hotspots, ...) or a scenario YAML file",
    )
    parser.add_argument(
        "--policies",
        default=DEFAULT_POLICIES,
        help=f"comma-separated policy names (default {DEFAULT_POLICIES})",
    )
    parser.add_argument("--episodes", type=int, default=20, help="episodes per policy (20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0 (default 0)")
    parser.add_argument("--out", default="results", help="output folder (default ./results)")
    add_env_kwarg_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_hindsight_argument(parser)
    add_run_arguments(parser)


def add_env_kwarg_argument(parser: argparse.ArgumentParser) -> None:
    """``--env-kwarg KEY=VALUE`` (repeatable; see :func:`apply_overrides`)."""
    parser.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an env keyword argument (VALUE is YAML; dotted KEY for nested ones)",
    )


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``--threads``, ``--workers`` / ``--ray-address`` and ``--resume`` of a command that
    plays episodes (``evaluate``, ``evaluate-fleet``)."""
    add_threads_argument(parser)
    add_worker_arguments(parser)
    add_overwrite_argument(parser)
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run of the same command from <out>.progress.jsonl",
    )


def add_overwrite_argument(parser: argparse.ArgumentParser) -> None:
    """``--overwrite``: replace an ``--out`` folder this command did not write (see
    :mod:`uav_dispatch.tools.io`; without it such a folder is refused before any work)."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace --out even when this command did not write it (deleting what is in it)",
    )


def add_worker_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--ray-address`` (see :mod:`uav_dispatch.tools.distributed`)."""
    parser.add_argument(
        "--workers", type=int, default=1, help="run episodes on N Ray workers (default 1: serial)"
    )
    parser.add_argument("--ray-address", default=None, help=RAY_ADDRESS_HELP)


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b=3"`` -> ``(["a", "b"], 3)``; the value is parsed as YAML (safe loader)."""
    key, sep, value = text.partition("=")
    parts = key.strip().split(".")
    if not sep or not all(part.strip() for part in parts):
        raise ValueError(f"--env-kwarg must look like KEY=VALUE, got {text!r}")
    return [part.strip() for part in parts], parse_yaml(value, f"--env-kwarg {text!r}")


def apply_overrides(kwargs: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """A copy of ``kwargs`` with each ``KEY=VALUE`` override set (nested dicts by dotted key)."""
    merged = copy.deepcopy(dict(kwargs))
    for text in overrides:
        parts, value = parse_override(text)
        node = merged
        for depth, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ValueError(
                    f"--env-kwarg {text!r}: {'.'.join(parts[: depth + 1])} is not a mapping"
                )
            node = child
        node[parts[-1]] = value
    return merged


def run(args: argparse.Namespace) -> int:
    """Check every input, run the evaluation, print the table and write the files."""
    config = resolve_scenario(args.config)
    episodes = check_count(args.episodes, "--episodes", 1, MAX_EPISODES)
    seed = _check_count(args.seed, "--seed", 0)
    workers, address = check_worker_options(args.workers, args.ray_address)
    policies = _resolve_policies(args.policies)
    bars = not args.no_progress and sys.stderr.isatty()
    apply_time_limit(policies, args.hindsight_time_limit, progress=bars)
    env_id, env_kwargs = load_scenario(config)
    if args.env_kwarg:
        # Start from the id's registered kwargs so a dotted key edits, not replaces, a block.
        env_kwargs = apply_overrides({**registered_kwargs(env_id), **env_kwargs}, args.env_kwarg)
        # Checked here so that a bad value is named plainly, not inside gymnasium's wrapper.
        check_dispatch_kwargs(env_id, env_kwargs, "--env-kwarg")
    out = check_output_folder(args.out, overwrite=args.overwrite)
    with output_lock(out):
        fingerprint = {
            "command": "evaluate",
            "env_id": env_id,
            "env_kwargs": {**registered_kwargs(env_id), **env_kwargs},
            "policies": [p.name for p in policies],
            "seed": seed,
        }
        if HINDSIGHT in [p.name for p in policies]:
            fingerprint["hindsight_time_limit"] = args.hindsight_time_limit
        log = EpisodeLog(progress_path(out), fingerprint, resume=args.resume)
        if log.resumed:
            print(f"resuming: {log.resumed} episodes done in {log.path}")
        progress = not args.no_progress and sys.stderr.isatty()
        set_threads(args.threads)
        with log:
            result = run_logged(
                log, lambda: evaluate(env_id, env_kwargs, policies, episodes, seed,
                                      progress=progress, workers=workers, address=address, log=log)
            )  # fmt: skip
        print(format_table(result))
        extra = {"config_path": str(config), "env_kwarg_overrides": list(args.env_kwarg)}
        with staged_folder(out, then=log.discard, overwrite=args.overwrite) as staging:
            names = [path.relative_to(staging) for path in write_outputs(result, staging, extra)]
        for name in names:
            print(f"wrote {out / name}")
    return 0


def run_logged(log: EpisodeLog, work: Callable[[], Any]) -> Any:
    """``work()``; when it is interrupted or fails, the progress file stays for ``--resume``
    (and the interruption says so), unless it holds no episode."""
    try:
        return work()
    except BaseException as error:
        stop = interruption(error)
        if not log.rows:
            log.discard()
        elif stop is not None:
            hint = f"{len(log.rows)} episodes kept in {log.path}; continue with --resume"
            raise with_hint(stop, hint) from None
        if stop is not None and stop is not error:
            raise stop from None
        raise
