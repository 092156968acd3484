"""Control flow: ``sweep`` (a body once per value of a variable) and ``repeat`` (a body ``count`` times)."""
from __future__ import annotations

from dataclasses import dataclass

from host.sequence.registry import StepType
from host.sequence.schema import StepFields, spec


@dataclass(frozen=True, kw_only=True)
class SweepFields(StepFields):
    variable: str = spec("text")
    values: list = spec("numbers")


class Sweep(StepType):
    """Run the nested steps once per value, ``$variable`` bound to it."""

    type = "sweep"
    Fields = SweepFields
    nested = True
    variable = "variable"

    def check(self, f: SweepFields, c) -> None:
        if f.variable in c.scope:
            raise c.error(f"field variable: ${f.variable} already bound by an enclosing sweep", "variable")

    def body_scope(self, f: SweepFields) -> dict[str, list[float]]:
        return {f.variable: list(f.values)}

    def iterations(self, f: SweepFields) -> int:
        return len(f.values)

    def run(self, ctx, step, f: SweepFields, bindings):
        for value in f.values:
            inner = {**bindings, f.variable: value}
            ctx.event("sweep", step=step.label, variable=f.variable, value=value)
            yield from ctx.run_steps(step.children, inner)
        return {"values": f.values}


@dataclass(frozen=True, kw_only=True)
class RepeatFields(StepFields):
    count: int = spec("int", unit="", lo=1, hi=10000)
    variable: str | None = spec("text", None, help="bound to the iteration index 0..count-1")


class Repeat(StepType):
    """Run the nested steps ``count`` times, ``$variable`` (if named) bound to the index."""

    type = "repeat"
    Fields = RepeatFields
    nested = True
    variable = "variable"

    def body_scope(self, f: RepeatFields) -> dict[str, list[float]]:
        return {f.variable: [float(i) for i in range(int(f.count))]} if f.variable else {}

    def iterations(self, f: RepeatFields) -> int:
        return int(f.count)

    def run(self, ctx, step, f: RepeatFields, bindings):
        for i in range(int(f.count)):
            inner = dict(bindings)
            if f.variable:
                inner[f.variable] = float(i)
            yield from ctx.run_steps(step.children, inner)
        return {"count": f.count}
