"""The thread setting and the serial twins of every parallel kernel of the planner."""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys

import numba
import numpy as np
import pytest
from numba.core.registry import CPUDispatcher as Dispatcher

from tests.strategies import make_graph
from uav_dispatch.planner import free_visibility_graph, visibility_graph
from uav_dispatch.planner.threads import get_threads, max_threads, run_serially, set_threads
from uav_dispatch.world import Field

fw = importlib.import_module("uav_dispatch.planner.floyd_warshall")
vis = importlib.import_module("uav_dispatch.planner.visibility")
sym = importlib.import_module("uav_dispatch.planner.symmetry")


@pytest.fixture
def restore_threads():
    before = get_threads()
    yield
    set_threads(before)


def test_set_threads_validates_and_returns_the_old_count(restore_threads) -> None:
    top = max_threads()
    assert top == numba.config.NUMBA_NUM_THREADS
    old = set_threads(1)
    assert get_threads() == 1 and numba.get_num_threads() == 1
    assert set_threads(top) == 1 and get_threads() == top
    assert old >= 1
    for bad in (0, -1, top + 1):
        with pytest.raises(ValueError, match=f"between 1 and {top}"):
            set_threads(bad)
    for bad in (True, 1.0, "2", None):
        with pytest.raises(TypeError, match="threads must be an integer"):
            set_threads(bad)  # type: ignore[arg-type]
    assert get_threads() == top  # a refused value changes nothing


def test_one_thread_always_runs_serially(restore_threads) -> None:
    set_threads(max_threads())
    assert run_serially(10, 11) and not run_serially(11, 11)
    set_threads(1)
    assert run_serially(10**6, 11)


def test_every_parallel_kernel_has_a_serial_compile() -> None:
    # Any parallel=True dispatcher in the planner must come with its serial twin.
    modules = [fw, vis, sym, importlib.import_module("uav_dispatch.planner.visibility_search")]
    for module in modules:
        for name, obj in vars(module).items():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.targetoptions.get(
                "parallel"
            ):
                assert module.__name__.endswith("visibility_search") or any(
                    isinstance(o, numba.core.registry.CPUDispatcher)
                    and o.py_func.__code__ is obj.py_func.__code__
                    and not o.targetoptions.get("parallel")
                    for o in vars(module).values()
                ), f"{module.__name__}.{name} has no serial compile"


def test_helper_kernels_serial_equals_parallel() -> None:
    W = make_graph(4, 97, density=0.2, isolated=0.2).astype(np.float32)
    idx = np.flatnonzero(np.random.default_rng(0).random(97) < 0.7)
    outs = []
    for gather in (fw._gather_serial, fw._gather_kernel):
        out = np.empty((idx.size, idx.size), np.float32)
        gather(W, idx, out)
        outs.append(out)
    np.testing.assert_array_equal(outs[0], W[idx][:, idx])
    np.testing.assert_array_equal(outs[1], outs[0])
    nexts = []
    for init in (fw._init_successors_serial, fw._init_successors_kernel):
        N = np.empty(W.shape, np.int16)
        init(W, N)
        nexts.append(N)
    expected = np.where(np.isfinite(W), np.arange(97), -1)
    np.fill_diagonal(expected, np.arange(97))
    np.testing.assert_array_equal(nexts[0], expected)
    np.testing.assert_array_equal(nexts[1], expected)
    remapped = []
    for remap in (fw._remap_successors_serial, fw._remap_successors_kernel):
        N = nexts[0][: idx.size, : idx.size].copy()
        remap(N, idx)
        remapped.append(N)
    twin = nexts[0][: idx.size, : idx.size]
    np.testing.assert_array_equal(remapped[0], np.where(twin >= 0, idx[twin], -1))
    np.testing.assert_array_equal(remapped[1], remapped[0])


