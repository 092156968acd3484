"""Load and timing steps: ``apply_load``, ``await_load`` (the operator), ``hold`` and ``wait_until`` (a signal)."""
from __future__ import annotations

from dataclasses import dataclass

from host.run.supervision import RunAborted
from host.sequence.registry import StepType
from host.sequence.schema import StepFields, spec


@dataclass(frozen=True, kw_only=True)
class ApplyLoadFields(StepFields):
    force_n: list = spec("vec3", unit="N", lo=-100.0, hi=100.0, help="tip force, base frame; [0,0,0] removes it")
    prompt: str | None = spec("text", None)
    settle_s: float = spec("number", 1.0, "s", 0.0, 600.0)


class ApplyLoad(StepType):
    """A tip load through the operator (the simulator applies it; a person is prompted on a real bench)."""

    type = "apply_load"
    Fields = ApplyLoadFields

    def run(self, ctx, step, f: ApplyLoadFields, bindings):
        done = ctx.operator.apply_load(f.force_n, f.prompt)
        ctx.event("load", force_n=f.force_n)
        while not done():
            yield
        yield from ctx.wait(f.settle_s)
        return {"force_n": f.force_n}


@dataclass(frozen=True, kw_only=True)
class AwaitLoadFields(StepFields):
    prompt: str = spec("text", "confirm the load is in place")
    timeout_s: float = spec("number", 300.0, "s", 0.01, 36000.0)


class AwaitLoad(StepType):
    """Wait for the operator's confirmation."""

    type = "await_load"
    Fields = AwaitLoadFields

    def run(self, ctx, step, f: AwaitLoadFields, bindings):
        done = ctx.operator.confirm(f.prompt)
        yield from ctx.wait_until(done, f.timeout_s, step, lambda: "operator did not confirm")
        return {}


@dataclass(frozen=True, kw_only=True)
class HoldFields(StepFields):
    duration_s: float = spec("number", unit="s", lo=0.0, hi=36000.0)


class Hold(StepType):
    """Keep everything as it is for ``duration_s``."""

    type = "hold"
    Fields = HoldFields

    def run(self, ctx, step, f: HoldFields, bindings):
        yield from ctx.wait(f.duration_s)
        return {"duration_s": f.duration_s}


@dataclass(frozen=True, kw_only=True)
class WaitUntilFields(StepFields):
    signal: str = spec("signal", help="role.signal, e.g. sma:1.temperature or tracker.m0.x")
    op: str = spec("text", choices=("<", "<=", ">", ">="))
    value: float = spec("number")
    timeout_s: float = spec("number", 30.0, "s", 0.01, 36000.0)
    on_timeout: str = spec("text", "abort", choices=("abort", "continue"))


class WaitUntil(StepType):
    """Wait until a status signal (or a tracker coordinate) compares true with ``value``."""

    type = "wait_until"
    Fields = WaitUntilFields

    def run(self, ctx, step, f: WaitUntilFields, bindings):
        role, sig = f.signal.split(".", 1)
        proxy = ctx.by_role[role]
        op, value = f.op, f.value

        def reading():
            if proxy.entry.device_class == "tracker":
                marker, axis = sig.split(".")
                pos = proxy.position(int(marker[1:]))
                return None if pos is None else pos["xyz".index(axis)]
            return proxy.status.get(sig, proxy.status2.get(sig))

        def holds():
            r = reading()
            return r is not None and {"<": r < value, "<=": r <= value, ">": r > value, ">=": r >= value}[op]
        end = ctx.clock.now() + f.timeout_s
        while not holds():
            if ctx.clock.now() >= end:
                if f.on_timeout == "continue":
                    ctx.event("wait_timeout", step=step.label, signal=f.signal, reading=reading())
                    return {"timed_out": True, "reading": reading()}
                raise RunAborted(f"{step.describe()} at {step.where}: timeout after {f.timeout_s:g} s waiting "
                                 f"for {f.signal} {op} {value:g} (reading {reading()})")
            yield
        return {"timed_out": False, "reading": reading()}
