"""The ``register_tracker`` step: fit the tracker's frame to the robot's base frame, then use it.

using "base_markers": the base rigid body's labeled markers, averaged over ``average_s`` in the tracker's
frame, are paired with their known base-frame positions (``base_markers_m`` of the tracker's
``[devices.tracker]``).

using "tip_poses": the robot moves through the poses of ``pose_setpoints_m`` (one setpoint per motor of
``roles``, pose after pose); at each, once there and ``settle_s`` later, the tip is averaged over
``average_s`` in the tracker's frame and paired with the model's tip at the tensions the load cells measure
then (``models.tendon`` for a tendon robot: the same statics the bench's model is validated with).  The
robot stays at the last pose.

Either way the pairs are fitted by least squares (host.trackers.registration: rotation, offset, and the
scale if ``fit_scale``), the residual of every point is reported, a residual above ``max_residual_m``
aborts the run (a marker swapped or moved, a pose the model does not reach), the transform goes to
``tracker_registration.json`` in the run directory and to the tracker proxy, which applies it to every
later pose (marker 0 = tip, 1 = base, in the base frame).
"""
from __future__ import annotations

import json

import numpy as np

from host.trackers.registration import fit_similarity

MODEL_ROBOTS = ("tendon",)      # robots whose tip the host can compute from measured tensions


def check_register_tracker(c, fields) -> None:
    """Validation of a register_tracker step (``c``: the validator's ``StepCheck``, for its file:line errors)."""
    bench = c.bench
    trackers = bench.of_class("tracker")
    if not trackers or trackers[0].on_bus:
        raise c.error("registering needs a host-side tracker (driver natnet, ndi or qtm)")
    if fields["using"] == "base_markers":
        if "base_markers_m" not in trackers[0].tracker:
            raise c.error("using base_markers needs base_markers_m in the tracker's [devices.tracker]", "using")
        return
    if bench.robot not in MODEL_ROBOTS:
        raise c.error(f"using tip_poses needs the model's tip from measured tensions: robot(s) "
                      f"{', '.join(MODEL_ROBOTS)} only, not {bench.robot!r}", "using")
    roles, flat = fields["roles"], fields["pose_setpoints_m"]
    if not roles or not flat:
        raise c.error("using tip_poses needs roles and pose_setpoints_m")
    if len(flat) % len(roles) or len(flat) // len(roles) < 3:
        raise c.error(f"field pose_setpoints_m: {len(flat)} values are not 3 or more poses of {len(roles)} "
                      f"setpoints (one per role)", "pose_setpoints_m")
    from host.sequence.validate import device_param, find_device, paired_loadcell

    for i, value in enumerate(flat):
        entry = find_device(bench, roles[i % len(roles)])
        lo, hi = device_param(bench, entry, "position_min"), device_param(bench, entry, "position_max")
        if not lo <= value <= hi:
            raise c.error(f"field pose_setpoints_m[{i}]: {value:g} m for {entry.role} outside [{lo:g}, {hi:g}] m",
                          "pose_setpoints_m")
    for d in bench.of_class("motor"):
        if d.role.startswith("tendon:") and paired_loadcell(bench, d) is None:
            raise c.error(f"using tip_poses: tendon {d.role} has no load cell to measure its tension")


def register_tracker(runner, step, f, abort):
    """Generator run by the step (``yield`` once per control cycle); ``runner``: its
    ``host.run.steps.context.StepContext``; ``abort(reason)`` raises."""
    tracker = runner.node.proxies[runner.bench.of_class("tracker")[0].name]
    if f["using"] == "base_markers":
        known = tracker.config.base_markers_m
        seen, frames = yield from _average(runner, step, f, abort, tracker, lambda: tracker.raw_base_markers,
                                           known.shape, f"the {len(known)} base markers")
        pairs, detail = (known, seen), {"frames": frames}
    else:
        pairs, detail = yield from _tip_poses(runner, step, f, abort, tracker)
    fit = fit_similarity(*pairs, with_scale=f["fit_scale"])
    record = {"step": step.label, "using": f["using"], **detail, **fit.as_dict(),
              "points_base_m": np.asarray(pairs[0]).tolist(), "points_tracker_m": np.asarray(pairs[1]).tolist()}
    path = runner.rundir.path / "tracker_registration.json"
    path.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    worst = float(np.max(fit.residuals_m))
    runner.event("tracker_registered", step=step.label, device=tracker.name, using=f["using"],
                 angle_deg=record["angle_deg"], offset_m=record["tracker_from_base"]["offset_m"],
                 scale=fit.frame.scale, residuals_m=record["residuals_m"], rms_m=fit.rms_m)
    if worst > f["max_residual_m"]:
        abort(f"{step.describe()} at {step.where}: registration residual {worst * 1e3:.3f} mm exceeds "
              f"max_residual_m {f['max_residual_m'] * 1e3:g} mm (point {int(np.argmax(fit.residuals_m))})")
    tracker.set_frame(fit.frame)
    return {
        "angle_deg": record["angle_deg"],
        "axis": record["axis"],
        "offset_m": record["tracker_from_base"]["offset_m"],
        "scale": fit.frame.scale,
        "residuals_m": record["residuals_m"],
        "rms_m": fit.rms_m,
    }


