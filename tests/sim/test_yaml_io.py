"""The package's one YAML reader (``uav_dispatch/sim/yaml_io.py``): safe, duplicate keys
rejected, YAML 1.2 floats, errors with file and line."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import yaml

from uav_dispatch.sim.yaml_io import load_yaml, parse_yaml

ROOT = Path(__file__).resolve().parents[2]


def test_plain_documents_read_as_safe_load_reads_them() -> None:
    text = "a: 1\nb: [x, 2.5, true, null]\nc: {d: e}\n"
    assert parse_yaml(text) == yaml.safe_load(text) == {
        "a": 1, "b": ["x", 2.5, True, None], "c": {"d": "e"}
    }  # fmt: skip


@pytest.mark.parametrize(
    ("text", "value"),
    [("1e-300", 1e-300), ("5e6", 5e6), ("-2E+3", -2000.0), ("1.5e-3", 1.5e-3), ("1_0e2", 1e3),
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
