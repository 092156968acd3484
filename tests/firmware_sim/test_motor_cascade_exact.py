"""The DC drive's cascade substep (``DcMotorFirmware.physics``, written for speed) is bit for bit the
reference arithmetic below (the substep as first written: one attribute read per use, a tuple of inputs
built before the substep, clip calls): the same state after every substep, the same wake times and the same
frames, through every mode, quick stops, saturation, limits, following-error faults, stalls against the
self-locking screw (with their closed-form wind-up) and signed zeros."""
from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.motor import CURRENT, DISABLE, LIMIT_MARGIN_M, POSITION, STALL_DRIFT_MAX_A, VELOCITY, DcMotorFirmware
from firmware_sim.registry import make_firmware
from protocol.bench_file import load_bench
from protocol.codec import get_codec
from protocol.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
STATE = ("mode", "stopping", "target", "x", "v", "omega", "i", "integral", "profile", "profile_v", "at_limit",
         "saturated", "following_error", "_drift", "_drift_until", "_physics_t", "state", "fault_code")


class ReferenceDcMotor(DcMotorFirmware):
    """The cascade substep in its reference form (an independent statement of the same arithmetic)."""

    def physics_wake(self, t: float) -> float:
        """The cascade's wake time as the reference computes it."""
        idle = (self.mode == DISABLE and not self.stopping and self.omega == 0.0 and self.i == 0.0
                and self.integral == 0.0 and self.v == 0.0 and self.profile == self.x and self.profile_v == 0.0
                and not self.at_limit and self.following_error == 0.0)
        if idle:
            return math.inf
        if self._still is not None and self._still == self._physics_inputs():
            return self._drift_until if self._drift is not None else math.inf
        return t

    def _physics_inputs(self) -> tuple:
        """What the cascade reads besides its own state: command, load, saturation, the configured limits and
        the model (a CiA 402 drive sets the latter two from its object dictionary)."""
        c = self.config
        return (self.mode, self.stopping, self.target, self._external_force_n, self.saturation_limit,
                c["max_current"], c["max_velocity"], c["position_min"], c["position_max"], c["max_following_error"],
                self.model)

    def physics(self, t: float, dt: float) -> None:
        # the arithmetic of the cascade, operation for operation; locals and conditional clips instead of
        # attribute reads and min/max calls (the hot loop of the simulator: every motor, every substep)
        m = self.model
        config = self.config
        imax = config["max_current"]
        vmax = config["max_velocity"]
        lo, hi = config["position_min"], config["position_max"]
        drift = self._drift
        if (self._still is not None and self._still == self._physics_inputs()
                and (drift is None or t < self._drift_until)):
            # at rest with the same inputs (a STATUS or heartbeat tick of a sleeping drive): the substep
            # would leave the state as it is, or wind a stalled drive up by its constant step
            if drift is not None:
                self._catch_up(t + dt, dt)
            self._physics_t = t
            return
        if drift is not None:
            self._catch_up(t, dt)
            self._drift = None
        self._physics_t = t
        mode = self.mode
        omega = self.omega
        x = self.x
        inputs = self._physics_inputs()
        i_before, integral_before = self.i, self.integral
        before = (self.profile, self.profile_v, self.v, self.at_limit, self.saturated, self.following_error)
        self.at_limit = False
        self._still = None
        following_error = 0.0
        if mode == DISABLE:
            if self.stopping and abs(omega) > 1e-2:      # quick stop until below 0.01 rad/s, then hold
                i_sp = -self.kp_v * omega          # quick stop at the current limit
                i_sp = _clip(i_sp, imax)
            else:
                self.following_error = 0.0
                self.stopping = False
                self.omega = self.v = 0.0
                self.i = 0.0
                self.integral = 0.0
                self.profile, self.profile_v = x, 0.0
                return
        elif mode == CURRENT:
            i_sp = self.target
        else:
            acc = m.acceleration_m_s2
            v_prev = profile_v = self.profile_v
            adt = acc * dt
            if mode == POSITION:
                # trapezoidal profile: accelerate to vmax, decelerate to stop at the target
                profile = self.profile
                err = self.target - profile
                v_des = math.sqrt(2.0 * acc * abs(err))
                v_des = math.copysign(v_des if v_des < vmax else vmax, err)
                d = v_des - profile_v
                d = d if d < adt else adt
                profile_v += d if d > -acc * dt else -acc * dt
                step = profile_v * dt
                if abs(step) >= abs(err):
                    step, profile_v = err, 0.0
                profile += step
                self.profile = profile
                v_cmd = step / dt + m.position_gain_per_s * (profile - x)
                v_cmd = _clip(v_cmd, vmax)
                following_error = profile - x
            else:
                d = self.target - profile_v
                d = d if d < adt else adt
                profile_v += d if d > -acc * dt else -acc * dt
                v_cmd = profile_v
                if (x >= hi and v_cmd > 0) or (x <= lo and v_cmd < 0):
                    v_cmd, self.at_limit = 0.0, True
                    profile_v = 0.0
            self.profile_v = profile_v
            rad_per_m = self.rad_per_m
            err = v_cmd * rad_per_m - omega
            integral = self.integral + self.ki_v * err * dt
            integral = _clip(integral, imax)
            self.integral = integral
            i_ff = m.inertia_kgm2 * (profile_v - v_prev) / dt * rad_per_m / m.torque_constant_nm_a
            i_sp = self.kp_v * err + integral + i_ff     # PI + acceleration feed-forward
        self.following_error = following_error
        i_sp = _clip(i_sp, imax)
        kt = m.torque_constant_nm_a
        headroom = (m.supply_voltage_v - kt * abs(omega)) / m.resistance_ohm
        sat = False
        if self.saturation_limit is not None:
            i_sp, sat = self.saturate(i_sp, imax)
        saturated = sat or abs(i_sp) >= imax - 1e-12
        if abs(i_sp) > headroom:
            i_sp, saturated = math.copysign(headroom if not 0.0 > headroom else 0.0, i_sp), True
        self.saturated = saturated
        decay = self._decay.get(dt)
        if decay is None:
            decay = self._decay[dt] = math.exp(-dt / m.current_time_constant_s)
        i = self.i = i_sp + (self.i - i_sp) * decay
        drive = kt * i
        direction = (omega > 0) - (omega < 0) or (drive > 0) - (drive < 0)
        f = self._external_force_n
        rad_per_m = self.rad_per_m
        if direction and f * direction < 0:
            load = f / (rad_per_m * m.screw_efficiency)          # the motor lifts the load through the screw
        else:
            load = f / rad_per_m * self.back_efficiency          # an aiding load back-drives (0: self-locking)
        torque = drive + load - m.viscous_nms * omega
        omega_new = omega + torque / m.inertia_kgm2 * dt
        if direction and omega_new * direction < 0:
            omega_new = 0.0                                           # stops at zero; the next step decides
        self.omega = omega_new
        v = self.v = omega_new / rad_per_m
        x_new = self.x = x + v * dt
        if mode == POSITION and following_error and abs(following_error) > config["max_following_error"]:
            self.raise_fault(t, "FOLLOWING_ERROR", detail=self.pid("max_following_error"), value=following_error)
        if x_new > hi + LIMIT_MARGIN_M or x_new < lo - LIMIT_MARGIN_M:
            self._check_limits(t)
        if (omega_new == omega and x_new == x
                and before == (self.profile, self.profile_v, v, self.at_limit, saturated, following_error)
                and self._physics_inputs() == inputs):     # (a fault raised above changed the mode: not at rest)
            di, dintegral = i - i_before, self.integral - integral_before
            if di == 0.0 and dintegral == 0.0:
                self._still = inputs                       # a fixed point
            elif omega == 0.0 and direction and torque * direction < 0.0 and self.saturation_limit is None:
                self._stalled(t, dt, inputs, di, dintegral, i, i_sp, -torque * direction,
                              min(imax - 1e-12, headroom))

    def _stalled(self, t: float, dt: float, inputs: tuple, di: float, dintegral: float, i: float, i_sp: float,
                 margin_nm: float, cap_a: float) -> None:
        """The reference sleeps a stall only for a steady, small drift, checked here rather than by the
        caller (the sleep itself is the firmware's)."""
        if max(abs(di), abs(dintegral)) > STALL_DRIFT_MAX_A or abs(di - dintegral) > 1e-6 * abs(dintegral):
            return
        super()._stalled(t, dt, inputs, di, dintegral, i, i_sp, margin_nm, cap_a)


