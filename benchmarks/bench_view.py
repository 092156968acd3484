"""What the view costs the control loop: the same embedded run (tests/view/short.toml on the yang-sma bench,
simulated clock, unpaced) without and with the page (the runner's publisher at 20 Hz of wall time, the
server in its thread, one websocket client reading in its own process as a browser would, and one that never
reads), side by side in alternating passes.  Per pass: the median and 99th percentile of the control cycle's
wall time (Runner.cycle: bus service, simulator steps, loops, the signals row, and with the page the
publisher's call), and the publisher's own cost per call and per snapshot built.  The summaries of both
sides must be identical (checked).

    python benchmarks/bench_view.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "view"))
SEQUENCE = ROOT / "tests" / "view" / "short.toml"


def one_run(out: Path, with_view: bool) -> dict:
    from firmware_sim.simulator import Simulator
    from host.node import HostNode
    from host.run import Runner, SimOperator
    from host.rundir import RunDir
    from host.sequence import load_sequence
    from protocol.clock import SimClock
    from protocol.transport import BusConfig, open_bus

    sequence, bench = load_sequence(SEQUENCE)
    cfg = BusConfig("virtual", f"bench-view-{out.name}")
    clock = SimClock()
    sim_bus, host_bus = open_bus(cfg), open_bus(cfg)
    sim = Simulator(bench, sim_bus, clock, seed=0)
    rundir = RunDir(out)
    node = HostNode(bench, host_bus, clock, rundir.frames, tick=sim.step_until)
    runner = Runner(bench, sequence, node, rundir, SimOperator(sim), mode="embedded")
    cycle_s: list[float] = []
    inner = runner.cycle

    def timed_cycle():
        t0 = time.perf_counter()
        inner()
        cycle_s.append(time.perf_counter() - t0)
    runner.cycle = timed_cycle
    view = clients = None
    call_s: list[float] = []
    build_s: list[float] = []
    if with_view:
        from host.view.attach import start_run_view

        view = start_run_view(runner, sim=sim, port=0, speed=0.0)
        publisher = view.publisher
        raw_call = publisher._cycle

        def timed_call(r):
            before = publisher.published
            t0 = time.perf_counter()
            raw_call(r)
            (build_s if publisher.published > before else call_s).append(time.perf_counter() - t0)
        publisher._cycle = timed_call
        clients = _clients(view.server.url.split("/?")[0])
    try:
        if clients is not None:
            time.sleep(1.0)                        # the reader's interpreter and aiohttp start
        result = runner.run()
    finally:
        if view is not None:
            view.close()
        node.close()
        sim_bus.shutdown()
    if clients is not None:
        clients["frames"] = int(clients["reader"].communicate(timeout=30)[0] or 0)
        clients["stalled"].close()
    summary = {k: v for k, v in result.summary.items() if k not in ("sequence_file",)}
    return {"cycle_s": cycle_s, "call_s": call_s, "build_s": build_s, "summary": summary, "clients": clients}


READER = """
import asyncio, sys
import aiohttp
async def main():
    n = 0
    async with aiohttp.ClientSession() as session:
        async with session.ws_connect(sys.argv[1] + "/ws") as ws:
            async for _ in ws:
                n += 1
    print(n)
asyncio.run(main())
"""


def _clients(base: str) -> dict:
    """A websocket client in its own process that reads everything (as a browser would be), and a stalled
    raw socket in this one (4 kB receive buffer, never reads)."""
    import socket
    import subprocess

    host, port = base.split("//", 1)[1].split(":")
    stalled = socket.socket()
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.connect((host, int(port)))
    stalled.sendall(f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n".encode())
    reader = subprocess.Popen([sys.executable, "-c", READER, base], stdout=subprocess.PIPE, text=True)
    return {"stalled": stalled, "reader": reader}


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        one_run(Path(tmp) / "warm", True)          # imports, numba caches, the DBC: untimed
        rows = {False: [], True: []}
        for k in range(args.repeat):
            for with_view in (False, True):
                rows[with_view].append(one_run(Path(tmp) / f"r{k}-{int(with_view)}", with_view))
    plain, viewed = rows[False], rows[True]
    same = all(json.dumps(a["summary"], sort_keys=True) == json.dumps(b["summary"], sort_keys=True)
               for a, b in zip(plain, viewed))
    med = statistics.median
    c0 = med(med(r["cycle_s"]) for r in plain)
    c1 = med(med(r["cycle_s"]) for r in viewed)
    p0 = med(pct(r["cycle_s"], 0.99) for r in plain)
    p1 = med(pct(r["cycle_s"], 0.99) for r in viewed)
    calls = [c for r in viewed for c in r["call_s"]]
    builds = [c for r in viewed for c in r["build_s"]]
    print(f"cycles per run: {len(plain[0]['cycle_s'])}; summaries identical with and without the view: {same}")
    print(f"control cycle median: {c0 * 1e6:.0f} us without, {c1 * 1e6:.0f} us with the view (ratio {c1 / c0:.3f}); "
          "passes without " + ", ".join(f"{med(r['cycle_s']) * 1e6:.0f}" for r in plain) + " / with " +
          ", ".join(f"{med(r['cycle_s']) * 1e6:.0f}" for r in viewed) + " us")
    print(f"control cycle p99:    {p0 * 1e6:.0f} us without, {p1 * 1e6:.0f} us with the view (ratio {p1 / p0:.3f})")
    print(f"publisher call without a snapshot: median {med(calls) * 1e6:.1f} us; with one (20 Hz wall): median "
          f"{med(builds) * 1e6:.0f} us, max {max(builds) * 1e6:.0f} us")
    print(f"frames read by the reading client per run: {[r['clients']['frames'] for r in viewed]}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
