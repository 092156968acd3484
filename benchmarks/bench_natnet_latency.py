"""NatNet latency on this machine: the simulated Motive and the host's NatNet client over 127.0.0.1 UDP, side by
side with the latency the server is configured to report.

    python benchmarks/bench_natnet_latency.py [--seconds 5] [--latency 0.004] [--poll 0.002]

The server (firmware_sim.natnet_server, UDP) runs in one thread, the host source (host.trackers.natnet) polls in
another every ``--poll`` s as the host node does; both read one perf_counter clock, so for every frame:
arrival - exposure (what the host really waits), and the host's exposure estimate (arrival minus the latency in
the frame's stamps) minus the true exposure (what remains uncorrected: UDP, scheduling, polling).  Prints
medians and 95th percentiles in ms, and the frame rate received.
"""
from __future__ import annotations

import argparse
import statistics
import threading
import time

import numpy as np

from firmware_sim.natnet_server import NatNetServer, NatNetWorld, UdpTransport
from host.trackers.natnet import NatNetSource
from protocol.tracker_config import HostTrackerConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--latency", type=float, default=0.004)
    ap.add_argument("--poll", type=float, default=0.002)
    ap.add_argument("--rate", type=float, default=100.0)
    args = ap.parse_args()
    transport = UdpTransport(0, 0)
    port = transport.command_port
    world = NatNetWorld(1.0 / args.rate, 0.0, args.latency, np.eye(3), np.zeros(3), 1, 2, np.zeros((0, 3)),
                        10_000_000, port, 0)
    t0 = time.perf_counter()
    server = NatNetServer(world, np.random.default_rng(0), transport, t0=0.0)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            server.service(time.perf_counter() - t0, np.zeros(3))
            time.sleep(0.0005)

    cfg = HostTrackerConfig("natnet", 1.0 / args.rate, "127.0.0.1", port, 0, "127.0.0.1", 1, 2, None, "abort", 2.0,
                            2.0, "", (), None)
    source = NatNetSource(cfg)
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    waited, residual = [], []
    try:
        source.open(time.perf_counter() - t0)
        end = time.perf_counter() + args.seconds
        while time.perf_counter() < end:
            for fr in source.poll(time.perf_counter() - t0):
                exposure = fr.tracker_t            # the server's clock is ours here (t0 shared)
                waited.append(fr.arrival_t - exposure)
                residual.append(fr.t - exposure)
            time.sleep(args.poll)
    finally:
        stop.set()
        thread.join()
        source.close()
        server.close()
    if len(waited) < 10:
        raise SystemExit(f"only {len(waited)} frames received")
    waited, residual = waited[len(waited) // 10:], residual[len(residual) // 10:]   # skip the connection's start

    def ms(v, q):
        return 1e3 * (statistics.median(v) if q == 50 else float(np.percentile(v, q)))
    print(f"frames: {len(waited)} in {args.seconds * 0.9:.1f} s ({len(waited) / (args.seconds * 0.9):.1f} Hz, "
          f"configured {args.rate:g} Hz); poll every {args.poll * 1e3:g} ms")
    print(f"configured (reported) latency: {args.latency * 1e3:.2f} ms")
    print(f"arrival - exposure: median {ms(waited, 50):.2f} ms, p95 {ms(waited, 95):.2f} ms")
    print(f"host exposure estimate - true exposure: median {ms(residual, 50):.2f} ms, p95 {ms(residual, 95):.2f} ms")


if __name__ == "__main__":
    main()
