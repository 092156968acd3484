"""Every example on the embedded simulator (``vsbench run``, simulated clock), the stepping of before and
the event stepping side by side in one process.

    python benchmarks/bench_run_examples.py [--repeat 3] [--only yang-sma-stiffening]

"old" is ``VSBENCH_SIM_STEPPING=substep``: every device ticked on every 1 ms substep, host and simulator on
two python-can ``virtual`` buses (a deepcopy per frame); "new" is the default: event stepping on
``firmware_sim.link``.  Both run the same commit (the codec's bit packing and every other change serve
both), each example once untimed first (imports, numba caches), then ``--repeat`` rounds in alternating
order; medians.  Wall time moves with the machine's load, process CPU time much less: both are printed,
with the load average.  "metrics" is the largest relative difference of any number in summary.json's
metrics between the two steppings; "signals" says whether signals.csv is byte for byte the same.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

MODES = ("substep", "event")


def run_example(path: Path, stepping: str) -> dict:
    """One ``vsbench run`` in this process: wall s, CPU s, the summary and a digest of signals.csv."""
    from host.cli.main import main

    os.environ["VSBENCH_SIM_STEPPING"] = stepping
    try:
        with tempfile.TemporaryDirectory() as tmp:
            w0, c0 = time.perf_counter(), time.process_time()
            with contextlib.redirect_stdout(io.StringIO()):
                code = main(["run", str(path), "--out", f"{tmp}/run", "--quiet", "--no-plots"])
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            summary = json.loads(Path(f"{tmp}/run/summary.json").read_text())
            digest = hashlib.sha256(Path(f"{tmp}/run/signals.csv").read_bytes()).hexdigest()
    finally:
        os.environ.pop("VSBENCH_SIM_STEPPING", None)
    if code != 0:
        raise SystemExit(f"{path.name} ({stepping}): exit {code}: {summary['reason']}")
    return {"wall": wall, "cpu": cpu, "summary": summary, "signals": digest}


def numbers(tree, prefix: str = "") -> dict[str, float]:
    """Every number in a JSON tree by its path."""
    out: dict[str, float] = {}
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.update(numbers(v, f"{prefix}/{k}"))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.update(numbers(v, f"{prefix}[{i}]"))
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        out[prefix] = float(tree)
    return out


def max_relative_difference(a: dict, b: dict) -> float:
    """Largest |a - b| / max(|b|, 1e-9) over the metrics of two summaries (inf if their keys differ)."""
    na, nb = numbers(a.get("metrics", {})), numbers(b.get("metrics", {}))
    if na.keys() != nb.keys():
        return float("inf")
    worst = 0.0
    for k, vb in nb.items():
        va = na[k]
        if va != va and vb != vb:
            continue
        worst = max(worst, abs(va - vb) / max(abs(vb), 1e-9))
    return worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default=None, help="examples whose name contains this")
    a = ap.parse_args()
    examples = [p for p in sorted((ROOT / "examples").glob("*.toml")) if not a.only or a.only in p.stem]
    print(f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}; load average at start {os.getloadavg()[0]:.2f}")
    print(f"{'example':30} {'sim s':>6} {'old wall':>9} {'new wall':>9} {'ratio':>6} {'old cpu':>8} {'new cpu':>8} "
          f"{'ratio':>6} {'x real':>7} {'metrics':>8} signals")
    ratios = {}
    for path in examples:
        run_example(path, "event")                           # untimed: imports, numba caches, DBC
        runs: dict[str, list] = {m: [] for m in MODES}
        for r in range(a.repeat):
            for mode in (MODES if r % 2 == 0 else MODES[::-1]):
                runs[mode].append(run_example(path, mode))
        med = {m: {k: statistics.median(x[k] for x in runs[m]) for k in ("wall", "cpu")} for m in MODES}
        old, new = runs["substep"][0], runs["event"][0]
        diff = max_relative_difference(new["summary"], old["summary"])
        same = all(x["signals"] == old["signals"] for m in MODES for x in runs[m])
        sim_s = new["summary"]["duration_s"]
        ratios[path.stem] = (med["substep"]["wall"] / med["event"]["wall"], med["substep"]["cpu"] / med["event"]["cpu"])
        print(f"{path.stem:30} {sim_s:6.1f} {med['substep']['wall']:9.2f} {med['event']['wall']:9.2f} "
              f"{ratios[path.stem][0]:6.2f} {med['substep']['cpu']:8.2f} {med['event']['cpu']:8.2f} "
              f"{ratios[path.stem][1]:6.2f} {sim_s / med['event']['wall']:7.1f} {diff:8.1e} "
              f"{'same' if same else 'DIFFERENT'}", flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    if ratios:
        wall, cpu = [r[0] for r in ratios.values()], [r[1] for r in ratios.values()]
        print(f"ratio old / new: wall {min(wall):.2f}-{max(wall):.2f}, CPU {min(cpu):.2f}-{max(cpu):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
