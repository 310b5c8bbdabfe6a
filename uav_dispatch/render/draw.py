"""Matplotlib drawing of fields, paths, UAVs and incidents on a given ``Axes``.

Coordinates are in cell units, as in the cost model: cell ``(r, c)`` is the unit square
``[c, c + 1] x [r, r + 1]`` and its centre is ``(x, y) = (c + 0.5, r + 0.5)``. The y axis
points down (row 0 at the top) like a map and like the paper's Figure 5.

These functions take plain data (cell indices, ``(x, y)`` arrays) and know nothing of the
environments, so they serve env frames, the demo and publication figures alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.collections import LineCollection, PathCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import AxesImage

from uav_dispatch.planner import Oracle
from uav_dispatch.render import style
from uav_dispatch.world import Field

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.typing import ColorType
    from numpy.typing import ArrayLike

    from uav_dispatch.planner import Dispatch, Oracle

#: A path: cell indices (1-D integers) or points (an ``(N, 2)`` array of ``(x, y)``).
PathLike = Sequence[int] | np.ndarray


def cells_xy(field: Field, cells: object, name: str = "cells") -> np.ndarray:
    """Centres ``(x, y)`` of cell indices as a float ``(N, 2)`` array.

    Raises:
        TypeError: Non-integer cells.
        ValueError: A cell outside the grid.
    """
    array = np.asarray([] if cells is None else cells).reshape(-1)
    if array.size == 0:
        return np.empty((0, 2))
    if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"{name} must hold integer cell indices, got dtype {array.dtype}")
    bad = (array < 0) | (array >= field.n_cells)
    if bad.any():
        field.check_in_grid(int(array[np.flatnonzero(bad)[0]]), name)
    rows, cols = np.divmod(array.astype(np.int64), field.width)
    return np.column_stack([cols + 0.5, rows + 0.5])


def path_xy(field: Field, path: PathLike | None) -> np.ndarray | None:
    """A path as an ``(N, 2)`` array of points; ``None`` for a missing or one-point path."""
    if path is None:
        return None
    array = np.asarray(path)
    if array.ndim == 2 and array.shape[1] == 2 and np.issubdtype(array.dtype, np.floating):
        points = array.astype(np.float64)
    else:
        points = cells_xy(field, array, "path")
    return points if len(points) >= 2 else None


def draw_field(
    ax: Axes,
    field: Field,
    *,
    grid: bool | None = None,
    ticks: bool = True,
    obstacle_color: str = style.OBSTACLE_COLOR,
    free_color: str = style.FREE_COLOR,
) -> AxesImage:
    """Draw obstacles as dark squares on a light field and set map-like axes.

    Args:
        ax: The axes to draw on; its limits become the field, y pointing down.
        field: The field.
        grid: Draw cell boundaries; default only for fields up to
            :data:`~uav_dispatch.render.style.GRID_MAX_CELLS` cells a side.
        ticks: Keep axis ticks (row and column numbers); env frames turn them off.
        obstacle_color: Colour of the obstacle squares.
        free_color: Colour of the free cells.

    Returns:
        The image artist of the field.
    """
    height, width = field.shape
    image = np.empty((height, width, 3))
    image[...] = to_rgb(free_color)
    image[field.obstacles] = to_rgb(obstacle_color)
    # origin="upper" with this extent puts row 0 at the top and cell (r, c) on its unit square.
    artist = ax.imshow(
        image,
        extent=(0, width, height, 0),
        origin="upper",
        interpolation="nearest",
        zorder=0,
    )
    if grid if grid is not None else max(height, width) <= style.GRID_MAX_CELLS:
        ax.add_collection(_grid_lines(height, width))
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    if ticks:
        ax.set_xlabel("column")
        ax.set_ylabel("row")
    else:
        ax.set_xticks([])
        ax.set_yticks([])
    return artist


def _grid_lines(height: int, width: int) -> LineCollection:
    vertical = [((c, 0), (c, height)) for c in range(1, width)]
    horizontal = [((0, r), (width, r)) for r in range(1, height)]
    return LineCollection(vertical + horizontal, colors=style.GRID_COLOR, linewidths=0.5, zorder=1)


def draw_paths(
    ax: Axes,
    field: Field,
    paths: Sequence[PathLike | None],
    *,
    colors: Sequence[str] | str | None = None,
    linewidth: float = 2.0,
    alpha: float = 0.9,
    zorder: float = 3,
    **kwargs: Any,
) -> LineCollection:
    """Draw paths as polylines through cell centres (``None`` entries are skipped).

    Args:
        ax: The axes.
        field: The field the cell indices refer to.
        paths: Each a list of cell indices or an ``(N, 2)`` array of ``(x, y)`` points.
        colors: One colour for all, or one per path (default: UAV ``k``'s colour for
            ``paths[k]``, :func:`~uav_dispatch.render.style.uav_color`).
        linewidth: Line width in points.
        alpha: Line opacity.
        zorder: Drawing order (above the field, below markers by default).
        **kwargs: Passed to :class:`~matplotlib.collections.LineCollection`.

    Returns:
        The line collection (one segment list per drawn path).
    """
    segments, chosen_colors = [], []
    for k, path in enumerate(paths):
        points = path_xy(field, path)
        if points is None:
            continue
        segments.append(points)
        if colors is None:
            chosen_colors.append(style.uav_color(k))
        else:
            chosen_colors.append(colors if isinstance(colors, str) else colors[k])
    lines = LineCollection(
        segments,
        colors=chosen_colors or "none",
        linewidths=linewidth,
        alpha=alpha,
        zorder=zorder,
        capstyle="round",
        joinstyle="round",
        **kwargs,
    )
    ax.add_collection(lines)
    return lines


def draw_points(
    ax: Axes,
    xy: np.ndarray,
    *,
    color: ArrayLike | Sequence[ColorType] | ColorType | None = style.SOURCE_COLOR,
    marker: str = "o",
    size: float = 60.0,
    zorder: float = 5,
    # Any, not object: matplotlib's stubs give each keyword its own type.
    **kwargs: Any,
) -> PathCollection:
    """Scatter markers at ``(x, y)`` points in cell units (``size`` in points squared)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return ax.scatter(xy[:, 0], xy[:, 1], s=size, c=color, marker=marker, zorder=zorder, **kwargs)


