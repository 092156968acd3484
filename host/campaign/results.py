"""A campaign's table: one row per run (axis values, seed, status, metrics), from each run's summary.json,
written to DIR/results.parquet and DIR/results.csv (atomically: a reader never sees half a file).

Metrics of a run: every number at the top of ``summary.json`` ``metrics`` (rise_time_s, overshoot_pct, ...),
each stiffness table ``stiffness_n_per_m_by_<var>`` as ``stiffness_n_per_m_by_<var>[<value>]`` and its ratio to
the table's first value as ``stiffness_ratio_by_<var>[<value>]`` (the 0 A -> 2 A stiffness ratio of the SMA
sequence is ``stiffness_ratio_by_current[2]``), each measured tip pose as ``tip_m_by_step[<step>].x|y|z``,
and the run's own ``duration_s``, ``frames`` and ``late_cycles``.
"""
from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

ROW_FILE = "campaign_row.json"
STATUSES = ("completed", "plant_fallback", "aborted", "error", "lost")
FIXED_COLUMNS = ("index", "key", "seed", "sample", "status", "reason", "wall_s", "plant_model_failures")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def run_metrics(summary: dict) -> dict:
    """Metric name -> number of one run's summary.json."""
    out = {}
    for k in ("duration_s", "frames", "late_cycles"):
        if _number(summary.get(k)):
            out[k] = float(summary[k])
    m = summary.get("metrics") or {}
    for k, v in m.items():
        if _number(v):
            out[k] = float(v)
        elif k.startswith("stiffness_n_per_m_by_") and k != "stiffness_n_per_m_by_step" and isinstance(v, dict):
            var = k[len("stiffness_n_per_m_by_"):]
            items = [(x, y) for x, y in v.items() if _number(y)]
            for x, y in items:
                out[f"{k}[{x}]"] = float(y)
            if items and items[0][1] != 0:
                for x, y in items:
                    out[f"stiffness_ratio_by_{var}[{x}]"] = float(y) / float(items[0][1])
        elif k == "tip_m_by_step" and isinstance(v, dict):
            for step, xyz in v.items():
                if isinstance(xyz, list) and len(xyz) == 3 and all(_number(c) for c in xyz):
                    for axis, c in zip("xyz", xyz):
                        out[f"tip_m_by_step[{step}].{axis}"] = float(c)
    return out


def select_metrics(metrics: dict, chosen: tuple | None) -> dict:
    """The chosen metrics (a name ending in ``*`` chooses every metric with that prefix); all if None."""
    if not chosen:
        return metrics
    out = {}
    for name in chosen:
        if name.endswith("*"):
            out.update({k: v for k, v in metrics.items() if k.startswith(name[:-1])})
        else:
            out[name] = metrics.get(name, math.nan)
    return out


def expand_metrics(chosen, available) -> list[str]:
    """The metric names ``chosen`` stands for among ``available`` (``prefix*`` expanded; all if None)."""
    available = sorted(available)
    if not chosen:
        return available
    out: list[str] = []
    for name in chosen:
        hits = [m for m in available if m.startswith(name[:-1])] if name.endswith("*") else [name]
        out += [m for m in hits if m not in out]
    return out


def columns(rows: list[dict], axes: list[str]) -> list[str]:
    seen = set(FIXED_COLUMNS) | set(axes)
    metric_cols = sorted({k for r in rows for k in r if k not in seen})
    return [*FIXED_COLUMNS[:4], *axes, *FIXED_COLUMNS[4:], *metric_cols]


def write_tables(out: Path, rows: list[dict], axes: list[str]) -> None:
    """DIR/results.parquet and DIR/results.csv, rows sorted by run index."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["index"])
    cols = columns(rows, axes)
    table = {c: [r.get(c) for r in rows] for c in cols}
    arrays = {}
    for c, vals in table.items():
        present = [v for v in vals if v is not None]
        if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present) \
                and c not in ("index", "seed", "sample"):
            arrays[c] = pa.array([math.nan if v is None else float(v) for v in vals], pa.float64())
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            arrays[c] = pa.array(vals, pa.int64())
        elif present and all(isinstance(v, bool) for v in present):
            arrays[c] = pa.array(vals, pa.bool_())
        else:
            arrays[c] = pa.array([None if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in vals],
                                 pa.string())
    tmp = out / "results.parquet.tmp"
    pq.write_table(pa.table(arrays), tmp)
    os.replace(tmp, out / "results.parquet")
    tmp = out / "results.csv.tmp"
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    os.replace(tmp, out / "results.csv")


def read_rows(out: Path) -> list[dict]:
    """The rows of DIR/results.parquet (NaN metrics as NaN, missing axis values as None)."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out) / "results.parquet").to_pylist()
