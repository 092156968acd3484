"""One-page summary of a campaign directory (DIR/report.md): the spec, the runs by status, each metric's
median and spread, the runs that failed and, per metric, the runs farthest from the median (robust z:
distance / (1.4826 x median absolute deviation))."""
from __future__ import annotations

import json
import math
from pathlib import Path

from host.campaign.results import FIXED_COLUMNS, expand_metrics


class CampaignReportError(ValueError):
    """A directory that is not a (finished or partial) campaign directory."""


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def campaign_page(out: str | Path, worst: int = 8, max_metrics: int = 12) -> str:
    import numpy as np

    from host.campaign.results import read_rows

    out = Path(out)
    try:
        meta = json.loads((out / "campaign.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise CampaignReportError(f"{out / 'campaign.json'}: {exc}") from None
    if not (out / "results.parquet").exists():
        raise CampaignReportError(f"{out / 'results.parquet'}: missing (no run of the campaign has finished)")
    spec = meta.get("spec", {})
    rows = read_rows(out)
    axes = [a["target"] for a in spec.get("vary", [])] + [s["target"] for s in spec.get("sample", [])]
    lines = [f"# Campaign {spec.get('name')}", "",
             f"- sequence {spec.get('sequence')}, bench {spec.get('bench')}, code {spec.get('code_version')}",
             f"- {len(rows)} of {len(meta.get('runs', []))} runs in the table; seeds {spec.get('seeds')}"]
    for a in spec.get("vary", []):
        lines.append(f"- grid axis {a['target']}: {a['values']}")
    for s in spec.get("sample", []):
        params = {k: v for k, v in s.items() if k not in ("target", "distribution", "samples", "seed")}
        lines.append(f"- Monte Carlo axis {s['target']}: {s['distribution']} {params}, {s['samples']} samples, "
                     f"seed {s['seed']}")
    counts: dict[str, int] = {}
    for r in rows:
        counts[r.get("status")] = counts.get(r.get("status"), 0) + 1
    lines.append("- status: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items(), key=lambda x: str(x[0]))))
    bad = [r for r in rows if r.get("status") != "completed"]
    if bad:
        lines += ["", "## Runs that did not complete cleanly", "| run | key | status | reason |", "|---|---|---|---|"]
        lines += [f"| {r['index']} | runs/{r['key']} | {r['status']} | {str(r.get('reason') or '')[:100]} |"
                  for r in bad[:20]]
    skip = set(FIXED_COLUMNS) | set(axes)
    metrics = [m for m in expand_metrics(spec.get("metrics"), {k for r in rows for k in r}) if m not in skip]
    good = [r for r in rows if r.get("status") in ("completed", "plant_fallback")]
    stats, worst_rows = [], []
    for m in metrics[:max_metrics]:
        vals = [(r, r[m]) for r in good if _finite(r.get(m))]
        if not vals:
            continue
        v = np.array([x for _, x in vals])
        med = float(np.median(v))
        mad = 1.4826 * float(np.median(np.abs(v - med)))
        stats.append(f"| {m} | {med:.4g} | {np.percentile(v, 5):.4g} | {np.percentile(v, 95):.4g} | "
                     f"{v.min():.4g} | {v.max():.4g} | {v.size} |")
        scale = mad if mad > 0 else (float(np.std(v)) or 1.0)
        for r, x in vals:
            z = (x - med) / scale
            if abs(z) > 0:
                worst_rows.append((abs(z), m, r, x, z))
    if stats:
        lines += ["", "## Metrics (completed runs)", "| metric | median | 5 % | 95 % | min | max | runs |",
                  "|---|---|---|---|---|---|---|", *stats]
    if worst_rows:
        lines += ["", "## Worst runs (farthest from their metric's median)",
                  "| metric | run | directory | value | robust z | inputs |", "|---|---|---|---|---|---|"]
        for _, m, r, x, z in sorted(worst_rows, key=lambda w: -w[0])[:worst]:
            ax = ", ".join(f"{a}={r.get(a)!r}" for a in axes)
            lines.append(f"| {m} | {r['index']} | runs/{r['key']} | {x:.4g} | {z:+.1f} | seed {r['seed']}"
                         f"{', ' + ax if ax else ''} |")
    plots = sorted((out / "plots").glob("*.png")) if (out / "plots").is_dir() else []
    if plots:
        lines += ["", "## Plots"] + [f"- plots/{p.name}" for p in plots]
    return "\n".join(lines) + "\n"
