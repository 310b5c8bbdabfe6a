"""Training envs with subprocess workers: the workers' numba threads are limited without
touching this process's ``NUMBA_NUM_THREADS`` (numba re-reads it at every compile and raises
once its threads run, so a changed value breaks the first compile after it)."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("supersuit")

from uav_dispatch.tools.training.envs import InWorker

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_in_worker_limits_the_worker_and_leaves_this_process_alone(method) -> None:
    before = numba.get_num_threads()
    build = InWorker(numba.get_num_threads, 1)
    assert build() == before  # in this process it only builds
    assert numba.get_num_threads() == before
    with multiprocessing.get_context(method).Pool(1) as pool:
        assert pool.apply(build) == 1
    assert numba.get_num_threads() == before and "NUMBA_NUM_THREADS" not in os.environ


def test_in_worker_caps_at_the_pool_size() -> None:
    top = numba.config.NUMBA_NUM_THREADS
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        assert pool.apply(InWorker(numba.get_num_threads, top + 5)) == top


# A fresh process with an empty numba cache, threads running (a parallel kernel has run), then
# both subprocess-worker paths and the in-process path with threads=1. A cold cache makes the
# env build compile in this process: the old way (NUMBA_NUM_THREADS changed while the envs
# were built) raised RuntimeError there.
SCRIPT = """
import json, sys
import numba, numpy as np
from uav_dispatch.tools.training.config import load_train_config
from uav_dispatch.tools.training.envs import make_train_env

@numba.njit(parallel=True)
def total(a):
    s = 0.0
    for i in numba.prange(a.size):
        s += a[i]
    return s

total(np.ones(100))
config, fleet = sys.argv[1], sys.argv[2]
steps = {}
for name, path in (("dispatch", config), ("fleet", fleet)):
    for vec_env in ("subproc", "dummy"):
        spec = load_train_config(path, n_envs=2, vec_env=vec_env)
        env = make_train_env(spec, threads=1)
        env.seed(3)
        env.reset()
        actions = np.zeros((env.num_envs,) + env.action_space.shape, env.action_space.dtype)
        for _ in range(5):
            env.step(actions)
        env.close()
        steps[name + "/" + vec_env] = env.num_envs
print(json.dumps({"steps": steps, "threads": numba.get_num_threads()}))
"""


@pytest.mark.slow
def test_subprocess_workers_from_a_cold_cache(tmp_path) -> None:
    configs = []
    for name, scenario in (("ppo", "tiny.yaml"), ("fleet", "fleet/tiny.yaml")):
        block = {"algo": "ppo", "scenario": scenario, "n_timesteps": 256}
        configs.append(tmp_path / f"{name}.yml")
        configs[-1].write_text(json.dumps({"default": block}), encoding="utf-8")
    environment = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
        "PYTHONPATH": str(ROOT),
    }
    environment.pop("NUMBA_NUM_THREADS", None)
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, *map(str, configs)],
        capture_output=True, text=True, env=environment, timeout=900,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["threads"] == numba.config.NUMBA_NUM_THREADS  # this process is untouched
    assert report["steps"]["dispatch/subproc"] == report["steps"]["dispatch/dummy"] == 2
    assert report["steps"]["fleet/subproc"] == report["steps"]["fleet/dummy"] > 2  # agent slots
