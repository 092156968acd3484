"""``vsbench stop --interface I --channel C``: the operator's stop from a second terminal.

Listens for device heartbeats (``--discover`` seconds, default 0.35 s: three of the default 100 ms
periods) to learn which devices are on the bus (plus every device of ``--bench`` if given), commands every
SMA driver's current off, sends NMT STOP to every device (repeated every 100 ms), and waits until each
device's heartbeat, received after the first STOP, reads STOPPED or FAULT.  Exit 0 when every device has
confirmed, 1 naming those that did not within ``--timeout`` (or when no device was heard at all), 2 for
bad arguments.  Every frame it sends or hears can be kept with ``--log FILE.blf``.
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--interface", required=True, choices=("socketcan", "slcan", "udp_multicast", "virtual"))
    parser.add_argument("--channel", required=True)
    parser.add_argument("--bitrate", type=int, default=1_000_000)
    parser.add_argument("--port", type=int, default=None, help="udp_multicast port")
    parser.add_argument("--bench", help="bench file: these devices must confirm even if not heard")
    parser.add_argument("--discover", type=float, default=0.35, help="seconds to listen for heartbeats first")
    parser.add_argument("--timeout", type=float, default=1.0, help="seconds for every device to confirm")
    parser.add_argument("--log", help="write the traffic to this .blf/.asc file")


# noqa reason (C901): linear CLI flow (argument checks, stop, confirm); split in a later refactor
def run(args: argparse.Namespace) -> int:  # noqa: C901
    import time

    from protocol.codec import get_codec
    from protocol.errors import ProtocolError
    from protocol.spec import load_spec
    from protocol.tomlfile import FileError
    from protocol.transport import DEFAULT_UDP_PORT, BusConfig, TransportError, open_bus

    if args.discover < 0 or args.timeout <= 0:
        print("vsbench stop: error: --discover must be >= 0 and --timeout > 0", file=sys.stderr)
        return 2
    expected: dict[tuple[str, int], str] = {}
    if args.bench:
        from protocol.bench_file import load_bench
        try:
            bench = load_bench(args.bench)
        except FileError as exc:
            print(f"vsbench stop: error: {exc}", file=sys.stderr)
            return 2
        expected = {(d.device_class, d.node): d.name for d in bench.devices}
    try:
        cfg = BusConfig(args.interface, args.channel, bitrate=args.bitrate, port=args.port or DEFAULT_UDP_PORT)
    except TransportError as exc:
        print(f"vsbench stop: error: {exc}", file=sys.stderr)
        return 2
    codec, spec = get_codec(), load_spec()
    log = None
    if args.log:
        from protocol.trafficlog import FrameLog
        log = FrameLog(args.log)
    bus = open_bus(cfg)
    seen: dict[tuple[str, int], str] = {}
    confirmed: dict[tuple[str, int], str] = {}
    stop_sent_at = [None]

    def send(msg) -> None:
        msg.timestamp = time.time()
        bus.send(msg)
        if log is not None:
            log.write(msg)

    def listen(until: float) -> None:
        while True:
            remaining = until - time.monotonic()
            if remaining <= 0:
                return
            msg = bus.recv(timeout=min(0.02, remaining))
            if msg is None:
                continue
            if log is not None:
                log.write(msg)
            try:
                frame = codec.decode(msg)
            except ProtocolError:
                continue
            if frame.kind != "HEARTBEAT" or frame.device_class == "host":
                continue
            key = (frame.device_class, frame.node)
            state = spec.state_name(int(frame.signals["state"]))
            seen[key] = state
            if stop_sent_at[0] is not None and state in ("STOPPED", "FAULT"):
                confirmed[key] = state

    def name(key) -> str:
        return expected.get(key, f"{key[0]}{key[1]}")

    try:
        listen(time.monotonic() + args.discover)
        for (cls, node_id) in sorted(set(seen) | set(expected)):
            if cls == "sma":
                send(codec.encode("sma", "COMMAND", node_id, current_setpoint=0.0, enable=0))
        deadline = time.monotonic() + args.timeout
        stop_sent_at[0] = time.monotonic()
        while time.monotonic() < deadline:
            send(codec.encode("host", "NMT", 0, command=spec.nmt_commands["STOP"], target_class=0, target_node=255))
            listen(min(deadline, time.monotonic() + 0.1))
            if (set(seen) | set(expected)) and (set(seen) | set(expected)) <= set(confirmed):
                break
    finally:
        bus.shutdown()
        if log is not None:
            log.close()
    everyone = set(seen) | set(expected)
    if not everyone:
        print("vsbench stop: no device heard on the bus; nothing confirmed the stop", file=sys.stderr)
        return 1
    missing = sorted(everyone - set(confirmed))
    for key in sorted(confirmed):
        print(f"{name(key)}: {confirmed[key]}")
    if missing:
        print("vsbench stop: NOT confirmed: " + ", ".join(
            f"{name(k)} ({'last state ' + seen[k] if k in seen else 'never heard'})" for k in missing),
            file=sys.stderr)
        return 1
    print(f"vsbench stop: all {len(confirmed)} devices confirmed the safe state")
    return 0
