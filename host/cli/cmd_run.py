"""``vsbench run SEQUENCE.toml``: validate a sequence, arm the bench, run it, write the run directory.

With no ``--interface`` the bench's firmware simulator runs in-process on a simulated clock (faster than
real time; ``--realtime`` paces it on the wall clock); with ``--interface socketcan|slcan|udp_multicast
--channel C`` the same runner drives that bus in real time; its tip loads are hung by a person at the console
(Enter when done), or with ``--load-socket PATH`` by the ``vsbench sim --load-socket PATH`` process.  Exit
status: 0 completed, 1 aborted (fault, timeout, refused command), 2 bad input (nothing sent), 130/143
stopped by SIGINT/SIGTERM (safe stop, data kept).  The reason is printed on stderr and stored in summary.json.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from host.cli.errors import CliError, reports_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", nargs="?", help="sequence file (TOML)")
    parser.add_argument("--steps", action="store_true", help="print the reference of every step type and exit")
    parser.add_argument("--bench", help="bench file (default: the sequence's [sequence] bench)")
    parser.add_argument("--out", help="run directory (default: runs/<sequence>-<timestamp>); refused if it already "
                                      "holds a recorded run, unless --force")
    parser.add_argument("--force", action="store_true", help="replace the recorded run in --out")
    parser.add_argument("--interface", choices=("socketcan", "slcan", "udp_multicast", "virtual"),
                        help="drive a real bus (default: the embedded simulator in-process)")
    parser.add_argument("--channel", help="bus channel (can0, /dev/ttyUSB0, an ff11:: group)")
    parser.add_argument("--bitrate", type=int, default=None, help="bit/s (default: the bench's)")
    parser.add_argument("--port", type=int, default=None, help="udp_multicast port")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (embedded mode)")
    parser.add_argument("--realtime", action="store_true", help="embedded mode on the wall clock")
    parser.add_argument("--no-plots", action="store_true", help="skip plots/*.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--wait-devices", type=float, default=None, metavar="S",
                        help="on a bus: wait up to S s for every device's first heartbeat before arming, for devices "
                             "powered up with the host (default: 5 heartbeat periods, at least 1 s)")
    parser.add_argument("--load-socket", metavar="PATH",
                        help="on a bus: the simulator process serving this Unix socket (vsbench sim --load-socket "
                             "PATH) hangs the tip loads instead of a person at the console")
    parser.add_argument("--view", action="store_true", help="serve the live page beside the run (host.view)")
    parser.add_argument("--view-host", default="127.0.0.1", help="address the page binds (default 127.0.0.1)")
    parser.add_argument("--view-port", type=int, default=8765, help="port of the page (0: any free port)")
    parser.add_argument("--view-speed", type=float, default=1.0, metavar="X",
                        help="embedded run with --view: simulated time at most X times wall time (default 1: real "
                             "time; 0: as fast as it goes); data and metrics are those of the unpaced run")


@reports_errors("run")
def run(args: argparse.Namespace) -> int:
    if args.steps:
        from host.sequence.schema import reference
        sys.stdout.write(reference())
        return 0
    _check_arguments(args)
    sequence, bench = _load(args)
    out = _run_dir(args, sequence)
    side = _open_bench_side(args, bench, _bus_config(args, bench, sequence))
    result, rundir = _run_sequence(args, sequence, bench, out, side)
    if not args.no_plots:
        try:
            from host.rundir.plots import make_plots
            make_plots(rundir.path)
        except Exception as exc:  # plots are a convenience; the data are already on disk
            print(f"vsbench run: warning: plots failed: {exc}", file=sys.stderr)
    _print_outcome(result, sequence, bench, side.mode, rundir)
    return result.exit_code


def _check_arguments(args: argparse.Namespace) -> None:
    if not args.sequence:
        raise CliError("a sequence file is needed (or --steps for the step reference)")
    if args.interface and not args.channel:
        raise CliError("--interface needs --channel")
    if args.channel and not args.interface:
        raise CliError("--channel needs --interface")
    if args.load_socket and not args.interface:
        raise CliError("--load-socket needs --interface (embedded, the in-process simulator hangs the loads)")
    if args.load_socket:
        from protocol.load_channel import LoadChannelError, check_socket_path
        try:
            check_socket_path(args.load_socket)
        except LoadChannelError as exc:
            raise CliError(f"--load-socket: {exc}") from None
    if args.wait_devices is not None and not 0.0 < args.wait_devices <= 600.0:
        raise CliError(f"--wait-devices {args.wait_devices:g}: must be in (0, 600] s")
    if args.view and not (0 <= args.view_port <= 65535 and 0.0 <= args.view_speed <= 1000.0):
        raise CliError(f"--view-port {args.view_port} must be in [0, 65535] and --view-speed {args.view_speed:g} "
                       "in [0, 1000]")


def _load(args: argparse.Namespace):
    """(sequence, bench), validated (file:line) and the bench within its bus-load budget."""
    from host.sequence import load_sequence
    from protocol.tomlfile import FileError

    try:
        sequence, bench = load_sequence(args.sequence, bench_path=args.bench)
    except FileError as exc:
        raise CliError(str(exc)) from None
    try:
        bench.budget().check()
    except Exception as exc:  # BusLoadError
        raise CliError(f"{bench.source.path}: {exc}") from None
    return sequence, bench


def _run_dir(args: argparse.Namespace, sequence) -> str:
    """--out, or a new runs/<sequence>-<timestamp>; refused when it holds a recorded run (unless --force)."""
    from host.rundir import RunDirExistsError, check_not_recorded, new_run_dir

    out = args.out or new_run_dir("runs", sequence.name)
    try:
        check_not_recorded(out, force=args.force)
    except RunDirExistsError as exc:
        raise CliError(str(exc)) from None
    return out


def _bus_config(args: argparse.Namespace, bench, sequence):
    """The embedded simulator's private virtual channel, or the bus of --interface/--channel."""
    import os

    from protocol.transport import DEFAULT_UDP_PORT, BusConfig, TransportError

    try:
        if args.interface is None:
            return BusConfig("virtual", f"vsbench-embedded-{os.getpid()}-{id(sequence)}")
        return BusConfig(args.interface, args.channel, bitrate=args.bitrate or bench.bitrate,
                         port=args.port or DEFAULT_UDP_PORT)
    except TransportError as exc:
        raise CliError(str(exc)) from None