def _average(runner, step, f, abort, tracker, read, shape, what: str):
    """Mean of ``read()`` over ``average_s`` of fresh frames (one sample per frame); (mean, frames)."""
    samples: list[np.ndarray] = []
    last = None
    end = runner.clock.now() + f["average_s"]
    while True:
        fr, value = tracker.last_frame, read()
        if fr is not None and fr is not last and value is not None and np.shape(value) == tuple(shape) \
                and tracker.lost_since is None:
            samples.append(np.array(value, float))
            last = fr
        now = runner.clock.now()
        if now >= end and samples:
            return np.mean(samples, axis=0), len(samples)
        if now >= end + 1.0:
            abort(f"{step.describe()} at {step.where}: no frame with {what} from {tracker.name} in "
                  f"{f['average_s'] + 1.0:g} s")
        yield


def _tip_poses(runner, step, f, abort, tracker):
    from host.sequence.validate import paired_loadcell
    from models.tendon import WarmTendonSolver, preset

    robot = preset(runner.bench.preset)
    model = WarmTendonSolver(robot)
    loadcells = [runner.by_role[f"tension:{i + 1}"] for i in range(len(robot.tendons))]
    roles = f["roles"]
    motors = [runner.by_role[r] for r in roles]
    for m in motors:
        lc = paired_loadcell(runner.bench, m.entry)
        if lc is not None:
            runner.tension_loops.pop(lc.role, None)       # a pose is a position: no tension loop fights it
    flat = f["pose_setpoints_m"]
    poses = [flat[i:i + len(roles)] for i in range(0, len(flat), len(roles))]
    model_tips, seen_tips, tensions_used = [], [], []
    for k, pose in enumerate(poses):
        for m, sp in zip(motors, pose):
            m.move_to(sp)
        yield from runner.wait_until(
            lambda pose=pose: all(m.position is not None and abs(m.position - sp) <= 5e-4
                                  for m, sp in zip(motors, pose)), f["timeout_s"], step,
            lambda pose=pose, k=k: f"pose {k}: " + ", ".join(f"{m.name} at {m.position} m (target {sp:g})"
                                                             for m, sp in zip(motors, pose)))
        yield from runner.wait(f["settle_s"])
        seen, _ = yield from _average(runner, step, f, abort, tracker, lambda: tracker.raw_tip, (3,),
                                      f"the tip at pose {k}")
        tensions = [max(0.0, lc.force_n or 0.0) for lc in loadcells]
        load = tuple(float(v) for v in getattr(runner.operator, "load_n", (0.0, 0.0, 0.0)))
        sol = yield from runner.while_cycling(model.solve, tensions, load)
        if not sol.converged:
            abort(f"{step.describe()} at {step.where}: the model did not converge at pose {k} "
                  f"(tensions {tensions} N): {sol.message}")
        model_tips.append(np.asarray(sol.tip_position, float))
        seen_tips.append(seen)
        tensions_used.append(tensions)
        runner.event("registration_pose", step=step.label, pose=k, setpoints_m=list(pose), tensions_n=tensions,
                     model_tip_m=model_tips[-1].tolist(), tracker_tip_m=seen.tolist())
    base = np.array(model_tips)
    if np.linalg.matrix_rank(base - base.mean(axis=0), tol=1e-5) < 2:
        abort(f"{step.describe()} at {step.where}: the model's tips of the {len(poses)} poses lie on a line "
              f"(within 10 um): choose poses that bend the tip in two directions")
    return (base, np.array(seen_tips)), {"poses": len(poses), "tensions_n": tensions_used}
