"""Codec cost: vsbench's checked encode/decode against bare cantools on the same messages, side by side.

    python benchmarks/bench_codec.py [--n 20000]

Prints the median per-message time of each and the ratio (the price of range, DLC and finiteness checks).
"""
from __future__ import annotations

import argparse
import statistics
import time

from protocol.codec import get_codec


def _median_us(fn, n: int, rounds: int = 7) -> float:
    per = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        per.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(per)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=20000)
    args = ap.parse_args()
    codec = get_codec()
    cases = {
        "motor status": ("motor", "STATUS", 3, dict(position=0.0123, velocity=0.01, current=0.8)),
        "sma status": (
            "sma",
            "STATUS",
            1,
            dict(current=1.2, duty=0.4, temperature=71.5, enabled=1, overtemp=0, limited=0),
        ),
        "motor command (mux)": ("motor", "COMMAND", 2, dict(mode=1, seq=7, position_setpoint=0.004)),
    }
    print(f"{'message':22s} {'op':7s} {'cantools us':>12s} {'vsbench us':>11s} {'ratio':>6s}")
    for label, (cls, kind, node, sig) in cases.items():
        msg = codec.encode(cls, kind, node, **sig)
        m = codec.db.get_message_by_frame_id(msg.arbitration_id)
        data = bytes(msg.data)
        base_enc = _median_us(lambda: m.encode(sig, strict=True), args.n)
        ours_enc = _median_us(lambda: codec.encode(cls, kind, node, **sig), args.n)
        base_dec = _median_us(lambda: m.decode(data, decode_choices=False), args.n)
        ours_dec = _median_us(lambda: codec.decode(msg), args.n)
        print(f"{label:22s} {'encode':7s} {base_enc:12.2f} {ours_enc:11.2f} {ours_enc / base_enc:6.2f}")
        print(f"{label:22s} {'decode':7s} {base_dec:12.2f} {ours_dec:11.2f} {ours_dec / base_dec:6.2f}")


if __name__ == "__main__":
    main()
