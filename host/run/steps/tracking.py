"""Tracker steps: ``track_tip`` (closed-loop tip tracking on the tracker) and ``register_tracker`` (the
tracker's frame fitted to the base frame, ``host.run.tracker_registration``)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host.run.supervision import RunAborted
from host.sequence.registry import StepType
from host.sequence.schema import Ref, StepFields, spec
from host.sequence.validate import paired_loadcell


def tip_model(ctx):
    """The rod-driven tip model of this bench (built once per run)."""
    from host.run.tip_tracking import RodDrivenTipModel

    return ctx.state("tip_model", lambda: RodDrivenTipModel(ctx.bench.preset))


@dataclass(frozen=True, kw_only=True)
class TrackTipFields(StepFields):
    tip: list = spec("vec3", unit="m", lo=-3.2, hi=3.2, help="tip target (base frame), held by closed-loop tracking")
    feedforward: bool = spec("bool", True, help="true: model inverse + PID trim on the tracker's tip error; "
                                                "false: the PID trim alone from the home position")
    duration_s: float = spec("number", 6.0, "s", 0.1, 3600.0, help="tracking time; the error is averaged at its end")
    average_s: float = spec("number", 1.0, "s", 0.0, 60.0)
    marker: int = spec("int", 0, "", 0, 15)
    label: str | None = spec("text", None)


class TrackTip(StepType):
    """Hold the tip at a target: feedforward (model inverse) + PID trim on the tracker's smoothed tip,
    or the trim alone (host.run.tip_tracking); the final tip error is averaged over average_s."""

    type = "track_tip"
    Fields = TrackTipFields

    def check(self, f: TrackTipFields, c) -> None:
        from host.sequence.feedforward import TIP_TRACKING

        b = c.bench
        if b.robot not in TIP_TRACKING:
            raise c.error(f"field tip: closed-loop tip tracking is wired for robot(s) {', '.join(TIP_TRACKING)} "
                          f"only, not {b.robot!r}", "tip")
        if any(isinstance(v, Ref) for v in f.tip):
            raise c.error("field tip: a tip target must be literal numbers", "tip")
        if not b.of_class("tracker"):
            raise c.error(f"bench {b.name} has no tracker to close the loop on", "tip")

    def prepare(self, ctx) -> None:
        tip_model(ctx)    # imports and Jacobian solves, which would otherwise stall the loop at the step's start

    def run(self, ctx, step, f: TrackTipFields, bindings):
        from host.run.tip_tracking import RESEND_M, TRACKING_PROCESS_Q, make_tip_controller, tracker_filter

        model = tip_model(ctx)
        motors = [ctx.by_role[r] for r in model.roles]
        lo = max(m.position_limits()[0] for m in motors)
        hi = min(m.position_limits()[1] for m in motors)
        ctl = make_tip_controller(model, f.feedforward, 0.999 * lo, 0.999 * hi)
        target = [float(v) for v in f.tip]
        try:
            ff = yield from ctx.while_cycling(ctl.set_target, target)
        except Exception as exc:
            raise RunAborted(f"{step.describe()} at {step.where}: feedforward: {exc}") from None
        for r in model.roles:
            loadcell = paired_loadcell(ctx.bench, ctx.by_role[r].entry)
            if loadcell is not None:
                ctx.tension_loops.pop(loadcell.role, None)
        ctx.event("tip_tracking", step=step.label, target_m=target, feedforward=f.feedforward,
                  feedforward_m=[float(v) for v in model.full(ff)])
        marker, t_start = f.marker, ctx.clock.now()
        t_avg = t_start + f.duration_s - f.average_s
        sent = [None] * len(motors)
        errors, tips = [], []
        tracker = ctx.tracker()
        smoother = tracker_filter(ctx.bench, 1, TRACKING_PROCESS_Q)
        while ctx.clock.now() < t_start + f.duration_s - 1e-9:
            now = ctx.clock.now()
            pos = tracker.position(marker)
            fresh = pos is not None and tracker.marker_age(marker, now) < 0.5
            est = smoother.step(now, [pos if fresh else (math.nan,) * 3])
            tip = [float(v) for v in est.positions_m[0]] if est.valid[0] else None
            if tip is not None:
                cmd = ctl.step(now, tip)
                full = np.clip(model.full(cmd.setpoints), 0.999 * lo, 0.999 * hi)
                for i, m in enumerate(motors):
                    if sent[i] is None or abs(full[i] - sent[i]) > RESEND_M:
                        m.move_to(float(full[i]))
                        sent[i] = float(full[i])
                if now >= t_avg:
                    tips.append(tip)
                    errors.append(math.dist(tip, target))
            yield
        if not tips:
            raise RunAborted(f"{step.describe()} at {step.where}: no tracker data for marker {marker}")
        mean_tip = [sum(p[i] for p in tips) / len(tips) for i in range(3)]
        rec = {"label": step.label, "name": f.label or step.name, "bindings": dict(bindings),
               "feedforward": f.feedforward, "target_m": target, "tip_m": mean_tip,
               "tip_error_mm": math.dist(mean_tip, target) * 1e3,
               "mean_abs_error_mm": sum(errors) / len(errors) * 1e3,
               "feedforward_m": [float(v) for v in model.full(ff)], "final_setpoints_m": sent}
        ctx.records.tip_tracks.append(rec)
        ctx.event("tip_error", step=step.label, feedforward=f.feedforward, tip_error_mm=rec["tip_error_mm"])
        return {k: rec[k] for k in ("feedforward", "tip_m", "tip_error_mm", "final_setpoints_m")}


@dataclass(frozen=True, kw_only=True)
class RegisterTrackerFields(StepFields):
    using: str = spec("text", "base_markers", choices=("base_markers", "tip_poses"),
                      help="base_markers: the base rigid body's markers against their base-frame positions "
                           "([devices.tracker]); tip_poses: the tip at each pose against the model's tip at the "
                           "measured tensions")
    average_s: float = spec("number", 1.0, "s", 0.05, 60.0, help="markers (or the tip at each pose) averaged over this")
    fit_scale: bool = spec("bool", False, help="fit a scale too (a tracker calibrated in other units)")
    max_residual_m: float = spec("number", 0.002, "m", 1e-6, 0.1, help="abort if any point's residual exceeds this")
    roles: list | None = spec("roles", None, classes=("motor",), help="tip_poses: the motors moved")
    pose_setpoints_m: list | None = spec("numbers", None, "m",
                                         help="tip_poses: one setpoint per role for each pose, pose after pose "
                                              "(>= 3 poses)")
    settle_s: float = spec("number", 0.5, "s", 0.0, 600.0, help="tip_poses: wait at each pose before averaging")
    timeout_s: float = spec("number", 20.0, "s", 0.01, 3600.0, help="tip_poses: to reach each pose")


class RegisterTracker(StepType):
    """Fit the tracker's frame to the base frame and apply it (host.run.tracker_registration)."""

    type = "register_tracker"
    Fields = RegisterTrackerFields

    def check(self, f: RegisterTrackerFields, c) -> None:
        from host.run.tracker_registration import check_register_tracker

        check_register_tracker(c, f)

    def run(self, ctx, step, f: RegisterTrackerFields, bindings):
        from host.run.tracker_registration import register_tracker

        def abort(reason):
            raise RunAborted(reason)
        return (yield from register_tracker(ctx, step, f, abort))
