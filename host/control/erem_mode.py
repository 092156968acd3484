"""eREM threshold mode switching (paper 001 §4, Fig. 6), one muscle, as a pure clock-driven state machine.

With e = l_d - l (m):

    PNEUMATIC  |e| > threshold: unlocked, PID on length drives the pressure regulator (coarse, ~3 mm).
    LOCKING    |e| <= threshold: hold the pressure, command the lock servo, wait for its locked flag
               (timeout -> FAULT, latched until ``clear_fault``).
    FINE       locked: step the linear motor (0.003175 mm/step, <= 300 steps/s) by move-settle-measure-
               correct cycles until |e| is within the potentiometer's half resolution.
    HOLD       done: locked, pressure held, motor still.
    UNLOCKING  a new far target (|e| > threshold) or lost fine authority: release the lock, wait for the
               flag to drop (timeout -> FAULT), then PNEUMATIC.

Hysteresis: once locked, the muscle is only unlocked by a new far target, or when |e| exceeds
threshold + hysteresis (slip, disturbance, motor travel exhausted), so noise near the 5 mm threshold
cannot chatter the mode.  A new near target while locked re-runs FINE without a new lock cycle.

Commands are plain data (``EremCommand``): pressure setpoint (Pa), lock command (bool), motor target
position (steps, absolute, from the controller's own profile) and the profile's rate (steps/s).
Lock cycles (entries into LOCKING) are counted per target.  Mode transitions are kept in ``transitions``
as ``ModeTransition(t, from_mode, to_mode, reason)`` for events.jsonl.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from host.control.switching_pid import SwitchingPid, SwitchingPidConfig


class EremMode(str, Enum):
    PNEUMATIC = "pneumatic"
    LOCKING = "locking"
    FINE = "fine"
    HOLD = "hold"
    UNLOCKING = "unlocking"
    FAULT = "fault"


@dataclass(frozen=True)
class EremModeConfig:
    """Mode-switching parameters, SI.  Paper 001 values cited; the rest are named assumptions."""

    threshold_m: float = 5e-3                 # paper 001 §4: mode switch at |e| = 5 mm ("equal or smaller" locks)
    hysteresis_m: float = 1.5e-3              # assumed: > 3x the potentiometer noise plus resolution, well below 5 mm
    motor_step_m: float = 0.003175e-3         # paper 001: Haydon linear motor 0.003175 mm/step
    motor_max_rate_sps: float = 300.0         # paper 001: 4 kg thrust at 300 pulses/s (rated)
    motor_travel_steps: int = 3150            # assumed: +-10 mm of fine travel (paper gives none)
    length_per_step_m: float = 0.003175e-3    # assumed: locked rod ~rigid (E A 22 kN), 1 motor step = 1 step of length
    sensor_resolution_m: float = 0.2e-3       # paper 001: membrane potentiometer resolution 0.2 mm
    fine_tolerance_m: float | None = None     # None: half the sensor resolution (the best a quantised reading shows)
    settle_s: float = 0.2                     # assumed: wait (and average the length) after each fine move
    max_fine_corrections: int = 20            # assumed: give up refining (HOLD, converged False) after this many
    lock_timeout_s: float = 1.0               # assumed: ES08MAII ~0.1 s/60 deg, cam travel well under 0.5 s
    unlock_timeout_s: float = 1.0             # assumed, as lock_timeout_s
    pressure_min_pa: float = 0.0              # regulator range used: 0 ..
    pressure_max_pa: float = 0.35e6  # paper 001 Table 1: P_max 0.35 MPa
    pneumatic_kp_pa_per_m: float = 2.0e6  # assumed: ~0.27 loop gain with the 0.137 mm/kPa elongation (48 mm / 0.35 MPa)
    pneumatic_ki_pa_per_m_s: float = 1.5e7    # assumed: ~2 rad/s integral crossover on that plant
    pneumatic_kd_pa_s_per_m: float = 0.0      # assumed: none (potentiometer quantisation makes D noisy)

    def __post_init__(self) -> None:
        if self.threshold_m <= 0 or self.hysteresis_m < 0:
            raise ValueError("EremModeConfig: threshold_m must be > 0 and hysteresis_m >= 0")
        if self.motor_step_m <= 0 or self.motor_max_rate_sps <= 0 or self.length_per_step_m <= 0:
            raise ValueError("EremModeConfig: motor_step_m, motor_max_rate_sps and length_per_step_m must be > 0")
        if self.settle_s < 0 or self.lock_timeout_s <= 0 or self.unlock_timeout_s <= 0:
            raise ValueError("EremModeConfig: settle_s >= 0 and lock/unlock timeouts > 0 are needed")
        if not self.pressure_min_pa < self.pressure_max_pa:
            raise ValueError("EremModeConfig: pressure_min_pa must be < pressure_max_pa")

    @property
    def tolerance_m(self) -> float:
        return self.fine_tolerance_m if self.fine_tolerance_m is not None else 0.5 * self.sensor_resolution_m

    def pneumatic_pid_config(self) -> SwitchingPidConfig:
        """One-stage length PID, error in m, output in Pa, clamped to the regulator range."""
        return SwitchingPidConfig.single(
            self.pneumatic_kp_pa_per_m, self.pneumatic_ki_pa_per_m_s, self.pneumatic_kd_pa_s_per_m,
            anti_windup="clamp", output_min=self.pressure_min_pa, output_max=self.pressure_max_pa,
            derivative_filter_s=0.05, max_dt_s=0.1,
        )

    @classmethod
    def paper_001(cls, **kw) -> "EremModeConfig":
        """Paper 001 defaults (5 mm threshold, 0.003175 mm/step at <= 300 steps/s, 0.2 mm potentiometer)."""
        return cls(**kw)


@dataclass(frozen=True)
class ModeTransition:
    t: float
    from_mode: EremMode
    to_mode: EremMode
    reason: str

    def as_event(self) -> dict:
        """A plain, JSON-ready record for events.jsonl."""
        return {"t": self.t, "event": "erem_mode", "from": self.from_mode.value, "to": self.to_mode.value,
                "reason": self.reason}


@dataclass(frozen=True)
class EremCommand:
    """One step's commands (SI) and status."""

    t: float
    mode: EremMode
    pressure_pa: float
    lock: bool
    motor_target_steps: int
    motor_rate_sps: float
    error_m: float
    lock_cycles: int
    done: bool
    converged: bool
    fault: str | None = None
    transition: ModeTransition | None = None


