"""HIL timing: the host's control loop against the simulator process over udp_multicast, side by side with a
one-process baseline (the same loop and the same simulator on a python-can ``virtual`` bus, in a thread).

    python benchmarks/bench_hil_timing.py                         # 1 kHz for 10 s and 100 Hz for 10 s
    python benchmarks/bench_hil_timing.py --rates 100 --duration 600   # the 10-minute 100 Hz run
    python benchmarks/bench_hil_timing.py --no-baseline --json out.json

The loop is the real host code: ``HostNode`` (poll, decode, log, host heartbeat, supervision) and the
``MotorProxy`` of the bench's first motor, whose STATUS period is set to the loop period in a bench variant.
Each cycle: sleep until the tick (RealClock), service the node, read the newest motor STATUS, send a
POSITION command built from it (a slow sine around the start position).

Figures, per rate:
  period jitter        |wake - tick|, s (how late each cycle starts)
  sensor-to-command    send time of a command - receive time of the STATUS it used (kernel timestamp on
                       udp_multicast; the sender's stamp on ``virtual``), only for STATUS frames new that cycle
  command round trip   send time of a command - arrival of the motor's STATUS2 echoing its ``seq``
  deadline misses      cycles whose command went out after the next tick (or not at all)
Goals (issue 9): p99 sensor-to-command <= 1 ms at 1 kHz; zero misses at 100 Hz.
"""
from __future__ import annotations

import argparse
import bisect
import json
import math
import os
import platform
import select
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from hil.bench_variant import write_variant  # noqa: E402
from hil.harness import BENCHES, SimProcess, open_link  # noqa: E402
from protocol.bench_file import load_bench  # noqa: E402
from protocol.clock import RealClock  # noqa: E402
from protocol.transport import BusConfig, open_bus  # noqa: E402


