"""The name of the command that runs, for the folders it writes (a light module: the CLI
imports it before any subcommand).

:mod:`uav_dispatch.tools.io` marks every folder a command writes with that command's name
and replaces only folders carrying it; the CLI names the subcommand here
(:func:`running_command`), the Python API's default is ``python``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

__all__ = ["current_command", "running_command"]

_COMMAND: ContextVar[str] = ContextVar("uav_dispatch_command", default="python")


@contextmanager
def running_command(name: str) -> Iterator[None]:
    """Name the command that writes folders meanwhile (the CLI sets it to the subcommand, so
    ``evaluate`` replaces only folders marked by ``evaluate``); the default is ``python``."""
    token = _COMMAND.set(name)
    try:
        yield
    finally:
        _COMMAND.reset(token)


def current_command() -> str:
    """The command named by :func:`running_command` (``python`` outside the CLI)."""
    return _COMMAND.get()
