"""Render arguments shared by the environments (the drawing itself is in ``render/``)."""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Integral


def check_render_args(
    render_mode: str | None, render_size: Sequence[int], modes: Sequence[str]
) -> tuple[str | None, tuple[int, int]]:
    """Validate ``render_mode`` (one of ``modes`` or ``None``) and ``render_size`` (W, H).

    Raises:
        ValueError: An unknown mode, or a size that is not two positive integers.
    """
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {list(modes)} or None, got {render_mode!r}")
    size = tuple(render_size) if isinstance(render_size, Sequence) else ()
    if len(size) != 2 or not all(
        isinstance(v, Integral) and not isinstance(v, bool) and v > 0 for v in size
    ):
        raise ValueError(f"render_size must be two positive integers (W, H), got {render_size!r}")
    return render_mode, (int(size[0]), int(size[1]))