class StampingBus:
    """Wraps a python-can bus: remembers each frame's receive timestamp before HostNode overwrites it."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.stamp: dict[int, float] = {}
        self.arrivals: list[tuple[int, bytes, float]] = []

    def recv(self, timeout=None):
        msg = self.bus.recv(timeout)
        if msg is not None:
            self.stamp[msg.arbitration_id] = msg.timestamp
            self.arrivals.append((msg.arbitration_id, bytes(msg.data), msg.timestamp))
        return msg

    def send(self, msg, timeout=None):
        self.bus.send(msg, timeout)

    def fileno(self):
        return self.bus.fileno()

    def shutdown(self):
        self.bus.shutdown()


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{os.cpu_count()} cores (nproc), {cpu}, Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}")


def percentiles(values) -> dict:
    a = np.asarray(values, float)
    if a.size == 0:
        return {"n": 0, "p50": math.nan, "p99": math.nan, "max": math.nan}
    return {"n": int(a.size), "p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def wait_readable(bus, timeout_s: float) -> None:
    """Block until ``bus`` has a frame or ``timeout_s`` passes (select on its socket; short naps otherwise)."""
    if timeout_s <= 0:
        return
    try:
        fd = bus.fileno()
    except (NotImplementedError, AttributeError):
        fd = None
    if fd is not None and fd >= 0:
        select.select([fd], [], [], timeout_s)
    else:
        time.sleep(min(timeout_s, 5e-5))


def control_loop(node, motor, stamping: StampingBus, clock: RealClock, rate_hz: float, duration_s: float,
                 sync: str = "tick", arm_timeout_s: float = 5.0) -> dict:
    """Arm the motor (NMT START), then run ``rate_hz`` for ``duration_s``; returns the raw figures.

    ``sync="tick"``: wake on the host's own clock every period, use the newest STATUS (its age is the
    latency).  ``sync="sensor"``: block until the motor's next STATUS arrives and answer it at once (the
    loop is paced by the device's status period; a cycle with no new STATUS within 1.5 periods is a miss).
    """
    period = 1.0 / rate_hz
    if not node.wait_for(lambda: motor.state == "PREOP" or motor.state == "OPERATIONAL", arm_timeout_s):
        raise RuntimeError(f"{motor.name}: no heartbeat in PREOP within {arm_timeout_s} s (state {motor.state})")
    node.nmt("START", motor.entry.device_class, motor.entry.node)
    if not node.wait_for(lambda: motor.state == "OPERATIONAL" and motor.status, arm_timeout_s):
        raise RuntimeError(f"{motor.name}: not OPERATIONAL within {arm_timeout_s} s (state {motor.state})")
    status_id = node.codec.frame_id("motor", "STATUS", motor.entry.node)
    status2_id = node.codec.frame_id("motor", "STATUS2", motor.entry.node)
    x0 = float(motor.status["position"])
    lo, hi = motor.position_limits()
    amp = min(0.002, 0.25 * (hi - lo))
    x0 = min(max(x0, lo + amp), hi - amp)
    lateness, latency, sent_at, misses, disturbances = [], [], {}, 0, {}
    last_used = None
    n = int(round(duration_s * rate_hz))
    t0 = clock.now() + 0.05
    wall_offset = time.time() - clock.now()
    clock.sleep_until(t0)
    last_cmd_t = t0 - period
    for k in range(n):
        if sync == "tick":
            tick = t0 + k * period
            clock.sleep_until(tick)
            lateness.append(clock.now() - tick)
            node.service()
        else:   # sensor-synchronous: block until a new STATUS arrives, at most 1.5 periods after the last command
            tick = last_cmd_t + period
            deadline = last_cmd_t + 1.5 * period
            while True:
                node.service()
                if stamping.stamp.get(status_id) not in (None, last_used) or clock.now() >= deadline:
                    break
                wait_readable(stamping.bus, deadline - clock.now())
        stamp = stamping.stamp.get(status_id)
        x = x0 + amp * math.sin(2 * math.pi * 0.5 * (clock.now() - t0))
        seq = motor._seq
        motor.move_to(x)
        done = clock.now()
        if sync == "sensor":
            lateness.append(abs(done - last_cmd_t - period))
        last_cmd_t = done
        sent_at.setdefault(seq, []).append(done + wall_offset)
        fresh = stamp is not None and stamp != last_used
        if fresh:
            latency.append(done + wall_offset - stamp)
            last_used = stamp
        if done > tick + period or (sync == "sensor" and not fresh):
            misses += 1
        if k % 64 == 0:
            for event in node.take_events():
                if event.kind in ("emcy", "heartbeat_lost", "bus_silence", "reboot"):
                    label = event.kind + (f" {event.detail.get('fault')}" if event.kind == "emcy" else "")
                    disturbances[label] = disturbances.get(label, 0) + 1
            if motor.state == "FAULT":          # e.g. a starved simulator's watchdog: clear, restart, go on
                node.nmt("CLEAR_FAULT", motor.entry.device_class, motor.entry.node)
                node.nmt("START", motor.entry.device_class, motor.entry.node)
    node.wait_for(lambda: False, 0.05)
    # command round trip: STATUS2.seq echoes the last accepted command; count each seq once, when it first
    # appears (seq wraps every 256 commands, so only a send less than 0.25 s before the echo is matched)
    rtt, previous = [], None
    for fid, data, t in stamping.arrivals:
        if fid != status2_id:
            continue
        seq = data[6]
        if seq != previous:
            times = sent_at.get(seq, [])
            i = bisect.bisect_right(times, t)
            if i and t - times[i - 1] < 0.25:
                rtt.append(t - times[i - 1])
        previous = seq
    node.nmt("STOP", motor.entry.device_class, motor.entry.node)
    node.service()
    return {"cycles": n, "lateness": lateness, "latency": latency, "rtt": rtt, "misses": misses,
            "malformed": node.malformed, "disturbances": disturbances}


def variant_bench(src: Path, rate_hz: float, tmp: Path) -> tuple[Path, str]:
    bench = load_bench(src)
    motor = bench.of_class("motor")[0]
    period = max(0.001, 1.0 / rate_hz)
    path = write_variant(
        src, tmp / f"timing-{int(rate_hz)}hz.toml", per_device={motor.name: {"status_period_s": period}}
    )
    return path, motor.name


def run_over_process(src: Path, rate_hz: float, duration_s: float, tmp: Path, sync: str) -> dict:
    from host.node import HostNode

    path, motor_name = variant_bench(src, rate_hz, tmp)
    bench = load_bench(path)
    with open_link("udp_multicast") as link, SimProcess(path, link, seed=1) as sim:
        stamping = StampingBus(open_bus(link.host_config()))
        clock = RealClock()
        node = HostNode(bench, stamping, clock)
        try:
            out = control_loop(node, node.proxies[motor_name], stamping, clock, rate_hz, duration_s, sync)
        finally:
            node.close()
        if not sim.alive():
            raise RuntimeError(f"simulator died\n{sim.tail()}")
    return out


def run_in_process(src: Path, rate_hz: float, duration_s: float, tmp: Path, sync: str) -> dict:
    import uuid

    from firmware_sim.simulator import Simulator
    from host.node import HostNode

    path, motor_name = variant_bench(src, rate_hz, tmp)
    bench = load_bench(path)
    cfg = BusConfig("virtual", f"hil-timing-{uuid.uuid4().hex[:8]}")
    sim_bus, stamping = open_bus(cfg), StampingBus(open_bus(cfg))
    clock = RealClock()
    sim = Simulator(bench, sim_bus, RealClock(), seed=1)
    stop = threading.Event()
    thread = threading.Thread(target=sim.run, args=(stop,), daemon=True)
    thread.start()
    node = HostNode(bench, stamping, clock)
    try:
        return control_loop(node, node.proxies[motor_name], stamping, clock, rate_hz, duration_s, sync)
    finally:
        stop.set()
        thread.join(5.0)
        node.close()
        sim_bus.shutdown()


def summarize(raw: dict) -> dict:
    return {"cycles": raw["cycles"], "misses": raw["misses"], "malformed": raw["malformed"],
            "disturbances": raw["disturbances"],
            "jitter_s": percentiles(raw["lateness"]), "latency_s": percentiles(raw["latency"]),
            "round_trip_s": percentiles(raw["rtt"])}


def print_table(rate_hz: float, duration_s: float, results: dict[str, dict]) -> None:
    print(f"\n{rate_hz:g} Hz host loop for {duration_s:g} s")
    cols = list(results)
    print(f"{'figure':34s}" + "".join(f"{c:>26s}" for c in cols))
    rows = [("period jitter", "jitter_s"), ("sensor-to-command latency", "latency_s"),
            ("command round trip (STATUS2 seq)", "round_trip_s")]
    for label, key in rows:
        for stat in ("p50", "p99", "max"):
            cells = "".join(f"{1e3 * results[c][key][stat]:23.3f} ms" for c in cols)
            print(f"{label + ' ' + stat:34s}{cells}")
    print(f"{'samples (latency)':34s}" + "".join(f"{results[c]['latency_s']['n']:26d}" for c in cols))
    print(f"{'deadline misses':34s}" + "".join(f"{str(results[c]['misses']) + ' of ' + str(results[c]['cycles']):>26s}"
                                               for c in cols))
    for name, r in results.items():
        if r["disturbances"]:
            print(f"{name}: disturbances {r['disturbances']} (motor faults are cleared and the loop goes on)")
        if not name.startswith("udp"):
            continue
        if rate_hz >= 1000:
            ok = r["latency_s"]["p99"] <= 1e-3
            print(f"{name}: goal p99 sensor-to-command <= 1 ms at 1 kHz {'met' if ok else 'NOT met'}")
        elif rate_hz <= 100:
            print(f"{name}: goal zero misses at 100 Hz {'met' if r['misses'] == 0 else 'NOT met'}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", default=str(BENCHES / "yang-sma.toml"), help="bench file (its first motor is used)")
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 100.0], help="loop rates, Hz")
    ap.add_argument("--duration", type=float, default=10.0, help="s per rate (600 for the 10-minute run)")
    ap.add_argument("--sync", nargs="+", choices=("tick", "sensor"), default=["tick", "sensor"],
                    help="loop pacing: host clock ticks, or answering each sensor frame (default both)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the one-process virtual-bus baseline")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()
    src = Path(args.bench)
    if not src.exists():
        print(f"bench_hil_timing: error: bench file {src} not found", file=sys.stderr)
        return 2
    if not all(1.0 <= r <= 1000.0 for r in args.rates) or args.duration <= 0:
        print("bench_hil_timing: error: --rates must be within 1..1000 Hz and --duration > 0", file=sys.stderr)
        return 2
    print(f"machine: {machine()}")
    print(f"bench: {src}")
    report = {"machine": machine(), "bench": str(src), "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            results = {}
            for sync in args.sync:
                results[f"udp sim-process {sync}"] = summarize(
                    run_over_process(src, rate, args.duration, Path(tmp), sync)
                )
                if not args.no_baseline:
                    results[f"virtual sim-thread {sync}"] = summarize(
                        run_in_process(src, rate, args.duration, Path(tmp), sync))
            print_table(rate, args.duration, results)
            report["runs"].append({"rate_hz": rate, "duration_s": args.duration, "results": results})
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
