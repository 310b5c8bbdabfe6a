"""Independent work items (episodes, study scenarios) on Ray workers, results in task order.

:func:`run_episodes` is the one entry point of the evaluation and the timing study. With
``workers == 1`` it runs serially in this process and never imports Ray (the ``ray`` extra is
optional). With more, it starts ``workers`` Ray actors (one CPU each); every actor builds its
state once (``setup()``: an env and its policies) and then runs tasks sent to it, and the
results come back in the order of ``tasks``, whichever actor finished first. Ray runs on this
machine (``ray.init()``, started here and shut down after) unless ``address`` names a cluster
(``"auto"``, ``"host:port"`` or ``"ray://host:port"``), or a Ray session is already running
in this process (tests start one), which is then used and left running.

Each task is pure: a function of the state and of its own item (an episode reset with its
seed), so the parallel results equal the serial ones to the last digit. Timing figures
measured by parallel workers are not: workers on one machine share its cores and memory
bandwidth (see docs/DISTRIBUTED.md).
"""

from __future__ import annotations

import importlib.util
import os
import re
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

__all__ = [
    "RAY_ADDRESS_HELP",
    "RAY_EXTRA",
    "check_address",
    "check_worker_options",
    "check_workers",
    "connect",
    "require_ray",
    "run_episodes",
]

S = TypeVar("S")
T = TypeVar("T")
R = TypeVar("R")

RAY_ADDRESS_HELP = (
    "Ray cluster address ('auto', 'HOST:PORT' or 'ray://HOST:PORT'); default: a local Ray "
    "on this machine when --workers > 1"
)
_ADDRESS = re.compile(r"^(auto|local|(ray://)?[A-Za-z0-9_.\-]+:\d{1,5})$")
#: numba threads of each worker process: one worker per core, so no nested parallelism.
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def check_workers(workers: object, name: str = "--workers") -> int:
    """``workers`` as an int >= 1 (``TypeError`` / ``ValueError`` naming ``name`` otherwise)."""
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise TypeError(f"{name} must be an integer, got {workers!r}")
    if workers < 1:
        raise ValueError(f"{name} must be >= 1, got {workers}")
    return workers


#: How to install what the parallel runs need.
RAY_EXTRA = "pip install 'uav-dispatch[ray]'"


def require_ray(what: str) -> None:
    """Refuse ``what`` (an option, e.g. ``--workers 2``) in one line naming the ``ray`` extra
    when Ray is not installed, before any work (instead of a ModuleNotFoundError later)."""
    if importlib.util.find_spec("ray") is None:
        raise ValueError(f"{what} needs Ray, which is not installed: {RAY_EXTRA}")


def check_worker_options(workers: object, address: str | None) -> tuple[int, str | None]:
    """``--workers`` and ``--ray-address`` of a command, checked together before any work:
    each valid, Ray installed when more than one worker is asked for, and no address for a
    serial run (where it would mean nothing)."""
    count, address = check_workers(workers), check_address(address)
    if address is not None and count == 1:
        raise ValueError(
            "--ray-address is used only with --workers N > 1 (the run is serial otherwise)"
        )
    if count > 1:
        require_ray(f"--workers {count}")
    return count, address


def check_address(address: str | None) -> str | None:
    """A syntactically valid Ray address or ``None`` (``ValueError`` naming it otherwise)."""
    if address is None:
        return None
    if not isinstance(address, str) or not _ADDRESS.match(address.strip()):
        raise ValueError(
            f"--ray-address {address!r} is not a Ray address ('auto', 'HOST:PORT' or "
            "'ray://HOST:PORT')"
        )
    return address.strip()


def run_episodes(
    tasks: Sequence[T],
    workers: int = 1,
    address: str | None = None,
    *,
    setup: Callable[[], S],
    work: Callable[[S, T], R],
) -> Iterator[R]:
    """``work(state, task)`` for every task, yielded in task order.

    Args:
        tasks: The work items (picklable when ``workers > 1``).
        workers: 1: serially here, ``state = setup()`` once; more: that many Ray actors,
            each with its own ``setup()``.
        address: A Ray cluster (``None``: a local Ray; ignored when ``workers == 1``).
        setup: Builds the state a worker needs (called once per worker; picklable).
        work: One task (a module-level function, so workers import it by name).

    Raises:
        TypeError, ValueError: Bad ``workers`` or ``address``, before any task runs.
        ValueError: Also when no Ray cluster answers at ``address``.
    """
    workers = check_workers(workers)
    address = check_address(address)
    if workers == 1:
        return _serial(tasks, setup, work)
    return _parallel(list(tasks), workers, address, setup, work)


def _serial(tasks: Sequence[T], setup: Callable[[], S], work: Callable[[S, T], R]) -> Iterator[R]:
    state = setup()
    for task in tasks:
        yield work(state, task)


def _parallel(
    tasks: list, workers: int, address: str | None, setup: Callable, work: Callable
) -> Iterator[Any]:
    # Imported here: Ray is the optional `ray` extra and takes seconds to import.
    import ray

    started = connect(ray, address)
    try:
        actor_class = ray.remote(num_cpus=1)(_Worker)
        options = {"runtime_env": {"env_vars": dict(WORKER_ENV)}}
        actors = [
            actor_class.options(**options).remote(setup, work)
            for _ in range(min(workers, len(tasks)))
        ]
        yield from _ordered(ray, actors, tasks)
    finally:
        if started:
            ray.shutdown()


def connect(ray: Any, address: str | None) -> bool:
    """Join the running Ray session, the cluster at ``address`` or a new local one; returns
    whether this call started it (and so must shut it down)."""
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if address not in (None, "local", "auto"):
        _probe(address)
    try:
        if address in (None, "local"):
            ray.init(**kwargs)
        else:
            ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, TimeoutError) as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(f"cannot reach a Ray cluster at {address!r}: {first}") from None
    return True


def _probe(address: str, timeout: float = 5.0) -> None:
    """``ValueError`` unless something listens at ``HOST:PORT`` (``ray.init`` would wait for
    a missing cluster for minutes)."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise ValueError(f"cannot reach a Ray cluster at {address!r}: {error}") from None


def _ordered(ray: Any, actors: list, tasks: list) -> Iterator[Any]:
    """Keep every actor busy with the next task; yield results in task order."""
    pending: dict[Any, tuple[int, Any]] = {}
    done: dict[int, Any] = {}
    upcoming = iter(enumerate(tasks))
    for actor in actors:
        _submit(pending, actor, upcoming)
    following = 0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        index, actor = pending.pop(ready[0])
        done[index] = ray.get(ready[0])
        _submit(pending, actor, upcoming)
        while following in done:
            yield done.pop(following)
            following += 1


def _submit(pending: dict, actor: Any, upcoming: Iterator[tuple[int, Any]]) -> None:
    item = next(upcoming, None)
    if item is not None:
        pending[actor.run.remote(item[1])] = (item[0], actor)


class _Worker:
    """A Ray actor: ``setup()`` once, then ``work(state, task)`` per call."""

    def __init__(self, setup: Callable[[], Any], work: Callable[[Any, Any], Any]) -> None:
        os.environ.update(WORKER_ENV)
        self.state = setup()
        self.work = work

    def run(self, task: Any) -> Any:
        return self.work(self.state, task)
