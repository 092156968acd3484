"""``vsbench firmware build`` / ``vsbench firmware run``: the lab's board firmware (``firmware/``, C).

    vsbench firmware build [--cross] [--force]
        compile the host build with the system C compiler (-Wall -Wextra -Werror) into build/firmware/;
        --cross also builds every lab board for the ATmega328P (avr-gcc) and a Cortex-M4
        (arm-none-eabi-gcc) and prints flash/RAM per board (a missing compiler is skipped with the reason)
    vsbench firmware run --bench FILE [--devices NAME,...] [--seed N]
        run the bench's vsbench-protocol devices of the firmware classes as one board process on a new
        pseudo-terminal; prints "ready <bench> on <tty path>" and serves until SIGINT/SIGTERM.  Connect as
        to a USB-serial board: vsbench run SEQ --bench FILE --interface slcan --channel <tty path>

Exit 2 on bad arguments or files (file:line), 1 when a compiler fails.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from host.cli.errors import fail

ROOT = Path(__file__).resolve().parents[2]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    if parser.prog.split()[-1] == "build":
        parser.set_defaults(_firmware="build")
        parser.add_argument("--cross", action="store_true", help="also cross-build every lab board (avr, cortex-m4)")
        parser.add_argument("--force", action="store_true", help="rebuild even when nothing changed")
        parser.add_argument("--out", help="build directory (default: build/firmware)")
    else:
        parser.set_defaults(_firmware="run")
        parser.add_argument("--bench", required=True, help="bench file (benches/*.toml)")
        parser.add_argument("--devices", help="comma-separated device names (default: every firmware device)")
        parser.add_argument("--seed", type=int, default=0, help="seed of the plant stubs' sensor noise")


def _tools():
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))      # firmware/ lives beside host/ in the source tree
    from firmware.tools import board, build

    return board, build


def run(args: argparse.Namespace) -> int:
    if not (ROOT / "firmware" / "tools" / "build.py").exists():
        print(f"vsbench firmware: no firmware/ sources beside {ROOT / 'host'} (run from a source checkout)",
              file=sys.stderr)
        return 1
    return _build(args) if args._firmware == "build" else _serve(args)


def _build(args) -> int:
    _, build = _tools()
    out_dir = Path(args.out) if args.out else build.BUILD
    try:
        binary, output = build.host_build(out_dir, force=args.force)
    except build.BuildError as exc:
        print(f"vsbench firmware build: {exc}", file=sys.stderr)
        return 1
    print(f"host build: {binary} ({'no warnings' if not output else 'compiler said: ' + output})")
    boards = build.lab_boards()
    try:
        names = build.host_check_boards(boards, out_dir)
    except build.BuildError as exc:
        print(f"vsbench firmware build: {exc}", file=sys.stderr)
        return 1
    print(f"board tables: {', '.join(names)} (system compiler, no warnings)")
    if not args.cross:
        return 0
    failed = False
    for target, t in build.TARGETS.items():
        ok, why = build.cross_available(target)
        if not ok:
            print(f"{target}: skipped: {why}")
            continue
        for b in boards:
            try:
                r = build.cross_build(target, b, out_dir)
            except build.BuildError as exc:
                print(f"{target} {b.name}: FAILED\n{exc}", file=sys.stderr)
                failed = True
                continue
            fits = r.flash <= t.flash_bytes and r.ram <= t.ram_bytes
            print(f"{target} {b.name}: flash {r.flash} B of {t.flash_bytes}, RAM {r.ram} B of {t.ram_bytes} "
                  f"(static; .text {r.text}, .data {r.data}, .bss {r.bss}){'' if fits else '  DOES NOT FIT'}")
    return 1 if failed else 0


def _serve(args) -> int:
    import os
    import signal
    import subprocess
    import tempfile

    from protocol.bench_file import load_bench
    from protocol.tomlfile import FileError

    board_mod, build = _tools()

    names = None
    if args.devices is not None:
        names = [n.strip() for n in args.devices.split(",") if n.strip()]
        if not names:
            return fail("firmware run", f"--devices {args.devices!r}: no device names")
    try:
        bench = load_bench(args.bench)
        board = board_mod.board_from_bench(bench, names)
    except (FileError, board_mod.BoardError, OSError) as exc:
        return fail("firmware run", str(exc))
    for reason in board.skipped:
        print(f"vsbench firmware run: not on the board: {reason}", file=sys.stderr)
    try:
        binary, _ = build.host_build()
    except build.BuildError as exc:
        print(f"vsbench firmware run: {exc}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="vsbench-board-") as tmp:
        board_file = Path(tmp) / f"{board.name}.board"
        board_mod.write_board_file(board, board_file)
        child = subprocess.Popen([str(binary), str(board_file), "--seed", str(args.seed)], stdout=subprocess.PIPE,
                                 text=True)

        def forward(signum, frame):
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)

        old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            first = child.stdout.readline().split()
            if len(first) != 2 or first[0] != "tty":
                child.wait(10)
                print(f"vsbench firmware run: the board process did not start (exit {child.returncode})",
                      file=sys.stderr)
                return 1
            print(f"ready {bench.name} on {first[1]}", flush=True)
            print(f"vsbench firmware run: {len(board.devices)} devices on {first[1]} "
                  f"({', '.join(d.entry.name for d in board.devices)}); pid {os.getpid()}", file=sys.stderr)
            return child.wait()
        finally:
            if child.poll() is None:
                child.terminate()
                child.wait(10)
            for s, h in old.items():
                signal.signal(s, h)
