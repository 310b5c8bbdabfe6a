"""Memory checks before large allocations: an estimate against a cap and the machine's RAM.

Every size a user gives that drives an allocation (a field's cells, incidents per episode,
image and patch sides, oracle tables) is checked here *before* numpy allocates, so that a
typo such as ``height: 100000`` ends in one clear ``ValueError`` naming the size and the
estimate instead of a ``MemoryError`` (or the machine swapping). This module is in the bottom
layer (``world``) so that every layer above can use it; it depends on the standard library only.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Fallback when neither ``/proc/meminfo`` nor ``os.sysconf`` tells the available memory.
UNKNOWN_AVAILABLE = None
#: Share of the available memory one allocation may take: the rest of the process (numba,
#: the other tables, the interpreter) needs some too.
AVAILABLE_SHARE = 0.9


class MemoryLimitError(ValueError):
    """A size whose allocation would exceed a cap or the memory the machine has."""


def available_bytes() -> int | None:
    """Bytes of memory available to new allocations now, or ``None`` if unknown.

    Linux: ``MemAvailable`` of ``/proc/meminfo`` (free memory plus reclaimable caches);
    elsewhere the free physical pages of ``os.sysconf``.
    """
    meminfo = Path("/proc/meminfo")
    try:
        for line in meminfo.read_text(encoding="ascii").splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return UNKNOWN_AVAILABLE


def format_bytes(count: float) -> str:
    """``1536`` -> ``"1.5 KiB"``; binary units up to EiB (decimal TB beyond is not needed)."""
    value = float(count)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(value) < 1024:
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{value:.1f} EiB"


def memory_limit(cap: int | None = None) -> int | None:
    """The bytes one allocation may take: ``min(cap, AVAILABLE_SHARE * available)``."""
    available = available_bytes()
    limits = [int(AVAILABLE_SHARE * available)] if available is not None else []
    if cap is not None:
        limits.append(int(cap))
    return min(limits) if limits else None


def check_memory(needed: float, what: str, cap: int | None = None, hint: str = "") -> None:
    """Raise :class:`MemoryLimitError` if ``needed`` bytes exceed ``cap`` or the memory
    the machine has available.

    Args:
        needed: The estimate, in bytes.
        what: The size that drives it, for the message (``"field 100000x100000: the grid"``).
        cap: A fixed cap in bytes (``None``: the machine's memory only).
        hint: Appended to the message (what to change).
    """
    available = available_bytes()
    if available is not None and needed > AVAILABLE_SHARE * available:
        limit = (
            f"more than {AVAILABLE_SHARE:.0%} of the {format_bytes(available)} this machine "
            "has available"
        )
    elif cap is not None and needed > cap:
        limit = f"more than the cap of {format_bytes(cap)}"
    else:
        return
    tail = f" ({hint})" if hint else ""
    raise MemoryLimitError(f"{what} needs {format_bytes(needed)}, {limit}{tail}")
