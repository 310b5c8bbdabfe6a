"""Vectorised training and evaluation envs for a training spec.

Dispatch envs (Gymnasium ids) go through SB3's ``make_vec_env`` (``Monitor`` per env,
``DummyVecEnv`` or ``SubprocVecEnv``). The fleet env (PettingZoo Parallel) is trained with
parameter sharing: SuperSuit's ``pettingzoo_env_to_vec_env_v1`` makes every agent a slot of a
vector env and ``concat_vec_envs_v1(..., base_class="stable_baselines3")`` stacks copies of the
fleet; one policy acts for every agent. ``VecMonitor`` records its episodes (one per agent).
With ``vec: native`` a dispatch env is the batched ``DispatchVectorEnv`` (SAME_STEP autoreset)
behind :class:`~uav_dispatch.tools.training.native_vec.NativeVecEnv` and a ``VecMonitor``;
env ``i`` is seeded ``seed + i`` as on the SB3 path, so both see the same episodes. The fleet
env is ``fleet_v0.vector_env`` instead, behind
:class:`~uav_dispatch.tools.training.fleet_vec.FleetVecEnv` (same rows, one compiled step).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cloudpickle
import gymnasium as gym
import numba
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

from uav_dispatch import fleet_v0
from uav_dispatch.envs.registry import make_env
from uav_dispatch.tools.training.config import TrainSpec
from uav_dispatch.tools.training.fleet_vec import FleetVecEnv
from uav_dispatch.tools.training.native_vec import NativeVecEnv

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs

#: Offset of the evaluation envs' seeds from the training seed (disjoint episodes).
EVAL_SEED_OFFSET = 10_000


@contextlib.contextmanager
def limit_threads(threads: int) -> Iterator[None]:
    """Inside the block, this process uses ``threads`` torch and numba threads (restored after).

    numba's OpenMP workers spin after each parallel kernel and starve torch's: on 2 cores a
    PPO update next to the fleet env ran 6x slower with numba's default thread count.
    """
    import torch

    saved = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(threads)
    # numba.config sets its options at import time, unseen by the type checker.
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    try:
        yield
    finally:
        torch.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])


class InWorker:
    """An env constructor for a subprocess worker that first limits the worker's numba threads.

    Setting ``NUMBA_NUM_THREADS`` in this process's environment while workers start would
    also reach this process: numba re-reads the variable at every compile and raises
    ``RuntimeError`` when it differs once its threads run (a cold cache compiles env kernels
    here too), and a forked worker inherits the parent's pool and would raise the same. So
    the worker sets its own count when it builds its env; called in the parent (SuperSuit
    builds one example env there) it only builds.

    Args:
        build: The env constructor (picklable).
        threads: numba threads for the worker (capped at its pool size).
    """

    def __init__(self, build: Any, threads: int) -> None:
        self.build = build
        self.threads = threads
        self.parent = os.getpid()

    def __call__(self) -> Any:
        if os.getpid() != self.parent:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        return self.build()


def make_dispatch_env(env_id: str, env_kwargs: dict[str, Any]) -> Any:
    """One Gymnasium env (module level, so subprocess workers can unpickle it by name)."""
    return make_env(env_id, **env_kwargs)


def make_fleet_env(env_kwargs: dict[str, Any]) -> Any:
    """One fleet ``ParallelEnv``."""
    return fleet_v0.parallel_env(**env_kwargs)


def single_env(spec: TrainSpec) -> Any:
    """A plain env (no monitor, no vectorisation): for checking spaces before a run starts."""
    if spec.is_fleet:
        return make_fleet_env(spec.env_kwargs)
    return make_dispatch_env(spec.env_id, spec.env_kwargs)


def env_spaces(spec: TrainSpec) -> tuple[Any, Any]:
    """``(observation_space, action_space)`` a model for this spec sees (per agent: fleet)."""
    env = single_env(spec)
    try:
        if spec.is_fleet:
            agent = env.possible_agents[0]
            return env.observation_space(agent), env.action_space(agent)
        return env.observation_space, env.action_space
    finally:
        env.close()


def make_train_env(
    spec: TrainSpec,
    *,
    n_envs: int | None = None,
    seed: int | None = None,
    monitor_dir: str | os.PathLike[str] | None = None,
    vec_env: str | None = None,
    threads: int = 1,
) -> Any:
    """The SB3 ``VecEnv`` of a spec: ``n_envs`` copies, env ``i`` seeded ``seed + i``.

    Args:
        spec: The resolved training spec.
        n_envs: Copies (default ``spec.n_envs``).
        seed: Seed of the first copy (default ``spec.seed``).
        monitor_dir: Folder for the monitor CSV files (``None``: no file, still monitored).
        vec_env: ``"dummy"`` or ``"subproc"`` (default ``spec.vec_env``).
        threads: numba threads of subprocess workers (see :class:`InWorker`).
    """
    n_envs = spec.n_envs if n_envs is None else n_envs
    seed = spec.seed if seed is None else seed
    vec_env = spec.vec_env if vec_env is None else vec_env
    if monitor_dir is not None:
        Path(monitor_dir).mkdir(parents=True, exist_ok=True)
    if spec.is_fleet:
        return _fleet_vec_env(spec, n_envs, seed, monitor_dir, vec_env, threads)
    if spec.vec == "native":
        return _native_dispatch_vec_env(spec, n_envs, seed, monitor_dir)
    return _dispatch_vec_env(spec, n_envs, seed, monitor_dir, vec_env, threads)


def _native_dispatch_vec_env(spec: TrainSpec, n_envs: int, seed: int, monitor_dir) -> Any:
    venv = gym.make_vec(
        spec.env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **spec.env_kwargs,
    )
    native = NativeVecEnv(venv)
    native.seed(seed)
    filename = None if monitor_dir is None else str(Path(monitor_dir) / "native")
    return VecMonitor(native, filename=filename)


def _dispatch_vec_env(
    spec: TrainSpec, n_envs: int, seed: int, monitor_dir, vec_env: str, threads: int
) -> Any:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    factory = functools.partial(make_dispatch_env, spec.env_id, spec.env_kwargs)
    use_subproc = vec_env == "subproc" and n_envs > 1
    return make_vec_env(
        InWorker(factory, threads) if use_subproc else factory,
        n_envs=n_envs,
        seed=seed,
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        vec_env_cls=SubprocVecEnv if use_subproc else DummyVecEnv,
    )


def _fleet_vec_env(
    spec: TrainSpec, n_envs: int, seed: int, monitor_dir, vec_env: str, threads: int
) -> Any:
    import supersuit
    from supersuit.vector import MakeCPUAsyncConstructor
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    if spec.vec == "native":  # every agent of n_envs fleets a row of one compiled batch
        filename = None if monitor_dir is None else str(Path(monitor_dir) / "fleet")
        return VecMonitor(FleetVecEnv(n_envs, seed, **spec.env_kwargs), filename=filename)
    parallel = make_fleet_env(spec.env_kwargs)
    markov = supersuit.pettingzoo_env_to_vec_env_v1(parallel)
    cpus = min(n_envs, os.cpu_count() or 1) if vec_env == "subproc" and n_envs > 1 else 0
    # concat_vec_envs_v1(markov, n_envs, num_cpus=cpus, base_class="stable_baselines3"), with
    # each copy built by InWorker (the same copies: a cloudpickle round trip of ``markov``).
    build = InWorker(functools.partial(_copy_of, markov), threads)
    stacked = SB3VecEnvWrapper(
        MakeCPUAsyncConstructor(cpus)(
            [build] * n_envs, markov.observation_space, markov.action_space
        )
    )
    seeded = SeededVecEnv(stacked, seed, per_env=len(parallel.possible_agents))
    filename = None if monitor_dir is None else str(Path(monitor_dir) / "fleet")
    return VecMonitor(seeded, filename=filename)


def _copy_of(env: Any) -> Any:
    return cloudpickle.loads(cloudpickle.dumps(env))


class SeededVecEnv(VecEnvWrapper):
    """SuperSuit's SB3 vector env with the ``seed()`` SB3 calls (SuperSuit's lacks it).

    Every copy of the fleet is deep-copied from one env, so unseeded copies would replay the
    same episodes: the first reset is always seeded (copy ``i`` with ``seed + i``, SuperSuit's
    rule), later resets continue each copy's generator.

    Args:
        venv: ``concat_vec_envs_v1(..., base_class="stable_baselines3")``.
        seed: Seed of the first reset.
        per_env: Agents per fleet (vector slots per copy).
    """

    def __init__(self, venv: Any, seed: int, per_env: int) -> None:
        super().__init__(venv)
        self._next_seed: int | None = seed
        self.per_env = per_env

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next reset."""
        self._next_seed = seed
        return [seed] * self.num_envs

    def reset(self) -> VecEnvObs:
        """Reset every copy (seeded when a seed is pending)."""
        if self._next_seed is None:
            return self.venv.reset()
        seed, self._next_seed = self._next_seed, None
        # self.venv is SuperSuit's SB3 wrapper, typed as SB3's VecEnv; its own vector env,
        # whose reset takes a seed, is its (untyped) ``venv``.
        observations, self.venv.reset_infos = self.venv.venv.reset(seed=seed)  # type: ignore[attr-defined]
        return observations

    def step_wait(self) -> Any:
        """SuperSuit's step."""
        return self.venv.step_wait()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """SuperSuit's attributes; ``render_mode`` from its wrapper (its envs lack it)."""
        if attr_name == "render_mode":
            return [getattr(self.venv, "render_mode", None)] * self.num_envs
        return self.venv.get_attr(attr_name, indices)


def make_eval_env(spec: TrainSpec, monitor_dir: str | os.PathLike[str] | None = None) -> Any:
    """One monitored env for ``EvalCallback``, seeded apart from the training envs (always
    the SB3 path: evaluations compare alike whichever env trained)."""
    spec = dataclasses.replace(spec, vec="sb3")
    return make_train_env(
        spec, n_envs=1, seed=spec.seed + EVAL_SEED_OFFSET, monitor_dir=monitor_dir, vec_env="dummy"
    )
