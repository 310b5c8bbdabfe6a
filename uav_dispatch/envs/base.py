"""What both environments share: the config factory, render arguments and rendering, and the
public ``field`` / ``oracle`` of the current episode (Minigrid's ``MiniGridEnv`` role).

:class:`UavEnvBase` is a mixin beside ``gymnasium.Env`` or ``pettingzoo.ParallelEnv``: a
subclass sets :attr:`CONFIG` and implements :meth:`_frame_data` (what to draw); its ``sim``
attribute is the simulator (``field``, ``oracle``, ``time``). The drawing itself is in
:mod:`uav_dispatch.render`, which knows nothing of environments.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from numbers import Integral
from typing import Any, ClassVar

import numpy as np
from gymnasium import logger

from uav_dispatch.sim.config import ScenarioConfig
from uav_dispatch.world.memory import check_memory

#: Largest side of a rendered frame: matplotlib's Agg canvas stops below 2**16 pixels.
MAX_RENDER_SIDE = 2**16 - 1
#: Bytes per rendered pixel: the RGBA canvas, the RGB frame and a copy.
RENDER_BYTES_PER_PIXEL = 4 + 3 + 3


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
    width, height = int(size[0]), int(size[1])
    if max(width, height) > MAX_RENDER_SIDE:
        raise ValueError(
            f"render_size {width}x{height}: matplotlib draws at most {MAX_RENDER_SIDE} "
            "pixels a side"
        )
    check_memory(
        width * height * RENDER_BYTES_PER_PIXEL,
        f"render_size {width}x{height}",
        hint="use a smaller render_size",
    )
    return render_mode, (width, height)


class UavEnvBase:
    """Shared parts of the dispatch and the fleet environment."""

    #: The env's frozen config class (a :class:`~uav_dispatch.sim.config.ScenarioConfig`).
    CONFIG: ClassVar[type[ScenarioConfig]] = ScenarioConfig
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    sim: Any
    render_mode: str | None
    render_size: tuple[int, int]

    def _setup(
        self,
        render_mode: str | None,
        render_size: Sequence[int],
        config: ScenarioConfig | Mapping[str, Any] | None,
        kwargs: Mapping[str, Any],
    ) -> Any:
        """Check the render arguments and build the config; returns the config."""
        self.render_mode, self.render_size = check_render_args(
            render_mode, render_size, self.metadata["render_modes"]
        )
        return self.make_config(config, kwargs)

    @classmethod
    def make_config(
        cls, config: ScenarioConfig | Mapping[str, Any] | None, kwargs: Mapping[str, Any]
    ) -> Any:
        """A :attr:`CONFIG` from a config object or dict, with keyword overrides on top."""
        name = cls.CONFIG.__name__
        if config is None:
            return cls.CONFIG.from_dict(dict(kwargs))
        if isinstance(config, cls.CONFIG):
            return cls.CONFIG.from_dict(config.to_dict(), **kwargs) if kwargs else config
        if isinstance(config, Mapping):
            return cls.CONFIG.from_dict(config, **kwargs)
        raise TypeError(f"config must be a {name} or a dict, got {type(config).__name__}")

    # ------------------------------------------------------------------ public state
    @property
    def field(self) -> Any:
        """The current episode's field (``None`` before the first reset of a regenerated one)."""
        return self.sim.field

    @property
    def oracle(self) -> Any:
        """The current field's :class:`~uav_dispatch.planner.Oracle` (``None`` before it has
        a field)."""
        return self.sim.oracle

    # ------------------------------------------------------------------ rendering
    def _is_started(self) -> bool:
        """Whether ``reset`` has run (rendering needs an episode)."""
        raise NotImplementedError

    def _frame_data(self) -> dict[str, Any]:
        """The keyword arguments of :func:`uav_dispatch.render.render_frame` besides the field
        and the size: bases, positions, paths, incidents, time, title."""
        raise NotImplementedError

    def render(self) -> np.ndarray | None:
        """An RGB frame (``rgb_array``), or show it in a window (``human``)."""
        # Lazy: matplotlib takes a second to import and most envs never render.
        from uav_dispatch.render import render_frame, show_frame

        name = type(self).__name__
        if self.render_mode is None:
            logger.warn(f"{name}.render() called without a render_mode; returning None")
            return None
        if not self._is_started():
            raise RuntimeError(f"{name}.render() called before reset()")
        frame = render_frame(self.sim.field, **self._frame_data(), size_px=self.render_size)
        if self.render_mode == "human":
            show_frame(frame)
            return None
        return frame
