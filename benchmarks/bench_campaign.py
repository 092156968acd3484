"""Campaign throughput: the same N embedded runs (a shortened tension-step over seeds) as a plain serial loop in
one process, and on a Dask LocalCluster with 1 and 2 worker processes, side by side (runs per minute), and the
overhead per run that Dask adds (1 worker against the serial loop: task submission, payload, scheduling, the
worker's result).  Every side is warmed first (one run per process, untimed: imports and numba caches), and
cluster start-up is timed on its own.  Medians over --repeat passes.  --main adds one pass of the main job's
Monte Carlo (examples/campaigns/yang-sma-monte-carlo.toml, --samples draws) on 2 workers.

    python benchmarks/bench_campaign.py [--runs 8] [--repeat 3] [--main --samples 4]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SHORT = ROOT / "tests" / "campaign" / "data" / "tension-step-short.toml"


def campaign(tmp: Path, name: str, seeds: list[int]):
    from host.campaign.spec import load_campaign

    p = tmp / f"{name}.toml"
    p.write_text(f'[campaign]\nname = "{name}"\nsequence = "{SHORT}"\nseeds = {seeds}\n', encoding="utf-8")
    return load_campaign(p, version=f"bench-{name}")


def serial(tmp: Path, seeds: list[int]) -> float:
    from host.campaign.worker import run_point

    camp = campaign(tmp, f"serial-{seeds[0]}", seeds)
    out = tmp / f"serial-{seeds[0]}"
    t0 = time.perf_counter()
    for p in camp.points:
        row = run_point(p.payload(), str(out), None, False)
        assert row["status"] == "completed", row
    return time.perf_counter() - t0


def on_dask(client, tmp: Path, seeds: list[int]) -> tuple[float, float]:
    """(wall time of the campaign, the sum of its runs' own times measured inside the workers)."""
    from host.campaign.execute import execute

    camp = campaign(tmp, f"dask-{seeds[0]}", seeds)
    t0 = time.perf_counter()
    outcome = execute(camp, tmp / f"dask-{seeds[0]}", client=client, progress=False, plots=False)
    wall = time.perf_counter() - t0
    assert outcome.ran == len(seeds) and outcome.failed == 0, outcome
    return wall, sum(r["wall_s"] for r in outcome.rows)


def round_trip(client, n: int = 200) -> float:
    """Median submit -> result time of an empty task, s (Dask's own cost per task)."""
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        client.submit(int, k, pure=False).result()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--main", action="store_true", help="also the main job's Monte Carlo on 2 workers")
    ap.add_argument("--samples", type=int, default=4)
    args = ap.parse_args()
    from distributed import Client

    from host.campaign.execute import local_cluster

    n = args.runs
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmpdir:
        tmp = Path(tmpdir)
        serial(tmp, [10_000])                                    # warm this process
        base = 0
        results: dict[str, list[float]] = {"serial": [], "dask-1": [], "dask-2": []}
        inside: list[float] = []        # dask-1: the runs' own time inside the worker
        starts = {}
        clients = {}
        for w in (1, 2):
            t0 = time.perf_counter()
            cluster = local_cluster(w)
            client = Client(cluster)
            starts[w] = time.perf_counter() - t0
            on_dask(client, tmp, [20_000 + 10 * w + k for k in range(w)])     # warm every worker
            clients[w] = (cluster, client)
        for _ in range(args.repeat):
            base += 1000
            results["serial"].append(serial(tmp, [base + k for k in range(n)]))
            for w in (1, 2):
                base += 1000
                wall, own = on_dask(clients[w][1], tmp, [base + k for k in range(n)])
                results[f"dask-{w}"].append(wall)
                if w == 1:
                    inside.append(wall - own)
        empty = round_trip(clients[1][1])
        for cluster, client in clients.values():
            client.close()
            cluster.close()
        med = {k: statistics.median(v) for k, v in results.items()}
        print(f"{n} runs of {SHORT.name} (2.5 s simulated each), median of {args.repeat}:")
        print("| side | wall (s) | runs/min | vs serial |")
        print("|---|---|---|---|")
        for k, v in med.items():
            print(f"| {k} | {v:.2f} | {60 * n / v:.1f} | {med['serial'] / v:.2f}x |")
        print(
            f"Dask overhead per run: (1 worker - serial) / runs {1e3 * (med['dask-1'] - med['serial']) / n:.0f} ms; "
            f"(1-worker wall - the runs' own time in the worker) / runs {1e3 * statistics.median(inside) / n:.0f} ms; "
            f"empty-task round trip {1e3 * empty:.1f} ms"
        )
        print(f"LocalCluster start: 1 worker {starts[1]:.2f} s, 2 workers {starts[2]:.2f} s")
        print(f"all passes: { {k: [round(x, 2) for x in v] for k, v in results.items()} }")
        if args.main:
            from host.campaign.execute import execute
            from host.campaign.spec import load_campaign

            src = (ROOT / "examples" / "campaigns" / "yang-sma-monte-carlo.toml").read_text(encoding="utf-8")
            src = src.replace("samples = 32", f"samples = {args.samples}").replace(
                '"../yang-sma-stiffening.toml"', f'"{ROOT / "examples" / "yang-sma-stiffening.toml"}"')
            (tmp / "mc.toml").write_text(src, encoding="utf-8")
            camp = load_campaign(tmp / "mc.toml", version="bench-mc")
            cluster = local_cluster(2)
            client = Client(cluster)
            t0 = time.perf_counter()
            outcome = execute(camp, tmp / "mc", client=client, progress=False, plots=False)
            wall = time.perf_counter() - t0
            client.close()
            cluster.close()
            ratios = [r.get("stiffness_ratio_by_current[2]") for r in outcome.rows]
            print(f"main job Monte Carlo: {len(outcome.rows)} runs on 2 workers in {wall:.1f} s "
                  f"({60 * len(outcome.rows) / wall:.2f} runs/min); 0 A -> 2 A stiffness ratios {ratios}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
