"""Cold codec load: ``bench.dbc`` built from its layout versus parsed into an empty DBC store, side by side.

    python benchmarks/bench_dbc_load.py [--repeat 7]

Each measurement is a fresh ``python`` process with a new empty ``VSBENCH_CACHE_DIR`` that imports
``protocol.codec`` and constructs the codec (``get_codec()``), timed from process start to the codec's return.
"parsed" is the route before ``protocol.dbc_build`` (``protocol.dbc_file.is_generated_dbc`` forced to False:
cantools parses the text and fills the store, what every cold simulator paid); "built" is today's.  The two
alternate (parsed, built, parsed, ...) so both see the same load; medians and their ratio are printed, with the
load average before and after.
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
PROGRAM = """
import time
t0 = time.perf_counter()
import protocol.dbc_file as dbc_file
if {parsed}:
    dbc_file.is_generated_dbc = lambda path: False
from protocol.codec import get_codec
assert len(get_codec().db.messages) == 706
print(time.perf_counter() - t0)
"""


def one(parsed: bool) -> float:
    """Seconds of one cold codec load in a fresh process (its own timer: interpreter start-up excluded)."""
    with tempfile.TemporaryDirectory(prefix="vsbench-dbc-") as store:
        env = {**os.environ, "VSBENCH_CACHE_DIR": store, "PYTHONDONTWRITEBYTECODE": "1"}
        done = subprocess.run([sys.executable, "-c", PROGRAM.format(parsed=parsed)], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=300)
        if done.returncode != 0:
            raise SystemExit(done.stderr[-800:])
        return float(done.stdout.split()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    t0 = time.time()
    parsed, built = [], []
    for _ in range(a.repeat):
        parsed.append(one(True))
        built.append(one(False))
    p, b = statistics.median(parsed), statistics.median(built)
    print(f"cold codec load, medians of {a.repeat} (load average {load0:.2f} -> {os.getloadavg()[0]:.2f}, "
          f"{time.time() - t0:.0f} s)")
    print(f"  parsed into an empty store  {p:6.3f} s   (min {min(parsed):.3f}, max {max(parsed):.3f})")
    print(f"  built from the layout       {b:6.3f} s   (min {min(built):.3f}, max {max(built):.3f})")
    print(f"  parsed / built              {p / b:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
