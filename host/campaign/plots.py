"""DIR/plots/ of a campaign: each metric against each grid axis (median over seeds and samples, the
25-75 % band and the min-max range) and, with Monte Carlo axes, each metric's histogram over the samples
and its scatter against every sampled parameter."""
from __future__ import annotations

import math
import re
from pathlib import Path

from host.campaign.results import FIXED_COLUMNS, expand_metrics, read_rows

MAX_METRICS = 16       # plotted per campaign (the table holds them all): the first ones of campaign.metrics


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")[:80]


def plotted_metrics(rows: list[dict], axes: list[str], chosen) -> list[str]:
    skip = set(FIXED_COLUMNS) | set(axes)
    names = [m for m in expand_metrics(chosen, {k for r in rows for k in r}) if m not in skip]
    varied = [m for m in names if len({r.get(m) for r in rows if _finite(r.get(m))}) > 1]
    return varied[:MAX_METRICS]


def make_campaign_plots(out: str | Path, spec: dict) -> list[Path]:
    """Write the plots of campaign directory ``out``; ``spec``: the campaign's resolved spec (campaign.json)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out = Path(out)
    rows = [r for r in read_rows(out) if r.get("status") in ("completed", "plant_fallback")]
    grid = [a["target"] for a in spec.get("vary", [])]
    sampled = [s["target"] for s in spec.get("sample", [])]
    metrics = plotted_metrics(rows, grid + sampled, spec.get("metrics"))
    name = spec.get("name", "")
    pdir = out / "plots"
    pdir.mkdir(exist_ok=True)
    written = []
    for axis in grid:
        xs = sorted({r[axis] for r in rows if _finite(r.get(axis))})
        if len(xs) < 2:       # one value: nothing to plot against
            continue
        for m in metrics:
            stats = []
            for x in xs:
                v = np.array([r[m] for r in rows if r.get(axis) == x and _finite(r.get(m))])
                if v.size:
                    stats.append((x, np.median(v), *np.percentile(v, [25, 75]), v.min(), v.max(), v.size))
            if not stats:
                continue
            s = np.array(stats)
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.fill_between(s[:, 0], s[:, 4], s[:, 5], alpha=0.15, label="min-max")
            ax.fill_between(s[:, 0], s[:, 2], s[:, 3], alpha=0.35, label="25-75 %")
            ax.plot(s[:, 0], s[:, 1], "o-", label="median")
            ax.set_xlabel(axis)
            ax.set_ylabel(m)
            ax.set_title(f"{name}: {m} (n = {int(s[:, 6].sum())} runs)", fontsize=9)
            ax.legend(fontsize=8)
            fig.tight_layout()
            p = pdir / f"{_slug(m)}__vs__{_slug(axis)}.png"
            fig.savefig(p, dpi=90)
            plt.close(fig)
            written.append(p)
    if sampled:
        for m in metrics:
            v = np.array([r[m] for r in rows if _finite(r.get(m))])
            if v.size < 2:
                continue
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.hist(v, bins=max(5, min(40, int(math.sqrt(v.size)) * 2)))
            ax.axvline(float(np.median(v)), color="k", ls="--", label=f"median {np.median(v):.4g}")
            ax.set_xlabel(m)
            ax.set_ylabel("runs")
            ax.set_title(f"{name}: {m} over {', '.join(sampled)}", fontsize=8)
            ax.legend(fontsize=8)
            fig.tight_layout()
            p = pdir / f"hist__{_slug(m)}.png"
            fig.savefig(p, dpi=90)
            plt.close(fig)
            written.append(p)
            for axis in sampled:
                pts = [(r[axis], r[m]) for r in rows if _finite(r.get(axis)) and _finite(r.get(m))]
                if len(pts) < 2:
                    continue
                fig, ax = plt.subplots(figsize=(6, 4))
                ax.plot([x for x, _ in pts], [y for _, y in pts], ".", alpha=0.7)
                ax.set_xlabel(axis)
                ax.set_ylabel(m)
                ax.set_title(f"{name}: {m} against the sampled {axis}", fontsize=8)
                fig.tight_layout()
                p = pdir / f"{_slug(m)}__vs__{_slug(axis)}.png"
                fig.savefig(p, dpi=90)
                plt.close(fig)
                written.append(p)
    return written
