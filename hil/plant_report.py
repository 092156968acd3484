"""A HIL run's plant fallbacks: the simulator process's failure report merged into the host's run directory.

In HIL the plant runs in ``vsbench sim``, not beside the host, so the host cannot read
``Plant.failure_report()`` as an embedded run does.  The simulator prints the report when it stops
(``firmware_sim.plant.failure_report``); :func:`mark_run` adds it to the run the host recorded, with the same
keys an embedded run has (summary.json ``model_failures``, ``plant_model_failures``, ``plant_fell_back``;
one ``plant_model_failure`` event per logged failure), plus ``plant_report_source = "simulator process"``.
Keys the host wrote itself are never replaced, and nothing is written where the host left no summary.
"""
from __future__ import annotations

import json
from pathlib import Path

from firmware_sim.plant.failure_report import parse_report


def mark_run(out: Path, sim_stderr: str, summary: dict) -> dict | None:
    """Merge the report found in ``sim_stderr`` into ``out``'s summary.json and events.jsonl; returns the
    report (None when the simulator printed none: then ``summary`` gets ``plant_report_source = "missing"``
    so a run without the report is not taken for a clean one)."""
    report = parse_report(sim_stderr)
    path = Path(out) / "summary.json"
    if not summary or not path.exists():
        return report
    if report is None:
        added = {"plant_report_source": "missing"}
    else:
        added = {"model_failures": report["count"],
                 "plant_model_failures": {k: v for k, v in report.items() if k != "first"},
                 "plant_fell_back": report["count"] > 0,
                 "plant_report_source": "simulator process"}
    added = {k: v for k, v in added.items() if k not in summary}
    if not added:
        return report
    summary.update(added)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
    events = Path(out) / "events.jsonl"
    if report is not None and "model_failures" in added and events.exists():
        t_end = summary.get("duration_s")
        with events.open("a", encoding="utf-8") as f:
            for e in report.get("first", []):
                # t: when the host learned of it (the run's end); sim_t_s: the simulator's clock at the failure
                f.write(json.dumps({"t": t_end, "type": "plant_model_failure", "source": "simulator process",
                                    "sim_t_s": e.get("t_s"), "fallback": e.get("fallback"),
                                    "error": e.get("error")}) + "\n")
    return report
