"""``uav-dispatch render``: an episode of either env to a GIF, frame counts, the legend, errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from tests.test_docs import ROOT
from uav_dispatch import Field
from uav_dispatch.cli import main
from uav_dispatch.envs.scenarios import load_scenario
from uav_dispatch.render import style
from uav_dispatch.render.frame import FrameRenderer
from uav_dispatch.tools import render_episode
from uav_dispatch.tools.evaluation.evaluate import evaluate

SIZE = 240


def gif_frames(path) -> list[np.ndarray]:
    with Image.open(path) as gif:
        frames = []
        for index in range(gif.n_frames):
            gif.seek(index)
            frames.append(np.asarray(gif.convert("RGB")))
    return frames


def near(region: np.ndarray, color: str, atol: float = 8) -> int:
    """Pixels of ``region`` within ``atol`` of ``color`` (GIF palettes round colours)."""
    target = np.round(np.array(to_rgb(color)) * 255)
    return int(np.all(np.abs(region.astype(float) - target) <= atol, axis=-1).sum())


def legend_px() -> int:
    # Where the strip is depends only on the frame size; any field tells it.
    return FrameRenderer(Field.random(8, 8, 8, seed=0), size_px=(SIZE, SIZE)).legend_px


def test_a_whole_dispatch_episode_gives_steps_plus_one_frames(tmp_path, capsys):
    out = tmp_path / "new" / "folder" / "tiny.gif"
    args = ["render", "--config", "tiny", "--size", str(SIZE), "--seed", "3", "--out", str(out)]
    assert main(args) == 0
    captured = capsys.readouterr()
    # The same episode through evaluate (an independent loop): its step count.
    (episode,) = evaluate("uav_dispatch/Dispatch-v0", tiny_kwargs(), ["oracle"], 1, 3).episodes
    frames = gif_frames(out)
    assert len(frames) == episode.steps + 1 == 11
    assert frames[0].shape == (SIZE, SIZE, 3)
    assert f"{episode.steps + 1} frames ({episode.steps} steps" in captured.out
    assert "the episode ended" in captured.out
    assert captured.err == ""  # no progress bar when stderr is not a terminal
    assert sorted(p.name for p in out.parent.iterdir()) == ["tiny.gif"]  # no temporary left
    strip = legend_px()
    for frame in (frames[0], frames[-1]):
        bottom = frame[-strip:]
        for color in (style.uav_color(0), style.OBSTACLE_COLOR, style.TARGET_COLOR):
            assert near(bottom, color) >= 4, color


def tiny_kwargs() -> dict:
    return load_scenario("tiny")[1]


def test_a_fleet_episode_stops_at_max_steps(tmp_path, capsys):
    out = tmp_path / "fleet.gif"
    args = ["render", "--env", "fleet", "--config", "fleet/tiny", "--max-steps", "12"]
    assert main([*args, "--size", str(SIZE), "--fps", "5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "13 frames (12 steps" in printed and "stopped at --max-steps 12" in printed
    assert "policy oracle_flight" in printed
    frames = gif_frames(out)
    assert len(frames) == 13
    strip = legend_px()
    assert near(frames[0][-strip:], style.OBSTACLE_COLOR) >= 4
    with Image.open(out) as gif:
        assert gif.info["duration"] == 200  # ms at 5 fps


def test_record_episode_frames_move_while_the_legend_stays():
    kind, env_id, kwargs = render_episode.resolve_env("fleet", "fleet/tiny")
    policy = render_episode.make_any_policy(kind, None)
    recording = render_episode.record_episode(
        kind, env_id, kwargs, policy, seed=1, max_steps=5, size=SIZE
    )
    assert recording.steps == 5 and not recording.ended and len(recording.frames) == 6
    first, last = recording.frames[0], recording.frames[-1]
    strip = legend_px()
    assert not np.array_equal(first[:-strip], last[:-strip])
    np.testing.assert_array_equal(first[-strip:], last[-strip:])


def test_an_env_id_and_another_policy(tmp_path, capsys):
    out = tmp_path / "id.gif"
    args = ["render", "--config", "uav_dispatch/Dispatch-Tiny-v0", "--policy", "random"]
    assert main([*args, "--max-steps", "3", "--size", str(SIZE), "--out", str(out)]) == 0
    assert "uav_dispatch/Dispatch-Tiny-v0, policy random" in capsys.readouterr().out
    assert len(gif_frames(out)) == 4


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--policy", "nope"], "sb3:PATH"),
        (["--env", "fleet", "--policy", "oracle"], "unknown flight policy"),
        (["--policy", "sb3:missing.zip"], "not found"),
        (["--env", "fleet", "--config", "tiny"], "contradicts"),
        (["--config", "no-such-scenario"], "not found"),
        (["--max-steps", "0"], "--max-steps"),
        (["--fps", "0"], "--fps"),
        (["--fps", "nan"], "--fps"),
        (["--size", "100"], "--size"),
        (["--seed", "-1"], "--seed"),
        (["--threads", "0"], "--threads"),
        (["--out", "run.avi"], ".gif or .mp4"),
        (["--env", "cars"], "invalid choice"),
        (["--env-kwarg", "n_uavs"], "KEY=VALUE"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["render", *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_mp4_without_imageio_ffmpeg_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(render_episode, "has_ffmpeg", lambda: False)
    assert main(["render", "--out", "run.mp4"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install imageio-ffmpeg" in err
    assert list(tmp_path.iterdir()) == []


def test_an_output_in_the_way_is_refused_before_any_work(tmp_path, capsys):
    (tmp_path / "taken.gif").mkdir()
    (tmp_path / "file").write_text("x")
    for out, message in ((tmp_path / "taken.gif", "is a folder"),
                         (tmp_path / "file" / "e.gif", "is a file")):  # fmt: skip
        assert main(["render", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "taken.gif"]


def test_the_command_is_documented_on_the_evaluation_page():
    page = (ROOT / "docs" / "evaluation.md").read_text(encoding="utf-8")
    section = page.split("## Recording an episode", 1)[1].split("\n## ", 1)[0]
    assert re.search(r"uav-dispatch render .*--out \S+\.gif", section)


@pytest.mark.slow
def test_a_trained_model_renders_through_the_sb3_scheme(tmp_path, capsys):
    config = str(Path(__file__).resolve().parents[2] / "configs" / "train" / "ppo.yml")
    train = ["train", "--config", config, "--scenario", "tiny", "--timesteps", "64"]
    assert main([*train, "--eval-episodes", "0", "--out", str(tmp_path / "runs")]) == 0
    model = tmp_path / "runs" / "ppo-tiny-s0" / "model.zip"
    out = tmp_path / "sb3.gif"
    args = ["render", "--config", "tiny", "--policy", f"sb3:{model}", "--size", str(SIZE)]
    assert main([*args, "--out", str(out)]) == 0
    assert "policy ppo-tiny-s0" in capsys.readouterr().out
    assert len(gif_frames(out)) == 11  # tiny: 10 incidents, one decision each
    # A model of another scenario is refused in one line, before any frame is written.
    assert main([*args[:2], "hotspots", *args[3:], "--out", str(tmp_path / "no.gif")]) == 2
    assert "does not fit" in capsys.readouterr().err
    assert not (tmp_path / "no.gif").exists()
