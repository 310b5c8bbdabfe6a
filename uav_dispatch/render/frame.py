"""RGB frames of the fleet for ``render_mode="rgb_array"`` and a window for ``"human"``.

An env renders every step, so :class:`FrameRenderer` draws the field once, keeps a copy of
those pixels and, per frame, restores them and redraws only the moving artists (blitting).
:func:`render_frame` keeps a few renderers cached by field and frame size. Frames are drawn
on a headless Agg canvas, never through pyplot, so rendering works without a display and
does not touch pyplot's global figure state.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any, SupportsInt, cast

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PathCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from uav_dispatch.render import style
from uav_dispatch.render.draw import PathLike, cells_xy, draw_field, path_xy
from uav_dispatch.world import Field

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.image import AxesImage

logger = logging.getLogger(__name__)

#: Height in pixels of the strip above the field holding the title and the time.
HEADER_PX = 22
#: Height in pixels of one row of the legend strip below the field.
LEGEND_ROW_PX = 15
#: Frames at least this many pixels wide and high get the legend by default.
LEGEND_MIN_PX = 200
#: Legend labels, in order (what each marker of a frame means).
LEGEND_LABELS = ("UAV", "base", "incident", "dispatching", "path", "obstacle")
_WITHOUT_TARGET = tuple(label for label in LEGEND_LABELS if label != "dispatching")
#: Frame renderers kept by :func:`render_frame` (each holds one figure).
CACHE_SIZE = 8
#: Backends that cannot open a window (``"human"`` mode falls back to doing nothing).
NON_INTERACTIVE_BACKENDS = frozenset(
    {
        "agg",
        "cairo",
        "pdf",
        "pgf",
        "ps",
        "svg",
        "template",
        "module://matplotlib_inline.backend_inline",
    }
)


def check_size_px(size_px: object) -> tuple[int, int]:
    """Validate a frame size ``(width, height)`` in pixels (each 16..8192)."""
    try:
        # Any object may come in: a non-iterable or a bad item raises and is reported below.
        width, height = (int(v) for v in cast("Iterable[SupportsInt]", size_px))
    except (TypeError, ValueError):
        message = f"size_px must be a pair (width, height) of ints, got {size_px!r}"
        raise TypeError(message) from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise ValueError(f"size_px={size_px!r}: width and height must be within 16..8192")
    return width, height


class FrameRenderer:
    """Draws frames of one field at one size, reusing its figure between frames.

    Args:
        field: The field (drawn once).
        size_px: Frame size ``(width, height)`` in pixels.
        header: Keep a strip above the field for the title and the time.
        grid: Draw cell boundaries (default: only on small fields, see :func:`draw_field`).
        dpi: Resolution; sets the size of text and line widths relative to the frame.
        legend: Keep a strip below the field with the legend (:data:`LEGEND_LABELS`); default
            on frames of at least :data:`LEGEND_MIN_PX` pixels each way.
        target_legend: List the dispatch target ("dispatching") in the legend; ``False`` for
            frames that never mark one (the fleet env's).

    Attributes:
        legend_px: Height of the legend strip at the bottom of each frame (0: no legend).

    Example:
        >>> from uav_dispatch import Field
        >>> renderer = FrameRenderer(Field.random(10, 10, 20, seed=0), size_px=(200, 160))
        >>> renderer.render(uav_positions=[(0.5, 0.5)], target=99).shape
        (160, 200, 3)
    """

    def __init__(
        self,
        field: Field,
        size_px: tuple[int, int] = (640, 640),
        *,
        header: bool = True,
        grid: bool | None = None,
        dpi: float = 100.0,
        legend: bool | None = None,
        target_legend: bool = True,
    ) -> None:
        self.field = field
        labels = LEGEND_LABELS if target_legend else _WITHOUT_TARGET
        self.legend_labels: tuple[str, ...] = labels
        self.size_px = check_size_px(size_px)
        width, height = self.size_px
        # A hair over the size: Agg truncates width * dpi to an int, and 57 / 100 * 100 < 57.
        self.figure = Figure(figsize=((width + 0.01) / dpi, (height + 0.01) / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        if legend is None:
            legend = min(width, height) >= LEGEND_MIN_PX
        columns = _legend_columns(width, len(labels))
        rows = -(-len(labels) // columns)
        self.legend_px = rows * LEGEND_ROW_PX + 4 if legend else 0
        field_px = height - self.legend_px - (HEADER_PX if header else 0)
        if legend and field_px < 16:
            raise ValueError(
                f"size_px={size_px!r} leaves {field_px} px for the field beside the legend; "
                "make the frame taller or pass legend=False"
            )
        top = HEADER_PX / height if header else 0.0
        bottom = self.legend_px / height
        pad_x, pad_y = 2.0 / width, 2.0 / height
        self.ax = self.figure.add_axes(
            (pad_x, pad_y + bottom, 1 - 2 * pad_x, 1 - 2 * pad_y - top - bottom)
        )
        draw_field(self.ax, field, grid=grid, ticks=False)
        self._make_artists(header)
        if legend:
            self._draw_legend(columns)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.figure.bbox)

    def _make_artists(self, header: bool) -> None:
        box = self.ax.bbox
        cell_px = min(box.width / self.field.width, box.height / self.field.height)
        points = 72.0 / self.figure.dpi  # points per pixel
        dot = float(np.clip(0.7 * cell_px, 5.0, 18.0)) * points
        self._linewidth = float(np.clip(0.22 * cell_px, 1.0, 4.0)) * points
        ax = self.ax
        self._paths = LineCollection(
            [], linewidths=self._linewidth, alpha=0.85, zorder=3, animated=True
        )
        ax.add_collection(self._paths)
        self._bases = _scatter(
            ax, (1.25 * dot) ** 2, marker="s", facecolors="none",
            edgecolors=style.SOURCE_COLOR, linewidths=max(1.0, dot / 6), zorder=4,
        )  # fmt: skip
        self._incidents = _scatter(
            ax, (0.8 * dot) ** 2, c=style.INCIDENT_COLOR, edgecolors=style.TARGET_COLOR,
            linewidths=0.8, zorder=5,
        )  # fmt: skip
        self._target = _scatter(
            ax, (1.1 * dot) ** 2, c=style.TARGET_COLOR, edgecolors="black", linewidths=1.0,
            zorder=7,
        )  # fmt: skip
        self._uavs = _scatter(ax, dot**2, edgecolors="black", linewidths=0.8, zorder=6)
        y_text = 1 - (HEADER_PX / 2) / self.size_px[1]
        self._header = header
        text: dict[str, Any] = {"va": "center", "fontsize": 9, "animated": True}
        self._title = self.figure.text(0.01, y_text, "", **text)
        self._time = self.figure.text(0.99, y_text, "", ha="right", **text)

    def _draw_legend(self, columns: int) -> None:
        """The legend strip, drawn once into the cached background (it never changes)."""
        dot: dict[str, Any] = {"linestyle": "none", "markersize": 7, "markeredgewidth": 0.8}
        square = {**dot, "marker": "s", "markersize": 8}
        handles = [
            Line2D([], [], marker="o", color=style.uav_color(0), markeredgecolor="black", **dot),
            Line2D([], [], color="none", markeredgecolor=style.SOURCE_COLOR,
                   **{**square, "markeredgewidth": 1.5}),
            Line2D([], [], marker="o", color=style.INCIDENT_COLOR,
                   markeredgecolor=style.TARGET_COLOR, **dot),
            Line2D([], [], marker="o", color=style.TARGET_COLOR, markeredgecolor="black", **dot),
            Line2D([], [], color=style.uav_color(0), linewidth=2.0),
            Line2D([], [], color=style.OBSTACLE_COLOR, markeredgecolor=style.OBSTACLE_COLOR,
                   **square),
        ]  # fmt: skip
        by_label = dict(zip(LEGEND_LABELS, handles, strict=True))
        self.figure.legend(
            [by_label[label] for label in self.legend_labels],
            self.legend_labels,
            loc="lower center",
            bbox_to_anchor=(0.5, 1.0 / self.size_px[1]),
            ncol=columns,
            fontsize=7.5,
            frameon=False,
            handlelength=1.4,
            handletextpad=0.4,
            columnspacing=0.9,
            borderaxespad=0.0,
            borderpad=0.1,
            labelspacing=0.15,
        )

    def cell_to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """Pixel ``(row, column)`` in a frame of the point ``(x, y)`` in cell units."""
        px, py = self.ax.transData.transform((x, y))
        return int(self.size_px[1] - py), int(px)

    def render(
        self,
        *,
        bases: object = None,
        uav_positions: object = None,
        paths: Sequence[PathLike | None] = (),
        incidents: object = None,
        target: int | None = None,
        time: float | None = None,
        title: str | None = None,
    ) -> np.ndarray:
        """Draw one frame; see :func:`render_frame` for the arguments."""
        field = self.field
        self._set_paths(paths)
        self._bases.set_offsets(cells_xy(field, bases, "bases"))
        self._incidents.set_offsets(cells_xy(field, incidents, "incidents"))
        self._target.set_offsets(cells_xy(field, [] if target is None else [target], "target"))
        xy = np.asarray([] if uav_positions is None else uav_positions, dtype=np.float64)
        xy = xy.reshape(-1, 2)
        self._uavs.set_offsets(xy)
        self._uavs.set_facecolor([style.uav_color(k) for k in range(len(xy))] or "none")
        self._title.set_text("" if title is None else str(title))
        self._time.set_text("" if time is None else f"t = {float(time):.2f}")
        self.canvas.restore_region(self._background)
        for artist in (self._paths, self._bases, self._incidents, self._uavs, self._target):
            self.ax.draw_artist(artist)
        if self._header:
            self.figure.draw_artist(self._title)
            self.figure.draw_artist(self._time)
        width, height = self.size_px
        # One contiguous copy of RGB: the buffer is reused by the next frame.
        return np.asarray(self.canvas.buffer_rgba())[:height, :width, :3].copy()

    def _set_paths(self, paths: Sequence[PathLike | None]) -> None:
        segments, colors = [], []
        for k, path in enumerate(paths or ()):
            points = path_xy(self.field, path)
            if points is not None:
                segments.append(points)
                colors.append(style.uav_color(k))
        self._paths.set_segments(segments)
        self._paths.set_colors(colors or "none")


def _legend_columns(width: int, entries: int) -> int:
    """Legend entries per row: all of them on a wide frame, else rows of three or two."""
    return entries if width >= 440 else 3 if width >= 240 else 2


def _scatter(ax: Axes, size: float, **kwargs: Any) -> PathCollection:
    # Animated artists are skipped by canvas.draw(), so the cached background stays empty.
    return ax.scatter([], [], s=size, animated=True, **kwargs)


_RENDERERS: OrderedDict[tuple[Field, tuple[int, int], bool, bool | None, bool], FrameRenderer] = (
    OrderedDict()
)


def render_frame(
    field: Field,
    *,
    bases: object = None,
    uav_positions: object = None,
    paths: Sequence[PathLike | None] = (),
    incidents: object = None,
    target: int | None = None,
    time: float | None = None,
    title: str | None = None,
    size_px: tuple[int, int] = (640, 640),
    legend: bool | None = None,
    target_legend: bool = True,
) -> np.ndarray:
    """One RGB frame of the fleet on a field.

    Args:
        field: The field.
        bases: Cell indices of the bases (green squares).
        uav_positions: ``(K, 2)`` UAV positions ``(x, y)`` in cell units (dots in UAV colours).
        paths: ``paths[k]`` is UAV ``k``'s remaining path (cell indices or ``(N, 2)`` points,
            or ``None``), drawn in UAV ``k``'s colour.
        incidents: Cell indices of the pending incidents (light red dots).
        target: Cell of the incident being dispatched (the red dot), or ``None``.
        time: Simulation time shown at the top right, or ``None``.
        title: Text shown at the top left, or ``None``.
        size_px: Frame size ``(width, height)`` in pixels.
        legend: A legend strip below the field; default on frames of at least
            :data:`LEGEND_MIN_PX` pixels each way (see :class:`FrameRenderer`).
        target_legend: List "dispatching" in the legend (``False`` where no target is ever
            marked, as in the fleet env).

    Returns:
        ``uint8`` array of shape ``(height, width, 3)``.
    """
    size = check_size_px(size_px)
    header = title is not None or time is not None
    key = (field, size, header, legend, bool(target_legend))
    renderer = _RENDERERS.get(key)
    if renderer is None:
        renderer = _RENDERERS[key] = FrameRenderer(
            field, size, header=header, legend=legend, target_legend=bool(target_legend)
        )
        if len(_RENDERERS) > CACHE_SIZE:
            _RENDERERS.popitem(last=False)
    else:
        _RENDERERS.move_to_end(key)
    return renderer.render(
        bases=bases,
        uav_positions=uav_positions,
        paths=paths,
        incidents=incidents,
        target=target,
        time=time,
        title=title,
    )


def gui_available() -> bool:
    """Whether matplotlib's backend can open a window (false on a headless machine)."""
    return str(matplotlib.get_backend()).lower() not in NON_INTERACTIVE_BACKENDS


