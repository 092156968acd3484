"""Multi-stage (gain-scheduled, "switching") PID, paper 002 §4, as a pure clock-driven object.

The stage is chosen on the error magnitude |r - y| relative to the setpoint: stage 0 runs far from the
setpoint, stage k once |e| <= its ``within`` band.  Paper 002's default (``SwitchingPidConfig.paper_002``):
Kp = 1 until within 0.2 N, then Kp = 0.15; Ki = 3 and Kd = 0.15 throughout.

Control law (positional form, integrator state in output units so Ki changes never bump):

    u_raw = Kp e + I - Kd dy_f/dt,     y_f = first-order low-pass of y (derivative on filtered measurement)
    u     = rate_limit(clip(u_raw, out_min, out_max))
    I    += Ki e dt                                   (anti_windup "none")
    I    += Ki e dt  unless saturated further          ("clamp": conditional integration, I clipped to the limits)
    I'    = Ki e + (u - u_raw) / Tt                    ("back_calculation", Tt the tracking time; solved
                                                        exactly over dt while saturated)

Bumpless transfer: at a stage switch the integrator absorbs the change of the P and D terms so the
output is continuous.  The object never reads a clock: ``step(t, y)`` takes the time in seconds; dt is the
difference from the previous call, so it is correct at any rate (tested 100 Hz to 1 kHz).

Output units: generic.  Paper 002 does not give its PID output units (pulses or a step rate); the
runner maps ``command.output`` (= ``output_scale`` x the law's value) to its actuator, e.g. a motor
velocity in m/s.  Gain switches are returned with the command and kept in ``switches`` as
``GainSwitch(t, from_stage, to_stage, error)`` for events.jsonl.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

ANTI_WINDUP_MODES = ("none", "clamp", "back_calculation")
SWITCH_MODES = ("latch", "reevaluate")


@dataclass(frozen=True)
class GainStage:
    """One gain stage.  ``within``: the stage applies once |error| <= within (error units); stage 0 has inf."""

    kp: float
    ki: float
    kd: float
    within: float = math.inf


@dataclass(frozen=True)
class SwitchingPidConfig:
    """Switching PID parameters (error in measurement units, output in controller units).

    stages: ordered far to near, ``within`` strictly decreasing, the first ``inf``.
    switch_mode: "latch" (advance only, per setpoint; the notes' likely reading of paper 002) or
        "reevaluate" (every step, with ``switch_hysteresis`` to leave a near stage).
    relative_band: optional extra band as a fraction of |setpoint| (band = max(within, relative_band |r|)).
    anti_windup: "none", "clamp" or "back_calculation"; tracking_time_s: Tt for back-calculation
        (None: sqrt(Ti Td) of the active stage, or Ti when Kd = 0).
    derivative_filter_s: time constant of the measurement low-pass feeding the derivative, s.
    output_min/max: output limits (controller units, before ``output_scale``).
    rate_limit_per_s: max |du/dt| (controller units per second); inf for none.
    output_scale: multiplies the output handed to the runner (e.g. m/s per controller unit).
    bumpless: integrator absorbs the P/D jump at stage switches.
    max_dt_s: a larger gap between steps (a stall) is integrated as this dt, so one late step cannot
        dump a huge integral increment.
    nominal_rate_hz: documentation of the intended loop rate (the law uses the measured dt).
    """

    stages: tuple[GainStage, ...]
    switch_mode: str = "latch"
    switch_hysteresis: float = 0.0
    relative_band: float = 0.0
    anti_windup: str = "back_calculation"
    tracking_time_s: float | None = None
    derivative_filter_s: float = 0.05
    output_min: float = -math.inf
    output_max: float = math.inf
    rate_limit_per_s: float = math.inf
    output_scale: float = 1.0
    bumpless: bool = True
    max_dt_s: float = 0.1
    nominal_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        if not self.stages:
            raise ValueError("SwitchingPidConfig: at least one gain stage is needed")
        if not math.isinf(self.stages[0].within):
            raise ValueError("SwitchingPidConfig: stage 0 must have within=inf (it runs far from the setpoint)")
        for a, b in zip(self.stages, self.stages[1:]):
            if not b.within < a.within:
                raise ValueError(
                    f"SwitchingPidConfig: stage bands must strictly decrease, got {a.within} then {b.within}"
                )
        for i, s in enumerate(self.stages):
            if s.kp < 0 or s.ki < 0 or s.kd < 0 or s.within <= 0:
                raise ValueError(f"SwitchingPidConfig: stage {i} needs kp, ki, kd >= 0 and within > 0, got {s}")
        if self.switch_mode not in SWITCH_MODES:
            raise ValueError(f"SwitchingPidConfig: switch_mode must be one of {SWITCH_MODES}, got {self.switch_mode!r}")
        if self.anti_windup not in ANTI_WINDUP_MODES:
            raise ValueError(
                f"SwitchingPidConfig: anti_windup must be one of {ANTI_WINDUP_MODES}, got {self.anti_windup!r}"
            )
        if not self.output_min < self.output_max:
            raise ValueError(f"SwitchingPidConfig: output_min {self.output_min} must be < output_max {self.output_max}")
        if self.rate_limit_per_s <= 0 or self.derivative_filter_s < 0 or self.max_dt_s <= 0:
            raise ValueError("SwitchingPidConfig: rate_limit_per_s and max_dt_s must be > 0, derivative_filter_s >= 0")
        if self.tracking_time_s is not None and self.tracking_time_s <= 0:
            raise ValueError(f"SwitchingPidConfig: tracking_time_s must be > 0, got {self.tracking_time_s}")
        if self.switch_hysteresis < 0 or self.relative_band < 0:
            raise ValueError("SwitchingPidConfig: switch_hysteresis and relative_band must be >= 0")

    @classmethod
    def single(cls, kp: float, ki: float, kd: float, **kw) -> "SwitchingPidConfig":
        """An ordinary (one-stage) PID."""
        return cls(stages=(GainStage(kp, ki, kd),), **kw)

    @classmethod
    def paper_002(cls, **kw) -> "SwitchingPidConfig":
        """Paper 002 §4 two-stage tension PID (error in N): Kp 1 until within 0.2 N, then Kp 0.15; Ki 3, Kd 0.15.

        Paper values: the gains, the 0.2 N band and the 100 Hz rate.  Named assumptions (the paper gives no
        discrete form, filter, anti-windup or limits): latch per setpoint (notes: "switched in the second
        stage"), back-calculation anti-windup, a 50 ms derivative filter (5 samples at 100 Hz), output
        limits +-10 controller units (the runner's output_scale maps them to the motor).
        """
        defaults = dict(
            stages=(GainStage(1.0, 3.0, 0.15), GainStage(0.15, 3.0, 0.15, within=0.2)),
            switch_mode="latch", anti_windup="back_calculation", derivative_filter_s=0.05,
            output_min=-10.0, output_max=10.0, nominal_rate_hz=100.0,
        )
        defaults.update(kw)
        return cls(**defaults)


@dataclass(frozen=True)
class GainSwitch:
    """A stage change at time t (s) with the error (measurement units) that caused it."""

    t: float
    from_stage: int
    to_stage: int
    error: float

    def as_event(self) -> dict:
        """A plain, JSON-ready record for events.jsonl."""
        return {"t": self.t, "event": "gain_switch", "from_stage": self.from_stage,
                "to_stage": self.to_stage, "error": self.error}


@dataclass(frozen=True)
class PidCommand:
    """One step's result.  ``output`` is scaled by ``output_scale``; p/i/d are the unscaled terms."""

    t: float
    output: float
    stage: int
    error: float
    p: float
    i: float
    d: float
    saturated: bool
    valid: bool = True
    switch: GainSwitch | None = None


@dataclass
class _State:
    t: float | None = None
    integral: float = 0.0
    y_filtered: float = 0.0
    derivative: float = 0.0
    output: float = 0.0
    stage: int = 0
    stage_fresh: bool = True      # no stage chosen yet for this setpoint


class SwitchingPid:
    """Stage-switched PID stepped with explicit time.  ``reset`` -> ``set_target`` -> ``step`` ..."""

    def __init__(self, config: SwitchingPidConfig, target: float = 0.0) -> None:
        self.config = config
        self.target = float(target)
        self.switches: list[GainSwitch] = []
        self._s = _State()

    # -- setup -------------------------------------------------------------------------------------
    def reset(self, output: float = 0.0, target: float | None = None) -> None:
        """Forget history; the next step starts from ``output`` (controller units, unscaled)."""
        if target is not None:
            self.target = float(target)
        self._s = _State(integral=float(output), output=float(output))
        self.switches = []

    def set_target(self, target: float) -> None:
        """New setpoint.  Latch mode re-arms the stage choice; the integrator is kept (no bump)."""
        target = float(target)
        if not math.isfinite(target):
            raise ValueError(f"SwitchingPid.set_target: target must be finite, got {target}")
        if target != self.target:
            self._s.stage_fresh = True
        self.target = target

    @property
    def stage(self) -> int:
        return self._s.stage

    @property
    def integral(self) -> float:
        return self._s.integral

    def drain_switches(self) -> list[GainSwitch]:
        """Return and forget the recorded gain switches (for the runner's events.jsonl)."""
        out, self.switches = self.switches, []
        return out

    # -- stage selection ----------------------------------------------------------------------------
    def _band(self, k: int) -> float:
        return max(self.config.stages[k].within, self.config.relative_band * abs(self.target)) if k else math.inf

    def _deepest_stage(self, abs_e: float) -> int:
        k = 0
        for j in range(1, len(self.config.stages)):
            if abs_e <= self._band(j):
                k = j
        return k

    def _choose_stage(self, abs_e: float) -> int:
        s, cfg = self._s, self.config
        deepest = self._deepest_stage(abs_e)
        if s.stage_fresh or cfg.switch_mode == "latch":
            return deepest if s.stage_fresh else max(s.stage, deepest)
        # re-evaluate: go deeper at once; leave a near stage only beyond its band plus the hysteresis
        k = s.stage
        if deepest > k:
            return deepest
        while k > 0 and abs_e > self._band(k) + cfg.switch_hysteresis:
            k -= 1
        return k

    # -- the law ------------------------------------------------------------------------------------
    def step(self, t: float, measurement: float) -> PidCommand:
        """Advance to time ``t`` (s) with the measurement; return the command.

        A NaN/inf measurement holds the previous output and freezes the state (``valid=False``).
        """
        cfg, s = self.config, self._s
        t = float(t)
        if s.t is not None and t < s.t:
            raise ValueError(f"SwitchingPid.step: time went backwards ({t} < {s.t})")
        y = float(measurement)
        if not math.isfinite(y):
            return PidCommand(t, s.output * cfg.output_scale, s.stage, math.nan, 0.0, s.integral, 0.0,
                              False, valid=False)
        first = s.t is None
        dt = 0.0 if first else min(t - s.t, cfg.max_dt_s)
        e = self.target - y

        # derivative on the low-pass-filtered measurement (exact discretisation: rate independent)
        if first:
            s.y_filtered, s.derivative = y, 0.0
        elif dt > 0:
            alpha = 1.0 - math.exp(-dt / cfg.derivative_filter_s) if cfg.derivative_filter_s > 0 else 1.0
            y_new = s.y_filtered + alpha * (y - s.y_filtered)
            s.derivative = (y_new - s.y_filtered) / dt
            s.y_filtered = y_new

        # stage choice and bumpless transfer
        old = s.stage
        new = self._choose_stage(abs(e))
        s.stage_fresh = False
        switch = None
        if new != old:
            g_old, g_new = cfg.stages[old], cfg.stages[new]
            if cfg.bumpless and not first:
                s.integral += (g_old.kp - g_new.kp) * e - (g_old.kd - g_new.kd) * s.derivative
            s.stage = new
            if not first:               # the first step's choice is an initial condition, not a switch
                switch = GainSwitch(t, old, new, e)
                self.switches.append(switch)
        g = cfg.stages[s.stage]

        p = g.kp * e
        d = -g.kd * s.derivative
        u_raw = p + s.integral + d
        u = min(max(u_raw, cfg.output_min), cfg.output_max)
        if not first and math.isfinite(cfg.rate_limit_per_s):
            du = cfg.rate_limit_per_s * dt
            u = min(max(u, s.output - du), s.output + du)
        saturated = u != u_raw

        # integrator update (after the output, so this step's output used the previous integral)
        if dt > 0:
            if cfg.anti_windup == "none":
                s.integral += g.ki * e * dt
            elif cfg.anti_windup == "clamp":
                pushing_out = (u_raw > u and e > 0) or (u_raw < u and e < 0)
                if not pushing_out:
                    s.integral += g.ki * e * dt
                s.integral = min(max(s.integral, cfg.output_min), cfg.output_max)
            elif not saturated:
                s.integral += g.ki * e * dt
            else:
                # I' = Ki e + (u - u_raw) / Tt solved exactly over dt (e, u held): stable for any dt/Tt
                # and the same equilibrium I = u - Kp e - D + Ki e Tt at every loop rate
                tt = self._tracking_time(g)
                s.integral += (u - u_raw + g.ki * e * tt) * (1.0 - math.exp(-dt / tt))
        s.output, s.t = u, t
        return PidCommand(t, u * cfg.output_scale, s.stage, e, p, s.integral, d, saturated, True, switch)

    def _tracking_time(self, g: GainStage) -> float:
        if self.config.tracking_time_s is not None:
            return self.config.tracking_time_s
        if g.ki > 0 and g.kp > 0:
            ti = g.kp / g.ki
            return math.sqrt(ti * g.kd / g.kp) if g.kd > 0 else ti
        return 1.0 / g.ki if g.ki > 0 else 1.0