def _clip(value: float, limit: float) -> float:
    """``max(-limit, min(limit, value))``, the same result for every float (ties and signed zeros included)."""
    value = value if value < limit else limit
    return value if value > -limit else -limit


def _bits(value):
    if isinstance(value, float):
        return ("f", struct.pack("<d", value))
    if isinstance(value, tuple):
        return tuple(_bits(v) for v in value)
    return (type(value).__name__, value)


def _pair():
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    entry = bench.of_class("motor")[0]
    spec, codec = load_spec(), get_codec()
    fast = make_firmware(bench, entry, spec, codec, 0)
    ref = ReferenceDcMotor(fast.entry, spec, codec, np.random.default_rng(0), fast.model, 0.0)
    assert type(fast) is DcMotorFirmware
    for fw in (fast, ref):                       # limits within reach of the script's targets
        fw.config["position_min"], fw.config["position_max"] = -0.01, 0.01
    return fast, ref


def _script(rng: np.random.Generator, n: int):
    """``n`` substeps of random inputs held for random stretches: (mode, stopping, target, force, saturation,
    max_following_error) per substep."""
    out = []
    while len(out) < n:
        mode = int(rng.choice([POSITION, POSITION, VELOCITY, CURRENT, DISABLE]))
        target = {POSITION: float(rng.choice([0.0, -0.0, rng.uniform(-0.012, 0.012), rng.uniform(-1e-6, 1e-6)])),
                  VELOCITY: float(rng.choice([0.0, -0.0, rng.uniform(-0.02, 0.02)])),
                  CURRENT: float(rng.choice([0.0, rng.uniform(-2.0, 2.0)])), DISABLE: 0.0}[mode]
        force = float(rng.choice([0.0, -0.0, rng.uniform(-40.0, 40.0), rng.uniform(-3.0, 3.0), 100.0, -100.0]))
        saturation = None if rng.random() < 0.7 else float(rng.uniform(0.05, 1.0))
        following = math.inf if rng.random() < 0.8 else float(rng.uniform(1e-5, 1e-3))
        stopping = bool(rng.random() < 0.5)
        hold = int(rng.choice([1, 3, 20, 200, 600]))
        out += [(mode, stopping, target, force, saturation, following)] * hold
    return out[:n]


