"""``vsbench sim``: a bench's firmware simulator in real time on a bus, as its own process.

    vsbench sim --bench benches/yang-sma.toml --interface udp_multicast --channel ff11::7673:6231 [--port P]
                [--bitrate B] [--seed N] [--duration S] [--faults FILE] [--substep S] [--log FILE.blf]
                [--natnet-port P]     # a bench tracker with driver "natnet": its NatNet server on 127.0.0.1

A bench tracker with driver "ndi" is played as an NDI Aurora on a pty, linked at its serial_port; one with
driver "qtm" as a Qualisys real-time server on 127.0.0.1 (--qtm-port P, default the bench's command_port).
With --load-socket PATH it plays the operator who hangs tip loads: a host's ``vsbench run --load-socket PATH``
sends them over that Unix socket (``firmware_sim.load_channel``), one stderr line per load set.

Prints one line ``vsbench sim: ready <bench> on <interface> <channel> (<n> devices)`` on stderr once the
bus is open; SIGINT/SIGTERM stop cleanly (bus shut down, log flushed).  Exit 2 on bad arguments or files.
When it stops it prints the model plant's failed solves and fallbacks as one line
``vsbench sim: plant model failures {json}`` (``firmware_sim.plant.failure_report``; the HIL harness marks
the host's run with it).
"""
from __future__ import annotations

import argparse
import sys