def draw_bases(ax: Axes, field: Field, cells: object, **kwargs: Any) -> PathCollection:
    """Bases (where UAVs are housed): green squares at cell centres."""
    options: dict[str, Any] = {
        "marker": "s",
        "color": "none",
        "edgecolors": style.SOURCE_COLOR,
        "zorder": 4,
    }
    options.update({"linewidths": 1.5, **kwargs})
    return draw_points(ax, cells_xy(field, cells, "bases"), **options)


def draw_uavs(
    ax: Axes, positions: object, *, colors: Sequence[str] | None = None, **kwargs: Any
) -> PathCollection:
    """UAVs at continuous ``(x, y)`` positions: dots in each UAV's colour."""
    xy = np.asarray([] if positions is None else positions, dtype=np.float64).reshape(-1, 2)
    if colors is None:
        colors = [style.uav_color(k) for k in range(len(xy))]
    options: dict[str, Any] = {"edgecolors": "black", "linewidths": 0.8, "zorder": 6, **kwargs}
    return draw_points(ax, xy, color=list(colors) or "none", **options)


def draw_incidents(ax: Axes, field: Field, cells: object, **kwargs: Any) -> PathCollection:
    """Pending incidents: light red dots at cell centres."""
    options = {"color": style.INCIDENT_COLOR, "edgecolors": style.TARGET_COLOR, **kwargs}
    return draw_points(ax, cells_xy(field, cells, "incidents"), **options)


def draw_target(ax: Axes, field: Field, cell: int | None, **kwargs: Any) -> PathCollection:
    """The destination (incident being dispatched): the paper's red dot."""
    cells = [] if cell is None else [cell]
    options = {"color": style.TARGET_COLOR, "edgecolors": "black", "zorder": 7, **kwargs}
    return draw_points(ax, cells_xy(field, cells, "target"), **options)


