"""Pneumatic steps: ``set_pressures`` (regulators to pressures), and the wait for pressures other steps use."""
from __future__ import annotations

from dataclasses import dataclass

from host.sequence.registry import StepType
from host.sequence.schema import StepFields, spec


def reach_pressures(ctx, step, targets: dict, tol: float, settle_s: float, timeout_s: float):
    """Set each regulator's pressure, wait until every one reads within ``tol`` Pa, then ``settle_s``."""
    regs = {r: ctx.by_role[r] for r in targets}
    for r, p in targets.items():
        regs[r].set_pressure(p)

    def reached():
        return all(g.pressure_pa is not None and abs(g.pressure_pa - targets[r]) <= tol for r, g in regs.items())

    def where():
        return ", ".join(f"{r} {g.pressure_pa} Pa (target {targets[r]:g})" for r, g in regs.items())
    yield from ctx.wait_until(reached, timeout_s, step, where)
    yield from ctx.wait(settle_s)
    return {"pressures_pa": {r: g.pressure_pa for r, g in regs.items()}}


@dataclass(frozen=True, kw_only=True)
class SetPressuresFields(StepFields):
    pressures: dict = spec("role_table", unit="Pa", classes=("regulator",), limit="pressure")
    tolerance_pa: float = spec("number", 2000.0, "Pa", 1.0, 1e5)
    settle_s: float = spec("number", 0.2, "s", 0.0, 600.0)
    timeout_s: float = spec("number", 10.0, "s", 0.01, 3600.0)


class SetPressures(StepType):
    """Pressure regulators to their setpoints."""

    type = "set_pressures"
    Fields = SetPressuresFields

    def run(self, ctx, step, f: SetPressuresFields, bindings):
        return (yield from reach_pressures(ctx, step, f.pressures, f.tolerance_pa, f.settle_s, f.timeout_s))
