"""Background control loops kept running across steps: tension (switching PID on a load cell driving its
motor's velocity) and SMA boost-hold scheduling.  Pure controllers from ``host.control``; I/O here."""
from __future__ import annotations

import math

from host.control.loadcell_filter import LoadcellFilter, LoadcellFilterConfig
from host.control.sma_schedule import BoostHoldSchedule, SmaScheduleConfig
from host.control.switching_pid import GainStage, SwitchingPid, SwitchingPidConfig

# Assumptions (paper 002 gives no PID output unit; its Uno "outputs pulses to the stepper driver"):
# output "position" reads the PID output u as a pulse count, carriage = start + gain_m_per_n * u, default
# 0.1 mm per unit (with a 5 kN/m tendon: loop gain 0.5, a first-order, non-oscillating approach under the
# integral-dominated paper gains); output "velocity" reads u as a step rate, carriage velocity =
# gain_m_s_per_n * u.  Both clipped to the motor's travel and speed (0.999 of the configured limits, so the
# device's float32 copy of a limit never refuses a value on the edge).
# Assumption: a carriage moving toward +position pulls its tendon/cable (as in the benches' plants); a bench
# whose motors are mounted the other way sets [operator] tension_sign = -1.
DEFAULT_TENSION_SIGN = 1.0
DEFAULT_GAIN_M_PER_UNIT = 1e-4
DEFAULT_GAIN_M_S_PER_UNIT = 2e-3
EDGE = 0.999
# A bad tension reading (NaN, stuck, saturated, stale: host.control.loadcell_filter) holds the motor where it
# is; one lasting longer than this aborts the run naming the load cell.  Assumed: 50 samples at 100 Hz.
SENSOR_BAD_ABORT_S = 0.5
# Assumed: a carriage step changes the tension at once (stiff tendon), so the load-cell filter's
# constant-velocity process noise is raised from its quasi-static default (0.05) to 2000 N^2/s^3 (predicted
# std ~0.03 N per 10 ms step): genuine fast tension changes pass its 6-sigma gate, a 20 N noise burst or a
# jump does not.
TENSION_PROCESS_Q = 2000.0


def _pid_config(pid: str, lo: float, hi: float) -> SwitchingPidConfig:
    if pid == "paper_002":
        return SwitchingPidConfig.paper_002(output_min=lo, output_max=hi)
    if pid == "single_002":     # paper 002's one-stage Ziegler-Nichols gains (its 70 s rise-time baseline)
        return SwitchingPidConfig.paper_002(stages=(GainStage(0.15, 3.0, 0.15),), output_min=lo, output_max=hi)
    return SwitchingPidConfig.single(1.0, 1.0, 0.0, output_min=lo, output_max=hi)


