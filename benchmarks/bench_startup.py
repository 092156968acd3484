"""First use after install, cold, beside the dependency-import baseline: every ``vsbench solve`` robot and
every bench's ``vsbench sim`` start, each in a fresh process on a fresh copy of the sources.

    python benchmarks/bench_startup.py [--repeat 3] [--only erem] [--compile-timeout 900]

Baseline: ``python -c "import numpy, scipy.optimize, can, cantools"``, run right before and right after each cold
command (the machine's load moves within seconds: the ratio is against the baseline of the same moment).
Cold, as after a fresh clone and ``pip install -e .``: the packages copied to a new temporary directory without
any ``__pycache__`` (no byte code, no numba cache beside the sources), numba's cache and vsbench's DBC store in
new empty directories (``NUMBA_CACHE_DIR``, ``VSBENCH_CACHE_DIR``); nothing from an earlier measurement is
reused.  The cold command leaves ``models.jit``'s background compiler running; the script waits for the robot's
ready stamp ("compile s": cold start to stamp), stops that compiler (by its pid, from its lock file) and times
"warm": the same command again on the caches the cold run and its compiler left.  ``vsbench sim`` is timed to
its "ready" line: every device's boot-up heartbeat is sent by then (in the simulator's constructor, after the
plant's first solve).  Medians of ``--repeat`` measurements; ratios against the baseline median of the same row.
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("host", "models", "protocol", "firmware_sim", "hil", "benches")

SOLVES = {
    "rod-driven": ["--preset", "yang-sma", "--displacements", "4,-2,-2,2,-4,2", "--tip-load", "-1,0,0", "--json"],
    "twin-pivot": ["--preset", "twin-pivot", "--tensions", "10,0,0,0,0,0", "--json"],
    "tendon-cosserat": ["--preset", "isbister-endoscope", "--tensions", "0,3,0,0", "--json"],
    "pam-cosserat": ["--preset", "pam-manipulator", "--pressures", "10,70,15,15", "--json"],
    "erem": ["--preset", "sun-erem", "--pressures", "200,50,50", "--json"],
}
STAMP_NAME = {"tendon-cosserat": "tendon", "pam-cosserat": "pam"}   # models.jit's robot names
BASELINE = "import numpy, scipy.optimize, can, cantools"


def timed(cmd: list[str], env: dict, cwd: Path, ready: str | None = None, timeout: float = 600.0) -> float:
    """Wall seconds until ``cmd`` exits 0 (or prints ``ready`` on stderr, then it is stopped)."""
    t0 = time.perf_counter()
    if ready is None:
        done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
        if done.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr[-500:]}")
        return time.perf_counter() - t0
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        for line in proc.stderr:
            if ready in line:
                return time.perf_counter() - t0
        raise SystemExit(f"{' '.join(cmd)}: ended without {ready!r} (exit {proc.wait()})")
    finally:
        proc.terminate()
        proc.wait(30)


def fresh_copy(into: Path) -> Path:
    """The packages under ``into/src`` as a fresh clone has them: no ``__pycache__`` anywhere."""
    src = into / "src"
    for name in PACKAGES:
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return src


def compiler_pids(cache: Path) -> list[int]:
    pids = []
    for lock in cache.glob("vsbench-jit-*.lock"):
        try:
            pids.append(int(lock.read_text().strip()))
        except (OSError, ValueError):
            pass
    return pids


def stop_compilers(cache: Path) -> None:
    """Stop the background compiler(s) working on ``cache`` (each leads its own session: its group goes)."""
    from models.jit import process_alive

    for pid in compiler_pids(cache):
        try:
            os.killpg(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(process_alive(p) for p in compiler_pids(cache)):
        time.sleep(0.2)


def wait_for_stamp(cache: Path, robot: str, t0: float, timeout: float) -> float | None:
    """Seconds from ``t0`` until ``robot``'s ready stamp exists in ``cache`` (None: not within ``timeout``)."""
    while time.perf_counter() - t0 < timeout:
        if any(cache.glob(f"vsbench-jit-{robot}-*.ready")):
            return time.perf_counter() - t0
        time.sleep(0.25)
    return None


def measure(cmd: list[str], robot: str, ready: str | None, repeat: int, compile_timeout: float):
    """Median baseline, cold, compile and warm seconds of ``cmd`` over ``repeat`` fresh installs."""
    base, cold, comp, warm = [], [], [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="vsbench-startup-") as tmp:
            tmp = Path(tmp)
            src = fresh_copy(tmp)
            cache = tmp / "numba-cache"
            env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "VSBENCH_CACHE_DIR": str(tmp / "vsbench-cache"),
                   "PYTHONPATH": str(src)}
            for key in ("VSBENCH_JIT", "VSBENCH_JIT_BACKGROUND"):
                env.pop(key, None)     # the user's defaults
            try:
                base.append(timed([sys.executable, "-c", BASELINE], env, src))
                t0 = time.perf_counter()
                cold.append(timed(cmd, env, src, ready))
                base.append(timed([sys.executable, "-c", BASELINE], env, src))
                ready_s = wait_for_stamp(cache, robot, t0, compile_timeout)
                comp.append(float("nan") if ready_s is None else ready_s)
                stop_compilers(cache)
                warm.append(timed(cmd, env, src, ready))
            finally:
                stop_compilers(cache)
    return tuple(statistics.median(v) for v in (base, cold, comp, warm))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default=None, help="robots / benches whose name contains this")
    ap.add_argument("--compile-timeout", type=float, default=900.0, help="s to wait for the background compiler")
    a = ap.parse_args()
    py = sys.executable
    print(f"load average at start {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores), python {sys.version.split()[0]}")
    rows = [(f"vsbench solve {robot}", [py, "-m", "host.cli.main", "solve", robot, *args], None,
             STAMP_NAME.get(robot, robot)) for robot, args in SOLVES.items()]
    for b in sorted((ROOT / "benches").glob("*.toml")):
        robot = tomllib.loads(b.read_text())["bench"]["robot"]
        rows.append((f"vsbench sim --bench {b.stem} (to ready)",
                     [py, "-m", "host.cli.main", "sim", "--bench", f"benches/{b.name}", "--interface", "virtual",
                      "--channel", f"bench-startup-{os.getpid()}-{b.stem}", "--duration", "5"], "ready", robot))
    print(f"{'first use':60} {'base s':>6} {'cold s':>6} {'compile s':>9} {'warm s':>6} {'cold/base':>9} "
          f"{'warm/base':>9}")
    for label, cmd, ready, robot in rows:
        if a.only and a.only not in label:
            continue
        base, cold, comp, warm = measure(cmd, robot, ready, a.repeat, a.compile_timeout)
        print(f"{label:60} {base:6.2f} {cold:6.2f} {comp:9.1f} {warm:6.2f} {cold / base:9.2f} {warm / base:9.2f}",
              flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
