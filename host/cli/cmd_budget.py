"""``vsbench budget --bench FILE``: worst-case bus load of a bench's periodic traffic (refused above 70 %).

Counts the project's frames and, on a bench with CANopen devices, SYNC, PDOs and CiA 301 heartbeats; the
SDO transfers of arming are one-off and reported apart (``--sdo`` lists every one of them: a dry run,
nothing is sent).  A bench on an slcan (serial) adapter is also checked against its serial line:
6 + 2n ASCII bytes per frame at 10 bits a byte against ``--baud`` (default 115200).
"""
from __future__ import annotations

import argparse
import json
import sys

from host.cli.errors import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bench", required=True, help="bench file (benches/*.toml)")
    parser.add_argument("--bitrate", type=int, help="override the bench's bitrate, bit/s")
    parser.add_argument("--baud", type=int, help="serial line baud rate of an slcan bench (default 115200); "
                                                 "checks the line even for another interface")
    parser.add_argument("--limit", type=float, default=0.70, help="refuse above this load fraction (default 0.70)")
    parser.add_argument("--sdo", action="store_true", help="print every SDO write the host makes at arming "
                                                          "(dry run: no bus is opened)")
    parser.add_argument("--json", action="store_true", help="print JSON")


def _arming_sdos(bench) -> dict[str, list]:
    from protocol.canopen_arming import writes_for_node
    from protocol.spec import load_spec

    spec = load_spec()
    groups: dict[int, list] = {}
    for d in bench.canopen_devices:
        groups.setdefault(d.canopen.node_id, []).append(d)
    return {f"node {nid} ({', '.join(e.name for e in entries)}, {entries[0].driver})": writes_for_node(entries, bench,
                                                                                                        spec)
            for nid, entries in groups.items()}


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from protocol.bench_file import load_bench
    from protocol.busload import DEFAULT_SLCAN_BAUD, BusLoadError, worst_case_frame_bits
    from protocol.tomlfile import FileError

    if args.baud is not None and not 300 <= args.baud <= 20_000_000:
        return fail("budget", f"--baud {args.baud} outside 300..20000000")
    if args.bitrate is not None and not 10_000 <= args.bitrate <= 1_000_000:
        return fail("budget", f"--bitrate {args.bitrate} outside 10000..1000000")
    try:
        bench = load_bench(args.bench, max_load=None)
    except FileError as exc:
        return fail("budget", str(exc))
    if args.bitrate:
        bench = dataclasses.replace(bench, bitrate=args.bitrate)
    try:
        sdos = _arming_sdos(bench)
    except ValueError as exc:
        return fail("budget", str(exc))
    budget = bench.budget()
    serial = bench.interface == "slcan" or args.baud is not None
    baud = args.baud or DEFAULT_SLCAN_BAUD
    n_sdo = sum(len(w) for w in sdos.values())
    sdo_bus_s = 2 * n_sdo * worst_case_frame_bits(8) / bench.bitrate
    if args.json:
        out = {"load": budget.load, "bits_per_s": budget.bits_per_s, "frames_per_s": budget.frames_per_s,
               "bitrate": budget.bitrate,
               "largest": [{"name": s.name, "bits_per_s": s.bits_per_s} for s in budget.largest(5)],
               "arming_sdo_writes": n_sdo, "arming_sdo_bus_s": sdo_bus_s}
        if serial:
            out.update({"baud": baud, "line_load": budget.line_load(baud), "line_bytes_per_s": budget.line_bytes_per_s})
        if args.sdo:
            out["sdo"] = {node: [{"index": w.index, "subindex": w.subindex, "value": w.value, "what": w.what}
                                 for w in writes] for node, writes in sdos.items()}
        json.dump(out, sys.stdout)
        print()
    else:
        print(budget.describe())
        if serial:
            print(budget.describe_line(baud))
        if n_sdo:
            print(f"arming: {n_sdo} SDO writes to {len(sdos)} CANopen nodes ({2 * n_sdo} frames, "
                  f"{1000 * sdo_bus_s:.1f} ms of bus time), not periodic")
        if args.sdo:
            for node, writes in sdos.items():
                print(f"\n{node}: SDO download (expedited) on 0x{0x600 + int(node.split()[1]):03X}")
                for w in writes:
                    print(f"  {w}")
    rc = 0
    try:
        budget.check(args.limit)
    except BusLoadError as exc:
        print(f"vsbench budget: over the limit: {exc}", file=sys.stderr)
        rc = 1
    if serial:
        try:
            budget.check_line(baud, args.limit)
        except BusLoadError as exc:
            print(f"vsbench budget: over the limit: {exc}", file=sys.stderr)
            rc = 1
    return rc
