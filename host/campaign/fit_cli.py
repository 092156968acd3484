"""``vsbench campaign fit FIT.toml``: load and check a fit file, fit on Dask, write DIR/fit.json and
DIR/fit_residuals.csv and print the fitted values with their standard errors."""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def run_fit(path: str, args) -> int:
    from host.campaign.fit import fit, load_fit
    from protocol.tomlfile import FileError

    try:
        spec = load_fit(path)
    except FileError as exc:
        print(f"vsbench campaign fit: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("fits") / spec.name
    if (out / "fit.json").exists():
        print(f"vsbench campaign fit: error: {out} already holds a fit (fit.json); choose another --out",
              file=sys.stderr)
        return 2
    from distributed import Client

    from host.campaign.execute import local_cluster

    cluster = None
    if args.scheduler:
        client = Client(args.scheduler, timeout="30s")
    else:
        cluster = local_cluster(args.workers or 2)
        client = Client(cluster)
    try:
        result = fit(spec, client)
    except ValueError as exc:
        print(f"vsbench campaign fit: error: {exc}", file=sys.stderr)
        return 2
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_fit(out, result)
    for p in result["parameters"]:
        print(f"{p['target']} = {p['value']:.6g} +/- {p['std']:.3g}  (initial {p['initial']:g}, "
              f"bounds [{p['lower']:g}, {p['upper']:g}])")
    print(f"fit {result['name']}: {len(result['runs'])} runs, {result['residuals']} residuals, rms "
          f"{result['rms_mm']:.4g} mm, {result['evaluations']} evaluations -> {out}")
    return 0 if result["success"] else 1


def write_fit(out: Path, result: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "fit.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    with open(out / "fit_residuals.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["run", "poses", "rms_mm", "residuals_mm"])
        for r in result["runs"]:
            w.writerow([r["dir"], r["poses"], r["rms_mm"], " ".join(f"{v:.6g}" for v in r["residuals_mm"])])
