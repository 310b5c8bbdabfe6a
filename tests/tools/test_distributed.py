"""``uav_dispatch.tools.distributed`` without Ray: the serial path and the input checks."""

from __future__ import annotations

import functools
import operator
import sys

import pytest

from uav_dispatch.tools.distributed import check_address, check_workers, run_episodes


def test_one_worker_runs_serially_in_task_order_without_ray():
    calls = []

    def setup():
        calls.append("setup")
        return 10

    def work(state, task):
        calls.append(task)
        return state * task

    had_ray = "ray" in sys.modules
    assert list(run_episodes([3, 1, 2], 1, setup=setup, work=work)) == [30, 10, 20]
    assert calls == ["setup", 3, 1, 2]  # the state is built once
    assert ("ray" in sys.modules) == had_ray


@pytest.mark.parametrize(
    "workers, error", [(0, ValueError), (-2, ValueError), (1.5, TypeError), (True, TypeError)]
)
def test_bad_worker_counts_are_refused_before_any_task(workers, error):
    setup = functools.partial(int, 0)
    with pytest.raises(error, match="--workers"):
        run_episodes([1], workers, setup=setup, work=operator.add)


@pytest.mark.parametrize("address", ["auto", "10.0.0.1:6379", "ray://head:10001", None])
def test_ray_addresses_in_the_documented_forms_are_accepted(address):
    assert check_address(address) == address
    assert check_workers(4) == 4


@pytest.mark.parametrize("address", ["", "head", "http://head:8265", "a b:1", "head:port"])
def test_other_addresses_are_refused(address):
    with pytest.raises(ValueError, match="not a Ray address"):
        check_address(address)