class EremModeController:
    """Per-muscle mode switching.  ``set_target(l_d)`` then ``step(t, length_m, locked)`` each cycle."""

    def __init__(self, config: EremModeConfig | None = None, target_m: float | None = None,
                 pressure_pa: float = 0.0) -> None:
        self.config = config or EremModeConfig()
        self._pid = SwitchingPid(self.config.pneumatic_pid_config())
        self.transitions: list[ModeTransition] = []
        self.reset(target_m=target_m, pressure_pa=pressure_pa)

    # -- setup --------------------------------------------------------------------------------------
    def reset(self, target_m: float | None = None, pressure_pa: float = 0.0, motor_steps: int = 0) -> None:
        """Unlocked, in PNEUMATIC, starting from ``pressure_pa`` and the motor at ``motor_steps``."""
        self.target_m = target_m
        self._pending_target: float | None = None
        self.mode = EremMode.PNEUMATIC
        self._pressure = float(pressure_pa)
        self._pid.reset(output=self._pressure, target=target_m if target_m is not None else 0.0)
        self._motor_pos = float(motor_steps)        # the profile position, steps
        self._motor_target = int(motor_steps)
        self._motor_rate = 0.0
        self._t: float | None = None
        self._mode_since = 0.0
        self.lock_cycles = 0
        self.fault: str | None = None
        self._fine_phase = "settle"
        self._fine_samples: list[float] = []
        self._settle_since = 0.0
        self._fine_corrections = 0
        self._converged = False
        self._last_error = math.nan
        self.transitions = []

    def set_target(self, target_m: float) -> None:
        """New length target, m; applied at the next ``step`` (a far one unlocks, a near one refines)."""
        target_m = float(target_m)
        if not math.isfinite(target_m):
            raise ValueError(f"EremModeController.set_target: target must be finite, got {target_m}")
        self._pending_target = target_m

    def clear_fault(self) -> None:
        """Leave FAULT for UNLOCKING (release the lock, then pneumatic).  No effect otherwise."""
        if self.mode is EremMode.FAULT:
            self.fault = None
            self._go(self._t or 0.0, EremMode.UNLOCKING, "fault cleared")

    def drain_transitions(self) -> list[ModeTransition]:
        out, self.transitions = self.transitions, []
        return out

    # -- helpers ------------------------------------------------------------------------------------
    def _go(self, t: float, mode: EremMode, reason: str) -> ModeTransition:
        tr = ModeTransition(t, self.mode, mode, reason)
        self.transitions.append(tr)
        self.mode, self._mode_since = mode, t
        if mode is EremMode.LOCKING:
            self.lock_cycles += 1
        if mode is EremMode.FINE:
            self._fine_phase, self._fine_samples, self._fine_corrections = "settle", [], 0
            self._converged = False
        if mode is EremMode.PNEUMATIC:
            self._pid.reset(output=self._pressure, target=self.target_m)   # bumpless from the held pressure
        return tr

    def _advance_motor(self, dt: float, target: int) -> None:
        """Move the profile toward ``target`` at <= the rated step rate."""
        cfg = self.config
        target = int(max(-cfg.motor_travel_steps, min(cfg.motor_travel_steps, target)))
        self._motor_target = target
        if dt <= 0:
            self._motor_rate = 0.0
            return
        gap = target - self._motor_pos
        move = max(-cfg.motor_max_rate_sps * dt, min(cfg.motor_max_rate_sps * dt, gap))
        self._motor_pos += move
        self._motor_rate = move / dt

    # -- the machine --------------------------------------------------------------------------------
    def step(self, t: float, length_m: float, locked: bool) -> EremCommand:
        """Advance to ``t`` (s) with the measured length (m) and the servo's locked flag."""
        cfg = self.config
        t = float(t)
        if self._t is not None and t < self._t:
            raise ValueError(f"EremModeController.step: time went backwards ({t} < {self._t})")
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        transition = None
        length = float(length_m)
        valid = math.isfinite(length)

        if self._pending_target is not None:
            new_target, self._pending_target = self._pending_target, None
            self.target_m = new_target
            self.lock_cycles = 0
            self._pid.set_target(new_target)
            if valid and self.mode in (EremMode.LOCKING, EremMode.FINE, EremMode.HOLD):
                if abs(new_target - length) > cfg.threshold_m:
                    transition = self._go(t, EremMode.UNLOCKING, "new far target")
                else:
                    transition = self._go(t, EremMode.FINE, "new near target")
        if self.target_m is None or not valid:
            # nothing to track, or no usable length: hold everything as it is
            self._advance_motor(0.0, self._motor_target)
            return self._command(t, math.nan, transition)

        e = self.target_m - length
        self._last_error = e
        mode = self.mode

        if mode is EremMode.PNEUMATIC:
            self._advance_motor(dt, 0)                    # rod unclamped: recentre the fine travel
            if locked:                                    # e.g. left locked by a previous run: release first
                transition = self._go(t, EremMode.UNLOCKING, "locked flag set while pneumatic")
            elif abs(e) <= cfg.threshold_m:
                transition = self._go(t, EremMode.LOCKING, f"|e| {abs(e)*1e3:.2f} mm <= threshold")
            else:
                self._pressure = self._pid.step(t, length).output
        elif mode is EremMode.LOCKING:
            self._advance_motor(dt, int(round(self._motor_pos)))
            if locked:
                transition = self._go(t, EremMode.FINE, "locked flag seen")
            elif t - self._mode_since > cfg.lock_timeout_s:
                self.fault = f"lock timeout: locked flag not seen within {cfg.lock_timeout_s} s"
                transition = self._go(t, EremMode.FAULT, self.fault)
        elif mode is EremMode.FINE:
            transition = self._fine(t, dt, e, length, locked)
        elif mode is EremMode.HOLD:
            self._advance_motor(dt, self._motor_target)
            if not locked:
                transition = self._go(t, EremMode.UNLOCKING, "lock lost while holding")
            elif abs(e) > cfg.threshold_m + cfg.hysteresis_m:
                transition = self._go(t, EremMode.UNLOCKING, "error beyond threshold + hysteresis while locked")
        elif mode is EremMode.UNLOCKING:
            self._advance_motor(dt, int(round(self._motor_pos)))
            if not locked:
                transition = self._go(t, EremMode.PNEUMATIC, "unlocked flag seen")
            elif t - self._mode_since > cfg.unlock_timeout_s:
                self.fault = f"unlock timeout: locked flag still set after {cfg.unlock_timeout_s} s"
                transition = self._go(t, EremMode.FAULT, self.fault)
        else:  # FAULT: latched; pressure held, motor still, lock command released
            self._advance_motor(0.0, int(round(self._motor_pos)))
        return self._command(t, e, transition)

    def _fine(self, t: float, dt: float, e: float, length: float, locked: bool) -> ModeTransition | None:
        cfg = self.config
        if not locked:
            return self._go(t, EremMode.UNLOCKING, "lock lost during fine positioning")
        if abs(e) > cfg.threshold_m + cfg.hysteresis_m:
            return self._go(t, EremMode.UNLOCKING, "error beyond threshold + hysteresis while locked")
        if self._fine_phase == "move":
            self._advance_motor(dt, self._motor_target)
            if abs(self._motor_pos - self._motor_target) < 1e-9:
                self._fine_phase, self._fine_samples = "settle", []
                self._settle_since = t
            return None
        # settle: motor still, average the length over the settle window
        self._advance_motor(dt, self._motor_target)
        if not self._fine_samples:
            self._settle_since = t
        self._fine_samples.append(length)
        if t - self._settle_since < cfg.settle_s:
            return None
        mean_e = self.target_m - sum(self._fine_samples) / len(self._fine_samples)
        if abs(mean_e) <= cfg.tolerance_m + 1e-12:
            self._converged = True
            return self._go(t, EremMode.HOLD, f"fine error {mean_e*1e3:.3f} mm within tolerance")
        if self._fine_corrections >= cfg.max_fine_corrections:
            return self._go(t, EremMode.HOLD, f"gave up after {cfg.max_fine_corrections} corrections")
        wanted = self._motor_target + int(round(mean_e / cfg.length_per_step_m))
        reachable = max(-cfg.motor_travel_steps, min(cfg.motor_travel_steps, wanted))
        if reachable == self._motor_target:      # at a travel limit and still off: fine has no authority
            return self._go(t, EremMode.UNLOCKING, "fine travel exhausted")
        self._fine_corrections += 1
        self._fine_phase = "move"
        self._advance_motor(0.0, reachable)
        return None

    def _command(self, t: float, e: float, transition: ModeTransition | None) -> EremCommand:
        mode = self.mode
        lock = mode in (EremMode.LOCKING, EremMode.FINE, EremMode.HOLD)
        return EremCommand(
            t=t, mode=mode, pressure_pa=self._pressure, lock=lock,
            motor_target_steps=int(round(self._motor_pos)), motor_rate_sps=self._motor_rate, error_m=e,
            lock_cycles=self.lock_cycles, done=mode is EremMode.HOLD, converged=self._converged,
            fault=self.fault, transition=transition,
        )
