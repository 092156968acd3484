"""Per-cycle host cost of six CiA 402 drives in csp against six motors on the project's protocol, side by side.

One control cycle of the host as the runner drives it: ``HostNode.service()`` (poll, decode, dispatch,
supervision, and for CANopen the cycle hook: one CiA 402 step + RPDO1 per drive and a SYNC) plus one
``move_to`` per motor.  Each cycle the other end of a python-can ``virtual`` bus has put one cycle of device
feedback on the bus (native: STATUS + STATUS2 per motor; CANopen: TPDO1 + TPDO2 per drive, statusword
OPERATION ENABLED), built once; the host's own frames are drained outside the timed region.  The drives are
put in NMT operational directly (no arming) so that only the steady-state cost is measured.  Medians of the
per-cycle time over --cycles cycles, --repeat passes alternating the two sides.

    python benchmarks/bench_canopen_cycle.py [--cycles 2000] [--repeat 5]
"""
from __future__ import annotations

import argparse
import statistics
import struct
import sys
import time
from pathlib import Path

import can

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def make(bench_name: str, channel: str):
    from host.node import HostNode
    from protocol.bench_file import load_bench
    from protocol.clock import SimClock
    from protocol.codec import get_codec
    from protocol.transport import BusConfig, open_bus

    bench = load_bench(ROOT / "benches" / f"{bench_name}.toml")
    cfg = BusConfig("virtual", channel)
    dev_bus, host_bus = open_bus(cfg), open_bus(cfg)
    clock = SimClock()
    node = HostNode(bench, host_bus, clock, None)
    node.heartbeat_enabled = True
    motors = [node.proxies[d.name] for d in bench.of_class("motor")]
    frames = []
    if node.canopen is None:
        codec = get_codec()
        for d in bench.of_class("motor"):
            frames.append(codec.encode("motor", "STATUS", d.node, position=0.001, velocity=0.0, current=0.1))
            frames.append(codec.encode("motor", "STATUS2", d.node, mode=1, enabled=1, at_target=1, limit=0,
                                       saturated=0, following_error=0.0, supply_voltage=24.0, seq=0))
        for p in node.proxies.values():
            p.state = "OPERATIONAL"
    else:
        for link in node.canopen.links.values():
            link.nmt_state, link.configured = 0x05, True
        for d in bench.of_class("motor"):
            n = d.canopen.node_id
            frames.append(can.Message(arbitration_id=0x180 + n, data=struct.pack("<Hi", 0x0237, 2048),
                                      is_extended_id=False))
            frames.append(can.Message(arbitration_id=0x280 + n, data=struct.pack("<ih", 0, 100),
                                      is_extended_id=False))
    return node, clock, dev_bus, motors, frames


def drain(bus) -> None:
    while bus.recv(timeout=0.0) is not None:
        pass


def pass_time(setup, cycles: int) -> float:
    node, clock, dev_bus, motors, frames = setup
    dt = 1.0 / node.bench.control_rate_hz
    times = []
    for k in range(cycles):
        for f in frames:
            dev_bus.send(f)
        clock.advance(dt)
        t0 = time.perf_counter()
        node.service()
        for i, m in enumerate(motors):
            m.move_to(0.001 + 1e-6 * ((k + i) % 100))
        times.append(time.perf_counter() - t0)
        drain(dev_bus)
        node.take_events()
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    native = make("yang-sma", "bench-native-cycle")
    canopen = make("yang-sma-canopen", "bench-canopen-cycle")
    pass_time(native, 200)
    pass_time(canopen, 200)                      # warm-up: imports, caches
    results = {"native": [], "canopen": []}
    for _ in range(args.repeat):
        results["native"].append(pass_time(native, args.cycles))
        results["canopen"].append(pass_time(canopen, args.cycles))
    nat, co = statistics.median(results["native"]), statistics.median(results["canopen"])
    print(f"per-cycle host cost, six motors, median of {args.repeat} x {args.cycles} cycles:")
    print(f"  project protocol (STATUS+STATUS2 in, COMMAND out): {1e6 * nat:8.1f} us")
    print(f"  CiA 402 csp (TPDO1+TPDO2 in, RPDO1 + SYNC out):   {1e6 * co:8.1f} us")
    print(f"  ratio canopen / native: {co / nat:.2f}")
    for node, _, dev_bus, _, _ in (native, canopen):
        node.close()
        dev_bus.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
