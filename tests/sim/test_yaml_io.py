"""The package's one YAML reader (``uav_dispatch/sim/yaml_io.py``): safe, duplicate keys
rejected, YAML 1.2 floats, errors with file and line."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from uav_dispatch.sim import yaml_io
from uav_dispatch.sim.yaml_io import load_yaml, parse_yaml

ROOT = Path(__file__).resolve().parents[2]


def test_plain_documents_read_as_safe_load_reads_them() -> None:
    text = "a: 1\nb: [x, 2.5, true, null]\nc: {d: e}\n"
    assert parse_yaml(text) == yaml.safe_load(text) == {
        "a": 1, "b": ["x", 2.5, True, None], "c": {"d": "e"}
    }  # fmt: skip


@pytest.mark.parametrize(
    ("text", "value"),
    [("1e-300", 1e-300), ("5e6", 5e6), ("-2E+3", -2000.0), ("1.5e-3", 1.5e-3), ("1_0e2", "1_0e2"),
     ("1.0e+308", 1e308), ("10", 10), ("1e", "1e"), ("e5", "e5"), ("'1e5'", "1e5")],
)  # fmt: skip
def test_exponent_numbers_are_floats_as_in_yaml_1_2(text: str, value: object) -> None:
    parsed = parse_yaml(f"x: {text}")["x"]
    assert parsed == value and type(parsed) is type(value)


def test_duplicate_keys_are_rejected_with_both_lines() -> None:
    with pytest.raises(ValueError, match=r"^s:3:1: not valid YAML: duplicate key 'a' .*line 1"):
        parse_yaml("a: 1\nb: 2\na: 3\n", "s")
    with pytest.raises(ValueError, match=r"s:1:11: .*duplicate key 'r'"):
        parse_yaml("x: {r: 1, r: 2}", "s")
    assert parse_yaml("x: {r: 1}\ny: {r: 2}") == {"x": {"r": 1}, "y": {"r": 2}}


@pytest.mark.parametrize(
    "text",
    ["!!python/object/apply:os.system ['true']", "x: !!python/name:os.getcwd ''",
     "!!python/object:collections.OrderedDict {}"],
)  # fmt: skip
def test_python_tags_are_rejected(text: str) -> None:
    with pytest.raises(ValueError, match=r"no Python tags"):
        parse_yaml(text)


def test_syntax_errors_give_one_line_with_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("a: 1\nb: [1, 2\nc: 3\n")
    with pytest.raises(ValueError) as caught:
        load_yaml(path)
    message = str(caught.value)
    assert message.startswith(f"{path}:3:2: not valid YAML: expected ',' or ']'")
    assert "\n" not in message


def test_files_are_utf8_with_an_optional_byte_order_mark(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_bytes("\ufeffname: Zürich\n".encode())
    assert load_yaml(path) == {"name": "Zürich"}
    path.write_bytes(b"a: 1\nb: \xff\n")
    with pytest.raises(ValueError, match=r"s\.yaml:2: not valid YAML: the file is not UTF-8"):
        load_yaml(path)
    with pytest.raises(IsADirectoryError):
        load_yaml(tmp_path)


def test_no_module_of_the_package_calls_pyyaml_loaders_itself() -> None:
    done = subprocess.run(
        ["git", "grep", "-n", "-E", r"yaml\.(safe_)?load\b|yaml\.load\(", "--", "uav_dispatch"],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    hits = [line for line in done.stdout.splitlines() if "uav_dispatch/sim/yaml_io.py" not in line]
    assert done.returncode in (0, 1) and hits == [], (done.stderr, hits)


@pytest.mark.parametrize(
    ("text", "value"),
    [("010", "010"), ("1:30", "1:30"), ("190:20:30.15", "190:20:30.15"), ("1_000", "1_000"),
     ("00", "00"), ("0b101", "0b101"), ("0o17", 15), ("0x1f", 31), ("-7", -7), ("+4", 4),
     ("0", 0), ("-0", 0), (".5", 0.5), ("1.", 1.0), ("1e5e5", "1e5e5"), ("9" * 20, int("9" * 20))],
)  # fmt: skip
def test_integers_follow_the_yaml_1_2_core_schema(text: str, value: object) -> None:
    parsed = parse_yaml(f"x: {text}")["x"]
    assert parsed == value and type(parsed) is type(value)


def test_infinities_and_nan_are_floats() -> None:
    data = parse_yaml("a: .inf\nb: -.Inf\nc: .nan")
    assert data["a"] == float("inf") and data["b"] == -float("inf") and data["c"] != data["c"]


def test_a_huge_integer_is_an_error_naming_the_line() -> None:
    with pytest.raises(ValueError, match=r"cfg:2:4: .*integer of 400 digits \(at most 20\)"):
        parse_yaml("a: 1\nb: " + "9" * 400, "cfg")


def test_deep_nesting_is_refused_while_composing() -> None:
    for text in (
        "[" * 5000 + "]" * 5000,
        "a:\n" + "".join(" " * i + "b:\n" for i in range(1, 200)),
    ):
        with pytest.raises(ValueError, match=f"nested deeper than {yaml_io.MAX_DEPTH} levels"):
            parse_yaml(text, "deep")
    assert parse_yaml("[" * 60 + "]" * 60) is not None


def test_an_alias_bomb_is_refused_fast_and_plain_aliases_work() -> None:
    rows = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        rows.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    started = time.perf_counter()
    with pytest.raises(ValueError, match="aliases expand to more than"):
        parse_yaml("\n".join(rows), "bomb")
    assert time.perf_counter() - started < 5.0  # generous; it takes milliseconds
    assert parse_yaml("a: &x {b: 1}\nc: *x") == {"a": {"b": 1}, "c": {"b": 1}}


def test_size_cap_and_only_regular_files(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(yaml_io, "MAX_YAML_BYTES", 100)
    big = tmp_path / "big.yaml"
    big.write_text("a: [" + ", ".join(["1"] * 100) + "]\n")
    with pytest.raises(ValueError, match="over the 100 bytes"):
        load_yaml(big)
    with pytest.raises(ValueError, match="over the 100"):
        parse_yaml("x" * 101)
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="is a FIFO"):  # and does not block
        load_yaml(fifo)
    with pytest.raises(ValueError, match="is a device"):
        load_yaml("/dev/zero")
    with pytest.raises(IsADirectoryError):
        load_yaml(tmp_path)
