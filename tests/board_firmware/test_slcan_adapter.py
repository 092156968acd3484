"""The firmware's end of the serial line behaves as the adapter end the host expects
(protocol/slcan_line.py): O / L / C / S answered with \\r, other commands refused with \\a, frames passed on
only while the channel is open (refused while closed), garbled lines dropped and counted, and the board's
frames forwarded only while open."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "firmware"


@pytest.fixture(scope="module")
def line(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no system C compiler")
    exe = tmp_path_factory.mktemp("slcan") / "slcan_check"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{FW / 'core'}", f"-I{FW / 'generated'}",
                    str(FW / "core" / "fw_slcan.c"), str(Path(__file__).with_name("slcan_check.c")), "-o", str(exe)],
                   check=True)

    def feed(data: bytes) -> tuple[list[str], list[str], tuple[int, int, int]]:
        out = subprocess.run([str(exe)], input=data, capture_output=True, check=True).stdout.decode().splitlines()
        written = [bytes.fromhex(ln[2:]).decode() for ln in out if ln.startswith("W ")]
        frames = [ln[2:] for ln in out if ln.startswith("F ")]
        s = next(ln for ln in out if ln.startswith("S ")).split()[1:]
        return written, frames, tuple(int(x) for x in s)

    return feed


def test_commands_are_answered_as_an_adapter(line):
    written, frames, _ = line(b"S8\rO\rC\rL\rs014\rV\rN\r\r")
    assert written == ["\r", "\r", "\r", "\r", "\r", "\a", "\a"]          # the empty command: no answer
    assert frames == []


def test_frames_only_while_the_channel_is_open(line):
    written, frames, (bad, taken, not_forwarded) = line(b"t0D0412345678\r@O\rt0D0412345678\r@C\r@")
    assert written == ["\a", "\r", "t1502AB01\r", "\r"]                  # refused while closed; forwarded while open
    assert frames == ["d0 4 0 12345678"] and taken == 1 and not_forwarded == 2 and bad == 0


def test_garbled_lines_are_dropped_and_counted(line):
    junk = b"O\rtZZZ4\rt0D04123\rt0D09\rT1234\r" + b"x" * 70 + b"\rr0D04\rT000000D011F\r"
    written, frames, (bad, taken, _) = line(junk)
    assert frames == ["d0 4 2 ", "d0 1 1 1f"]                              # the remote and the extended frame
    assert bad == 5 and taken == 2                                          # 4 bad frame lines + 70 bytes unended
    assert written == ["\r", "\a"]                                          # O, and the 'x..' line is a command
