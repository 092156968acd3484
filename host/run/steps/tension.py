"""Tendon tension steps: ``tare`` (zero the load cells) and ``set_tensions`` (closed loop by switching PID)."""
from __future__ import annotations

from dataclasses import dataclass

from host.run.loops import TensionLoop
from host.run.traces import TensionTrace
from host.sequence.registry import StepType
from host.sequence.schema import StepFields, spec
from host.sequence.validate import find_device, paired_loadcell, paired_motor


@dataclass(frozen=True, kw_only=True)
class TareFields(StepFields):
    roles: list | None = spec("roles", None, classes=("loadcell",), help="default: every load cell")
    averaging: int = spec("int", 8, "", 1, 64)
    settle_s: float = spec("number", 0.2, "s", 0.0, 60.0)


class Tare(StepType):
    """Zero the load cells (each averaging ``averaging`` readings)."""

    type = "tare"
    Fields = TareFields

    def run(self, ctx, step, f: TareFields, bindings):
        roles = f.roles or [d.role for d in ctx.bench.of_class("loadcell")]
        for r in roles:
            ctx.by_role[r].tare(f.averaging)
        ctx.event("tare", roles=roles)
        yield from ctx.wait(f.settle_s)
        return {"force_n": {r: ctx.by_role[r].force_n for r in roles}}


@dataclass(frozen=True, kw_only=True)
class SetTensionsFields(StepFields):
    tensions: dict = spec("role_table", unit="N", classes=("loadcell", "motor"), limit="tension",
                          help="load-cell (or its motor's) role -> tension, closed loop by switching PID")
    tolerance_n: float = spec("number", 0.1, "N", 1e-4, 100.0)
    settle_s: float = spec("number", 0.5, "s", 0.0, 600.0)
    timeout_s: float = spec("number", 30.0, "s", 0.01, 3600.0)
    ramp_s: float = spec("number", 0.0, "s", 0.0, 600.0, help="ramp each setpoint from its present value")
    release_others: bool = spec("bool", False, help="stop the tension loops of tendons not listed (they hold "
                                                    "their position): the combination alone is tensioned")
    pid: str = spec("text", "paper_002", choices=("paper_002", "single_002", "pi"),
                    help="paper_002: two-stage switching PID (002 §4); single_002: the paper's one-stage "
                         "Ziegler-Nichols gains Kp 0.15, Ki 3, Kd 0.15; pi: one-stage Kp 1, Ki 1 per N")
    output: str = spec("text", "position", choices=("position", "velocity"),
                       help="position: carriage = start + gain_m_per_n * u (the stepper's pulse count); "
                            "velocity: carriage velocity = gain_m_s_per_n * u")
    gain_m_per_n: float = spec("number", 1e-4, "m", 1e-7, 0.1,
                               help="carriage travel per controller unit (paper 002 gives no output unit)")
    gain_m_s_per_n: float = spec("number", 2e-3, "m/s", 1e-6, 1.0, help="velocity output: m/s per controller unit")
    report_step_response: bool = spec("bool", False,
                                      help="put this step's response (rise_time_s, overshoot_pct, gain_switches, "
                                           "steady_state_error_n, loadcell_noise_std_n) at the top of summary "
                                           "metrics (every stepped tension is also listed in tension_steps)")


class SetTensions(StepType):
    """Tension tendons by their load cells: one tension loop per tendon, kept running after the step."""

    type = "set_tensions"
    Fields = SetTensionsFields

    def run(self, ctx, step, f: SetTensionsFields, bindings):
        loops = self._loops(ctx, f)
        tol = f.tolerance_n
        settled_since = [None]

        def settled():
            now = ctx.clock.now()
            if all(lp.ramp_done(now) and abs(lp.error_n()) <= tol for lp in loops.values()):
                settled_since[0] = settled_since[0] if settled_since[0] is not None else now
                return now - settled_since[0] >= f.settle_s
            settled_since[0] = None
            return False

        def where():
            return ", ".join(f"{r} {lp.force_n()} N (target {lp.target_n:g})" for r, lp in loops.items())
        traces = {r: TensionTrace(lp, ctx.clock.now()) for r, lp in loops.items()}

        def settled_and_traced():
            now = ctx.clock.now()
            for tr in traces.values():
                tr.sample(now)
            return settled()
        yield from ctx.wait_until(settled_and_traced, f.timeout_s, step, where)
        responses = {r: tr.response(f.settle_s) for r, tr in traces.items()}
        responses = {r: v for r, v in responses.items() if v is not None}
        if responses:
            ctx.records.tension_responses.append({"label": step.label, "name": step.name, "bindings": dict(bindings),
                                                  "report": f.report_step_response, "responses": responses,
                                                  "pid": f.pid, "output": f.output})
        result = {"tensions_n": {r: lp.force_n() for r, lp in loops.items()},
                  "raw_tensions_n": {r: lp.loadcell.force_n for r, lp in loops.items()}}
        if responses:
            result["step_response"] = responses
        return result

    @staticmethod
    def _loops(ctx, f: SetTensionsFields) -> dict[str, TensionLoop]:
        """Start or retarget the tension loop of every listed tendon (releasing the others if asked)."""
        bench, t = ctx.bench, ctx.clock.now()
        loops = {}
        listed = set()
        for role in f.tensions:
            entry = find_device(bench, role)
            listed.add(entry.role if entry.device_class == "loadcell" else paired_loadcell(bench, entry).role)
        if f.release_others:
            for r in [r for r in ctx.tension_loops if r not in listed]:
                ctx.tension_loops.pop(r).stop()
                ctx.event("tension_released", device=r)
        for role, target in f.tensions.items():
            entry = find_device(bench, role)
            loadcell = entry if entry.device_class == "loadcell" else paired_loadcell(bench, entry)
            motor = paired_motor(bench, loadcell)
            loop = ctx.tension_loops.get(loadcell.role)
            if loop is None:
                loop = TensionLoop(ctx.node.proxies[motor.name], ctx.node.proxies[loadcell.name], target, t,
                                   f.ramp_s, ctx.tension_sign, f.pid, f.output, f.gain_m_per_n, f.gain_m_s_per_n)
                ctx.tension_loops[loadcell.role] = loop
            else:
                loop.retarget(target, t, f.ramp_s)
            loops[loadcell.role] = loop
        return loops
