"""Compile the firmware: the host build (system C compiler, warnings as errors) and the cross builds.

    host_build()                 -> path of build/firmware/host/fw_host_board (rebuilt when a source changed)
    cross_build("avr", board)    -> CrossResult with flash/RAM bytes from avr-size / arm-none-eabi-size

The host build is one executable that serves any board (its board file is read at start); an MCU build
compiles one board's device table in (``board.board_c_source``) with that target's HAL.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
BUILD = ROOT / "build" / "firmware"
CORE = sorted((FIRMWARE / "core").glob("*.c"))
GENERATED = sorted((FIRMWARE / "generated").glob("*.c"))
INCLUDES = [FIRMWARE / "core", FIRMWARE / "generated"]
WARNINGS = ["-Wall", "-Wextra", "-Werror"]
HOST_FLAGS = ["-std=c99", "-pedantic", *WARNINGS, "-O2"]
HOST_BINARY = "fw_host_board"


class BuildError(RuntimeError):
    """A compiler that is missing or failed; the text has its command and output."""


def system_compiler() -> str | None:
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc) or cc
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _sources_digest(paths: list[Path], flags: list[str]) -> str:
    h = hashlib.sha256(" ".join(flags).encode())
    for p in sorted(paths):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _headers() -> list[Path]:
    return sorted([*FIRMWARE.glob("core/*.h"), *FIRMWARE.glob("generated/*.h"), *FIRMWARE.glob("hal/*/*.h")])


def _run(cmd: list[str]) -> str:
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    out = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)}\n{out}")
    return out


def host_build(out_dir: Path = BUILD, force: bool = False) -> tuple[Path, str]:
    """(binary, compiler output) of the host build; a no-op when nothing changed since the last build."""
    cc = system_compiler()
    if cc is None:
        raise BuildError("no C compiler: install gcc (apt-get install gcc) or set CC")
    hal = sorted((FIRMWARE / "hal" / "host").glob("*.c"))
    sources = [*CORE, *GENERATED, *hal]
    include = [f"-I{p}" for p in (*INCLUDES, FIRMWARE / "hal" / "host")]
    target_dir = out_dir / "host"
    target_dir.mkdir(parents=True, exist_ok=True)
    binary = target_dir / HOST_BINARY
    stamp = target_dir / f"{HOST_BINARY}.digest"
    digest = _sources_digest([*sources, *_headers()], [cc, *HOST_FLAGS])
    if not force and binary.exists() and stamp.exists() and stamp.read_text() == digest:
        return binary, ""
    tmp = target_dir / f".{HOST_BINARY}.tmp"
    out = _run([cc, *HOST_FLAGS, *include, *map(str, sources), "-lm", "-o", str(tmp)])
    tmp.replace(binary)
    stamp.write_text(digest)
    return binary, out


def host_check_boards(boards, out_dir: Path = BUILD) -> list[str]:
    """Compile every board's device table with the system compiler (warnings as errors): the names checked."""
    cc = system_compiler()
    if cc is None:
        raise BuildError("no C compiler: install gcc (apt-get install gcc) or set CC")
    from firmware.tools.board import board_c_source

    work = out_dir / "host" / "boards"
    work.mkdir(parents=True, exist_ok=True)
    for board in boards:
        table = work / f"{board.name}.c"
        table.write_text(board_c_source(board))
        _run([cc, *HOST_FLAGS, *(f"-I{p}" for p in INCLUDES), "-c", str(table), "-o", str(table.with_suffix(".o"))])
    return [b.name for b in boards]


# -- cross builds -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    name: str
    cc: str
    size: str
    flags: tuple[str, ...]
    hal: str
    flash_bytes: int
    ram_bytes: int
    description: str


TARGETS = {
    "avr": Target("avr", "avr-gcc", "avr-size",
                  ("-mmcu=atmega328p", "-DF_CPU=16000000UL", "-std=gnu99", "-Os", "-ffunction-sections",
                   "-fdata-sections", "-Wl,--gc-sections", "-DFW_MAX_DEVICES=8", "-DFW_LC_RING=12"),
                  "avr", 32 * 1024, 2 * 1024, "ATmega328P (Arduino Uno), 16 MHz"),
    "cortex-m4": Target("cortex-m4", "arm-none-eabi-gcc", "arm-none-eabi-size",
                        ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-std=c99", "-Os", "-ffunction-sections",
                         "-fdata-sections", "-Wl,--gc-sections", "-nostartfiles", "--specs=nano.specs",
                         "--specs=nosys.specs", f"-T{FIRMWARE / 'hal' / 'cortex_m4' / 'stm32f401.ld'}"),
                        "cortex_m4", 512 * 1024, 96 * 1024, "STM32F401RE (Nucleo-F401RE), Cortex-M4 at 16 MHz"),
}


@dataclass(frozen=True)
class CrossResult:
    target: str
    board: str
    elf: Path
    text: int
    data: int
    bss: int

    @property
    def flash(self) -> int:
        return self.text + self.data

    @property
    def ram(self) -> int:
        return self.data + self.bss


def cross_available(target: str) -> tuple[bool, str]:
    t = TARGETS[target]
    missing = [tool for tool in (t.cc, t.size) if shutil.which(tool) is None]
    if missing:
        packages = "gcc-avr avr-libc" if target == "avr" else "gcc-arm-none-eabi libnewlib-arm-none-eabi"
        return False, f"{', '.join(missing)} not installed (Debian: apt-get install {packages})"
    return True, ""


def cross_build(target: str, board, out_dir: Path = BUILD) -> CrossResult:
    from firmware.tools.board import board_c_source

    t = TARGETS[target]
    ok, why = cross_available(target)
    if not ok:
        raise BuildError(why)
    work = out_dir / target / board.name
    work.mkdir(parents=True, exist_ok=True)
    table = work / "board_table.c"
    table.write_text(board_c_source(board))
    hal = sorted((FIRMWARE / "hal" / t.hal).glob("*.c"))
    include = [f"-I{p}" for p in (*INCLUDES, FIRMWARE / "hal" / t.hal)]
    elf = work / f"{board.name}.elf"
    _run([t.cc, *t.flags, *WARNINGS, *include, *map(str, [*CORE, *GENERATED, *hal, table]), "-o", str(elf)])
    out = _run([t.size, "-A", str(elf)])
    sections = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\S+)\s+(\d+)", out, re.MULTILINE)}
    text = sum(v for k, v in sections.items() if k in (".text", ".isr_vector", ".rodata", ".vectors"))
    return CrossResult(target, board.name, elf, text, sections.get(".data", 0), sections.get(".bss", 0))


# The boards the lab builds, as (board name, bench file, devices on it).
BOARDS = (
    ("isbister-endoscope", "benches/isbister-endoscope.toml",
     ("tendon1", "tendon2", "tendon3", "tendon4", "lc1", "lc2", "lc3", "lc4")),
    ("yang-sma-drivers", "benches/yang-sma.toml", ("sma1", "sma2")),
    ("sun-erem-locks", "benches/sun-erem.toml", None),
)


def lab_boards():
    """The lab's boards (firmware.tools.board.Board), from their bench files."""
    from firmware.tools.board import board_from_bench
    from protocol.bench_file import load_bench

    boards = []
    for name, bench_path, names in BOARDS:
        bench = load_bench(ROOT / bench_path)
        chosen = list(names) if names else [d.name for d in bench.devices if d.device_class == "lock"]
        board = board_from_bench(bench, chosen)
        board.name = name
        boards.append(board)
    return boards