class HumanRenderer:
    """Shows frames in a matplotlib window, for ``render_mode="human"``.

    Without a GUI backend (a headless machine) :meth:`show` does nothing and logs one
    warning per process, so a human-mode env still runs.

    Args:
        fps: Frames per second to pace the window at (``None``: as fast as drawn).
        title: Window title.
    """

    _warned = False

    def __init__(self, fps: float | None = None, title: str = "uav-dispatch") -> None:
        self.fps = fps
        self.title = title
        self._figure: Figure | None = None
        self._image: AxesImage | None = None

    def show(self, frame: np.ndarray) -> bool:
        """Display an RGB frame; returns whether a window showed it."""
        if not gui_available():
            if not HumanRenderer._warned:
                HumanRenderer._warned = True
                logger.warning("render_mode='human' needs a GUI matplotlib backend; not shown")
            return False
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            self._figure = plt.figure(self.title)
            ax = self._figure.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            self._image = ax.imshow(frame)
            plt.show(block=False)
        else:
            # The branch above sets the image with the figure, and close() clears both.
            assert self._image is not None
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(1.0 / self.fps if self.fps else 1e-3)
        return True

    def close(self) -> None:
        """Close the window, if one is open."""
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._image = None


_HUMAN = HumanRenderer()


def show_frame(frame: np.ndarray | None = None, /, **render_args: object) -> bool:
    """Show a frame in the shared window; or render one first from ``render_args``.

    ``show_frame(frame)`` shows an RGB array; ``show_frame(field=..., uav_positions=...)``
    calls :func:`render_frame` with those arguments and shows the result. Returns whether a
    window showed it (``False`` on a headless machine).
    """
    if frame is None:
        frame = render_frame(**render_args)  # type: ignore[arg-type]
    elif render_args:
        raise TypeError("show_frame takes a frame or render_frame arguments, not both")
    return _HUMAN.show(np.asarray(frame))
