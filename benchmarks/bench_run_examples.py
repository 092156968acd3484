"""Every example on the embedded simulator (``vsbench run``, simulated clock), the stepping of before and
the event stepping side by side in one process.

    python benchmarks/bench_run_examples.py [--repeat 3] [--only yang-sma-stiffening]

"old" is ``VSBENCH_SIM_STEPPING=substep``: every device ticked on every 1 ms substep, host and simulator on
two python-can ``virtual`` buses (a deepcopy per frame); "new" is the default: event stepping on
``firmware_sim.link`` (a device ticked only when its tick can act; a DC drive at rest or stalled and an SMA
driver with a settled current asleep, the substeps they slept through covered in closed form).  Both run
the same commit (the codec's bit packing, its payload caches and the plant's reuse of an unchanged
equilibrium serve both), each example once untimed first (imports, numba caches), then ``--repeat`` rounds
in alternating order; medians.  Wall time moves with the machine's load, process CPU time much less: both
are printed, with the load average.  "metrics" is the largest relative difference of any number in
summary.json's metrics between the two steppings (goal: within 1 %); "signals" says whether signals.csv is
byte for byte the same as the old stepping's; "logs" whether the new stepping's runs gave identical
signals.csv, events.jsonl and frames.blf (needs ``--repeat`` >= 2: the same seed, the same logs).

``--baseline-ref REF`` (e.g. the commit before the speed work) also runs every example on the sources of
that commit, extracted with ``git archive`` into a temporary directory, in a child process of its own
(one untimed run, then ``--repeat`` timed runs, medians), and prints this commit's event stepping against
it: the ratio a user sees between the two versions, shared costs included.  Its metrics are printed as
the largest difference against this commit's but not held to 1 %: physics changed between the versions
(the ratio of steppings above is the like-for-like check).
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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

MODES = ("substep", "event")
MAIN_JOB = "yang-sma-stiffening"
LOGS = ("signals.csv", "events.jsonl", "frames.blf")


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
            logs = tuple(hashlib.sha256(Path(f"{tmp}/run/{name}").read_bytes()).hexdigest() for name in LOGS)
    finally:
        os.environ.pop("VSBENCH_SIM_STEPPING", None)
    if code != 0:
        raise SystemExit(f"{path.name} ({stepping}): exit {code}: {summary['reason']}")
    return {"wall": wall, "cpu": cpu, "summary": summary, "signals": digest, "logs": logs}


BASELINE_DRIVER = r"""
import contextlib, io, json, os, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, os.getcwd())
from host.cli.main import main
example, repeat = sys.argv[1], int(sys.argv[2])
out = []
for i in range(1 + repeat):
    with tempfile.TemporaryDirectory() as tmp:
        w0, c0 = time.perf_counter(), time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(["run", example, "--out", f"{tmp}/run", "--quiet", "--no-plots"])
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        if code != 0:
            raise SystemExit(f"{example}: exit {code}")
        summary = json.loads(Path(f"{tmp}/run/summary.json").read_text())
    if i:
        out.append({"wall": wall, "cpu": cpu, "summary": summary})
