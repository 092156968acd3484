"""``vsbench view``: the bench in the browser.

    vsbench view --bench FILE --interface I --channel C   # watch a live bus (a passive listener; STOP as vsbench stop)
    vsbench view --run DIR [--bench FILE]                 # replay a run directory on a timeline

Prints ``view on http://HOST:PORT/?token=TOKEN`` and serves until Ctrl-C (exit 0).  Binds 127.0.0.1 unless
``--host`` says otherwise; beyond loopback every request needs the token.  Exit 2 for bad arguments or a
directory that cannot be replayed (nothing is sent on the bus then).
"""
from __future__ import annotations

import argparse
import sys

from host.cli.errors import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", metavar="DIR", help="replay this run directory")
    parser.add_argument("--bench", help="bench file (live: the devices to watch; replay: if the run's is not found)")
    parser.add_argument("--interface", choices=("socketcan", "slcan", "udp_multicast", "virtual"),
                        help="live bus to watch")
    parser.add_argument("--channel", help="bus channel (can0, /dev/ttyUSB0, an ff11:: group)")
    parser.add_argument("--bitrate", type=int, default=None, help="bit/s (default: the bench's)")
    parser.add_argument("--udp-port", type=int, default=None, help="udp_multicast port")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8765, help="HTTP port (default 8765; 0: any free port)")
    parser.add_argument("--duration", type=float, default=None, help="serve this many seconds, then exit")


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        return fail("view", f"--port {args.port}: must be in [0, 65535]")
    if args.duration is not None and args.duration <= 0:
        return fail("view", f"--duration {args.duration:g}: must be > 0")
    if args.run and args.interface:
        return fail("view", "--run replays a directory; --interface watches a bus: give one of them")
    if not args.run and not (args.bench and args.interface and args.channel):
        return fail("view", "give --run DIR, or --bench FILE --interface I --channel C")
    closers = []
    from host.cli.view_plant import install as install_plant_builder

    install_plant_builder()   # the model's backbone from measured signals, on the simulator's plant
    if args.run:
        from host.view.replay import ReplayError, RunReplay

        try:
            source = RunReplay.open(args.run, args.bench)
        except ReplayError as exc:
            return fail("view", str(exc))
    else:
        from host.view.watch import BusWatcher
        from protocol.bench_file import load_bench
        from protocol.clock import RealClock
        from protocol.tomlfile import FileError
        from protocol.transport import DEFAULT_UDP_PORT, BusConfig, TransportError, open_bus

        try:
            bench = load_bench(args.bench)
        except FileError as exc:
            return fail("view", str(exc))
        try:
            cfg = BusConfig(args.interface, args.channel, bitrate=args.bitrate or bench.bitrate,
                            port=args.udp_port or DEFAULT_UDP_PORT)
            bus = open_bus(cfg)
        except TransportError as exc:
            return fail("view", str(exc))
        except Exception as exc:
            return fail("view", f"cannot open {args.interface} {args.channel}: {exc}")
        source = BusWatcher(bench, bus, RealClock()).start()
        closers += [source.close, bus.shutdown]
    from host.view.server import ViewServer

    server = ViewServer(source, host=args.host, port=args.port)
    try:
        server.start()
    except OSError as exc:
        for close in closers:
            close()
        return fail("view", f"cannot serve on {args.host}:{args.port}: {exc.strerror or exc}")
    closers.insert(0, server.close)
    print(f"view on {server.url}", flush=True)
    if server.token_everywhere:
        print(f"vsbench view: bound to {args.host}: every request needs the token", file=sys.stderr)
    import threading

    try:
        threading.Event().wait(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        for close in closers:
            close()
    return 0
