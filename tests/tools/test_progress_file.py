"""Progress files read back by ``--resume``: only a cut-short last line is dropped; every
other damage is an error naming the file and the line."""

from __future__ import annotations

import json
import math

import pytest

from uav_dispatch.tools.evaluation import progress
from uav_dispatch.tools.evaluation.progress import EpisodeLog, check_record

FINGERPRINT = {"command": "evaluate", "policies": ["oracle", "random"], "seed": 5}


def row(policy: str = "oracle", episode: int = 0, **changes) -> dict:
    times = [1.5, 2.5, 4.0]
    record = {
        "policy": policy, "episode": episode, "seed": 5 + episode, "n_incidents": 4,
        "served": 3, "dropped": 1, "mean_response_time": sum(times) / 3,
        "p50_response_time": 2.5, "p90_response_time": 3.7, "episode_return": -8.0,
        "steps": 4, "response_times": times,
    }  # fmt: skip
    record.update(changes)
    return record


def write(path, lines: list[str]) -> None:
    path.write_text("".join(lines), encoding="utf-8")


def good_lines(n: int = 3) -> list[str]:
    header = json.dumps({"fingerprint": FINGERPRINT}) + "\n"
    return [header, *(json.dumps(row("oracle", i)) + "\n" for i in range(n))]


def test_a_cut_short_last_line_is_dropped_and_cut_off(tmp_path):
    path = tmp_path / "p.jsonl"
    lines = good_lines(3)
    write(path, [*lines, lines[-1][:20]])
    log = EpisodeLog(path, FINGERPRINT, resume=True)
    assert log.resumed == 3 and path.read_text() == "".join(lines)
    with log:
        log.append(row("oracle", 3))
    assert EpisodeLog(path, FINGERPRINT, resume=True).resumed == 4


def test_a_cut_short_fingerprint_starts_afresh(tmp_path):
    path = tmp_path / "p.jsonl"
    write(path, [good_lines(0)[0][:10]])
    log = EpisodeLog(path, FINGERPRINT, resume=True)
    assert log.resumed == 0 and not path.exists()
    with log:
        log.append(row())
    assert EpisodeLog(path, FINGERPRINT, resume=True).resumed == 1


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json\n", "not a JSON line"),
        ("\n", "not a JSON line"),
        (json.dumps(row(mean_response_time=math.nan)) + "\n", "'mean_response_time'"),
        (json.dumps(row(p90_response_time=-1.0)) + "\n", "finite and >= 0"),
        (json.dumps(row(mean_response_time=2.0)) + "\n", "not the mean of"),
        (json.dumps(row(served=2)) + "\n", "2 served"),
        (json.dumps(row(dropped=2)) + "\n", "exceed n_incidents"),
        (json.dumps(row(steps=-3)) + "\n", "'steps' must be an integer >= 0"),
        (json.dumps(row(steps=True)) + "\n", "'steps' must be an integer >= 0"),
        (json.dumps(row(episode_return=math.inf)) + "\n", "'episode_return'"),
        (json.dumps(row(seed=99)) + "\n", "this run's is"),
        (json.dumps(row("dqn")) + "\n", "not one of this run's"),
        (json.dumps(row(episode=-1)) + "\n", "'episode' must be"),
        (json.dumps(row(response_times=[1.0, "x", 2.0])) + "\n", "'response_times'"),
        (json.dumps(row("oracle", 1, episode_return=-9.0)) + "\n", "a second, different"),
        ("[1, 2]\n", "not a JSON object"),
    ],
    ids=lambda x: x[:24] if isinstance(x, str) else x,
)
def test_any_other_damage_names_the_file_and_line(tmp_path, line, message):
    path = tmp_path / "p.jsonl"
    lines = good_lines(3)
    write(path, [*lines[:3], line, lines[3]])  # line 4 of 5: a middle line
    before = path.read_bytes()
    with pytest.raises(ValueError, match=f"p.jsonl:4: .*{message}") as raised:
        EpisodeLog(path, FINGERPRINT, resume=True)
    assert "delete it to start over" in str(raised.value)
    assert path.read_bytes() == before  # not cut: nothing is lost by the refusal


def test_identical_duplicates_and_an_empty_mean_are_accepted(tmp_path):
    path = tmp_path / "p.jsonl"
    lines = good_lines(2)
    none_served = row("random", 0, served=0, dropped=4, mean_response_time=math.nan,
                      p50_response_time=math.nan, p90_response_time=math.nan,
                      response_times=[])  # fmt: skip
    write(path, [*lines, lines[1], json.dumps(none_served) + "\n"])
    log = EpisodeLog(path, FINGERPRINT, resume=True)
    assert log.resumed == 3 and math.isnan(log.get("random", 0)["mean_response_time"])


def test_a_file_over_the_cap_is_not_read(tmp_path, monkeypatch):
    path = tmp_path / "p.jsonl"
    write(path, good_lines(3))
    monkeypatch.setattr(progress, "MAX_PROGRESS_BYTES", 100)
    with pytest.raises(ValueError, match="over the 100"):
        EpisodeLog(path, FINGERPRINT, resume=True)


def test_check_record_leaves_unknown_keys_alone():
    assert check_record(row(regret_vs_hindsight=-0.5, note="x"), FINGERPRINT) is None
    assert check_record(row(), None) is None