def _apply(fw, inputs) -> None:
    """A new command, load, saturation and following-error limit, as the firmware takes them."""
    mode, stopping, target, force, saturation, following = inputs
    if mode != fw.mode or fw.mode == DISABLE:
        fw.profile, fw.profile_v = fw.x, fw.v
    fw.mode, fw.target, fw.external_force_n, fw.saturation_limit = mode, target, force, saturation
    fw.stopping = stopping if mode == DISABLE else False
    fw.config["max_following_error"] = following
    if fw.state == fw.S["FAULT"]:
        fw.state, fw.fault_code = fw.S["OPERATIONAL"], 0


def _run(drives, script, seen=None) -> None:
    """Substep the drives through the script (every substep, as ``stepping="substep"`` does); after each,
    assert that all drives agree bit for bit (state, wake time, frames); ``seen`` collects the branches hit."""
    dt, t = 0.001, 0.0
    previous = None
    for step, inputs in enumerate(script):
        t += dt
        if inputs != previous:
            if seen is not None and drives[0].state == drives[0].S["FAULT"]:
                seen.add("fault")
            for fw in drives:
                _apply(fw, inputs)
            previous = inputs
        for fw in drives:
            fw.physics(t, dt)
        got = [([_bits(getattr(fw, k)) for k in STATE], fw._still is None, _bits(fw.physics_wake(t)),
                [(m.arbitration_id, bytes(m.data), m.timestamp) for m in fw.outbox]) for fw in drives]
        assert all(g == got[0] for g in got), step
        fw = drives[0]
        if seen is not None:
            seen.add(("mode", fw.mode))
            seen |= {name for name, hit in (("at_limit", fw.at_limit), ("saturated", fw.saturated),
                                            ("still", fw._still is not None), ("drift", fw._drift is not None),
                                            ("quick stop", fw.stopping and abs(fw.omega) > 1e-2)) if hit}
        if abs(fw.x) > 0.01 + LIMIT_MARGIN_M:      # beyond the limit switch (a fault): back to the middle
            for fw in drives:
                fw.x = fw.profile = 0.0
                fw.v = fw.omega = fw.profile_v = 0.0


# to the soft limit at full speed (at_limit), then beyond it (POSITION_LIMIT), then hard back (quick stop)
LIMITS = ([(VELOCITY, False, 0.01, 0.0, None, math.inf)] * 1500 + [(CURRENT, False, 1.0, 0.0, None, math.inf)] * 300
          + [(DISABLE, True, 0.0, 0.0, None, math.inf)] * 100)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_fast_substep_is_the_reference_substep_bit_for_bit(seed):
    _run(_pair(), LIMITS + _script(np.random.default_rng(seed), 6000))


def test_a_stalled_drive_winds_up_and_sleeps_as_the_reference_does():
    """Held 0.1 um short of its target against a load the screw cannot lift (the closed-form wind-up)."""
    drives = _pair()
    for fw in drives:
        fw.mode, fw.target, fw.profile = POSITION, 0.001, 0.001
        fw.x = 0.001 - 1e-7
    seen: set = set()
    _run(drives, [(POSITION, False, 0.001, -20.0, None, math.inf)] * 3000, seen)
    assert "drift" in seen


def test_the_script_reaches_every_branch_of_the_substep():
    """The comparison above covers what it claims: faults, limits, saturation, stops, rests."""
    seen: set = set()
    fast, _ = _pair()
    _run([fast], LIMITS + _script(np.random.default_rng(1), 6000), seen)
    assert {("mode", m) for m in (POSITION, VELOCITY, CURRENT, DISABLE)} <= seen
    assert {"fault", "at_limit", "saturated", "still", "quick stop"} <= seen, seen