@dataclass
class _BenchSide:
    """What the runner talks to: the host's bus end, its clock and tick hook, the operator, the mode's name,
    and in embedded mode the simulator with its own bus end."""

    host_bus: object
    clock: object
    tick: object
    operator: object
    mode: str
    sim: object = None
    sim_bus: object = None

    def close(self) -> None:
        if self.sim_bus is not None:
            try:
                self.sim_bus.shutdown()
            except Exception:
                pass


def _open_bench_side(args: argparse.Namespace, bench, cfg) -> _BenchSide:
    from protocol.tomlfile import FileError

    if args.interface is not None:
        return _open_bus_side(args, cfg)
    try:
        import firmware_sim.simulator  # noqa: F401 - the composition root may start the simulator
    except ImportError as exc:
        raise CliError(f"the embedded simulator is not available ({exc}); use --interface") from None
    from host.run import SimOperator

    try:
        sim, sim_bus, host_bus, clock = open_embedded(bench, cfg.channel, seed=args.seed, realtime=args.realtime)
    except FileError as exc:
        raise CliError(str(exc)) from None
    return _BenchSide(host_bus, clock, sim.step_until, SimOperator(sim),
                      "embedded-realtime" if args.realtime else "embedded", sim, sim_bus)


def _open_bus_side(args: argparse.Namespace, cfg) -> _BenchSide:
    from host.run import ConsoleOperator
    from protocol.clock import RealClock
    from protocol.transport import open_bus

    clock = RealClock()
    try:
        host_bus = open_bus(cfg)
    except Exception as exc:
        raise CliError(f"cannot open {cfg.interface} {cfg.channel}: {exc}") from None
    if args.load_socket:
        from host.run.remote_operator import SimulatorProcessOperator
        operator = SimulatorProcessOperator(args.load_socket, clock)
    else:
        operator = ConsoleOperator()
    return _BenchSide(host_bus, clock, None, operator, f"bus:{cfg.interface}:{cfg.channel}")