def test_visibility_and_symmetrize_serial_equal_parallel() -> None:
    field = Field.random(13, 11, 25, seed=3)
    cells = np.asarray(field.free_cells, dtype=np.int64)
    rows, cols = np.divmod(cells, field.width)
    labels = np.ascontiguousarray(field.components[cells])
    tables = vis._prefix_tables(field.obstacles)
    outs = []
    for kernel in (vis._visibility_kernel_serial, vis._visibility_kernel):
        out = np.full((field.n_cells,) * 2, np.inf)
        np.fill_diagonal(out, 0.0)
        kernel(tables, labels, rows, cols, out, cells)
        outs.append(out)
    np.testing.assert_array_equal(outs[0], outs[1])
    np.testing.assert_array_equal(outs[0], visibility_graph(field))
    D = np.random.default_rng(1).random((77, 77))
    runs = []
    for kernel in (sym._symmetrize_min_serial, sym._symmetrize_min):
        A = D.copy()
        kernel(A)
        runs.append(A)
    np.testing.assert_array_equal(runs[0], np.minimum(D, D.T))
    np.testing.assert_array_equal(runs[1], runs[0])


def test_public_results_do_not_depend_on_the_thread_count(restore_threads) -> None:
    field = Field.random(12, 12, 20, seed=5)
    W = free_visibility_graph(field)
    set_threads(max_threads())
    many = fw.floyd_warshall(W), visibility_graph(field), fw.floyd_warshall(W, symmetric=True)
    set_threads(1)
    one = fw.floyd_warshall(W), visibility_graph(field), fw.floyd_warshall(W, symmetric=True)
    np.testing.assert_array_equal(many[0][0], one[0][0])
    np.testing.assert_array_equal(many[0][1], one[0][1])
    np.testing.assert_array_equal(many[1], one[1])
    np.testing.assert_array_equal(many[2][0], one[2][0])
    np.testing.assert_array_equal(many[2][1], one[2][1])


def _package_dispatchers() -> list[tuple[str, object]]:
    """Every numba dispatcher defined at module level in the layers that compile kernels."""
    found = []
    for layer in ("world", "planner", "sim", "envs", "render", "policies"):
        package = importlib.import_module(f"uav_dispatch.{layer}")
        for info in pkgutil.walk_packages(package.__path__, f"uav_dispatch.{layer}."):
            module = importlib.import_module(info.name)
            for name, value in vars(module).items():
                if isinstance(value, Dispatcher) and value.__module__ == module.__name__:
                    found.append((f"{info.name}.{name}", value))
    return found


def test_every_compile_has_its_own_disk_cache_entry() -> None:
    # numba keys its disk cache by function name, line and bytecode, not by compile options:
    # a serial and a parallel compile sharing one file would load each other's machine code.
    by_index: dict[str, list[tuple[str, dict]]] = {}
    for name, dispatcher in _package_dispatchers():
        cache = dispatcher._cache  # type: ignore[attr-defined]
        if hasattr(cache, "_cache_file"):
            by_index.setdefault(cache._cache_file._index_path, []).append(
                (name, dict(dispatcher.targetoptions))  # type: ignore[attr-defined]
            )
    assert len(by_index) > 50
    twins = [fw._fw_blocked, fw._fw_symmetric, vis._visibility_kernel, sym._symmetrize_min]
    assert all(d.targetoptions.get("parallel") for d in twins)
    for path, users in by_index.items():
        options = {repr(sorted(o.items())) for _, o in users}
        assert len(options) == 1, f"{[n for n, _ in users]} share the cache file {path}"


_CALL = """
import importlib, sys
import numpy as np
sym = importlib.import_module("uav_dispatch.planner.symmetry")
kernel = sym._symmetrize_min_serial if sys.argv[1] == "serial" else sym._symmetrize_min
kernel(np.ones((4, 4)))
print(len(kernel.stats.cache_hits))
"""


def test_the_parallel_compile_never_loads_the_serial_one(tmp_path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}

    def run(which: str) -> int:
        done = subprocess.run(
            [sys.executable, "-c", _CALL, which], env=env, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
        return int(done.stdout.split()[-1])

    assert run("serial") == 0
    assert run("parallel") == 0  # its own compile, not the serial code from the cache
    assert run("parallel") == 1 and run("serial") == 1
