"""Motion steps: ``move`` (actuator setpoints, or a tip target through the model inverse)."""
from __future__ import annotations

from dataclasses import dataclass, replace

from host.sequence.registry import StepType
from host.sequence.schema import Ref, StepFields, derived, spec
from host.sequence.validate import paired_loadcell


@dataclass(frozen=True, kw_only=True)
class MoveFields(StepFields):
    setpoints: dict | None = spec("role_table", None, "m", classes=("motor",), limit="motor_position",
                                  help="actuator setpoints: motor role -> slider/carriage position")
    tip: list | None = spec("vec3", None, "m", -3.2, 3.2, help="tip target through the model inverse")
    tolerance_m: float = spec("number", 5e-4, "m", 1e-6, 0.01)
    timeout_s: float = spec("number", 20.0, "s", 0.01, 3600.0)
    settle_s: float = spec("number", 0.0, "s", 0.0, 3600.0)
    tip_setpoints: dict | None = derived("tip: motor role -> setpoint found by the model inverse at validation")
    tip_inverse: dict | None = derived("tip: the inverse's detail (model, preset, iterations, tip error)")


class Move(StepType):
    """Move motors to setpoints (each motor's tension loop, if any, is stopped: a position wins)."""

    type = "move"
    Fields = MoveFields

    def check(self, f: MoveFields, c) -> MoveFields | None:
        if (f.setpoints is None) == (f.tip is None):
            raise c.error("give exactly one of 'setpoints' (actuator positions) or 'tip' "
                          "(target through the model inverse)")
        if f.tip is None:
            return None
        from host.sequence.feedforward import InverseError, inverse_for

        if any(isinstance(v, Ref) for v in f.tip):
            raise c.error("field tip: a tip target must be literal numbers (its inverse is solved and checked "
                          "before the run)", "tip")
        try:
            inverse = inverse_for(c.bench)
        except InverseError as exc:
            raise c.error(f"field tip: {exc}", "tip") from None
        if inverse is None:
            raise c.error(f"field tip: no feedforward inverse is available for robot {c.bench.robot!r}; give "
                          f"actuator 'setpoints' instead", "tip")
        try:
            setpoints, detail = inverse(f.tip)
        except InverseError as exc:
            raise c.error(f"field tip {f.tip}: {exc}", "tip") from None
        for role, value in setpoints.items():
            entry = c.device(role, f"{c.what}: field tip", ("motor",), "tip")
            lo, hi = c.limits("motor_position", entry, f"{c.what}: field tip", "tip")
            if not lo <= value <= hi:
                raise c.error(f"field tip {f.tip}: the inverse needs {role} at {value:g} m, outside "
                              f"[{lo:g}, {hi:g}] m", "tip")
        return replace(f, tip_setpoints=setpoints, tip_inverse=detail)

    def run(self, ctx, step, f: MoveFields, bindings):
        targets = dict(f.setpoints or f.tip_setpoints)   # tip: solved by the model inverse at validation
        motors = {role: ctx.by_role[role] for role in targets}
        for role, sp in targets.items():
            loadcell = paired_loadcell(ctx.bench, ctx.by_role[role].entry)
            if loadcell is not None:
                ctx.tension_loops.pop(loadcell.role, None)
            motors[role].move_to(sp)
        tol = f.tolerance_m

        def reached():
            return all(m.position is not None and abs(m.position - targets[r]) <= tol for r, m in motors.items())

        def where():
            return ", ".join(f"{r} at {m.position} m (target {targets[r]:g})" for r, m in motors.items()
                             if m.position is None or abs(m.position - targets[r]) > tol)
        yield from ctx.wait_until(reached, f.timeout_s, step, where)
        yield from ctx.wait(f.settle_s)
        result = {"positions_m": {r: m.position for r, m in motors.items()}}
        if f.tip is not None:
            result.update(tip_target_m=f.tip, feedforward=f.tip_inverse)
        return result
