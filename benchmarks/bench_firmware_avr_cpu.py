"""CPU time of the C firmware on an ATmega328P (16 MHz), in the simavr simulator, against the 1 ms tick's
budget of 16,000 cycles.

    python benchmarks/bench_firmware_avr_cpu.py [--board isbister-endoscope] [--ticks 3000]

Builds firmware/hal/avr_bench/bench_main.c with the board's compiled-in table (avr-gcc -Os, as the Uno
build), runs it in simavr (Debian: apt-get install simavr) and prints the per-tick cycle counts (median,
p99, max), the cost of a received line, the worst single millisecond and the busy share of the run, while
the host's traffic of a tension run is fed in (NMT START, 50 Hz heartbeat, a position COMMAND per axis at
100 Hz, every axis stepping at its rate cap).  Device pins are stubbed; the UART interrupt (~40 cycles per
byte) and the STEP pulses (~40 cycles per step) come on top.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BUDGET_CYCLES = 16_000       # one 1 ms tick at 16 MHz


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--board", default="isbister-endoscope")
    parser.add_argument("--ticks", type=int, default=3000)
    args = parser.parse_args()
    for tool in ("avr-gcc", "simavr"):
        if shutil.which(tool) is None:
            print(f"{tool} not installed (Debian: apt-get install gcc-avr avr-libc simavr)", file=sys.stderr)
            return 2
    from firmware.tools.board import board_c_source
    from firmware.tools.build import CORE, FIRMWARE, GENERATED, lab_boards

    board = next((b for b in lab_boards() if b.name == args.board), None)
    if board is None:
        print(f"no lab board {args.board!r}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "board_table.c"
        table.write_text(board_c_source(board))
        elf = Path(tmp) / "bench.elf"
        subprocess.run(["avr-gcc", "-mmcu=atmega328p", "-DF_CPU=16000000UL", "-std=gnu99", "-Os", "-ffunction-sections",
                        "-fdata-sections", "-Wl,--gc-sections", "-DFW_MAX_DEVICES=8", "-DFW_LC_RING=12",
                        f"-DBENCH_TICKS={args.ticks}u", "-Wall", "-Wextra", "-Werror",
                        f"-I{FIRMWARE / 'core'}", f"-I{FIRMWARE / 'generated'}", f"-I{FIRMWARE / 'hal' / 'avr_bench'}",
                        *map(str, [*CORE, *GENERATED, FIRMWARE / "hal" / "avr_bench" / "bench_main.c", table]),
                        "-o", str(elf)], check=True)
        out = subprocess.run(["simavr", "-m", "atmega328p", "-f", "16000000", str(elf)], capture_output=True,
                             text=True, timeout=600, check=False)
        out = out.stdout + out.stderr
    m = dict(re.findall(r"([a-z_0-9]+) (\d+)", re.sub(r"\x1b\[[0-9;]*m", "", out)))
    if "median" not in m:
        print(f"simavr gave no result:\n{out}", file=sys.stderr)
        return 1
    v = {k: int(x) for k, x in m.items()}
    print(f"board {board.name} ({len(board.devices)} devices), {v['ticks']} ticks after NMT START, ATmega328P 16 MHz")
    print(f"  tick median {v['median']} cycles ({v['median'] / BUDGET_CYCLES:.0%} of the 1 ms budget), "
          f"p99 >= {v['p99']}, max {v['max']} ({v['max'] / BUDGET_CYCLES:.1f} x the budget: the status burst)")
    print(f"  received line: mean {v['line_mean']} cycles, a heartbeat {v['hb_line']}")
    print(f"  worst millisecond {v['ms_max']} cycles; busy {v['load_permille'] / 10:.1f} % of the run "
          f"(+ UART interrupt and STEP pulses)")
    print(f"  {v['steps']} steps issued, {v['frames']} frames sent")
    print(f"  single calls: stepper STATUS+STATUS2 {v['ax_status']}, stepper physics {v['ax_physics']}, load-cell "
          f"STATUS {v['lc_status']}, load-cell physics {v['lc_physics']}, slcan line out {v['slcan_send']}, "
          f"cantools pack {v['pack']}, float32 x fixed {v['f32_mul']}, fixed -> float32 {v['fx_to_f32']} cycles")
    return 0


if __name__ == "__main__":
    sys.exit(main())
