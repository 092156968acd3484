"""``vsbench stop --interface I --channel C``: the operator's stop from a second terminal.

Listens for device heartbeats (``--discover`` seconds, default 0.35 s: three of the default 100 ms
periods) to learn which devices are on the bus (plus every on-bus device of ``--bench`` if given), commands
every actuator's safe state, sends NMT STOP to every device (repeated every 100 ms), and waits until each
device's heartbeat, received after the first STOP, reads STOPPED or FAULT.  Exit 0 when every device has
confirmed, 1 naming those that did not within ``--timeout`` (or when no device was heard at all), 2 for
bad arguments.  Every frame it sends or hears can be kept with ``--log FILE.blf``.

It is a second host on the bus built from the run's own parts, :mod:`host.safe_stop` (the view watching a bus
makes the same stop): the devices become the proxies of a passive ``HostNode`` (the frames heard while
discovering are handed to it first, so a drive's position from its TPDO is known), and each actuator proxy's
own ``safe()`` sends what a run's safe stop sends for it (an SMA driver's current off, a motor's velocity 0, a
CiA 402 drive's quick stop; a regulator or DAQ this host never commanded is left to its device's own NMT STOP
safe state, as in a run); ``HostNode.nmt("STOP")`` sends HOST_NMT STOP and, on a bench with CANopen nodes,
CiA 301 NMT STOP.  Unlike a run's host it sends no heartbeat, no SYNC, no SDO configuration: the host that
armed the bench owns those, and a second producer of them on the bus would be wrong.  It commands every
actuator, whatever state was last heard (a run's safe stop skips the devices not OPERATIONAL: they already
hold their safe state).
"""
from __future__ import annotations

import argparse
import sys
from collections import deque

from host.cli.errors import CliError, reports_errors
from host.safe_stop import StopResult, passive_node, spin, stop_devices


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--interface", required=True, choices=("socketcan", "slcan", "udp_multicast", "virtual"))
    parser.add_argument("--channel", required=True)
    parser.add_argument("--bitrate", type=int, default=1_000_000)
    parser.add_argument("--port", type=int, default=None, help="udp_multicast port")
    parser.add_argument("--bench", help="bench file: these devices must confirm even if not heard")
    parser.add_argument("--discover", type=float, default=0.35, help="seconds to listen for heartbeats first")
    parser.add_argument("--timeout", type=float, default=1.0, help="seconds for every device to confirm")
    parser.add_argument("--log", help="write the traffic to this .blf/.asc file")


@reports_errors("stop")
def run(args: argparse.Namespace) -> int:
    from protocol.clock import RealClock

    if args.discover < 0 or args.timeout <= 0:
        raise CliError("--discover must be >= 0 and --timeout > 0")
    bench = _load_bench(args.bench) if args.bench else None
    bus, log = _open(args)
    try:
        result = operator_stop(bench, bus, RealClock(), log, discover_s=args.discover, timeout_s=args.timeout)
    finally:
        bus.shutdown()
        if log is not None:
            log.close()
    return _report(result)


def _load_bench(path: str):
    from protocol.bench_file import load_bench
    from protocol.tomlfile import FileError

    try:
        return load_bench(path)
    except FileError as exc:
        raise CliError(str(exc)) from None


def _open(args: argparse.Namespace):
    """(bus, frame log or None) of the arguments; CliError when either cannot be opened."""
    from protocol.trafficlog import FrameLog, LogFormatError
    from protocol.transport import DEFAULT_UDP_PORT, BusConfig, TransportError, open_bus

    try:
        cfg = BusConfig(args.interface, args.channel, bitrate=args.bitrate, port=args.port or DEFAULT_UDP_PORT)
    except TransportError as exc:
        raise CliError(str(exc)) from None
    try:
        log = FrameLog(args.log) if args.log else None
    except LogFormatError as exc:
        raise CliError(str(exc)) from None
    try:
        return open_bus(cfg), log
    except Exception as exc:  # python-can raises CanError subclasses, OSError, ValueError
        if log is not None:
            log.close()
        raise CliError(f"cannot open {cfg.interface} {cfg.channel}: {exc}") from None


