"""``vsbench monitor --interface I --channel C``: live decoded traffic, one row per message, updated in place."""
from __future__ import annotations

import argparse
import sys

from host.cli.bus_args import add_bus_arguments, bus_config_from_args
from host.cli.errors import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_bus_arguments(parser)
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--plain", action="store_true", help="print one line per frame instead of a live table")


def run(args: argparse.Namespace) -> int:
    from protocol.transport import TransportError

    try:
        cfg = bus_config_from_args(args)
    except TransportError as exc:
        return fail("monitor", str(exc))
    from host.monitor import Monitor

    return Monitor(cfg, plain=args.plain or not sys.stdout.isatty()).run(args.duration)
