"""eREM steps: ``set_lengths`` (paper 001's threshold mode switching per electro-ribbon muscle)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from host.run.supervision import RunAborted
from host.sequence.registry import StepType
from host.sequence.schema import StepFields, spec


@dataclass(frozen=True, kw_only=True)
class SetLengthsFields(StepFields):
    lengths: dict = spec("role_table", unit="m", classes=("regulator",), limit="erem_length",
                         help="eREM regulator role (pressure:I) -> muscle length, by paper-001 mode switching")
    sensor_v_per_m: float = spec("number", 10.0 / 0.3, "V/m", 1e-3, 1e5,
                                 help="membrane potentiometer scale on the DAQ (assumed 0-300 mm -> 0-10 V)")
    sensor_offset_v: float = spec("number", 0.0, "V", -10.0, 10.0)
    timeout_s: float = spec("number", 60.0, "s", 0.01, 3600.0)


class SetLengths(StepType):
    """Paper 001 threshold mode switching per eREM: pressure PID while far, lock within 5 mm, then fine
    linear-motor steps; muscle length = (DAQ ai[I-1] - offset) / sensor_v_per_m."""

    type = "set_lengths"
    Fields = SetLengthsFields

    def run(self, ctx, step, f: SetLengthsFields, bindings):
        daq = ctx.node.proxies[ctx.bench.of_class("daq")[0].name]
        muscles = self._muscles(ctx, f)

        def length(m):
            v = daq.analog_input(m["index"])
            return math.nan if v is None else (v - f.sensor_offset_v) / f.sensor_v_per_m

        end = ctx.clock.now() + f.timeout_s
        while True:
            now = ctx.clock.now()
            for m in muscles:
                self._step_muscle(ctx, step, m, now, length(m))
            if all(m["cmd"].done for m in muscles):
                break
            if now >= end:
                raise RunAborted(f"{step.describe()} at {step.where}: timeout after {f.timeout_s:g} s: " + ", ".join(
                    f"{m['role']} {m['cmd'].mode.value} error {m['cmd'].error_m * 1e3:.2f} mm" for m in muscles))
            yield
        for m in muscles:
            ctx.records.length_results.append({"label": step.label, "name": step.name, "bindings": dict(bindings),
                                               "role": m["role"], "target_m": f.lengths[m["role"]],
                                               "final_m": length(m), "error_m": length(m) - f.lengths[m["role"]],
                                               "lock_cycles": m["cmd"].lock_cycles,
                                               "converged": m["cmd"].converged})
        return {"lengths_m": {m["role"]: length(m) for m in muscles},
                "converged": {m["role"]: m["cmd"].converged for m in muscles},
                "lock_cycles": {m["role"]: m["cmd"].lock_cycles for m in muscles}}

    @staticmethod
    def _muscles(ctx, f: SetLengthsFields) -> list[dict]:
        """One mode-switching controller per listed eREM, with its regulator, linear motor and lock."""
        from host.control.erem_mode import EremModeConfig, EremModeController

        muscles = []
        for role, target in f.lengths.items():
            suffix = role.split(":", 1)[1]
            reg, motor, lock = ctx.by_role[role], ctx.by_role[f"linear:{suffix}"], ctx.by_role[f"lock:{suffix}"]
            start_p = reg.pressure_pa or 0.0
            cfg = EremModeConfig(pressure_max_pa=min(EremModeConfig().pressure_max_pa, reg.param("max_pressure")))
            ctl = EremModeController(cfg, target_m=target, pressure_pa=start_p)
            x_ref = motor.position if motor.position is not None else 0.0
            muscles.append({"role": role, "index": int(suffix) - 1, "reg": reg, "motor": motor, "lock": lock,
                            "ctl": ctl, "x_ref": x_ref, "last": {}, "cmd": None})
        return muscles

    @staticmethod
    def _step_muscle(ctx, step, m: dict, now: float, length_m: float) -> None:
        """One controller step of a muscle: log its mode switches, send what changed."""
        cmd = m["ctl"].step(now, length_m, bool(m["lock"].locked))
        m["cmd"] = cmd
        for tr in m["ctl"].drain_transitions():
            ctx.event("mode_switch", what="erem", device=m["role"], **{k: v for k, v in tr.as_event().items()
                                                                      if k not in ("t", "event")})
        if cmd.fault:
            raise RunAborted(f"{step.describe()} at {step.where}: eREM {m['role']}: {cmd.fault}")
        last = m["last"]
        if last.get("p") is None or abs(cmd.pressure_pa - last["p"]) > 20.0:
            m["reg"].set_pressure(cmd.pressure_pa)
            last["p"] = cmd.pressure_pa
        if last.get("lock") != cmd.lock:
            m["lock"].lock() if cmd.lock else m["lock"].unlock()
            last["lock"] = cmd.lock
        if last.get("steps") != cmd.motor_target_steps:
            m["motor"].move_to(m["x_ref"] + cmd.motor_target_steps * m["ctl"].config.motor_step_m)
            last["steps"] = cmd.motor_target_steps
