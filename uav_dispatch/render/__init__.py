"""Rendering layer: matplotlib drawing of fields, UAVs and paths (the paper's Figure 5 look).

Plain-data functions: they take fields, cell indices and ``(x, y)`` positions and import only
the world and planner layers, never the environments or Gymnasium.

- :func:`draw_field`, :func:`draw_paths`, :func:`draw_bases`, :func:`draw_uavs`,
  :func:`draw_incidents`, :func:`draw_target`: draw on a matplotlib ``Axes``.
- :func:`plot_dispatch`: the paper's Figure 5 panel for one dispatch decision.
- :func:`render_frame` / :class:`FrameRenderer`: fast RGB frames for ``rgb_array`` mode.
- :class:`HumanRenderer` / :func:`show_frame`: a window for ``human`` mode.
- :func:`save_animation`: frames to a GIF (or an MP4 with imageio-ffmpeg), written atomically.
- :func:`plot_response_times`: response-time distributions of several policies.
"""

from uav_dispatch.render.animation import save_animation
from uav_dispatch.render.charts import plot_response_times
from uav_dispatch.render.draw import (
    cells_xy,
    draw_bases,
    draw_field,
    draw_incidents,
    draw_paths,
    draw_points,
    draw_target,
    draw_uavs,
    path_xy,
    plot_dispatch,
)
from uav_dispatch.render.frame import (
    FrameRenderer,
    HumanRenderer,
    gui_available,
    render_frame,
    show_frame,
)

__all__ = [
    "FrameRenderer",
    "HumanRenderer",
    "cells_xy",
    "draw_bases",
    "draw_field",
    "draw_incidents",
    "draw_paths",
    "draw_points",
    "draw_target",
    "draw_uavs",
    "gui_available",
    "path_xy",
    "plot_dispatch",
    "plot_response_times",
    "render_frame",
    "save_animation",
    "show_frame",
]
