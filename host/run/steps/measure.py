"""Measuring steps: ``measure_stiffness`` (tip deflection under a load) and ``measure_pose`` (the tip)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from host.control.uncertainty import SE_METHOD_STIFFNESS, SE_METHOD_TIP, stiffness_with_se
from host.run.supervision import RunAborted
from host.sequence.registry import StepType
from host.sequence.schema import Ref, StepFields, spec


def tip_average(ctx, tracker, marker: int, seconds: float):
    """(mean tip, fixes, standard error per axis) over ``seconds`` of the tracker's marker: the mean of
    the fresh fixes a host.control.tracker_filter accepts (a fresh, quasi-static filter per window gates
    jumps and outliers), and its standard error by ``host.control.uncertainty.mean_and_se``."""
    from host.control.uncertainty import mean_and_se
    from host.run.tip_tracking import tracker_filter

    smoother = tracker_filter(ctx.bench, 1)
    samples = []
    last_stamp = None
    end = ctx.clock.now() + seconds
    while True:
        pos = tracker.position(marker)
        now = ctx.clock.now()
        stamp = tracker.markers.get(marker, (None,))[0]
        if pos is not None and tracker.marker_age(marker, now) < 0.5 and stamp != last_stamp:
            last_stamp = stamp
            est = smoother.step(now, [pos])
            if est.valid[0] and not est.rejected[0]:
                samples.append([float(v) for v in pos])
        if ctx.clock.now() >= end and len(samples) >= 2:
            break
        if ctx.clock.now() >= end + 1.0:
            raise RunAborted(f"no tracker data for marker {marker} from {tracker.name}")
        yield
    mean, se = mean_and_se(samples)
    return mean, len(samples), se


def _load(ctx, step, force):
    """Apply ``force`` through the operator and wait until it is in place."""
    done = ctx.operator.apply_load(force, None)
    ctx.event("load", force_n=force, step=step.label)
    while not done():
        yield


@dataclass(frozen=True, kw_only=True)
class MeasureStiffnessFields(StepFields):
    force_n: list = spec("vec3", unit="N", lo=-100.0, hi=100.0, help="load applied for the measurement")
    settle_s: float = spec("number", 3.0, "s", 0.0, 600.0)
    average_s: float = spec("number", 0.5, "s", 0.0, 60.0)
    marker: int = spec("int", 0, "", 0, 15)
    axis: str = spec("text", "force", choices=("force", "x", "y", "z"))
    remove_after: bool = spec("bool", True)
    label: str | None = spec("text", None)


class MeasureStiffness(StepType):
    """Tip before and under a load (tracker averages), deflection and stiffness with standard errors."""

    type = "measure_stiffness"
    Fields = MeasureStiffnessFields

    def check(self, f: MeasureStiffnessFields, c) -> None:
        if not c.bench.of_class("tracker"):
            raise c.error("measuring stiffness needs a tracker on the bench")
        if all(v == 0 for v in f.force_n if not isinstance(v, Ref)) and \
                not any(isinstance(v, Ref) for v in f.force_n):
            raise c.error("field force_n: a zero load measures nothing", "force_n")

    def run(self, ctx, step, f: MeasureStiffnessFields, bindings):
        tracker = ctx.tracker()
        force = f.force_n
        before, n0, se0 = yield from tip_average(ctx, tracker, f.marker, f.average_s)
        yield from _load(ctx, step, force)
        yield from ctx.wait(f.settle_s)
        after, n1, se1 = yield from tip_average(ctx, tracker, f.marker, f.average_s)
        if f.remove_after:
            yield from _load(ctx, step, [0.0, 0.0, 0.0])
        deflection = [a - b for a, b in zip(after, before)]
        fmag = math.sqrt(sum(v * v for v in force))
        if f.axis == "force":
            axis = [v / fmag for v in force]
        else:
            axis = [1.0 if a == f.axis else 0.0 for a in "xyz"]
        stiffness, stiffness_se, along, along_se = stiffness_with_se(force, axis, before, se0, after, se1)
        rec = {"label": step.label, "name": f.label or step.name, "bindings": dict(bindings), "force_n": force,
               "tip_before_m": before, "tip_loaded_m": after, "deflection_m": deflection,
               "deflection_along_m": along, "deflection_along_se_m": along_se, "stiffness_n_per_m": stiffness,
               "stiffness_se_n_per_m": stiffness_se, "tip_before_se_m": se0, "tip_loaded_se_m": se1,
               "se_method": SE_METHOD_STIFFNESS, "samples": [n0, n1],
               "inputs": {k: v for k, v in _inputs(ctx).items() if v}}
        ctx.records.measurements.append(rec)
        ctx.event("stiffness", step=step.label, stiffness_n_per_m=stiffness, stiffness_se_n_per_m=stiffness_se,
                  deflection_m=deflection, bindings=dict(bindings))
        return {"stiffness_n_per_m": stiffness, "deflection_m": deflection}


def _inputs(ctx) -> dict:
    """The stiffening inputs in force now: SMA currents, lock states, regulator pressures."""
    proxies = ctx.node.proxies.values()
    return {
        "sma_current_a": {p.entry.role: p.current_a for p in proxies if p.entry.device_class == "sma"},
        "locked": {p.entry.role: p.locked for p in proxies if p.entry.device_class == "lock"},
        "pressure_pa": {p.entry.role: p.pressure_pa for p in proxies if p.entry.device_class == "regulator"},
    }


@dataclass(frozen=True, kw_only=True)
class MeasurePoseFields(StepFields):
    average_s: float = spec("number", 0.5, "s", 0.0, 60.0)
    marker: int = spec("int", 0, "", 0, 15)
    label: str | None = spec("text", None)


class MeasurePose(StepType):
    """The tip (a tracker marker) averaged over ``average_s``, with its standard error."""

    type = "measure_pose"
    Fields = MeasurePoseFields

    def check(self, f: MeasurePoseFields, c) -> None:
        if not c.bench.of_class("tracker"):
            raise c.error("measuring the pose needs a tracker on the bench")

    def run(self, ctx, step, f: MeasurePoseFields, bindings):
        tip, n, se = yield from tip_average(ctx, ctx.tracker(), f.marker, f.average_s)
        rec = {"label": step.label, "name": f.label or step.name, "bindings": dict(bindings), "marker": f.marker,
               "tip_m": tip, "tip_se_m": se, "se_method": SE_METHOD_TIP, "samples": n,
               "load_n": list(getattr(ctx.operator, "load_n", [0.0, 0.0, 0.0]))}
        ctx.records.poses.append(rec)
        ctx.event("pose", step=step.label, tip_m=tip, tip_se_m=se, bindings=dict(bindings))
        return {"tip_m": tip}
