"""SIGINT and SIGTERM as one exception, and short sections they cannot cut in half.

``uav-dispatch`` (:func:`uav_dispatch.cli.main`) installs :func:`handle_signals` for the
duration of a command: either signal raises :class:`Interrupted`, a ``KeyboardInterrupt``, so
every ``except KeyboardInterrupt`` / ``finally`` cleans up the same way for both, and the exit
code is ``128 + signal`` (130 for SIGINT, 143 for SIGTERM). Inside :func:`deferred` (the final
rename of an output folder and its cleanup) a signal is held back and raised when the section
ends, so the section always finishes. SIGKILL cannot be caught: what survives it is what the
atomic writes of :mod:`uav_dispatch.tools.io` guarantee.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["Interrupted", "deferred", "handle_signals", "interruption", "with_hint"]

#: The signals turned into :class:`Interrupted`.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``hint`` says what was kept (for the one-line report)."""

    def __init__(self, signum: int = signal.SIGINT, hint: str = "") -> None:
        super().__init__(signum, hint)
        self.signum = int(signum)
        self.hint = hint

    @property
    def exit_code(self) -> int:
        """The shell's code for death by this signal: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + self.signum

    @property
    def name(self) -> str:
        """``"SIGINT"`` or ``"SIGTERM"``."""
        return signal.Signals(self.signum).name


class _State:
    depth = 0
    pending: int | None = None


def _raise(signum: int, frame: FrameType | None) -> None:
    if _State.depth:
        _State.pending = signum
        return
    raise Interrupted(signum)


@contextmanager
def handle_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block (main thread only;
    elsewhere the block runs with the handlers as they are). The old handlers come back."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {number: signal.signal(number, _raise) for number in SIGNALS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        _State.depth, _State.pending = 0, None


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT / SIGTERM back until the block ends, then raise :class:`Interrupted` (only
    under :func:`handle_signals`; a block that raises keeps its own exception)."""
    _State.depth += 1
    try:
        yield
    finally:
        _State.depth -= 1
    if _State.depth == 0 and _State.pending is not None:
        signum, _State.pending = _State.pending, None
        raise Interrupted(signum)


def interruption(error: BaseException) -> KeyboardInterrupt | None:
    """The interruption behind ``error``: itself, or one in its ``__cause__`` /
    ``__context__`` chain, else ``None``. A signal handler runs between any two bytecodes,
    also inside Python code that a compiled kernel calls back into (numba unpickling a
    constant); numba then raises a ``SystemError`` caused by the :class:`Interrupted`, and the
    run still has to end as an interruption."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


def with_hint(error: KeyboardInterrupt, hint: str) -> Interrupted:
    """``error`` (a plain ``KeyboardInterrupt`` counts as SIGINT) with a hint for the report."""
    return Interrupted(getattr(error, "signum", signal.SIGINT), hint)