print(json.dumps(out))
"""


def extract_tree(ref: str, into: Path) -> Path:
    """The sources of git ``ref`` of this repository, written under ``into`` (``git archive``)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", ref], capture_output=True)
    if archive.returncode != 0:
        raise SystemExit(f"--baseline-ref {ref}: {archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into


def run_in_tree(tree: Path, example: str, repeat: int) -> list[dict]:
    """``--repeat`` timed in-process runs (after one untimed) of ``example`` on the sources in ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), VSBENCH_JIT="numba")
    env.pop("VSBENCH_SIM_STEPPING", None)
    proc = subprocess.run([sys.executable, "-c", BASELINE_DRIVER, example, str(repeat)], cwd=tree, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"baseline {example}: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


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


def max_relative_difference(a: dict, b: dict) -> tuple[float, str]:
    """Largest |a - b| / max(|b|, 1e-9) over the metrics of two summaries, and its metric's path (inf if
    their keys differ)."""
    na, nb = numbers(a.get("metrics", {})), numbers(b.get("metrics", {}))
    if na.keys() != nb.keys():
        return float("inf"), "keys differ"
    worst, where = 0.0, ""
    for k, vb in nb.items():
        va = na[k]
        if va != va and vb != vb:
            continue
        d = abs(va - vb) / max(abs(vb), 1e-9)
        if d > worst:
            worst, where = d, k
    return worst, where


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default=None, help="examples whose name contains this")
    ap.add_argument("--baseline-ref", default=None, help="also run every example on this git commit's sources")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="vsbench-baseline-") as tmp:
        tree = extract_tree(a.baseline_ref, Path(tmp)) if a.baseline_ref else None
        return compare(a, tree)


def compare(a, tree: Path | None) -> int:
    """The side-by-side table (and, with ``tree``, the versions' table after it)."""
    examples = [p for p in sorted((ROOT / "examples").glob("*.toml")) if not a.only or a.only in p.stem]
    print(f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}; load average at start {os.getloadavg()[0]:.2f}")
    print(f"{'example':30} {'sim s':>6} {'old wall':>9} {'new wall':>9} {'ratio':>6} {'old cpu':>8} {'new cpu':>8} "
          f"{'ratio':>6} {'x real':>7} {'metrics':>8} signals logs")
    ratios, diffs, worst_at, versions = {}, {}, {}, {}
    for path in examples:
        run_example(path, "event")                           # untimed: imports, numba caches, DBC
        runs: dict[str, list] = {m: [] for m in MODES}
        for r in range(a.repeat):
            for mode in (MODES if r % 2 == 0 else MODES[::-1]):
                runs[mode].append(run_example(path, mode))
        med = {m: {k: statistics.median(x[k] for x in runs[m]) for k in ("wall", "cpu")} for m in MODES}
        old, new = runs["substep"][0], runs["event"][0]
        diff, worst_at[path.stem] = max_relative_difference(new["summary"], old["summary"])
        diffs[path.stem] = diff
        same = all(x["signals"] == old["signals"] for m in MODES for x in runs[m])
        logs = ("-" if a.repeat < 2 else
                "same" if all(x["logs"] == new["logs"] for x in runs["event"]) else "DIFFERENT")
        sim_s = new["summary"]["duration_s"]
        ratios[path.stem] = (med["substep"]["wall"] / med["event"]["wall"], med["substep"]["cpu"] / med["event"]["cpu"])
        print(f"{path.stem:30} {sim_s:6.1f} {med['substep']['wall']:9.2f} {med['event']['wall']:9.2f} "
              f"{ratios[path.stem][0]:6.2f} {med['substep']['cpu']:8.2f} {med['event']['cpu']:8.2f} "
              f"{ratios[path.stem][1]:6.2f} {sim_s / med['event']['wall']:7.1f} {diff:8.1e} "
              f"{'same' if same else 'DIFFERENT':9} {logs}", flush=True)
        if tree is not None:
            base = run_in_tree(tree, f"examples/{path.name}", a.repeat)
            bmed = {k: statistics.median(x[k] for x in base) for k in ("wall", "cpu")}
            bmed["sim_s"] = base[0]["summary"]["duration_s"]
            versions[path.stem] = (bmed, dict(med["event"], sim_s=sim_s),
                                   max_relative_difference(new["summary"], base[0]["summary"])[0])
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    if ratios:
        wall, cpu = [r[0] for r in ratios.values()], [r[1] for r in ratios.values()]
        print(f"ratio old / new: wall {min(wall):.2f}-{max(wall):.2f}, CPU {min(cpu):.2f}-{max(cpu):.2f}")
        for name, d in diffs.items():
            print(f"metrics {name}: largest relative difference {d:.1e}"
                  + (f" ({worst_at[name]})" if d else "") + (" within 1 %" if d <= 0.01 else " OUTSIDE 1 %"))
    if versions:
        print(f"\nthis commit (event stepping) against {a.baseline_ref} (its own stepping), same examples, medians:")
        print(f"{'example':30} {'base wall':>9} {'new wall':>9} {'ratio':>6} {'base cpu':>8} {'new cpu':>8} "
              f"{'ratio':>6} {'metrics':>8}")
        for name, (b, n, d) in versions.items():
            if abs(b["sim_s"] - n["sim_s"]) > 0.01 * n["sim_s"]:
                print(f"{name:30} not comparable: the example changed ({b['sim_s']:.1f} s simulated there, "
                      f"{n['sim_s']:.1f} s here)")
                continue
            print(f"{name:30} {b['wall']:9.2f} {n['wall']:9.2f} {b['wall'] / n['wall']:6.2f} {b['cpu']:8.2f} "
                  f"{n['cpu']:8.2f} {b['cpu'] / n['cpu']:6.2f} {d:8.1e}")
        if MAIN_JOB in versions:
            b, n, _ = versions[MAIN_JOB]
            w, c = b["wall"] / n["wall"], b["cpu"] / n["cpu"]
            print(f"main job {MAIN_JOB} against {a.baseline_ref}: wall {w:.2f}, CPU {c:.2f} "
                  f"(goal >= 5: {'met' if min(w, c) >= 5 else 'NOT met'})")
    if MAIN_JOB in ratios:
        w, c = ratios[MAIN_JOB]
        print(f"main job {MAIN_JOB}: wall old / new {w:.2f}, CPU old / new {c:.2f} "
              f"(goal >= 5: {'met' if min(w, c) >= 5 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