from host.cli.errors import CliError, reports_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bench", required=True, help="bench file (benches/*.toml)")
    parser.add_argument("--interface", help="python-can interface (default: the bench's [bus])")
    parser.add_argument("--channel", help="channel (udp_multicast: an ff11::/16 group)")
    parser.add_argument("--bitrate", type=int, help="bit rate, bit/s")
    parser.add_argument("--port", type=int, help="udp_multicast port")
    parser.add_argument("--seed", type=int, default=0, help="random seed (noise, faults)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--faults", help="TOML file with a [faults] table (replaces the bench's)")
    parser.add_argument("--substep", type=float, default=0.001, help="simulation substep, s (default 0.001)")
    parser.add_argument("--log", help="write every frame sent to this .blf/.asc file")
    parser.add_argument("--natnet-port", type=int, metavar="P",
                        help="NatNet command port of a natnet tracker (default: the bench's; data port P+1); "
                             "served on 127.0.0.1 only")
    parser.add_argument("--qtm-port", type=int, metavar="P",
                        help="real-time port of a qtm tracker (default: the bench's command_port); 127.0.0.1 only")
    parser.add_argument("--rt-priority", type=int, metavar="P",
                        help="run under SCHED_FIFO priority P (1-99) for low period jitter on a loaded machine; "
                             "needs CAP_SYS_NICE, otherwise a warning and normal scheduling")
    parser.add_argument("--load-socket", metavar="PATH",
                        help="play the operator who hangs tip loads: serve vsbench run --load-socket PATH on this "
                             "Unix socket (protocol/load_channel.py)")


@reports_errors("sim")
def run(args: argparse.Namespace) -> int:
    import signal
    import threading

    _check_arguments(args)
    bench, cfg = _bench_and_bus(args)
    from models import jit

    jit.first_use(bench.robot, long_running=True)  # cold cache: interpreted plant until the background compile ends
    log = _open_log(args)
    try:
        from protocol.transport import open_bus

        bus = open_bus(cfg)
    except Exception as exc:
        if log:
            log.close()
        print(f"vsbench sim: cannot open {cfg.interface} {cfg.channel}: {exc}", file=sys.stderr)
        return 1
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    closers: list = []          # what the servers beside the simulator need closed, in order
    try:
        sim = _simulator(args, bench, bus, log)
        served = _serve_trackers(args, sim, closers) + _serve_load_channel(args, sim, closers)
        _set_rt_priority(args)
        print(f"vsbench sim: ready {bench.name} on {cfg.interface} {cfg.channel} ({len(sim.devices)} devices)"
              + "".join(f", {n}" + ("" if n.startswith(("ndi", "load")) else " on 127.0.0.1") for n in served),
              file=sys.stderr, flush=True)
        sim.run(stop, duration=args.duration)
        print(f"vsbench sim: stopped after {sim.t - sim.t0:.3f} s, {sim.frames_sent} frames sent, "
              f"{sim.frames_dropped} dropped, {sim.rx_malformed} malformed received"
              + (f", {bus.frames_not_forwarded} not forwarded (serial channel closed by the host)"
                 if getattr(bus, "frames_not_forwarded", 0) else ""), file=sys.stderr)
        from firmware_sim.plant.failure_report import report_line  # its fallbacks, for whoever ran it (HIL)

        print(report_line(sim.plant.failure_report()), file=sys.stderr, flush=True)
        return 0
    finally:
        for close in closers:
            close()
        for s, h in old.items():
            signal.signal(s, h)
        bus.shutdown()
        if log:
            log.close()


def _check_arguments(args: argparse.Namespace) -> None:
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration {args.duration}: must be > 0")
    if not 1e-5 <= args.substep <= 0.01:
        raise CliError(f"--substep {args.substep}: must be in [1e-5, 0.01] s")
    if args.natnet_port is not None and not 0 <= args.natnet_port <= 65534:
        raise CliError(f"--natnet-port {args.natnet_port}: must be 0..65534 (0: any free port)")
    if args.qtm_port is not None and not 0 <= args.qtm_port <= 65535:
        raise CliError(f"--qtm-port {args.qtm_port}: must be 0..65535 (0: any free port)")
    if args.rt_priority is not None and not 1 <= args.rt_priority <= 99:
        raise CliError(f"--rt-priority {args.rt_priority}: must be 1..99")


def _bench_and_bus(args: argparse.Namespace):
    """(bench, BusConfig): the bench file and its [bus], overridden by the arguments."""
    from protocol.bench_file import load_bench
    from protocol.tomlfile import FileError
    from protocol.transport import DEFAULT_UDP_PORT, BusConfig, TransportError

    try:
        bench = load_bench(args.bench)
        cfg = BusConfig(interface=args.interface or bench.interface, channel=args.channel or bench.channel,
                        bitrate=args.bitrate or bench.bitrate, port=args.port or DEFAULT_UDP_PORT,
                        slcan_adapter=True)   # over a serial line the simulator is the adapter's end
    except (FileError, TransportError) as exc:
        raise CliError(str(exc)) from None
    return bench, cfg


def _open_log(args: argparse.Namespace):
    from protocol.trafficlog import FrameLog, LogFormatError

    try:
        return FrameLog(args.log) if args.log else None
    except LogFormatError as exc:
        raise CliError(str(exc)) from None


def _simulator(args: argparse.Namespace, bench, bus, log):
    from firmware_sim.simulator import Simulator
    from protocol.clock import RealClock
    from protocol.tomlfile import FileError

    try:
        return Simulator(bench, bus, RealClock(), seed=args.seed, faults=args.faults, substep_s=args.substep, log=log)
    except FileError as exc:
        raise CliError(str(exc)) from None


def _serve_trackers(args: argparse.Namespace, sim, closers: list) -> list[str]:
    """Start the servers of the bench's host-read trackers (NatNet and QTM on 127.0.0.1, an NDI Aurora on a pty
    linked at its serial_port); their closing goes to ``closers``; returns what is served, for the ready line."""
    served = []
    try:
        served = [f"natnet {fw.attach_udp(args.natnet_port, args.natnet_port and args.natnet_port + 1)}"
                  for fw in sim.devices.values() if getattr(fw, "serves", None) == "natnet"]
        for fw in [fw for fw in sim.devices.values() if getattr(fw, "serves", None) == "qtm"]:
            served.append(f"qtm {fw.attach_tcp(args.qtm_port)}")
            closers.append(fw.close)
    except OSError as exc:
        raise CliError(f"tracker server on 127.0.0.1: {exc}") from None
    from firmware_sim.ndi_tracker import link_serial_port, unlink_serial_port

    for fw in [fw for fw in sim.devices.values() if getattr(fw, "serves", None) == "ndi"]:   # an Aurora
        pty = fw.attach_pty()
        try:
            link_serial_port(fw.host_config.serial_port, pty)
        except OSError as exc:
            fw.close()
            raise CliError(f"NDI Aurora: {exc}") from None

        def close_aurora(fw=fw, link=fw.host_config.serial_port, pty=pty) -> None:
            fw.close()
            unlink_serial_port(link, pty)

        closers.append(close_aurora)
        served.append(f"ndi {fw.host_config.serial_port} -> {pty}")
    return served


def _serve_load_channel(args: argparse.Namespace, sim, closers: list) -> list[str]:
    """With --load-socket, the operator who hangs the tip loads (firmware_sim.load_channel) on that socket."""
    if not args.load_socket:
        return []
    from firmware_sim.load_channel import LoadChannelError, LoadChannelServer

    try:
        server = LoadChannelServer(sim.plant, args.load_socket, now=lambda: sim.t, log=sys.stderr)
    except LoadChannelError as exc:
        raise CliError(str(exc)) from None
    closers.append(server.close)
    return [f"load channel {args.load_socket}"]


def _set_rt_priority(args: argparse.Namespace) -> None:
    if args.rt_priority is None:
        return
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
    except (PermissionError, OSError, AttributeError) as exc:
        print(f"vsbench sim: warning: --rt-priority not applied ({exc}); normal scheduling", file=sys.stderr)