# -- the stop ----------------------------------------------------------------------------------
def operator_stop(bench, bus, clock, log=None, *, discover_s: float, timeout_s: float, tick=None) -> StopResult:
    """Discover the devices on ``bus`` (beside ``bench``'s, which may be None), then stop them from a passive
    node (:func:`host.safe_stop.stop_devices`: every actuator's safe state through its proxy, NMT STOP until
    every device confirmed or ``timeout_s``).  ``tick(t)`` is called before each poll (an embedded
    simulator's ``step_until``, None on a real bus)."""
    recorder = _RecordingBus(bus)
    spin(clock, clock.now() + discover_s, tick, recorder.take)
    node = passive_node(_with_heard(bench, recorder, bus), recorder, clock, log, tick)
    node.poll(max_frames=len(recorder.kept) + 256)     # what was heard while discovering, then the bus
    return stop_devices(node, clock, timeout_s, tick=tick)


class _RecordingBus:
    """The bus as the stop's node sees it: the frames read while discovering are kept, in order, and handed to
    the node before any new one; everything else goes to the bus itself."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.kept: deque = deque()

    def take(self) -> None:
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            self.kept.append(msg)

    def recv(self, timeout: float | None = None):
        return self.kept.popleft() if self.kept else self.bus.recv(timeout=timeout)

    def __getattr__(self, name: str):        # send, shutdown, take_bad_lines, ...
        return getattr(self.bus, name)


def _with_heard(bench, recorder: _RecordingBus, bus):
    """``bench``'s on-bus devices plus one entry (spec defaults) per device heard beating that it lacks."""
    import dataclasses

    from protocol.bench_file import Bench, DeviceEntry
    from protocol.canopen_ids import NMT, SYNC, node_cobids
    from protocol.codec import get_codec
    from protocol.errors import ProtocolError
    from protocol.spec import load_spec

    spec, codec = load_spec(), get_codec()
    known = [d for d in (bench.devices if bench is not None else ()) if d.on_bus]
    canopen_ids = {NMT, SYNC} | {cob for d in known if d.canopen is not None
                                 for cob in node_cobids(d.canopen.node_id).values()}
    have = {(d.device_class, d.node) for d in known}
    names = {d.name for d in known}
    extra = []
    for msg in recorder.kept:
        if msg.is_error_frame or msg.arbitration_id in canopen_ids:
            continue
        try:
            frame = codec.decode(msg)
        except ProtocolError:
            continue
        key = (frame.device_class, frame.node)
        if frame.kind != "HEARTBEAT" or frame.device_class not in spec.classes or key in have:
            continue
        cls = spec.classes[frame.device_class]
        name = f"{key[0]}{key[1]}" if f"{key[0]}{key[1]}" not in names else f"{key[0]}:{key[1]}"
        extra.append(DeviceEntry(name, key[0], key[1], name, cls.heartbeat_period_s, cls.status_period_s,
                                 spec.default_watchdog_s))
        have.add(key)
        names.add(name)
    if bench is None:
        return Bench(name="bus", description="devices heard on the bus", robot="", preset="",
                     interface=str(getattr(bus, "channel_info", "")), channel="", bitrate=0,
                     host_heartbeat_period_s=spec.host_heartbeat_period_s, control_rate_hz=100.0,
                     devices=tuple(extra), plant={}, faults={}, operator={}, source=None)
    return dataclasses.replace(bench, devices=tuple(known) + tuple(extra))


def _report(result: StopResult) -> int:
    for name, error in result.safe_errors.items():
        print(f"vsbench stop: {name}: safe state not commanded: {error}", file=sys.stderr)
    if not result.confirmed and not result.missing:
        print("vsbench stop: no device heard on the bus; nothing confirmed the stop", file=sys.stderr)
        return 1
    for name in sorted(result.confirmed):
        print(f"{name}: {result.confirmed[name]}")
    if result.missing:
        print("vsbench stop: NOT confirmed: " + ", ".join(
            f"{name} ({'last state ' + state if state else 'never heard'})"
            for name, state in sorted(result.missing.items())), file=sys.stderr)
        return 1
    print(f"vsbench stop: all {len(result.confirmed)} devices confirmed the safe state")
    return 0
