"""The ``register_tracker`` step: fit the tracker's frame to the robot's base frame, then use it.

method "base_markers": the base rigid body's labeled markers, averaged over ``average_s`` in the
tracker's frame, are paired with their known base-frame positions (``base_markers_m`` of the tracker's
``[devices.tracker]``) and fitted by least squares (host.trackers.registration: rotation, offset, and the
scale if ``fit_scale``).  The residual of every marker is reported; a residual above ``max_residual_m``
aborts the run (a marker swapped or moved on the plate).  The transform goes to
``tracker_registration.json`` in the run directory and to the tracker proxy, which applies it to every
later pose (marker 0 = tip, 1 = base, in the base frame).
"""
from __future__ import annotations

import json

import numpy as np

from host.trackers.registration import fit_similarity


def register_tracker(runner, step, f, abort):
    """Generator run by the runner (``yield`` once per control cycle); ``abort(reason)`` raises."""
    tracker = runner.node.proxies[runner.bench.of_class("tracker")[0].name]
    known = tracker.config.base_markers_m
    samples: list[np.ndarray] = []
    last = None
    end = runner.clock.now() + f["average_s"]
    while True:
        fr = tracker.last_frame
        raw = tracker.raw_base_markers
        if fr is not None and fr is not last and raw is not None and raw.shape == known.shape \
                and tracker.lost_since is None:
            samples.append(raw.copy())
            last = fr
        now = runner.clock.now()
        if now >= end and samples:
            break
        if now >= end + 1.0:
            abort(f"{step.describe()} at {step.where}: no complete frame of the {len(known)} base markers from "
                  f"{tracker.name} in {f['average_s'] + 1.0:g} s")
        yield
    seen = np.mean(samples, axis=0)
    fit = fit_similarity(known, seen, with_scale=f["fit_scale"])
    record = {"step": step.label, "method": "base_markers", "frames": len(samples), **fit.as_dict(),
              "points_base_m": known.tolist(), "points_tracker_m": seen.tolist()}
    path = runner.rundir.path / "tracker_registration.json"
    path.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    worst = float(np.max(fit.residuals_m))
    runner.event("tracker_registered", step=step.label, device=tracker.name, angle_deg=record["angle_deg"],
                 offset_m=record["tracker_from_base"]["offset_m"], scale=fit.frame.scale,
                 residuals_m=record["residuals_m"], rms_m=fit.rms_m, frames=len(samples))
    if worst > f["max_residual_m"]:
        abort(f"{step.describe()} at {step.where}: registration residual {worst * 1e3:.3f} mm exceeds "
              f"max_residual_m {f['max_residual_m'] * 1e3:g} mm (marker {int(np.argmax(fit.residuals_m))})")
    tracker.set_frame(fit.frame)
    return {"angle_deg": record["angle_deg"], "axis": record["axis"], "offset_m": record["tracker_from_base"]["offset_m"],
            "scale": fit.frame.scale, "residuals_m": record["residuals_m"], "rms_m": fit.rms_m}