def _run_sequence(args: argparse.Namespace, sequence, bench, out, side: _BenchSide):
    """Run the sequence on a HostNode over ``side`` (with the live view if asked); (result, RunDir)."""
    from host.node import HostNode
    from host.run import Runner
    from host.rundir import RunDir

    rundir = RunDir(out, overwrite=args.force)
    node = HostNode(bench, side.host_bus, side.clock, rundir.frames, tick=side.tick)
    progress = _Progress(enabled=not args.quiet and sys.stdout.isatty())
    runner = Runner(bench, sequence, node, rundir, side.operator, progress=progress.update, mode=side.mode,
                    device_wait_s=args.wait_devices)
    if side.sim is not None and hasattr(side.sim.plant, "failure_report"):
        runner.plant_report = side.sim.plant.failure_report      # summary.json model_failures, events
    view = None
    if args.view:
        from host.view.attach import ViewStartError, start_run_view
        try:
            view = start_run_view(runner, sim=side.sim, host=args.view_host, port=args.view_port,
                                  speed=args.view_speed)
        except ViewStartError as exc:
            node.close()
            side.close()
            raise CliError(str(exc)) from None
        print(view.banner, flush=True)
    try:
        result = _run_with_signals(runner)
    finally:
        progress.close()
        if view is not None:
            view.close()
        node.close()
        side.close()
    return result, rundir


def _run_with_signals(runner):
    """``runner.run()`` with SIGINT/SIGTERM turned into its safe stop (handlers restored after)."""
    import signal

    def on_signal(signum, _frame):
        runner.request_stop("SIGINT" if signum == signal.SIGINT else "SIGTERM")

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return runner.run()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _print_outcome(result, sequence, bench, mode: str, rundir) -> None:
    s = result.summary
    line = (f"{'completed' if result.ok else 'ABORTED'}: {sequence.name} on {bench.name} ({mode}) in "
            f"{s.get('duration_s', 0):.2f} s, {s.get('frames', 0)} frames -> {rundir.path}")
    print(line)
    metrics = s.get("metrics", {})
    for key, table in metrics.items():
        if key.startswith("stiffness_n_per_m_by_") and key != "stiffness_n_per_m_by_step":
            ses = metrics.get(key.replace("stiffness_n_per_m_by_", "stiffness_se_n_per_m_by_"), {})
            print(
                f"  {key}: " + ", ".join(f"{k}: {v:.4g} +- {float(ses.get(k) or 'nan'):.2g}" for k, v in table.items())
            )
    if not result.ok:
        where = s.get("aborted_step", {})
        print(f"vsbench run: aborted at step {where.get('label')} ({where.get('type')} {where.get('name')!r}): "
              f"{result.reason}", file=sys.stderr)


def open_embedded(bench, channel: str, *, seed: int = 0, realtime: bool = False):
    """The embedded simulator of ``bench`` on its own in-process link: ``(sim, sim_bus, host_bus, clock)``, the
    host's end to hand to ``HostNode`` (with ``tick=sim.step_until``).  ``FileError``: the bench's simulator tables
    refused (both ends closed).  Also what a campaign worker runs (``host.campaign.embedded``)."""
    import os

    from firmware_sim.simulator import Simulator
    from protocol.clock import RealClock, SimClock

    clock = RealClock() if realtime else SimClock()
    if os.environ.get("VSBENCH_SIM_STEPPING") == "substep":
        from protocol.transport import BusConfig, open_bus
        cfg = BusConfig("virtual", channel)
        sim_bus, host_bus = open_bus(cfg), open_bus(cfg)    # the baseline of before: python-can virtual
    else:
        from firmware_sim.link import link_pair  # the same pair without a deepcopy per frame
        sim_bus, host_bus = link_pair(channel)
    try:
        sim = Simulator(bench, sim_bus, clock, seed=seed)
    except BaseException:
        sim_bus.shutdown()
        host_bus.shutdown()
        raise
    return sim, sim_bus, host_bus, clock


class _Progress:
    """A rich progress bar over leaf steps (the current one named), shown only on a TTY and once the run
    has lasted 2 s of wall time; redrawn at most 10 times a second (it is called every control cycle)."""

    def __init__(self, enabled: bool) -> None:
        import time

        self.enabled = enabled
        self.t0 = time.monotonic()
        self._last = 0.0
        self._bar = None
        self._task = None

    def update(self, done: int, total: int, label: str) -> None:
        if not self.enabled:
            return
        import time

        now = time.monotonic()
        if now - self._last < 0.1:
            return
        self._last = now
        if self._bar is None:
            if now - self.t0 < 2.0:
                return
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), transient=True)
            self._bar.start()
            self._task = self._bar.add_task(label, total=total)
        self._bar.update(self._task, completed=done, description=label[:48])

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
