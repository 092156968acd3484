"""Plots of a run directory (matplotlib Agg): tip trajectory, tensions/pressures, SMA temperatures,
stiffness against the stiffening input.  ``make_plots(run_dir) -> [paths]``; used by ``vsbench run``
and ``vsbench report``.  Reads only signals.csv and summary.json, so a stopped run plots too."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path


def read_signals(path: Path) -> tuple[list[str], dict[str, list[float]]]:
    """Columns (header names) and numeric columns (NaN where empty or not a number)."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            return [], {}
        cols: dict[str, list[float]] = {h: [] for h in header}
        for row in reader:
            if len(row) != len(header):
                continue  # a torn last line of a killed run
            for h, v in zip(header, row):
                try:
                    cols[h].append(float(v))
                except ValueError:
                    cols[h].append(math.nan)
    return header, cols


def _finite_or_zero(v) -> float:
    """An error bar's half-length: 0 where the standard error is missing or not finite (no bar drawn)."""
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else 0.0


def _numeric(values: list[float]) -> bool:
    return any(math.isfinite(v) for v in values)


def make_plots(run_dir: str | Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    header, cols = read_signals(run_dir / "signals.csv") if (run_dir / "signals.csv").exists() else ([], {})
    t = cols.get("t_s", [])
    written: list[Path] = []

    def save(fig, name: str) -> None:
        p = out / name
        fig.tight_layout()
        fig.savefig(p, dpi=100)
        plt.close(fig)
        written.append(p)

    tip = [h for h in header if ".m0." in h and _numeric(cols[h])]
    if tip and t:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        for h in tip:
            a1.plot(t, [v * 1e3 for v in cols[h]], label=h)
        a1.set_xlabel("t (s)"), a1.set_ylabel("tip (mm)"), a1.legend(fontsize=7), a1.set_title("tip trajectory")
        xs = next((h for h in tip if h.endswith(".x[m]")), None)
        zs = next((h for h in tip if h.endswith(".z[m]")), None)
        if xs and zs:
            a2.plot([v * 1e3 for v in cols[xs]], [v * 1e3 for v in cols[zs]])
            a2.set_xlabel("x (mm)"), a2.set_ylabel("z (mm)"), a2.set_title("tip path (x-z)"), a2.axis("equal")
        save(fig, "tip_trajectory.png")
    for suffix, name, title, scale, unit in ((".force[N]", "tensions.png", "tensions (load cells)", 1.0, "N"),
                                             (".pressure[Pa]", "pressures.png", "pressures", 1e-3, "kPa")):
        hs = [h for h in header if h.endswith(suffix) and _numeric(cols[h])]
        if hs and t:
            fig, ax = plt.subplots(figsize=(8, 4))
            for h in hs:
                ax.plot(t, [v * scale for v in cols[h]], label=h.split(".")[0])
            ax.set_xlabel("t (s)"), ax.set_ylabel(unit), ax.set_title(title), ax.legend(fontsize=7)
            save(fig, name)
    temps = [h for h in header if h.endswith(".temperature[degC]") and _numeric(cols[h])]
    if temps and t:
        fig, ax = plt.subplots(figsize=(8, 4))
        for h in temps:
            ax.plot(t, cols[h], label=h.split(".")[0])
        ax.set_xlabel("t (s)"), ax.set_ylabel("degC"), ax.set_title("SMA temperatures"), ax.legend(fontsize=7)
        currents = [h.replace(".temperature[degC]", ".current[A]") for h in temps]
        ax2 = ax.twinx()
        for h in currents:
            if h in cols:
                ax2.plot(t, cols[h], "--", alpha=0.6)
        ax2.set_ylabel("current (A), dashed")
        save(fig, "sma_temperatures.png")
    summary_path = run_dir / "summary.json"
    if summary_path.exists():
        metrics = json.loads(summary_path.read_text()).get("metrics", {})
        tables = {k[len("stiffness_n_per_m_by_"):]: v for k, v in metrics.items()
                  if k.startswith("stiffness_n_per_m_by_") and k != "stiffness_n_per_m_by_step"}
        points = [(var, float(x), y, _finite_or_zero(metrics.get(f"stiffness_se_n_per_m_by_{var}", {}).get(x)))
                  for var, tab in tables.items() for x, y in tab.items() if y is not None and math.isfinite(y)]
        if points:
            fig, ax = plt.subplots(figsize=(6, 4))
            for var in tables:
                xy = sorted((x, y, e) for v, x, y, e in points if v == var)
                ax.errorbar([p[0] for p in xy], [p[1] for p in xy], yerr=[2 * p[2] for p in xy], fmt="o-",
                            capsize=4, label=f"swept: {var} (bars: 2 standard errors)")
            ax.set_xlabel(f"stiffening input: {', '.join(tables)} (sweep value, SI units)")
            ax.set_ylabel("stiffness (N/m)")
            ax.set_title("stiffness against the stiffening input"), ax.legend()
            save(fig, "stiffness.png")
        elif metrics.get("stiffness"):
            recs = metrics["stiffness"]
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.bar([r["name"] for r in recs], [r["stiffness_n_per_m"] for r in recs],
                   yerr=[2 * _finite_or_zero(r.get("stiffness_se_n_per_m")) for r in recs], capsize=4)
            ax.set_ylabel("stiffness (N/m); bars: 2 standard errors"), ax.set_title("stiffness per measurement")
            plt.setp(ax.get_xticklabels(), rotation=30, ha="right", fontsize=7)
            save(fig, "stiffness.png")
    return written
