"""Motor drivers: a DC brushed motor on a screw slider (cascaded current/velocity/position loops) and a
stepper (or stepper linear actuator) with step resolution and a step-rate limit.

Wire units: slider/carriage position m, velocity m/s, current A (``protocol/dbc_layout.py``).
``external_force_n`` is set by the plant: the axial force the robot applies to the carriage, positive in
the +position direction (a tensioned rod or tendon pulls the carriage towards the robot).

Safe state (devices.toml): motor stopped, drive disabled.  Both drives stop within a few ms (the DC
drive quick-stops at its current limit, the stepper stops stepping) and the screw is self-locking
(efficiency <= 0.5: a fine-lead screw is not back-drivable; a load larger than the motor's torque
stalls it instead of driving it back), so velocity reads exactly 0 once stopped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter

from firmware_sim.base import Firmware
from firmware_sim.params import Table

DISABLE, POSITION, VELOCITY, CURRENT = 0, 1, 2, 3
LIMIT_MARGIN_M = 0.5e-3     # assumed: hard-limit switch 0.5 mm beyond the configured soft limit
STALL_DRIFT_MAX_A = 1e-5    # a stalled drive whose current winds up by less per substep (10 mA/s) may sleep
COAST_MAX_SUBSTEPS = 1000   # longest look-ahead of a stepper coasting between two steps, substeps
_configured_limits = itemgetter("max_current", "max_velocity", "position_min", "position_max", "max_following_error")


@dataclass(frozen=True)
class DcMotorModel:
    """Maxon RE25-like brushed DC motor (paper 000 names the motor only; values are assumptions from the
    class of a 20 W, 24 V RE25 winding)."""

    torque_constant_nm_a: float = 0.0234     # assumed RE25 24 V winding, N m/A (= back-EMF V s/rad)
    resistance_ohm: float = 2.18             # assumed terminal resistance
    inertia_kgm2: float = 1.2e-6             # assumed rotor 1.08e-6 + screw/slider reflected
    viscous_nms: float = 2e-6                # assumed bearing + screw viscous friction, N m s/rad
    supply_voltage_v: float = 24.0           # assumed drive supply
    screw_efficiency: float = 0.4            # assumed lead-screw efficiency (load torque = F lead / (2 pi eta))
    lead_m_per_rev: float = 0.001            # assumed screw lead (paper 000 gives none); = devices.toml default
    encoder_counts_per_rev: float = 2000.0   # assumed 500-line quadrature encoder
    velocity_bandwidth_hz: float = 30.0      # assumed drive velocity-loop bandwidth
    position_gain_per_s: float = 40.0        # assumed position-loop P gain
    current_time_constant_s: float = 1.6e-4  # assumed current loop (1 kHz bandwidth)
    acceleration_m_s2: float = 0.5           # assumed profile acceleration of the drive (0 -> 10 mm/s in 20 ms)

    @classmethod
    def parse(cls, t: Table) -> "DcMotorModel":
        d = cls()
        return cls(
            torque_constant_nm_a=t.number("torque_constant_nm_a", d.torque_constant_nm_a, 1e-4, 10.0),
            resistance_ohm=t.number("resistance_ohm", d.resistance_ohm, 1e-3, 1e3),
            inertia_kgm2=t.number("inertia_kgm2", d.inertia_kgm2, 1e-9, 1.0),
            viscous_nms=t.number("viscous_nms", d.viscous_nms, 0.0, 1.0),
            supply_voltage_v=t.number("supply_voltage_v", d.supply_voltage_v, 1.0, 60.0),
            screw_efficiency=t.number("screw_efficiency", d.screw_efficiency, 0.05, 1.0),
            lead_m_per_rev=t.number("lead_m_per_rev", d.lead_m_per_rev, 1e-5, 0.1),
            encoder_counts_per_rev=t.number("encoder_counts_per_rev", d.encoder_counts_per_rev, 4.0, 1e7),
            velocity_bandwidth_hz=t.number("velocity_bandwidth_hz", d.velocity_bandwidth_hz, 1.0, 100.0),
            position_gain_per_s=t.number("position_gain_per_s", d.position_gain_per_s, 1.0, 200.0),
            current_time_constant_s=t.number("current_time_constant_s", d.current_time_constant_s, 1e-6, 0.01),
            acceleration_m_s2=t.number("acceleration_m_s2", d.acceleration_m_s2, 1e-3, 100.0),
        )


@dataclass(frozen=True)
class StepperModel:
    """Stepper with a step size on the carriage and a step-rate limit.  ``step_m`` is given directly
    (Haydon linear motor, paper 001: 0.003175 mm/step, 300 steps/s) or as step angle x lead
    (paper 002: 0.05625 deg/step on an 8 mm lead screw = 1.25 um/step)."""

    step_m: float = 1.25e-6
    max_step_rate_hz: float = 3200.0         # assumed unless the paper gives it
    holding_current_a: float = 0.5           # assumed coil current while enabled
    stall_force_n: float = 39.2              # assumed thrust at which steps are lost
    lead_m_per_rev: float = 0.008

    @classmethod
    def parse(cls, t: Table) -> "StepperModel":
        d = cls()
        lead = t.number("lead_m_per_rev", 0.0, 0.0, 0.1)
        if "step_angle_deg" in t.raw:
            if "step_m" in t.raw:
                raise t.error("step_m", f"{t.label}: give either step_m or step_angle_deg with lead_m_per_rev")
            if lead <= 0:
                raise t.error("step_angle_deg", f"{t.label}: step_angle_deg needs lead_m_per_rev > 0")
            step = t.number("step_angle_deg", None, 1e-4, 90.0) / 360.0 * lead
        else:
            step = t.number("step_m", d.step_m, 1e-9, 1e-3)
        return cls(step_m=step,
                   max_step_rate_hz=t.number("max_step_rate_hz", d.max_step_rate_hz, 1.0, 1e6),
                   holding_current_a=t.number("holding_current_a", d.holding_current_a, 0.0, 10.0),
                   stall_force_n=t.number("stall_force_n", d.stall_force_n, 0.0, 1e5),
                   lead_m_per_rev=lead)


def parse_motor_model(t: Table):
    kind = t.choice("type", "dc", ("dc", "stepper"))
    return DcMotorModel.parse(t) if kind == "dc" else StepperModel.parse(t)


class _MotorBase(Firmware):
    device_class = "motor"
    is_actuator = True

    def _init_physics(self) -> None:
        self.power_on_config["lead"] = self.model.lead_m_per_rev or self.power_on_config["lead"]
        self._external_force_n = 0.0
        self.x = 0.0            # true carriage position, m
        self.v = 0.0            # true carriage velocity, m/s

    @property
    def external_force_n(self) -> float:
        """The robot's axial force on the carriage, N (set by the plant)."""
        return self._external_force_n

    @external_force_n.setter
    def external_force_n(self, value: float) -> None:
        # the one input of the physics that reaches the device without a frame or a fault event: a change
        # wakes a device the event stepping had left asleep (``physics_wake``)
        if value != self._external_force_n:
            self.wake_t = -math.inf
        self._external_force_n = value

    def _reset_physics_outputs(self) -> None:
        self.mode = DISABLE
        self.target = 0.0
        self.seq = 0
        self.saturated = False
        self.at_limit = False
        self.following_error = 0.0

    def safe_state(self) -> None:
        self.mode = DISABLE
        self.stopping = True

    def accepts(self, name: str, value: float) -> bool:
        if name == "position_min":
            return value < self.config["position_max"]
        if name == "position_max":
            return value > self.config["position_min"]
        return True

    def check_command(self, s: dict):
        mode = int(s["mode"])
        if mode == POSITION:
            sp = s["position_setpoint"]
            if self.below(sp, self.config["position_min"]):
                return self.pid("position_min"), sp
            if self.above(sp, self.config["position_max"]):
                return self.pid("position_max"), sp
        elif mode == VELOCITY:
            if self.above(abs(s["velocity_setpoint"]), self.config["max_velocity"]):
                return self.pid("max_velocity"), s["velocity_setpoint"]
        elif mode == CURRENT:
            if self.above(abs(s["current_setpoint"]), self.config["max_current"]):
                return self.pid("max_current"), s["current_setpoint"]
        return None

    def apply_command(self, t: float, s: dict) -> None:
        mode = int(s["mode"])
        self.seq = int(s["seq"])
        if mode != self.mode or self.mode == DISABLE:
            self.profile = self.x
            self.profile_v = self.v
        self.mode = mode
        self.stopping = False
        self.target = {POSITION: s.get("position_setpoint"), VELOCITY: s.get("velocity_setpoint"),
                       CURRENT: s.get("current_setpoint")}.get(mode, 0.0) or 0.0

    def _check_limits(self, t: float) -> None:
        lo, hi = self.config["position_min"], self.config["position_max"]
        if self.x > hi + LIMIT_MARGIN_M or self.x < lo - LIMIT_MARGIN_M:
            self.raise_fault(t, "POSITION_LIMIT", detail=self.pid("position_max" if self.x > hi else "position_min"),
                             value=self.x)

    def status2(self) -> dict:
        mode = self.mode
        return {"mode": mode, "enabled": int(mode != DISABLE), "at_target": int(self.at_target()),
                "limit": int(self.at_limit), "saturated": int(self.saturated),
                "following_error": self.following_error, "supply_voltage": self.supply_voltage(), "seq": self.seq}

    def at_target(self) -> bool:
        if self.mode == POSITION:
            return abs(self.target - self.x) < 2e-5 and abs(self.v) < 1e-4
        if self.mode == VELOCITY:
            return abs(self.target - self.v) < 1e-4
        return self.mode == DISABLE and self.v == 0.0

    def supply_voltage(self) -> float:
        return 24.0

    def send_status(self, t: float) -> None:
        self._queue(t, "STATUS", position=self.measured_position(), velocity=self.v, current=self.measured_current())
        self._queue(t, "STATUS2", **self.status2())

    def describe(self) -> dict:
        return {**super().describe(), "position_m": self.x, "velocity_mps": self.v, "mode": self.mode}


