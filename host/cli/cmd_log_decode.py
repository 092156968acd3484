"""``vsbench log decode FILE``: print every message of a BLF/ASC log decoded with bench.dbc.

CANopen frames are named too: NMT, SYNC, EMCY, heartbeats and SDOs (index/subindex) always; with
``--bench FILE`` (the run's bench) PDO signals by object name and SDO objects by EDS name, and only the
bench's nodes are taken as CANopen.
"""
from __future__ import annotations

import argparse
import sys

from host.cli.errors import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="traffic log (.blf or .asc)")
    parser.add_argument("--errors-only", action="store_true", help="print only frames that do not decode")
    parser.add_argument("--bench", help="the run's bench file: names its CANopen nodes' PDO signals and objects")


def run(args: argparse.Namespace) -> int:
    from protocol.canopen_decode import CanopenDecoder
    from protocol.trafficlog import LogFormatError, decode_log, format_frame

    bench = None
    if args.bench:
        from protocol.bench_file import load_bench
        from protocol.tomlfile import FileError

        try:
            bench = load_bench(args.bench, max_load=None)
        except FileError as exc:
            return fail("log decode", str(exc))
    total = bad = 0
    t0 = None
    try:
        for msg, frame, error in decode_log(args.file, canopen=CanopenDecoder(bench)):
            total += 1
            t0 = msg.timestamp if t0 is None else t0
            stamp = f"{msg.timestamp - t0:12.6f}"
            if error is not None:
                bad += 1
                print(f"{stamp} 0x{msg.arbitration_id:03X} [{msg.dlc}] {bytes(msg.data).hex()}  ! {error}")
            elif not args.errors_only:
                print(f"{stamp} 0x{msg.arbitration_id:03X} {format_frame(frame)}")
    except LogFormatError as exc:
        return fail("log decode", str(exc))
    except BrokenPipeError:
        return 0
    print(f"# {total} frames, {bad} not decodable", file=sys.stderr)
    return 0
