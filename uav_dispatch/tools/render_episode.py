"""``uav-dispatch render``: record one episode of either environment as a GIF or an MP4.

The episode is the one ``evaluate`` (dispatch env) or ``evaluate-fleet`` (fleet env) plays for
the same scenario, policy and seed: the env is reset with ``--seed``, the policy acts until the
episode ends or ``--max-steps`` steps are taken, and ``env.render()`` gives one frame after the
reset and one after every step, so a file holds ``steps + 1`` frames. Every frame carries the
legend of :mod:`uav_dispatch.render.frame` (UAVs, bases, incidents, the incident being
dispatched, paths, obstacles).

The environment comes from ``--config`` (a shipped scenario such as ``hotspots`` or
``fleet/tiny``, a scenario YAML file, or a registered id such as
``uav_dispatch/Dispatch-Hotspots-v0``) or, without it, from ``--env dispatch|fleet`` (the
default ``Dispatch-v0`` or ``fleet_v0`` configuration). Policies are those of
``uav_dispatch/policies/dispatch.py`` (dispatch env) and ``uav_dispatch/policies/flight.py``
(fleet env), or ``sb3:PATH`` for a trained model (``uav_dispatch/policies/learned.py``).

The suffix of ``--out`` picks the format: ``.gif`` (Pillow) or ``.mp4`` (needs the
``imageio-ffmpeg`` package). The file is written atomically
(:func:`uav_dispatch.render.save_animation`). Usage::

    uav-dispatch render --config hotspots --policy oracle --seed 0 --out episode.gif
    uav-dispatch render --env fleet --policy oracle_flight --max-steps 120 --out fleet.gif
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from uav_dispatch import fleet_v0
from uav_dispatch.envs.fleet_config import FLEET_ENV_ID
from uav_dispatch.envs.registry import ENV_IDS, PARALLEL_ENVS, registered_kwargs
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.policies.dispatch import DispatchPolicy, make_policy
from uav_dispatch.policies.flight import FlightPolicy, make_flight_policy
from uav_dispatch.render.animation import FORMATS, remove_stale_temporaries, save_animation
from uav_dispatch.render.frame import LEGEND_MIN_PX
from uav_dispatch.tools.evaluation.evaluate import add_env_kwarg_argument, apply_overrides
from uav_dispatch.tools.io import output_lock
from uav_dispatch.tools.options import out_file, show_progress
from uav_dispatch.tools.threads import add_threads_argument, set_threads

DESCRIPTION = "record one episode of either env under a policy as a GIF or MP4"
#: ``--env`` -> the env id used without ``--config``.
ENVS: dict[str, str] = {"dispatch": "uav_dispatch/Dispatch-v0", "fleet": FLEET_ENV_ID}
#: The policy of each env when ``--policy`` is not given: the oracle.
DEFAULT_POLICIES: dict[str, str] = {"dispatch": "oracle", "fleet": "oracle_flight"}
#: Frame side in pixels: large enough for the legend, small enough to keep frames in memory.
SIZE_RANGE = (LEGEND_MIN_PX, 2048)
MP4_HINT = "pip install imageio-ffmpeg"
#: Frames per second: a GIF stores delays in hundredths of a second (10 ms at least, 655 s at
#: most), so outside this range the file would not play at the rate asked for.
FPS_RANGE = (0.01, 100.0)


@dataclasses.dataclass(frozen=True)
class Recording:
    """One recorded episode.

    Attributes:
        frames: ``uint8`` RGB frames, ``steps + 1`` of them (the reset, then every step).
        steps: Steps taken.
        ended: Whether the episode ended (``False``: stopped at ``max_steps``).
    """

    frames: tuple[np.ndarray, ...]
    steps: int
    ended: bool


def env_kind(env_id: str) -> str:
    """``"fleet"`` for the PettingZoo fleet env's id, ``"dispatch"`` for a Gymnasium id."""
    return "fleet" if env_id in PARALLEL_ENVS else "dispatch"


def resolve_env(
    env: str | None, config: str | None, overrides: Sequence[str] = ()
) -> tuple[str, str, dict[str, Any]]:
    """``(kind, env_id, kwargs)`` from ``--env``, ``--config`` and ``--env-kwarg`` overrides.

    Raises:
        FileNotFoundError: ``config`` is neither an id, a file nor a shipped scenario.
        ValueError: ``env`` contradicts ``config``, or a bad scenario or override.
    """
    if env is not None and env not in ENVS:
        raise ValueError(f"--env must be one of {', '.join(ENVS)}, got {env!r}")
    kwargs: dict[str, Any] = {}
    if config is None:
        env_id = ENVS[env or "dispatch"]
    elif config in ENV_IDS or config in PARALLEL_ENVS:
        env_id = config
    else:
        env_id, kwargs = load_scenario(config)
    kind = env_kind(env_id)
    if env is not None and env != kind:
        raise ValueError(f"--env {env} contradicts --config {config!r}, which is the {kind} env")
    if overrides:
        base = registered_kwargs(env_id) if kind == "dispatch" else {}
        kwargs = apply_overrides({**base, **kwargs}, overrides)
    return kind, env_id, dict(kwargs)


def make_any_policy(kind: str, spec: str | None) -> DispatchPolicy | FlightPolicy:
    """The policy named ``spec`` for the env kind (its oracle when ``None``)."""
    name = spec if spec is not None else DEFAULT_POLICIES[kind]
    return make_policy(name) if kind == "dispatch" else make_flight_policy(name)


def _make_env(kind: str, env_id: str, kwargs: Mapping[str, Any], size: int) -> Any:
    render = {"render_mode": "rgb_array", "render_size": (size, size)}
    if kind == "fleet":
        return fleet_v0.parallel_env(**{**kwargs, **render})
    # The passive checker only inspects the first steps; the env has its own check_env tests.
    return gym.make(env_id, disable_env_checker=True, **{**kwargs, **render})