class DcMotorFirmware(_MotorBase):
    """Cascaded drive at the simulator substep rate: position P (+ velocity feed-forward from a
    trapezoid-free rate-limited profile) -> velocity PI -> current (first-order, voltage-limited)."""

    def _init_physics(self) -> None:
        super()._init_physics()
        m = self.model
        self.omega = 0.0
        self.i = 0.0
        self.integral = 0.0
        self.profile = 0.0
        self.profile_v = 0.0
        self.stopping = False
        self.rad_per_m = 2 * math.pi / m.lead_m_per_rev
        self._still: tuple | None = None       # inputs of the last substep that left the drive at rest (physics_wake)
        self._drift: tuple[float, float] | None = None   # (di, dintegral) per substep of a stalled drive's wind-up
        self._drift_until = math.inf           # how far that wind-up is safe to integrate in closed form, s
        self._physics_t = -math.inf            # time of the last physics substep
        self.back_efficiency = max(0.0, 2.0 - 1.0 / m.screw_efficiency)   # <= 0.5 forward: self-locking
        wb = 2 * math.pi * m.velocity_bandwidth_hz
        self.kp_v = m.inertia_kgm2 * wb / m.torque_constant_nm_a
        self.ki_v = self.kp_v * wb / 10.0      # PI zero at a tenth of the bandwidth: little overshoot
        self._decay: dict = {}                 # substep -> exp(-dt / current_time_constant_s)
        self._constants: tuple = (None,)       # (model, ...) of :meth:`_cascade_constants`, for that model

    def _cascade_constants(self) -> tuple:
        """The model's constants the substep reads, with the model they belong to first (a CiA 402 drive
        replaces its model when its object dictionary changes): profile acceleration, position gain, inertia,
        torque constant, supply, resistance, viscous friction, rad/m, rad/m x screw efficiency (the lifting
        load's divisor), back-drive efficiency and the velocity PI gains (the last four fixed at power-on)."""
        m = self.model
        return (m, m.acceleration_m_s2, m.position_gain_per_s, m.inertia_kgm2, m.torque_constant_nm_a,
                m.supply_voltage_v, m.resistance_ohm, m.viscous_nms, self.rad_per_m,
                self.rad_per_m * m.screw_efficiency, self.back_efficiency, self.kp_v, self.ki_v)

    def _reset_physics_outputs(self) -> None:
        super()._reset_physics_outputs()
        self.i = 0.0
        self.integral = 0.0
        self.profile = self.x
        self.profile_v = 0.0
        self._still = self._drift = None

    def supply_voltage(self) -> float:
        return self.model.supply_voltage_v

    def physics_wake(self, t: float) -> float:
        """``inf`` once disabled and at rest (physics would only write the same zeros again), or at a fixed
        point of the cascade: the last substep left every state variable as it was, and its inputs (command,
        load, saturation, limits, model) are still the same, so every further substep would do the same.  A drive
        holding its position against a load the self-locking screw carries is such a point but for its PI
        integrator, which winds up by a constant amount per substep while the carriage stays stalled: it
        sleeps too, up to the horizon within which the wind-up cannot free the carriage, and the skipped
        substeps' wind-up is added in closed form when it wakes (:meth:`_catch_up`).  The plant's next force
        change wakes it through ``external_force_n``, a frame or a fault event through the simulator."""
        still = self._still
        if still is None and self.mode != DISABLE:
            return t                                       # moving (the common case): every substep
        idle = (self.mode == DISABLE and not self.stopping and self.omega == 0.0 and self.i == 0.0
                and self.integral == 0.0 and self.v == 0.0 and self.profile == self.x and self.profile_v == 0.0
                and not self.at_limit and self.following_error == 0.0)
        if idle:
            return math.inf
        if still is not None and still == self._physics_inputs():
            return self._drift_until if self._drift is not None else math.inf
        return t

    def _physics_inputs(self) -> tuple:
        """What the cascade reads besides its own state: command, load, saturation, the configured limits and
        the model (a CiA 402 drive sets the latter two from its object dictionary)."""
        return (self.mode, self.stopping, self.target, self._external_force_n, self.saturation_limit,
                _configured_limits(self.config), self.model)

    def measured_position(self) -> float:
        q = self.model.lead_m_per_rev / self.model.encoder_counts_per_rev
        return round(self.x / q) * q

    def measured_current(self) -> float:
        return self.i

    def physics(self, t: float, dt: float) -> None:
        """One substep of the cascade (asleep at a fixed point: nothing, or a stalled drive's wind-up).

        The hot loop of the simulator (every DC drive, every substep it moves): the arithmetic is that of
        the cascade operation for operation, with the state in locals, the clips as conditional expressions
        and each attribute written once, after the substep; the inputs tuple (:meth:`_physics_inputs`) is
        built only where the rest detection or a fault needs it."""
        if self._still is not None and self._sleep_through(t, dt):
            return
        if self._drift is not None:
            self._catch_up(t, dt)
            self._drift = None
        self._physics_t = t
        self._still = None
        config = self.config
        imax = config["max_current"]
        mode = self.mode
        omega = self.omega
        x = self.x
        i_before = self.i
        integral = integral_before = self.integral
        profile = self.profile
        profile_v = self.profile_v
        before = (profile, profile_v, self.v, self.at_limit, self.saturated, self.following_error)
        at_limit = False
        following_error = 0.0
        constants = self._constants
        if constants[0] is not self.model:
            constants = self._constants = self._cascade_constants()
        (_, acc, position_gain, inertia, kt, supply_v, resistance, viscous, rad_per_m, lift_divisor, back_efficiency,
         kp_v, ki_v) = constants
        if mode == DISABLE:
            if not (self.stopping and abs(omega) > 1e-2):    # quick stop until below 0.01 rad/s, then hold
                self._hold_disabled()
                return
            i_sp = -kp_v * omega                     # quick stop at the current limit
            i_sp = i_sp if i_sp < imax else imax
            i_sp = i_sp if i_sp > -imax else -imax
        elif mode == CURRENT:
            i_sp = self.target
        else:
            vmax = config["max_velocity"]
            v_prev = profile_v
            adt = acc * dt
            if mode == POSITION:
                # trapezoidal profile: accelerate to vmax, decelerate to stop at the target
                err = self.target - profile
                if err == 0.0 and profile_v == profile_v:
                    step, profile_v = err, 0.0           # on the target: what the profile below gives there
                else:
                    v_des = math.sqrt(2.0 * acc * abs(err))
                    v_des = math.copysign(v_des if v_des < vmax else vmax, err)
                    d = v_des - profile_v
                    d = d if d < adt else adt
                    profile_v += d if d > -acc * dt else -acc * dt
                    step = profile_v * dt
                    if abs(step) >= abs(err):
                        step, profile_v = err, 0.0
                profile += step
                v_cmd = step / dt + position_gain * (profile - x)
                v_cmd = v_cmd if v_cmd < vmax else vmax
                v_cmd = v_cmd if v_cmd > -vmax else -vmax
                following_error = profile - x
            else:
                v_cmd, profile_v, at_limit = self._velocity_profile(x, profile_v, acc, adt, dt)
            err = v_cmd * rad_per_m - omega
            integral = integral + ki_v * err * dt
            integral = integral if integral < imax else imax
            integral = integral if integral > -imax else -imax
            dv = profile_v - v_prev
            # acceleration feed-forward; a steady profile gives the signed zero the product would give
            i_ff = inertia * dv / dt * rad_per_m / kt if dv else dv
            i_sp = kp_v * err + integral + i_ff          # PI + acceleration feed-forward
        i_sp = i_sp if i_sp < imax else imax
        i_sp = i_sp if i_sp > -imax else -imax
        headroom = (supply_v - kt * abs(omega)) / resistance
        sat = False
        if self.saturation_limit is not None:
            i_sp, sat = self.saturate(i_sp, imax)
        saturated = sat or abs(i_sp) >= imax - 1e-12
        if abs(i_sp) > headroom:
            i_sp, saturated = math.copysign(headroom if not 0.0 > headroom else 0.0, i_sp), True
        decay = self._decay.get(dt)
        if decay is None:
            decay = self._decay[dt] = math.exp(-dt / self.model.current_time_constant_s)
        i = i_sp + (i_before - i_sp) * decay
        drive = kt * i
        if omega > 0:
            direction = 1
        elif omega < 0:
            direction = -1
        else:
            direction = (drive > 0) - (drive < 0)
        f = self._external_force_n
        if direction and f * direction < 0:
            load = f / lift_divisor              # the motor lifts the load through the screw
        else:
            load = f / rad_per_m * back_efficiency   # an aiding load back-drives (0: self-locking)
        torque = drive + load - viscous * omega
        omega_new = omega + torque / inertia * dt
        if direction and omega_new * direction < 0:
            omega_new = 0.0                                           # stops at zero; the next step decides
        v = omega_new / rad_per_m
        x_new = x + v * dt
        self.omega = omega_new
        self.v = v
        self.x = x_new
        self.i = i
        self.integral = integral
        self.profile = profile
        self.profile_v = profile_v
        self.at_limit = at_limit
        self.saturated = saturated
        self.following_error = following_error
        lo, hi = config["position_min"], config["position_max"]
        inputs = None                           # the inputs before a fault raised below
        if mode == POSITION and following_error and abs(following_error) > config["max_following_error"]:
            inputs = self._physics_inputs()
            self.raise_fault(t, "FOLLOWING_ERROR", detail=self.pid("max_following_error"), value=following_error)
        if x_new > hi + LIMIT_MARGIN_M or x_new < lo - LIMIT_MARGIN_M:
            inputs = inputs or self._physics_inputs()
            self._check_limits(t)
        if (omega_new == omega and x_new == x
                and before == (self.profile, self.profile_v, v, self.at_limit, saturated, following_error)):
            self._at_rest(t, dt, inputs, i - i_before, self.integral - integral_before, omega, direction, torque,
                          i, i_sp, min(imax - 1e-12, headroom))

    def _sleep_through(self, t: float, dt: float) -> bool:
        """Asleep at a fixed point with the same inputs (a STATUS or heartbeat tick of a sleeping drive):
        the substep would leave the state as it is, or wind a stalled drive up by its constant step (added
        here up to ``t``).  False when the substep is to be computed (inputs changed, or the wind-up's
        horizon reached)."""
        if self._still != self._physics_inputs():
            return False
        drift = self._drift
        if drift is not None:
            if not t < self._drift_until:
                return False
            n = round((t + dt - self._physics_t) / dt) - 1     # :meth:`_catch_up` to t + dt
            if n > 0:
                self.i += n * drift[0]
                self.integral += n * drift[1]
        self._physics_t = t
        return True

    def _hold_disabled(self) -> None:
        """Disabled and stopped: every output to rest, the profile on the carriage."""
        self.at_limit = False
        self.following_error = 0.0
        self.stopping = False
        self.omega = self.v = 0.0
        self.i = 0.0
        self.integral = 0.0
        self.profile, self.profile_v = self.x, 0.0

    def _velocity_profile(self, x: float, profile_v: float, acc: float, adt: float, dt: float) -> tuple:
        """Velocity mode: the profile velocity ramped towards the target at the profile acceleration, held at
        0 at a soft limit; (velocity command, profile velocity, at the limit)."""
        config = self.config
        d = self.target - profile_v
        d = d if d < adt else adt
        profile_v += d if d > -acc * dt else -acc * dt
        v_cmd = profile_v
        if (x >= config["position_max"] and v_cmd > 0) or (x <= config["position_min"] and v_cmd < 0):
            return 0.0, 0.0, True
        return v_cmd, profile_v, False

    def _at_rest(self, t: float, dt: float, inputs: tuple | None, di: float, dintegral: float, omega: float,
                 direction: int, torque: float, i: float, i_sp: float, cap_a: float) -> None:
        """After a substep that left the carriage, its profile and the flags as they were (the current and
        the integrator may have moved by ``di`` and ``dintegral``): sleep at a fixed point, or through a
        stall's steady wind-up (:meth:`_stalled`).  ``inputs``: the inputs before a fault raised in the
        substep (None: no fault, so unchanged)."""
        now = self._physics_inputs()
        if inputs is not None and now != inputs:
            return                                     # a fault raised above changed the mode: not at rest
        if di == 0.0 and dintegral == 0.0:
            self._still = now                          # a fixed point
        elif (omega == 0.0 and direction and torque * direction < 0.0 and self.saturation_limit is None
              and _steady_small_drift(di, dintegral)):
            self._stalled(t, dt, now, di, dintegral, i, i_sp, -torque * direction, cap_a)

    def _stalled(self, t: float, dt: float, inputs: tuple, di: float, dintegral: float, i: float, i_sp: float,
                 margin_nm: float, cap_a: float) -> None:
        """The carriage is stalled (the load through the self-locking screw beats the drive by ``margin_nm``)
        and only the current and the integrator move, by ``di`` and ``dintegral`` per substep.  Sleep for
        half the substeps within which that wind-up could free the carriage (|drive| reaching the load),
        let the current cross zero (the screw would then be back-driven), or reach the integrator's clip
        or saturation (``cap_a``).  Called only for a steady, small drift (:func:`_steady_small_drift`)."""
        rate = abs(dintegral)
        room = [margin_nm / (self.model.torque_constant_nm_a * abs(di)) if di else math.inf,
                (cap_a - abs(self.integral)) / rate if rate else math.inf,
                (cap_a - abs(i_sp)) / rate if rate else math.inf]
        if di * i < 0.0:
            room.append(abs(i) / abs(di))
        n = int(0.5 * min(room))
        if n >= 2:
            self._still, self._drift, self._drift_until = inputs, (di, dintegral), t + n * dt

    def _catch_up(self, t: float, dt: float) -> None:
        """Add the wind-up of the substeps after the last computed one and before ``t`` (closed form: a
        constant step per substep)."""
        di, dintegral = self._drift
        n = round((t - self._physics_t) / dt) - 1
        if n > 0:
            self.i += n * di
            self.integral += n * dintegral