def plot_dispatch(
    field: Field,
    uav_cells: Sequence[int] | np.ndarray,
    target: int,
    dispatch: Dispatch,
    ax: Axes | None = None,
    *,
    oracle: Oracle | None = None,
    paths: Sequence[PathLike | None] | None = None,
    title: str | None = None,
    labels: bool | None = None,
    legend: bool = True,
) -> Axes:
    """The paper's Figure 5 panel: every UAV's shortest path to one target.

    Sources are green dots, the destination a red dot; the chosen UAV's path is a thick
    line, every other reachable UAV's path a thin one, and a UAV that cannot reach the
    target is crossed out (the paper's Figure 5a).

    Args:
        field: The field.
        uav_cells: Cell of each UAV.
        target: The destination cell.
        dispatch: The decision, from :meth:`uav_dispatch.Oracle.dispatch` (gives ``etas``,
            the chosen ``uav`` and its ``path``).
        ax: Axes to draw on; default a new headless figure (``ax.figure.savefig(...)``).
        oracle: Planner for the other UAVs' paths; default a new ``Oracle(field)``.
        paths: Precomputed path of every UAV (overrides ``oracle``).
        title: Axes title; default a one-line summary of the decision.
        labels: Write each UAV's index beside it; default when there are at most 20.
        legend: Add a legend below the axes.

    Returns:
        The axes drawn on.
    """
    cells = np.asarray(uav_cells, dtype=np.int64).reshape(-1)
    if len(dispatch.etas) != len(cells):
        raise ValueError(f"dispatch has {len(dispatch.etas)} ETAs for {len(cells)} uav_cells")
    if ax is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        figure = Figure(figsize=(6.4, 6.4), layout="constrained")
        FigureCanvasAgg(figure)
        ax = figure.add_subplot()
    draw_field(ax, field)
    reachable = np.isfinite(dispatch.etas)
    if paths is None:
        paths = _dispatch_paths(field, cells, target, dispatch, oracle)
    others = [None if k == dispatch.uav else p for k, p in enumerate(paths)]
    draw_paths(ax, field, others, colors=style.OTHER_PATH_COLOR, linewidth=1.2, alpha=0.8)
    if dispatch.uav is not None:
        chosen: list[PathLike | None] = [None] * len(cells)
        chosen[dispatch.uav] = paths[dispatch.uav]
        draw_paths(ax, field, chosen, colors=style.CHOSEN_COLOR, linewidth=3.0, zorder=3.5)
    _draw_sources(ax, cells_xy(field, cells, "uav_cells"), reachable, labels)
    draw_target(ax, field, target, size=90)
    ax.set_title(title if title is not None else _dispatch_title(dispatch), fontsize=10)
    if legend:
        _dispatch_legend(ax, unreachable=not reachable.all())
    return ax


def _draw_sources(ax: Axes, xy: np.ndarray, reachable: np.ndarray, labels: bool | None) -> None:
    draw_points(ax, xy, color=style.SOURCE_COLOR, edgecolors="black", linewidths=0.6)
    draw_points(
        ax, xy[~reachable], color=style.UNREACHABLE_COLOR, marker="x", size=150, linewidths=2.2
    )
    if labels if labels is not None else len(xy) <= 20:
        for k, (x, y) in enumerate(xy):
            ax.annotate(str(k), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8)


def _dispatch_legend(ax: Axes, unreachable: bool) -> None:
    from matplotlib.lines import Line2D

    dot: dict[str, Any] = {"linestyle": "none", "markeredgecolor": "black", "markersize": 8}
    handles = [
        Line2D([], [], marker="o", color=style.SOURCE_COLOR, label="UAV (source)", **dot),
        Line2D([], [], marker="o", color=style.TARGET_COLOR, label="target", **dot),
        Line2D([], [], color=style.CHOSEN_COLOR, linewidth=3.0, label="chosen path"),
        Line2D([], [], color=style.OTHER_PATH_COLOR, linewidth=1.2, label="other paths"),
    ]
    if unreachable:
        cross: dict[str, Any] = {"linestyle": "none", "markersize": 8}
        handles.append(
            Line2D([], [], marker="x", color=style.UNREACHABLE_COLOR, label="unreachable", **cross)
        )
    # Below the axes, so the legend never hides part of the field.
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.09),
        ncol=len(handles),
        fontsize=8,
        frameon=False,
        handlelength=1.6,
        columnspacing=1.0,
    )


def _dispatch_paths(
    field: Field, cells: np.ndarray, target: int, dispatch: Dispatch, oracle: Oracle | None
) -> list[list[int] | None]:
    if oracle is None:
        oracle = Oracle(field)
    return [
        oracle.path(int(cell), target) if np.isfinite(eta) else None
        for cell, eta in zip(cells, dispatch.etas, strict=True)
    ]


def _dispatch_title(dispatch: Dispatch) -> str:
    unreachable = int(np.count_nonzero(~np.isfinite(dispatch.etas)))
    tail = f", {unreachable} unreachable" if unreachable else ""
    if dispatch.uav is None:
        return f"no UAV can reach the target ({len(dispatch.etas)} UAVs)"
    return f"UAV {dispatch.uav} dispatched, ETA {dispatch.eta:.2f}{tail}"