class TensionLoop:
    """Closed-loop tension of one load cell by its paired motor (switching PID from host.control)."""

    def __init__(self, motor, loadcell, target_n: float, t: float, ramp_s: float = 0.0, sign: float = 1.0,
                 pid: str = "paper_002", output: str = "position", gain_m_per_n: float = DEFAULT_GAIN_M_PER_UNIT,
                 gain_m_s_per_n: float = DEFAULT_GAIN_M_S_PER_UNIT) -> None:
        self.motor, self.loadcell, self.sign, self.output = motor, loadcell, sign, output
        # the PID only ever sees the filtered, checked force (full scale: the wire's; the device flags its own)
        self.filter = LoadcellFilter(LoadcellFilterConfig(full_scale_n=2000.0, process_q=TENSION_PROCESS_Q))
        self._status_t = None
        self.estimate = None
        self.bad_since: float | None = None
        self._outlier_episode = False
        self.x0 = motor.position if motor.position is not None else 0.0
        lo, hi = motor.position_limits()
        if output == "position":
            self.gain = gain_m_per_n
            u_a, u_b = (EDGE * lo - self.x0) / (sign * gain_m_per_n), (EDGE * hi - self.x0) / (sign * gain_m_per_n)
            self.pid = SwitchingPid(_pid_config(pid, min(u_a, u_b), max(u_a, u_b)))
        else:
            self.gain = gain_m_s_per_n
            self.pid = SwitchingPid(_pid_config(pid, -10.0, 10.0))
        self.switches: list = []          # every GainSwitch of this loop (host.control.switching_pid)
        self.retarget(target_n, t, ramp_s)

    def retarget(self, target_n: float, t: float, ramp_s: float = 0.0) -> None:
        start = self.loadcell.force_n if self.loadcell.force_n is not None else 0.0
        self.start_n, self.target_n, self.t0, self.ramp_s = float(start), float(target_n), t, float(ramp_s)
        self.pid.set_target(self.setpoint(t))

    def setpoint(self, t: float) -> float:
        if self.ramp_s <= 0 or t >= self.t0 + self.ramp_s:
            return self.target_n
        return self.start_n + (self.target_n - self.start_n) * (t - self.t0) / self.ramp_s

    def ramp_done(self, t: float) -> bool:
        return self.ramp_s <= 0 or t >= self.t0 + self.ramp_s

    def force_n(self) -> float | None:
        """The filtered tension, N (None while the estimate is not valid)."""
        e = self.estimate
        return e.force_n if e is not None and e.valid and self.bad_since is None else None

    def error_n(self) -> float:
        f = self.force_n()
        return math.inf if f is None else f - self.target_n

    def _sense(self, t: float) -> list:
        """Feed a new STATUS (only a new one) to the filter; flag bad readings as events."""
        cell = self.loadcell
        fresh = cell.status_t is not None and cell.status_t != self._status_t
        self._status_t = cell.status_t
        self.estimate = est = self.filter.step(t, cell.force_n if fresh else None)
        events = []
        bad = est.status in ("nan", "stuck", "saturated") or not est.valid or bool(cell.status.get("saturated"))
        if est.status == "outlier" and not self._outlier_episode:
            events.append({"type": "sensor_outlier", "device": cell.name, "reading_n": cell.force_n,
                           "estimate_n": est.force_n, "detail": "reading rejected by the load-cell filter"})
        self._outlier_episode = est.status == "outlier" or (self._outlier_episode and est.status == "none")
        if bad:
            status = "saturated" if cell.status.get("saturated") else est.status if est.status != "ok" else "invalid"
            if self.bad_since is None:
                self.bad_since = t
                events.append({"type": "sensor_invalid", "device": cell.name, "status": status,
                               "detail": "tension reading not usable: motor held"})
            elif t - self.bad_since > SENSOR_BAD_ABORT_S:
                events.append({"type": "sensor_fault", "device": cell.name, "status": status, "abort": True,
                               "detail": f"no usable tension reading for {SENSOR_BAD_ABORT_S:g} s"})
        elif self.bad_since is not None:
            self.bad_since = None
            events.append({"type": "sensor_valid", "device": cell.name})
        return events

    def step(self, t: float) -> list:
        self.pid.set_target(self.setpoint(t))
        events = self._sense(t)
        f = self.force_n()
        if f is None:
            if self.output == "velocity" and self.motor.last_command and \
                    self.motor.last_command.get("velocity_setpoint", 0.0) != 0.0:
                self.motor.set_velocity(0.0)
            return events
        cmd = self.pid.step(t, f)
        lo, hi = self.motor.position_limits()
        if self.output == "position":
            x = self.x0 + self.sign * self.gain * cmd.output
            x = max(EDGE * lo, min(EDGE * hi, x))
            if self.motor.force_target_position is None or abs(x - self.motor.force_target_position) > 1e-7:
                self.motor.move_to(x)
        else:
            vmax = EDGE * self.motor.param("max_velocity")
            v = max(-vmax, min(vmax, self.sign * self.gain * cmd.output))
            pos = self.motor.position
            if pos is not None and ((pos >= EDGE * hi and v > 0) or (pos <= EDGE * lo and v < 0)):
                v = 0.0
            self.motor.set_velocity(v)
        switches = self.pid.drain_switches()
        self.switches.extend(switches)
        stages = self.pid.config.stages
        return events + [{"type": "gain_switch", "device": self.loadcell.name, "from_stage": s.from_stage,
                          "to_stage": s.to_stage, "error_n": s.error, "target_n": self.target_n,
                          "threshold_n": stages[s.to_stage].within if s.to_stage < len(stages) else None}
                         for s in switches]

    def stop(self) -> None:
        if self.output == "velocity":
            self.motor.set_velocity(0.0)


class SmaBoostLoop:
    """Boost-then-hold current on one SMA driver, re-commanded when it changes by > 1 mA or every 0.1 s."""

    def __init__(self, proxy, max_current_a: float, t: float, config: SmaScheduleConfig | None = None,
                 monitor=None) -> None:
        """``config``: the schedule's temperatures (its driver_max_current_a is replaced by max_current_a);
        ``monitor``: a host.run.sma_monitor.SmaMonitor whose estimated temperature and std drive the
        schedule (default: the bus reading with std 0)."""
        import dataclasses

        self.proxy, self.monitor = proxy, monitor
        config = config or SmaScheduleConfig()
        self.schedule = BoostHoldSchedule(dataclasses.replace(config, driver_max_current_a=max(1e-3, max_current_a)))
        self.schedule.engage(t)
        self.last_a: float | None = None
        self.last_t = -math.inf
        self.phase = None

    def step(self, t: float) -> list:
        temp = self.proxy.temperature_c
        if temp is None:
            return []
        if self.monitor is not None:
            est = self.monitor.estimate
            cmd = self.schedule.step(t, est.temperature_c, est.std_c)
        else:
            cmd = self.schedule.step(t, temp)
        current = min(cmd.current_a, self.proxy.param("max_current"))
        if self.last_a is None or abs(current - self.last_a) > 1e-3 or t - self.last_t >= 0.1:
            self.proxy.set_current(current)
            self.last_a, self.last_t = current, t
        events = []
        if cmd.phase != self.phase:
            events.append({"type": "mode_switch", "device": self.proxy.name, "from": getattr(self.phase, "value", None),
                           "to": cmd.phase.value})
            self.phase = cmd.phase
        return events

    def stop(self) -> None:
        self.proxy.off()