def _steady_small_drift(di: float, dintegral: float) -> bool:
    """Whether a stalled drive's per-substep wind-up (``di`` of the current, ``dintegral`` of the integrator,
    A) is small enough to sleep through and already the steady one (the current following the integrator)."""
    return not (max(abs(di), abs(dintegral)) > STALL_DRIFT_MAX_A or abs(di - dintegral) > 1e-6 * abs(dintegral))


class StepperFirmware(_MotorBase):
    """Open-loop stepper: the reported position is the step count issued; steps are lost (true carriage
    stays put) while the load exceeds ``stall_force_n``."""

    def _init_physics(self) -> None:
        super()._init_physics()
        self.steps = 0           # steps issued (what the firmware reports)
        self.frac = 0.0
        self.stopping = False
        self.missed_steps = 0
        self._frac_step: tuple | None = None   # (mode, dt, fraction of a step per substep) of a rate move
        self._coast: tuple | None = None       # (t, dt, fraction per substep) while coasting between steps

    def _reset_physics_outputs(self) -> None:
        super()._reset_physics_outputs()
        self.frac = 0.0
        self.v = 0.0
        self._frac_step = self._coast = None

    def check_command(self, s: dict):
        if int(s["mode"]) == CURRENT:
            return 0, float(CURRENT)        # a stepper has no current mode
        return super().check_command(s)

    def physics_wake(self, t: float) -> float:
        """``inf`` while physics is a fixed point: disabled and at rest, or holding on the step of its
        position target (no step to issue, so the load, which only decides lost steps, changes nothing).
        Moving at a rate below one step per substep, the substeps before the next step only add to the
        fractional step (:meth:`_coast_until`)."""
        frac_step = self._frac_step
        if frac_step is not None and frac_step[0] == self.mode:
            return self._coast_until(t, frac_step[1], frac_step[2])
        if self.at_limit or self.v != 0.0 or self.frac != 0.0:
            return t
        if self.mode == DISABLE:
            return math.inf
        if self.mode != POSITION:
            return t
        m = self.model
        pos = self.steps * m.step_m
        if round(self.target / m.step_m) != self.steps or self.following_error != self.target - pos:
            return t
        rate_cap = min(m.max_step_rate_hz, self.config["max_velocity"] / m.step_m)
        if self.saturate(rate_cap, m.max_step_rate_hz)[1] != self.saturated:
            return t
        lo, hi = self.config["position_min"], self.config["position_max"]
        return math.inf if lo - LIMIT_MARGIN_M <= pos <= hi + LIMIT_MARGIN_M else t

    def _coast_until(self, t: float, dt: float, frac_step: float) -> float:
        """A rate move between two steps: the substeps before the next step (or before the next STATUS or
        heartbeat) change nothing but the fractional step, whose additions :meth:`_coast_through` makes when
        the stepper is next ticked; the time of that step's substep (``t``: the very next one)."""
        horizon = min(self.next_status_t, self.next_hb_t) - 1e-9
        frac = self.frac
        n = 0
        while n < COAST_MAX_SUBSTEPS:
            n += 1
            frac += frac_step
            if (int(frac) if frac >= 0 else -int(-frac)) or t + n * dt >= horizon:
                break
        if n == 1:
            return t
        self._coast = (t, dt, frac_step)
        return t + n * dt

    def _coast_through(self, t: float, coast: tuple) -> None:
        """The fractional steps of the substeps coasted through before ``t``: each substep's own addition
        (the same sum, bit for bit, as substep by substep)."""
        t0, dt, frac_step = coast
        frac = self.frac
        for _ in range(round((t - t0) / dt) - 1):
            frac += frac_step
        self.frac = frac

    def measured_position(self) -> float:
        return self.steps * self.model.step_m

    def measured_current(self) -> float:
        return self.model.holding_current_a if self.mode != DISABLE else 0.0

    def physics(self, t: float, dt: float) -> None:
        """One substep: issue the steps the rate allows towards the target (or at the commanded rate); the
        carriage follows unless the load stalls it.  Written for speed (state in locals, the target's step
        computed once, the clips as conditional expressions), the arithmetic operation for operation that
        of the substep as first written."""
        coast = self._coast
        if coast is not None:
            self._coast = None
            self._coast_through(t, coast)
        self._frac_step = None
        mode = self.mode
        self.at_limit = False
        if mode == DISABLE:
            self.v = 0.0
            self.frac = 0.0
            return
        m = self.model
        step_m = m.step_m
        max_rate = m.max_step_rate_hz
        config = self.config
        rate_cap = min(max_rate, config["max_velocity"] / step_m)
        if self.saturation_limit is None:
            self.saturated = False
        else:
            rate_cap, self.saturated = self.saturate(rate_cap, max_rate)
        steps = self.steps
        pos = steps * step_m
        target = self.target
        at_limit = False
        if mode == POSITION:
            target_steps = round(target / step_m)
            want = target_steps - steps
            rate = math.copysign(rate_cap, want) if want else 0.0
            self.following_error = target - pos
        else:
            rate = target / step_m
            rate = rate if rate < rate_cap else rate_cap
            rate = rate if rate > -rate_cap else -rate_cap
            if (pos >= config["position_max"] and rate > 0) or (pos <= config["position_min"] and rate < 0):
                rate, at_limit = 0.0, True
        frac = self.frac + rate * dt
        n = int(frac) if frac >= 0 else -int(-frac)
        if mode == POSITION:
            reach = abs(want)
            n = n if n < reach else reach
            n = n if n > -reach else -reach
            if n == want:
                frac = 0.0
        self.frac = frac - n
        force = self._external_force_n
        stalled = abs(force) > m.stall_force_n and (force > 0) != (rate > 0)
        if n:
            steps += n
            self.steps = steps
            if stalled:
                self.missed_steps += abs(n)        # the carriage does not follow: open loop loses steps
            else:
                self.x += n * step_m
        moving = rate != 0.0 and (mode != POSITION or target_steps != steps or n != 0)
        self.v = rate * step_m if moving and not stalled else 0.0
        self.at_limit = at_limit
        pos = steps * step_m
        if pos > config["position_max"] + LIMIT_MARGIN_M or pos < config["position_min"] - LIMIT_MARGIN_M:
            self._check_limits(t)
        elif mode != POSITION and rate != 0.0 and not at_limit:
            self._frac_step = (mode, dt, rate * dt)      # a rate move (:meth:`physics_wake`)

    def _check_limits(self, t: float) -> None:
        lo, hi = self.config["position_min"], self.config["position_max"]
        pos = self.steps * self.model.step_m
        if pos > hi + LIMIT_MARGIN_M or pos < lo - LIMIT_MARGIN_M:
            self.raise_fault(t, "POSITION_LIMIT", detail=self.pid("position_max" if pos > hi else "position_min"),
                             value=pos)
