"""Rendering: frame sizes, pixels where the field says, animations and atomic writes."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from uav_dispatch import Field, Oracle
from uav_dispatch.render import (
    FrameRenderer,
    HumanRenderer,
    plot_dispatch,
    plot_response_times,
    render_frame,
    save_animation,
    show_frame,
    style,
)
from uav_dispatch.render.animation import atomic_path

# Obstacles at (0, 1), (1, 1) and (2, 3); everything else free.
SMALL = Field.from_ascii(
    """
    .@...
    .@...
    ...@.
    .....
    """
)


def rgb255(color: str) -> np.ndarray:
    return np.round(np.array(to_rgb(color)) * 255)


def pixel(frame: np.ndarray, renderer: FrameRenderer, cell: int) -> np.ndarray:
    row, col = renderer.cell_to_pixel(*SMALL.cell_center(cell))
    return frame[row, col].astype(float)


@pytest.mark.parametrize("size", [(64, 64), (57, 33), (333, 201), (640, 480), (200, 700)])
@pytest.mark.parametrize("header", [False, True])
def test_frame_has_the_requested_shape_and_dtype(size, header):
    time = 1.5 if header else None
    frame = render_frame(SMALL, uav_positions=[(0.5, 0.5)], target=19, time=time, size_px=size)
    assert frame.shape == (size[1], size[0], 3)
    assert frame.dtype == np.uint8
    assert frame.flags.writeable and frame.flags.c_contiguous


def test_obstacles_and_free_cells_have_their_colours():
    renderer = FrameRenderer(SMALL, size_px=(500, 400), header=False)
    frame = renderer.render()
    obstacle, free = rgb255(style.OBSTACLE_COLOR), rgb255(style.FREE_COLOR)
    for cell in range(SMALL.n_cells):
        expected = obstacle if SMALL.obstacles.flat[cell] else free
        np.testing.assert_allclose(pixel(frame, renderer, cell), expected, atol=2)


def test_markers_land_on_their_cells_and_leave_no_trace():
    renderer = FrameRenderer(SMALL, size_px=(500, 400), header=False)
    clean = renderer.render()
    uav_cell, target = 10, 19  # (2, 0) and (3, 4)
    frame = renderer.render(uav_positions=[SMALL.cell_center(uav_cell)], target=target)
    np.testing.assert_allclose(pixel(frame, renderer, uav_cell), rgb255(style.uav_color(0)), atol=3)
    np.testing.assert_allclose(pixel(frame, renderer, target), rgb255(style.TARGET_COLOR), atol=3)
    # The next frame starts from the cached background: nothing of the last one remains.
    np.testing.assert_array_equal(renderer.render(), clean)


def test_paths_from_cells_and_points_draw_the_same_line():
    renderer = FrameRenderer(SMALL, size_px=(300, 240), header=False)
    by_cells = renderer.render(paths=[[0, 10, 14]])
    points = np.array([SMALL.cell_center(c) for c in (0, 10, 14)])
    np.testing.assert_array_equal(renderer.render(paths=[points]), by_cells)
    assert not np.array_equal(by_cells, renderer.render(paths=[None]))


def test_render_frame_is_deterministic_and_validates_input():
    args = {"bases": [0, 4], "uav_positions": [(2.2, 3.1)], "incidents": [18], "title": "t"}
    np.testing.assert_array_equal(render_frame(SMALL, **args), render_frame(SMALL, **args))
    with pytest.raises(ValueError, match="incidents"):
        render_frame(SMALL, incidents=[SMALL.n_cells])
    with pytest.raises(TypeError, match="target"):
        render_frame(SMALL, target=1.5)
    with pytest.raises(ValueError, match="size_px"):
        render_frame(SMALL, size_px=(4, 4))


def frames(n: int, size=(48, 40)) -> list[np.ndarray]:
    field = Field.random(8, 8, 10, seed=1)
    return [
        render_frame(field, uav_positions=[(0.5 + i, 4.0)], time=float(i), size_px=size)
        for i in range(n)
    ]


def test_gif_is_written_and_readable(tmp_path):
    path = save_animation(frames(5), tmp_path / "run.gif", fps=5)
    with Image.open(path) as gif:
        assert gif.n_frames == 5
        assert gif.size == (48, 40)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]


def test_failed_write_leaves_no_temporary_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "run.gif"
    target.write_bytes(b"old")

    def broken(stack, path, fps, loop):
        path.write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr("uav_dispatch.render.animation._write_gif", broken)
    with pytest.raises(OSError, match="disk full"):
        save_animation(frames(2), target)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


def test_atomic_path_publishes_only_on_success(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "a.txt") as temporary:
        temporary.write_text("partial")
        raise RuntimeError
    assert list(tmp_path.iterdir()) == []
    with atomic_path(tmp_path / "a.txt") as temporary:
        temporary.write_text("done")
    assert (tmp_path / "a.txt").read_text() == "done"
    with pytest.raises(FileNotFoundError), atomic_path(tmp_path / "missing" / "a.txt"):
        pass


def test_save_animation_rejects_bad_input(tmp_path):
    good = frames(2)
    with pytest.raises(ValueError, match="must end in"):
        save_animation(good, tmp_path / "run.avi")
    with pytest.raises(ValueError, match="at least one frame"):
        save_animation([], tmp_path / "run.gif")
    with pytest.raises(ValueError, match="shape"):
        save_animation([good[0], good[0][:-1]], tmp_path / "run.gif")
    with pytest.raises(TypeError, match="uint8"):
        save_animation([good[0].astype(float)], tmp_path / "run.gif")
    with pytest.raises(ValueError, match="fps"):
        save_animation(good, tmp_path / "run.gif", fps=0)
    assert list(tmp_path.iterdir()) == []


def test_mp4_needs_imageio_ffmpeg(tmp_path):
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        with pytest.raises(ModuleNotFoundError, match="imageio-ffmpeg"):
            save_animation(frames(2), tmp_path / "run.mp4")
        assert list(tmp_path.iterdir()) == []
    else:
        assert save_animation(frames(2), tmp_path / "run.mp4").stat().st_size > 0


def test_plot_dispatch_draws_every_path_and_marks_the_unreachable(tmp_path):
    # UAV 2 is walled into the top-right corner; UAV 1 is nearer the target than UAV 0.
    field = Field.from_ascii(
        """
        .....@.
        .....@@
        .......
        .......
        """
    )
    uav_cells = [field.cell_index(0, 0), field.cell_index(3, 2), field.cell_index(0, 6)]
    target = field.cell_index(3, 6)
    oracle = Oracle(field)
    decision = oracle.dispatch(uav_cells, target)
    assert decision.uav == 1 and not np.isfinite(decision.etas[2])
    ax = plot_dispatch(field, uav_cells, target, decision, oracle=oracle)
    assert "UAV 1 dispatched" in ax.get_title() and "1 unreachable" in ax.get_title()
    assert "unreachable" in [t.get_text() for t in ax.get_legend().get_texts()]
    thin, chosen = (c for c in ax.collections if hasattr(c, "get_segments") and c.get_zorder() >= 3)
    assert len(thin.get_segments()) == 1 and len(chosen.get_segments()) == 1
    np.testing.assert_allclose(chosen.get_segments()[0][0], field.cell_center(uav_cells[1]))
    ax.figure.savefig(tmp_path / "panel.png")
    assert Image.open(tmp_path / "panel.png").size[0] > 100


def test_response_time_chart(tmp_path):
    figure = plot_response_times(
        ["a", "b"], [[1.0, 2.0, 3.0], []], [(2.0, 1.0, 3.0), (float("nan"),) * 3], title="x"
    )
    figure.savefig(tmp_path / "chart.png")
    with pytest.raises(ValueError, match="one entry per policy"):
        plot_response_times(["a"], [], [])


def test_human_mode_without_a_display_warns_once_and_does_not_fail(caplog, monkeypatch):
    monkeypatch.setattr(HumanRenderer, "_warned", False)
    monkeypatch.setattr("uav_dispatch.render.frame.gui_available", lambda: False)
    with caplog.at_level(logging.WARNING, logger="uav_dispatch.render.frame"):
        assert HumanRenderer().show(frames(1)[0]) is False
        assert show_frame(field=SMALL, target=19, size_px=(64, 64)) is False
    assert sum("GUI" in r.getMessage() for r in caplog.records) == 1
    with pytest.raises(TypeError):
        show_frame(frames(1)[0], field=SMALL)


def colour_count(region: np.ndarray, color: str, atol: float = 3) -> int:
    """Pixels of ``region`` within ``atol`` of ``color`` in every channel."""
    return int(np.all(np.abs(region.astype(float) - rgb255(color)) <= atol, axis=-1).sum())


@pytest.mark.parametrize("size", [(512, 512), (320, 300), (200, 240)])
def test_frames_carry_a_legend_strip_below_the_field(size):
    with_legend = FrameRenderer(SMALL, size_px=size)
    assert with_legend.legend_px >= 19
    frame = with_legend.render(uav_positions=[SMALL.cell_center(10)])
    strip = frame[-with_legend.legend_px :]
    # The strip shows the UAV dot, the path line and the obstacle square in their colours.
    for color in (style.uav_color(0), style.OBSTACLE_COLOR, style.TARGET_COLOR):
        assert colour_count(strip, color) >= 4, color
    # The field sits above the strip: its lowest cell centre is above the strip's top.
    row, _ = with_legend.cell_to_pixel(*SMALL.cell_center(SMALL.n_cells - 1))
    assert row < size[1] - with_legend.legend_px
    bare = FrameRenderer(SMALL, size_px=size, legend=False)
    assert bare.legend_px == 0
    bottom = bare.render()[-with_legend.legend_px :]
    assert colour_count(bottom, style.uav_color(0)) == 0


def test_small_frames_have_no_legend_by_default():
    assert FrameRenderer(SMALL, size_px=(199, 400)).legend_px == 0
    assert FrameRenderer(SMALL, size_px=(64, 64)).legend_px == 0
    assert FrameRenderer(SMALL, size_px=(64, 100), legend=True, header=False).legend_px > 0
    with pytest.raises(ValueError, match="legend"):
        FrameRenderer(SMALL, size_px=(64, 64), legend=True)


def test_the_fleet_legend_leaves_out_the_dispatch_target():
    from uav_dispatch import fleet_v0
    from uav_dispatch.render.frame import _RENDERERS

    _RENDERERS.clear()
    env = fleet_v0.parallel_env(render_mode="rgb_array", render_size=(512, 512))
    env.reset(seed=0)
    frame = env.render()
    (renderer,) = _RENDERERS.values()
    assert renderer.legend_labels == ("UAV", "base", "incident", "path", "obstacle")
    legend = renderer.figure.legends[0]
    assert [t.get_text() for t in legend.get_texts()] == list(renderer.legend_labels)
    # The strip has no dot of the target colour: nothing marks a target in a fleet frame.
    assert colour_count(frame[-renderer.legend_px :], style.TARGET_COLOR) == 0
    with_target = FrameRenderer(SMALL, size_px=(512, 512))
    assert "dispatching" in with_target.legend_labels
    assert colour_count(with_target.render()[-with_target.legend_px :], style.TARGET_COLOR) >= 4
