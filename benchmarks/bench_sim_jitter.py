"""Real-time simulator period jitter, per bench: ``vsbench sim`` in its own process on udp_multicast
(an ff11:: group), a plain python-can listener records every heartbeat and status frame.

For each stream (device x kind) the intervals between consecutive frames are compared with the
configured period; jitter = |interval - period|.  Printed per bench and kind: the configured periods,
jitter p50 and p99 measured at the listener (transport included) and from the sender's timestamps
(the kernel's receive timestamps that python-can's udp_multicast puts on each frame: the
listener's own wake-up latency removed; the goal is judged on these).  Periods that are not a
multiple of the 1 ms substep (12.5 ms) alternate 12/13 ms by construction: 0.5 ms of the jitter., and the goal
p99 <= 2 ms.

    python benchmarks/bench_sim_jitter.py [--seconds 5] [--bench yang-sma ...] [--rt-priority 10]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
import tomllib
import uuid
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = tomllib.loads((ROOT / "protocol" / "devices.toml").read_text())
FUNC = {k: v["function"] for k, v in SPEC["kinds"].items()}
GOAL_P99_S = 0.002


def streams(bench_path: Path) -> dict[int, tuple[str, str, float]]:
    """frame id -> (device, kind, period) for every heartbeat and status stream of the bench."""
    b = tomllib.loads(bench_path.read_text())
    out = {}
    for d in b["devices"]:
        cls = SPEC["classes"][d["class"]]
        hb = d.get("heartbeat_period_s", cls["heartbeat_period_s"])
        st = d.get("status_period_s", cls["status_period_s"])
        base = cls["id"] << 4 | d["node"]
        out[FUNC["HEARTBEAT"] << 7 | base] = (d["name"], "HEARTBEAT", hb)
        if d["class"] != "tracker":          # a tracker sends one STATUS per marker: intervals are not periods
            out[FUNC["STATUS"] << 7 | base] = (d["name"], "STATUS", st)
    return out


def measure(bench: str, seconds: float, rt_priority: int | None = None) -> dict:
    path = ROOT / "benches" / f"{bench}.toml"
    h = uuid.uuid4().hex
    group, port = f"ff11::6a69:{h[:4]}:{h[4:8]}", 40000 + int(h[8:12], 16) % 20000
    ids = streams(path)
    listener = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "host.cli.main",
            "sim",
            "--bench",
            str(path),
            "--interface",
            "udp_multicast",
            "--channel",
            group,
            "--port",
            str(port),
            "--duration",
            str(seconds + 3),
        ]
        + (["--rt-priority", str(rt_priority)] if rt_priority else []),
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    ready = threading.Event()
    threading.Thread(target=lambda: [ready.set() for line in proc.stderr if "ready" in line], daemon=True).start()
    if not ready.wait(30):
        proc.kill()
        raise SystemExit(f"{bench}: simulator not ready")
    rx: dict[int, list[float]] = {}
    tx: dict[int, list[float]] = {}
    end = time.monotonic() + 0.5
    while time.monotonic() < end:            # skip boot
        listener.recv(0.05)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = listener.recv(0.05)
        if msg is None or msg.arbitration_id not in ids:
            continue
        rx.setdefault(msg.arbitration_id, []).append(time.perf_counter())
        tx.setdefault(msg.arbitration_id, []).append(msg.timestamp)
    proc.terminate()
    proc.wait(10)
    listener.shutdown()
    result = {}
    for kind in ("HEARTBEAT", "STATUS"):
        jr, jt, periods = [], [], set()
        for fid, (dev, k, period) in ids.items():
            if k != kind or len(rx.get(fid, [])) < 3:
                continue
            periods.add(period)
            jr.extend(np.abs(np.diff(rx[fid]) - period))
            jt.extend(np.abs(np.diff(tx[fid]) - period))
        if jr:
            result[kind] = (sorted(periods), np.percentile(jr, 50), np.percentile(jr, 99), np.percentile(jt, 50),
                            np.percentile(jt, 99), len(jr))
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rt-priority", type=int, default=None, help="also measure with vsbench sim --rt-priority P")
    ap.add_argument("--bench", nargs="*", default=["yang-sma", "sun-erem", "isbister-endoscope", "twin-pivot",
                                                   "pam-manipulator"])
    a = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2-core machine; real-time jitter depends on it)")
    print(f"{'bench':27s} {'kind':10s} {'periods (ms)':18s} {'listener p50':>12s} {'p99':>8s} "
          f"{'kernel p50':>11s} {'p99':>8s} {'n':>6s}  goal p99 <= {GOAL_P99_S * 1e3:.0f} ms")
    ok = True
    modes = [None] + ([a.rt_priority] if a.rt_priority else [])
    for bench in a.bench:
        for prio in modes:
            label = bench if prio is None else f"{bench} (rt {prio})"
            for kind, (periods, rp50, rp99, tp50, tp99, n) in measure(bench, a.seconds, prio).items():
                per = ",".join(f"{p * 1e3:g}" for p in periods)
                verdict = "ok" if tp99 <= GOAL_P99_S else "MISSED"      # judged on the bus (kernel) times
                ok &= tp99 <= GOAL_P99_S
                print(f"{label:27s} {kind:10s} {per:18s} {rp50 * 1e3:10.3f}ms {rp99 * 1e3:6.3f}ms "
                      f"{tp50 * 1e3:9.3f}ms {tp99 * 1e3:6.3f}ms {n:6d}  {verdict}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
