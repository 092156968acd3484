"""The serial (slcan) line: python-can's ``slcanBus`` against vsbench's ``TolerantSlcanBus``, side by side, over
a pty pair (the relay thread of ``protocol.pty_pair`` in between, as in the HIL tests).

    python benchmarks/bench_slcan_line.py [--frames 2000] [--rounds 5]

- receive: a backlog of ``--frames`` classic frames (about 22 bytes per line) already in the line, as when a
  host starts or stalls on a busy bench; time until the bus has handed all of them out (frames/s);
- send: ``--frames`` frames written by the bus, each with python-can's ``tcdrain`` (stock) or without.
Prints medians over ``--rounds`` and the ratio.  A busy bench (paper 002) is about 1,100 frames/s.
"""
from __future__ import annotations

import argparse
import os
import statistics
import threading
import time

from can.interfaces.slcan import slcanBus

from protocol.codec import get_codec
from protocol.pty_pair import PtyPair
from protocol.slcan_line import TolerantSlcanBus


def _frames(n: int):
    codec = get_codec()
    return [codec.encode("tracker", "STATUS", 2, marker=1, valid=1, x=1e-4 * i, y=0.0, z=0.5) for i in range(n)]


def _line(msg) -> bytes:
    return f"t{msg.arbitration_id:03X}{msg.dlc}{bytes(msg.data).hex().upper()}\r".encode()


def _raw(path: str) -> int:
    return os.open(path, os.O_RDWR | os.O_NOCTTY)


def _receive_rate(bus_cls, frames) -> float:
    """Frames/s at which ``bus_cls`` hands out a backlog of ``frames`` fed as fast as the line takes it."""
    blob = b"".join(_line(f) for f in frames)
    with PtyPair() as pty:
        bus = bus_cls(channel=pty.paths[0], bitrate=1_000_000, sleep_after_open=0.0)
        raw = _raw(pty.paths[1])
        try:
            time.sleep(0.05)
            feeder = threading.Thread(target=os.write, args=(raw, blob), daemon=True)   # blocks while full
            t0 = time.perf_counter()
            feeder.start()
            got = 0
            deadline = t0 + 60.0
            while got < len(frames) and time.perf_counter() < deadline:
                if bus.recv(0.5) is not None:
                    got += 1
            dt = time.perf_counter() - t0
            feeder.join(5.0)
        finally:
            os.close(raw)
            bus.shutdown()
    if got < len(frames):
        raise RuntimeError(f"{bus_cls.__name__}: {got} of {len(frames)} frames within 60 s")
    return got / dt


def _send_us(bus_cls, frames) -> float:
    """Microseconds per ``send`` of ``bus_cls``, the far end read by a thread."""
    with PtyPair() as pty:
        bus = bus_cls(channel=pty.paths[0], bitrate=1_000_000, sleep_after_open=0.0)
        raw = _raw(pty.paths[1])
        stop = threading.Event()

        def drain():
            os.set_blocking(raw, False)
            while not stop.is_set():
                try:
                    os.read(raw, 65536)
                except BlockingIOError:
                    time.sleep(0.0005)

        reader = threading.Thread(target=drain, daemon=True)
        reader.start()
        try:
            t0 = time.perf_counter()
            for f in frames:
                bus.send(f)
            dt = time.perf_counter() - t0
        finally:
            stop.set()
            reader.join(2.0)
            os.close(raw)
            bus.shutdown()
    return dt / len(frames) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    if not 1 <= args.frames <= 100_000 or not 1 <= args.rounds <= 50:
        ap.error("--frames must be 1..100000 and --rounds 1..50")
    frames = _frames(args.frames)
    rows = []
    for label, fn, better in (("receive backlog (frames/s)", _receive_rate, "higher"),
                              ("send (us/frame)", _send_us, "lower")):
        base = statistics.median(fn(slcanBus, frames) for _ in range(args.rounds))
        ours = statistics.median(fn(TolerantSlcanBus, frames) for _ in range(args.rounds))
        rows.append((label, base, ours, ours / base, better))
    print(f"{args.frames} frames, median of {args.rounds} rounds")
    print(f"{'':28s} {'python-can slcanBus':>20s} {'TolerantSlcanBus':>17s} {'ratio':>7s}")
    for label, base, ours, ratio, better in rows:
        print(f"{label:28s} {base:20.1f} {ours:17.1f} {ratio:7.2f}  ({better} is better)")


if __name__ == "__main__":
    main()
