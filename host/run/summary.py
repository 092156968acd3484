"""A run's summary: the records steps leave (``Records``), summary.json (``finish``) and its metrics.

``finish`` closes the run's files (signals.csv, events.jsonl, frames.blf) and writes summary.json: what ran,
whether and why it aborted (and at which step), frame and signal counts, every leaf step's record, and the
metrics of the measurements (stiffness tables, tension step responses, eREM lengths, SMA heating, tip
tracking, poses).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from host.run.sma_monitor import sma_metrics
from host.run.stiffness_metrics import stiffness_tables
from host.run.traces import length_metrics, tension_metrics


@dataclass
class Records:
    """What the measuring steps record for the summary's metrics, in run order."""

    measurements: list[dict] = field(default_factory=list)       # measure_stiffness
    poses: list[dict] = field(default_factory=list)              # measure_pose
    tension_responses: list[dict] = field(default_factory=list)  # set_tensions
    length_results: list[dict] = field(default_factory=list)     # set_lengths
    tip_tracks: list[dict] = field(default_factory=list)         # track_tip


def tag(rec: dict) -> str:
    """``name`` plus its sweep bindings, e.g. ``tip-1N current=0.5``."""
    return rec["name"] + "".join(f" {k}={v:g}" for k, v in rec["bindings"].items())


def metrics(records: Records, sma_monitors) -> dict:
    """summary.json ``metrics`` from the run's records and its SMA heatings (``host.run.sma_monitor``)."""
    m: dict = {"stiffness": records.measurements}
    m.update(stiffness_tables(records.measurements, tag))
    m.update(tension_metrics(records.tension_responses))
    m.update(length_metrics(records.length_results))
    m.update(sma_metrics([mon.record() for mon in sma_monitors]))
    if records.tip_tracks:
        m["tip_tracking"] = records.tip_tracks
        ff = [r for r in records.tip_tracks if r["feedforward"]]
        fb = [r for r in records.tip_tracks if not r["feedforward"]]
        if ff:
            m["tip_error_ff_fb_mm"] = ff[0]["tip_error_mm"]
        if fb:
            m["tip_error_fb_only_mm"] = fb[0]["tip_error_mm"]
    if records.poses:
        m["poses"] = records.poses
        m["tip_m_by_step"] = {tag(r): r["tip_m"] for r in records.poses}
        m["tip_se_m_by_step"] = {tag(r): r["tip_se_m"] for r in records.poses}
    return m


def finish(run, aborted: bool, reason: str, step) -> dict:
    """Close the run's files and write summary.json; the summary.  ``run`` is the ``host.run.Runner`` (its
    bench, sequence, node, run directory, cycle counts, step records, step context and ``plant_report``);
    ``step`` the step running at the stop (None: the run stopped while arming)."""
    rundir = run.rundir
    t_end = run.rel()
    rundir.signals.close()
    # an embedded simulator's model plant that failed to solve (set by cmd_run: Plant.failure_report)
    plant = run.plant_report() if getattr(run, "plant_report", None) is not None else None
    for e in (plant or {}).get("first", []):
        rundir.events.write({"t": round(run.rel(e["t_s"]), 6), "type": "plant_model_failure",
                             "fallback": e["fallback"], "error": e["error"]})
    rundir.events.write({"t": round(t_end, 6), "type": "run_end", "aborted": aborted, "reason": reason})
    rundir.events.close()
    rundir.frames.close()
    node, bench = run.node, run.bench
    summary = {
        "sequence": run.sequence.name, "sequence_file": run.sequence.path, "bench": bench.name,
        "robot": bench.robot, "mode": run.mode, "completed": not aborted, "aborted": aborted,
        "reason": reason, "duration_s": round(t_end, 6), "control_rate_hz": bench.control_rate_hz,
        "cycles": run.cycles, "late_cycles": run.late_cycles,
        "frames": rundir.frames.count, "frames_sent": node.frames_sent,
        "frames_received": node.frames_received, "malformed_frames": node.malformed,
        "signals_rows": rundir.signals.rows, "events": rundir.events.count,
        "devices_after_stop": getattr(run, "stopped", {}),
        "steps": run.step_records,
        "metrics": metrics(run.ctx.records, run.ctx.sma_monitors),
    }
    if plant is not None:   # a run whose plant fell back or held is marked: its numbers are not the model's
        summary["model_failures"] = plant["count"]
        summary["plant_model_failures"] = {k: v for k, v in plant.items() if k != "first"}
        summary["plant_fell_back"] = plant["count"] > 0
    if aborted:
        summary["aborted_step"] = ({"label": step.label, "type": step.type, "name": step.name,
                                    "where": step.where} if step is not None else
                                   {"label": None, "type": "arm", "name": "arm", "where": None})
    rundir.write_summary(summary)
    return summary
