"""First use after install, cold, beside the dependency-import baseline: every ``vsbench solve`` robot and
every bench's ``vsbench sim`` start, each in a fresh process.

    python benchmarks/bench_startup.py [--repeat 3] [--only erem]

Baseline: ``python -c "import numpy, scipy.optimize, can, cantools"``.  Cold: numba's cache and vsbench's DBC
store in new empty directories (``NUMBA_CACHE_DIR``, ``VSBENCH_CACHE_DIR``), as after a fresh install;
nothing from an earlier run is reused.  Warm: the same command again on the caches the cold run left.
``vsbench sim`` is timed to its "ready" line: the simulator has sent every device's boot-up heartbeat by then
(in its constructor, after the plant's first solve).  Medians of ``--repeat`` runs; ratio = cold / baseline
(the issue's goal: <= 2).
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SOLVES = {
    "rod-driven": ["--preset", "yang-sma", "--displacements", "4,-2,-2,2,-4,2", "--tip-load", "-1,0,0", "--json"],
    "twin-pivot": ["--preset", "twin-pivot", "--tensions", "10,0,0,0,0,0", "--json"],
    "tendon-cosserat": ["--preset", "isbister-endoscope", "--tensions", "0,3,0,0", "--json"],
    "pam-cosserat": ["--preset", "pam-manipulator", "--pressures", "10,70,15,15", "--json"],
    "erem": ["--preset", "sun-erem", "--pressures", "200,50,50", "--json"],
}
BASELINE = "import numpy, scipy.optimize, can, cantools"


def timed(cmd: list[str], env: dict, ready: str | None = None, timeout: float = 600.0) -> float:
    """Wall seconds until ``cmd`` exits 0 (or prints ``ready`` on stderr, then it is stopped)."""
    t0 = time.perf_counter()
    if ready is None:
        done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
        if done.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr[-500:]}")
        return time.perf_counter() - t0
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        for line in proc.stderr:
            if ready in line:
                return time.perf_counter() - t0
        raise SystemExit(f"{' '.join(cmd)}: ended without {ready!r} (exit {proc.wait()})")
    finally:
        proc.terminate()
        proc.wait(30)


def cold_and_warm(cmd: list[str], ready: str | None, repeat: int) -> tuple[float, float]:
    cold, warm = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as numba_dir, tempfile.TemporaryDirectory() as dbc_dir:
            env = {**os.environ, "NUMBA_CACHE_DIR": numba_dir, "VSBENCH_CACHE_DIR": dbc_dir,
                   "PYTHONPATH": str(ROOT)}
            cold.append(timed(cmd, env, ready))
            warm.append(timed(cmd, env, ready))
    return statistics.median(cold), statistics.median(warm)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default=None, help="robots / benches whose name contains this")
    a = ap.parse_args()
    py = sys.executable
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    base = statistics.median(timed([py, "-c", BASELINE], env) for _ in range(max(3, a.repeat)))
    print(f"load average at start {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    print(f"baseline `{BASELINE}`: {base:.2f} s")
    print(f"{'first use':60} {'cold s':>7} {'warm s':>7} {'cold/baseline':>14}")
    rows = [(f"vsbench solve {robot}", [py, "-m", "host.cli.main", "solve", robot, *args], None)
            for robot, args in SOLVES.items()]
    rows += [(f"vsbench sim --bench {b.stem} (to ready)",
              [py, "-m", "host.cli.main", "sim", "--bench", str(b), "--interface", "virtual",
               "--channel", f"bench-startup-{os.getpid()}-{b.stem}", "--duration", "5"], "ready")
             for b in sorted((ROOT / "benches").glob("*.toml"))]
    for label, cmd, ready in rows:
        if a.only and a.only not in label:
            continue
        cold, warm = cold_and_warm(cmd, ready, a.repeat)
        print(f"{label:60} {cold:7.2f} {warm:7.2f} {cold / base:14.2f}", flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