def record_episode(
    kind: str,
    env_id: str,
    kwargs: Mapping[str, Any],
    policy: DispatchPolicy | FlightPolicy,
    *,
    seed: int = 0,
    max_steps: int = 200,
    size: int = 480,
    progress: bool = False,
) -> Recording:
    """Play one seeded episode under ``policy`` and keep a frame after the reset and after
    every step (at most ``max_steps`` steps).

    Args:
        kind: ``"dispatch"`` or ``"fleet"`` (:func:`env_kind`).
        env_id: The env id (a Gymnasium id, or the fleet env's).
        kwargs: The env's keyword arguments (a scenario's).
        policy: A dispatch policy for the dispatch env, a flight policy for the fleet env.
        seed: Reset seed (the policy is reset with it too).
        max_steps: Steps at most.
        size: Frame side in pixels.
        progress: A tqdm bar on stderr.
    """
    env = _make_env(kind, env_id, kwargs, size)
    bar = tqdm(total=max_steps, desc="render", unit="step", file=sys.stderr, disable=not progress)
    try:
        with bar:
            return _play(env, kind, policy, seed, max_steps, bar)
    finally:
        env.close()


def _play(env: Any, kind: str, policy: Any, seed: int, max_steps: int, bar: tqdm) -> Recording:
    obs, info = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    frames = [env.render()]
    steps, ended = 0, False
    while steps < max_steps and not ended:
        if kind == "fleet":
            obs, _, _, _, info = env.step(policy.act(obs, info))
            ended = not env.agents
        else:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            ended = bool(terminated or truncated)
        frames.append(env.render())
        steps += 1
        bar.update(1)
    return Recording(frames=tuple(frames), steps=steps, ended=ended)


# ---------------------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the render options to its subcommand parser."""
    parser.add_argument(
        "--env", choices=list(ENVS), help="without --config: the default env of this kind"
    )
    parser.add_argument(
        "--config",
        help="a shipped scenario (hotspots, fleet/tiny, ...), a scenario YAML file or a "
        "registered env id",
    )
    parser.add_argument(
        "--policy",
        help="a dispatch policy (oracle, nearest_straight_line, nearest_idle, random), a "
        "flight policy (oracle_flight, straight_line, random) or sb3:PATH (default: the oracle)",
    )
    parser.add_argument("--seed", type=int, default=0, help="reset seed (default 0)")
    parser.add_argument("--max-steps", type=int, default=200, help="steps at most (200)")
    parser.add_argument(
        "--fps",
        type=float,
        default=4.0,
        help=f"frames per second, {FPS_RANGE[0]:g}..{FPS_RANGE[1]:g} (4)",
    )
    parser.add_argument("--size", type=int, default=480, help="frame side in pixels (480)")
    parser.add_argument(
        "--out",
        default="episode.gif",
        help="a .gif, or a .mp4 with imageio-ffmpeg; its folder is created if missing "
        "(default ./episode.gif); an existing file is refused unless --overwrite",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the --out file if it exists (checked before the episode is played)",
    )
    add_env_kwarg_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_threads_argument(parser)


def has_ffmpeg() -> bool:
    """Whether the ``imageio-ffmpeg`` package that writes MP4 files is installed."""
    return importlib.util.find_spec("imageio_ffmpeg") is not None


def check_args(args: argparse.Namespace) -> Path:
    """Validate the numbers and the output before any work; returns the output path."""
    if args.seed < 0:
        raise ValueError(f"--seed must be non-negative, got {args.seed}")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps must be a positive integer, got {args.max_steps}")
    low, high = FPS_RANGE
    if not (math.isfinite(args.fps) and low <= args.fps <= high):
        raise ValueError(
            f"--fps must be within {low:g}..{high:g} frames per second, got {args.fps}"
        )
    low, high = SIZE_RANGE
    if not low <= args.size <= high:
        raise ValueError(f"--size must be within {low}..{high} pixels, got {args.size}")
    out = out_file(args.out, tuple(FORMATS), create=False, overwrite=args.overwrite)
    if out.suffix.lower() == ".mp4" and not has_ffmpeg():
        raise ValueError(
            f"--out {str(out)!r}: an MP4 needs the imageio-ffmpeg package ({MP4_HINT}); "
            "or write a .gif"
        )
    return out


def run(args: argparse.Namespace) -> int:
    """Check every input, play the episode, write the animation; returns the exit code."""
    out = check_args(args)
    kind, env_id, kwargs = resolve_env(args.env, args.config, args.env_kwarg)
    policy = make_any_policy(kind, args.policy)
    out_file(
        out, create=True, overwrite=args.overwrite
    )  # every input is checked: now the folder may be made
    set_threads(args.threads)
    recording = record_episode(
        kind,
        env_id,
        kwargs,
        policy,
        seed=args.seed,
        max_steps=args.max_steps,
        size=args.size,
        progress=show_progress(args.no_progress),
    )
    # One writer per file; a run killed in its save (SIGKILL) left its temporary file: gone.
    with output_lock(out):
        remove_stale_temporaries(out)
        # A file may have been saved there while the episode played: checked again.
        out_file(out, create=False, overwrite=args.overwrite)
        save_animation(recording.frames, out, fps=args.fps)
    why = "the episode ended" if recording.ended else f"stopped at --max-steps {args.max_steps}"
    print(
        f"wrote {out}: {len(recording.frames)} frames ({recording.steps} steps after the "
        f"reset frame; {why}) at {args.fps:g} fps; {env_id}, policy {policy.name}, "
        f"seed {args.seed}"
    )
    return 0
