"""Simulator cost of six CiA 402 drives (csp) and a CiA 401 force module against the same devices on the
project's protocol, side by side: wall time per simulated second of ``Simulator.step_until``.

Both sides run the shipped bench (``benches/yang-sma.toml`` / ``benches/yang-sma-canopen.toml``, the
rod-driven model plant) on a SimClock with the same motion: every 10 ms control cycle each of the six rod
sliders gets the next point of the same slow ramp (native: a COMMAND per motor; CANopen: an RPDO1 per drive
and one SYNC, the drives answering with TPDO1/TPDO2 of transmission type 1), with the host heartbeat at
the bench's period.  The CANopen drives are configured and enabled by SDO through the library's client
first (untimed); only the simulator's stepping is timed, the feedback is drained outside the timed region.
Medians over --repeat passes of --seconds simulated seconds, alternating the two sides.

    python benchmarks/bench_canopen_sim.py [--seconds 2] [--repeat 3]
"""
from __future__ import annotations

import argparse
import statistics
import struct
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
EDS402 = ROOT / "protocol" / "eds" / "vsbench-cia402.eds"
CYCLE_S = 0.01
RAMP_M_PER_S = 0.002


def native_pass(seconds: float) -> float:
    from firmware_sim.testing import EmbeddedRig
    from protocol.bench_file import load_bench

    rig = EmbeddedRig(load_bench(ROOT / "benches" / "yang-sma.toml"), seed=0)
    try:
        rig.start()
        timed, hb_due, k = 0.0, 0.0, 0
        period = rig.bench.host_heartbeat_period_s
        while k * CYCLE_S < seconds:
            k += 1
            for node in range(6):
                rig.command("motor", node, mode=1, seq=k & 0xFF, position_setpoint=RAMP_M_PER_S * k * CYCLE_S)
            for _ in range(round(CYCLE_S / rig.tick_s)):
                if rig.clock.now() >= hb_due - 1e-12:
                    rig.send("host", "HEARTBEAT", 0, state=2, counter=k & 0xFF)
                    hb_due = rig.clock.now() + period
                rig.clock.advance(rig.tick_s)
                t0 = time.perf_counter()
                rig.sim.step_until(rig.clock.now())
                timed += time.perf_counter() - t0
                rig._collect()
        return timed / seconds
    finally:
        rig.close()


def canopen_pass(seconds: float) -> float:
    from firmware_sim.canopen.testing import MasterRig
    from protocol.bench_file import load_bench

    bench = load_bench(ROOT / "benches" / "yang-sma-canopen.toml")
    counts = {e.canopen.node_id: e.canopen.counts_per_m for e in bench.devices if e.driver == "cia402"}
    rig = MasterRig(bench, seed=0, host_node_id=bench.host_node_id,
                    heartbeat_period_s=bench.host_heartbeat_period_s)
    try:
        rig.run(0.1)
        for node_id in counts:
            drive = rig.add_node(node_id, EDS402)
            drive.sdo[0x6060].raw = 8
            drive.sdo[0x1800][2].raw = 1
            drive.sdo[0x1801][2].raw = 1
            for cw in (0x06, 0x07, 0x0F):
                drive.sdo[0x6040].raw = cw
        rig.nmt(0x01)
        rig.heartbeat = True
        rig.run(0.05)
        timed, k = 0.0, 0
        while k * CYCLE_S < seconds:
            k += 1
            for node_id, per_m in counts.items():
                rig.send(0x200 + node_id, struct.pack("<Hi", 0x0F, round(RAMP_M_PER_S * k * CYCLE_S * per_m)))
            rig.sync()
            for _ in range(round(CYCLE_S / rig.tick_s)):
                if rig.t >= rig._next_hb - 1e-12:
                    rig.send(0x700 + rig.host_node_id, bytes([0x05]))
                    rig._next_hb = rig.t + rig.heartbeat_period_s
                rig.clock.advance(rig.tick_s)
                t0 = time.perf_counter()
                rig.sim.step_until(rig.t)
                timed += time.perf_counter() - t0
                rig._collect()
        assert rig.sim.rx_malformed == 0
        return timed / seconds
    finally:
        rig.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per pass")
    ap.add_argument("--repeat", type=int, default=3, help="passes per side (alternating)")
    args = ap.parse_args(argv)
    native_pass(0.2)                                   # warm both (imports, numba caches, plant first solve)
    canopen_pass(0.2)
    native, canopen = [], []
    for _ in range(args.repeat):
        native.append(native_pass(args.seconds))
        canopen.append(canopen_pass(args.seconds))
    n, c = statistics.median(native), statistics.median(canopen)
    print(
        f"yang-sma (project protocol)      : {n:.3f} s wall per simulated s  "
        f"(passes {', '.join(f'{x:.3f}' for x in native)})"
    )
    print(
        f"yang-sma-canopen (CiA 402 + 401): {c:.3f} s wall per simulated s  "
        f"(passes {', '.join(f'{x:.3f}' for x in canopen)})"
    )
    print(f"ratio canopen / native: {c / n:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
