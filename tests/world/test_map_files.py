"""MovingAI map files: the header is validated, bytes are decoded per line (errors name the
file, line and column), a leading UTF-8 byte-order mark is accepted; and the memory check
that runs before a field is allocated."""

from __future__ import annotations

from pathlib import Path

import pytest

from uav_dispatch.world import Field, memory
from uav_dispatch.world.field import FIELD_BYTES_PER_CELL, check_shape
from uav_dispatch.world.memory import MemoryLimitError, check_memory, format_bytes

HEADER = b"type octile\nheight 2\nwidth 3\nmap\n"
ROWS = b".@.\n...\n"


def write(tmp_path: Path, data: bytes) -> Path:
    path = tmp_path / "m.map"
    path.write_bytes(data)
    return path


def test_a_leading_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    with_bom = Field.from_movingai(write(tmp_path, b"\xef\xbb\xbf" + HEADER + ROWS))
    assert with_bom == Field.from_ascii(".@.\n...")
    assert with_bom.name == "m"


def test_a_byte_order_mark_elsewhere_is_an_error_naming_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, HEADER + b".@.\n\xef\xbb\xbf...\n")
    with pytest.raises(ValueError, match=r"m\.map: line 6, column 1: byte 0xef is not ASCII"):
        Field.from_movingai(path)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"type octile\nheight \xd9\xa3\nwidth 3\nmap\n", r"line 2, column 8: byte 0xd9"),
        (bytes(range(256)), r"line 2, column 118: byte 0x80"),
        (HEADER + b".\xe9.\n...\n", r"line 5, column 2: byte 0xe9"),
    ],
)
def test_bytes_outside_ascii_name_file_line_and_column(
    tmp_path: Path, data: bytes, match: str
) -> None:
    path = write(tmp_path, data)
    with pytest.raises(ValueError, match=match) as caught:
        Field.from_movingai(path)
    assert str(path) in str(caught.value)
    assert not isinstance(caught.value, UnicodeDecodeError)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"type octile\ntype octile\nheight 2\nwidth 3\nmap\n" + ROWS, "line 2: a second 'type'"),
        (b"type octile\nheight 2\nwidth 3\nheight 2\nmap\n" + ROWS, "line 4: a second 'height'"),
        (b"type octile\nheight 2\nwidth 3\nwidth 4\nmap\n" + ROWS, "line 4: a second 'width'"),
        (b"type tile\nheight 2\nwidth 3\nmap\n" + ROWS, r"map type 'tile' is not supported"),
        (b"type OCTILE\nheight 2\nwidth 3\nmap\n" + ROWS, r"supported: octile"),
        (b"height 2\nwidth 3\nmap\n" + ROWS, "no 'type' line"),
        (b"type octile\nmap\n" + ROWS, "no 'height' or 'width' line"),
        (b"type octile\nheight 2\nwidth -3\nmap\n" + ROWS, "width must be a positive integer"),
        (b"", "no 'map' line"),
    ],
)
def test_the_header_is_validated(tmp_path: Path, data: bytes, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Field.from_movingai(write(tmp_path, data))


def test_windows_line_ends_and_a_missing_final_newline_are_read(tmp_path: Path) -> None:
    data = (HEADER + ROWS).replace(b"\n", b"\r\n").removesuffix(b"\r\n")
    assert Field.from_movingai(write(tmp_path, data)).to_ascii() == ".@.\n..."


def test_a_folder_or_a_missing_file_is_an_os_error(tmp_path: Path) -> None:
    with pytest.raises(IsADirectoryError):
        Field.from_movingai(tmp_path)
    with pytest.raises(FileNotFoundError):
        Field.from_movingai(tmp_path / "none.map")


def test_a_huge_header_fails_before_any_allocation(tmp_path: Path) -> None:
    path = write(tmp_path, b"type octile\nheight 100000\nwidth 100000\nmap\n")
    with pytest.raises(MemoryLimitError, match=r"field 100000x100000 .* needs 204\.9 GiB"):
        Field.from_movingai(path)


# ---------------------------------------------------------------------- memory helper
def test_check_shape_estimates_the_field_bytes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(memory, "available_bytes", lambda: 10 * 1024**2)
    rows = 1000
    assert check_shape(rows, 400) == (rows, 400)  # 400,000 cells x 22 B = 8.4 MiB < 9 MiB
    with pytest.raises(MemoryLimitError) as caught:
        check_shape(rows, 500)  # 500,000 x 22 B = 10.5 MiB
    message = str(caught.value)
    assert f"{500_000 * FIELD_BYTES_PER_CELL / 1024**2:.1f} MiB" in message
    assert "90% of the 10.0 MiB this machine has available" in message
    with pytest.raises(MemoryLimitError):
        Field.random(rows, 500, 0, seed=0)
    with pytest.raises(TypeError):
        check_shape(2.5, 3)


def test_check_memory_against_a_cap_and_the_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(memory, "available_bytes", lambda: 1000)
    check_memory(900, "x")
    check_memory(800, "x", cap=800)
    with pytest.raises(MemoryLimitError, match=r"^x needs 901 B, more than 90% of the 1000 B"):
        check_memory(901, "x")
    with pytest.raises(MemoryLimitError, match=r"needs 801 B, more than the cap of 800 B \(h\)"):
        check_memory(801, "x", cap=800, hint="h")
    monkeypatch.setattr(memory, "available_bytes", lambda: None)
    check_memory(10**30, "x")  # unknown memory: only the cap applies
    assert memory.memory_limit(5) == 5 and memory.memory_limit() is None


def test_available_bytes_reads_the_machine() -> None:
    available = memory.available_bytes()
    assert available is None or 0 < available < 2**60
    meminfo = Path("/proc/meminfo")
    if meminfo.exists():
        line = next(x for x in meminfo.read_text().splitlines() if x.startswith("MemAvailable"))
        assert abs(available - int(line.split()[1]) * 1024) < 2**30  # it moves a little


@pytest.mark.parametrize(
    ("count", "text"),
    [(0, "0 B"), (1023, "1023 B"), (1536, "1.5 KiB"), (3 * 1024**3, "3.0 GiB"),
     (80 * 1024**4, "80.0 TiB"), (2 * 1024**6, "2.0 EiB")],
)  # fmt: skip
def test_format_bytes(count: int, text: str) -> None:
    assert format_bytes(count) == text
