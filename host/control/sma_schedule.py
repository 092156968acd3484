"""SMA current scheduling on the lumped thermal model (paper 000 §2.5 Eq. 19, §4, §5.5).

``BoostHoldSchedule`` reaches the lock temperature in the least time the driver allows without
exceeding a configured maximum: for the first-order model m c dT/dt = I^2 R - h A (T - T0), the
time-optimal input under a state bound is bang (maximum current) until the aim temperature, then the
holding current.  Each step picks the current that would land exactly on the aim temperature after one
predicted interval (exact zero-order-hold solution of the model), clipped to the driver's limits: this
is maximum current while far below and the Eq. (19) holding current at the aim, never overshooting it.
The aim is ``hold_temperature_c``, lowered to ``max_temperature_c - n sigma`` when the temperature
estimate is uncertain, and to the robust ceiling T0 + (max - T0)/(1 + u) for a model gain uncertainty u.

``ConstantCurrentSchedule`` is the comparison baseline: one constant current (default: the Eq. 19
current whose steady temperature is the hold temperature, i.e. the safe constant current).

Both are stepped ``step(t, temperature_c, temperature_std_c=0) -> SmaCommand`` with the (estimated)
temperature; ``engage(t)`` starts heating, ``release(t)`` switches off.  They report the predicted time
to lock (at the present schedule) and the predicted time until unlocked after a switch-off now.
The thermal model is ``models.sma_thermal`` (not duplicated here).
"""
from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from enum import Enum

from models.sma_thermal import SmaThermalParams, current_for_temperature_a, steady_temperature_c, time_to_reach_s


class SmaPhase(str, Enum):
    OFF = "off"            # no current, unlocked
    HEATING = "heating"    # current on, below the lock temperature
    LOCKED = "locked"      # current on, at or above the lock temperature
    COOLING = "cooling"    # switched off, still above the unlock temperature


@dataclass(frozen=True)
class SmaScheduleConfig:
    """Scheduler parameters (degC, A, s).  Paper 000 values cited; the rest are named assumptions."""

    thermal: SmaThermalParams = field(default_factory=SmaThermalParams)   # paper 000 Table 2 (+ assumed m c)
    lock_temperature_c: float = 80.0      # paper 000 Table 2/§3.2: G_T = 35 GPa constant for T >= 80 degC
    hold_temperature_c: float = 85.0      # assumed: 5 K above lock so a model or sensor error does not drop out
    max_temperature_c: float = 100.0      # assumed default of the configured maximum (spring training margin)
    unlock_temperature_c: float = 70.0    # assumed: with the model's tau ~107 s, cooling 85 -> 70 degC takes
                                          # ~28 s, matching the paper's 22-29 s release (§5.5)
    driver_max_current_a: float = 2.0     # paper 000 §5.4: highest current used (2 A); the driver limit
    driver_max_duty: float = 1.0          # PWM duty limit (fraction of the period at max current)
    sigma_margin: float = 3.0             # aim at most max - sigma_margin * estimate std below the maximum
    model_gain_uncertainty: float = 0.0   # relative uncertainty u of the model's steady rise R/(h A); the aim
                                          # rise is cut to (max - T0)/(1 + u) so a spring heating (1 + u)x
                                          # faster than modelled stays below max.  Set it (e.g. 0.3) when
                                          # running without a temperature sensor: the estimator's white
                                          # process noise does not capture a systematic model error.
    nominal_dt_s: float = 0.01            # predicted step interval before one has been measured

    def __post_init__(self) -> None:
        a = self.thermal.ambient_c
        if not (a < self.unlock_temperature_c < self.lock_temperature_c <= self.hold_temperature_c
                < self.max_temperature_c):
            raise ValueError(
                "SmaScheduleConfig: need ambient < unlock < lock <= hold < max temperature, got "
                f"{a}, {self.unlock_temperature_c}, {self.lock_temperature_c}, {self.hold_temperature_c}, "
                f"{self.max_temperature_c} degC")
        if self.driver_max_current_a <= 0 or not 0 < self.driver_max_duty <= 1:
            raise ValueError("SmaScheduleConfig: driver_max_current_a > 0 and 0 < driver_max_duty <= 1 needed")
        if self.sigma_margin < 0 or self.nominal_dt_s <= 0 or self.model_gain_uncertainty < 0:
            raise ValueError("SmaScheduleConfig: sigma_margin >= 0, model_gain_uncertainty >= 0 and "
                             "nominal_dt_s > 0 needed")
        if self.robust_ceiling_c < self.lock_temperature_c:
            raise ValueError(
                f"SmaScheduleConfig: with model_gain_uncertainty {self.model_gain_uncertainty} the safe aim "
                f"{self.robust_ceiling_c:.1f} degC is below the {self.lock_temperature_c} degC lock temperature")
        if steady_temperature_c(self.thermal, self.max_rms_current_a) < self.lock_temperature_c:
            raise ValueError(
                f"SmaScheduleConfig: the driver's {self.max_rms_current_a:.3f} A (rms) cannot reach the "
                f"{self.lock_temperature_c} degC lock temperature (steady "
                f"{steady_temperature_c(self.thermal, self.max_rms_current_a):.1f} degC)")

    @property
    def robust_ceiling_c(self) -> float:
        """Highest aim that keeps a (1 + u)x faster-heating spring below the maximum, degC."""
        a = self.thermal.ambient_c
        return a + (self.max_temperature_c - a) / (1.0 + self.model_gain_uncertainty)

    @property
    def max_rms_current_a(self) -> float:
        """Largest heating-equivalent current: I_max sqrt(duty_max), A."""
        return self.driver_max_current_a * math.sqrt(self.driver_max_duty)

    @property
    def hold_current_a(self) -> float:
        """Eq. (19) inverse: the constant current holding the hold temperature, A."""
        return current_for_temperature_a(self.thermal, self.hold_temperature_c)


@dataclass(frozen=True)
class SmaCommand:
    """One step's command.  ``current_a``: heating-equivalent (rms) current for a current driver;
    ``duty``: the same heating as a PWM fraction at ``peak_current_a`` for a fixed-amplitude driver."""

    t: float
    phase: SmaPhase
    current_a: float
    duty: float
    peak_current_a: float
    aim_temperature_c: float
    time_to_lock_s: float              # predicted from now at this schedule (0 once locked, inf when off)
    time_until_unlocked_s: float       # predicted cooling time to the unlock temperature if off from now
    locked_at_s: float | None          # time the lock temperature was first reached since engage


@dataclass(frozen=True)
class PhaseChange:
    t: float
    from_phase: SmaPhase
    to_phase: SmaPhase
    temperature_c: float

    def as_event(self) -> dict:
        """A plain, JSON-ready record for events.jsonl."""
        return {"t": self.t, "event": "sma_phase", "from": self.from_phase.value, "to": self.to_phase.value,
                "temperature_c": self.temperature_c}


def cooling_time_s(p: SmaThermalParams, temperature_c: float, unlock_c: float) -> float:
    """Time at zero current from ``temperature_c`` down to ``unlock_c``: tau ln((T - T0)/(Tu - T0)), s."""
    if temperature_c <= unlock_c:
        return 0.0
    return p.time_constant_s * math.log((temperature_c - p.ambient_c) / (unlock_c - p.ambient_c))


class _Schedule(abc.ABC):
    def __init__(self, config: SmaScheduleConfig | None = None) -> None:
        self.config = config or SmaScheduleConfig()
        self.reset()

    def reset(self) -> None:
        self.phase = SmaPhase.OFF
        self.phase_changes: list[PhaseChange] = []
        self._engaged = False
        self._t: float | None = None
        self._dt = self.config.nominal_dt_s
        self.engaged_at_s: float | None = None
        self.locked_at_s: float | None = None
        self.released_at_s: float | None = None
        self.unlocked_at_s: float | None = None

    def engage(self, t: float) -> None:
        """Start heating toward the lock (a pure request; takes effect at the next step)."""
        self._engaged = True
        self.engaged_at_s, self.locked_at_s = float(t), None

    def release(self, t: float) -> None:
        """Switch the current off; the lock releases once cooled below the unlock temperature."""
        self._engaged = False
        self.released_at_s, self.unlocked_at_s = float(t), None

    @property
    def time_to_lock_s(self) -> float | None:
        """Measured: engage to first reaching the lock temperature, s (None until then)."""
        if self.locked_at_s is None or self.engaged_at_s is None:
            return None
        return self.locked_at_s - self.engaged_at_s

    def drain_phase_changes(self) -> list[PhaseChange]:
        out, self.phase_changes = self.phase_changes, []
        return out

    @abc.abstractmethod
    def _current(self, temperature_c: float, std_c: float) -> tuple[float, float]:
        """(current A, duty) for this step."""

    @abc.abstractmethod
    def _predicted_lock_s(self, temperature_c: float) -> float:
        """Predicted time from now to the lock temperature, s."""

    def step(self, t: float, temperature_c: float, temperature_std_c: float = 0.0) -> SmaCommand:
        """Advance to ``t`` (s) with the (estimated) spring temperature (degC) and its std (K)."""
        cfg = self.config
        t = float(t)
        if self._t is not None:
            if t < self._t:
                raise ValueError(f"SMA schedule step: time went backwards ({t} < {self._t})")
            if t > self._t:
                self._dt = t - self._t
        self._t = t
        temp = float(temperature_c)
        if not math.isfinite(temp):
            # no usable temperature: the only safe command is off
            return SmaCommand(t, self.phase, 0.0, 0.0, cfg.driver_max_current_a, math.nan, math.inf,
                              math.inf, self.locked_at_s)
        std = max(0.0, float(temperature_std_c)) if math.isfinite(temperature_std_c) else math.inf
        before = self.phase
        if self._engaged:
            current, aim = self._current(temp, std)
            if temp >= cfg.lock_temperature_c:
                if self.locked_at_s is None:
                    self.locked_at_s = t
                self.phase = SmaPhase.LOCKED
            else:
                self.phase = SmaPhase.HEATING
        else:
            current, aim = 0.0, cfg.thermal.ambient_c
            if temp > cfg.unlock_temperature_c and self.released_at_s is not None:
                self.phase = SmaPhase.COOLING
            else:
                if self.phase is SmaPhase.COOLING and self.unlocked_at_s is None:
                    self.unlocked_at_s = t
                self.phase = SmaPhase.OFF
        if self.phase is not before:
            self.phase_changes.append(PhaseChange(t, before, self.phase, temp))
        ttl = 0.0 if self.locked_at_s is not None and self._engaged else (
            self._predicted_lock_s(temp) if self._engaged else math.inf)
        duty = (current / cfg.driver_max_current_a) ** 2
        return SmaCommand(t, self.phase, current, duty, cfg.driver_max_current_a, aim, ttl,
                          cooling_time_s(cfg.thermal, temp, cfg.unlock_temperature_c), self.locked_at_s)


class BoostHoldSchedule(_Schedule):
    """Time-optimal boost-then-hold under the maximum temperature (see module docstring)."""

    def aim_c(self, std_c: float) -> float:
        cfg = self.config
        return min(cfg.hold_temperature_c, cfg.max_temperature_c - cfg.sigma_margin * std_c, cfg.robust_ceiling_c)

    def _current(self, temperature_c: float, std_c: float) -> tuple[float, float]:
        cfg, p = self.config, self.config.thermal
        aim = self.aim_c(std_c)
        decay = math.exp(-self._dt / p.time_constant_s)
        # the steady temperature that lands exactly on the aim after one interval (exact ZOH step)
        steady = (aim - temperature_c * decay) / (1.0 - decay)
        current = current_for_temperature_a(p, steady) if steady > p.ambient_c else 0.0
        return min(current, cfg.max_rms_current_a), aim

    def _predicted_lock_s(self, temperature_c: float) -> float:
        cfg = self.config
        return time_to_reach_s(cfg.thermal, temperature_c, cfg.lock_temperature_c, cfg.max_rms_current_a) \
            if temperature_c < cfg.lock_temperature_c else 0.0


class ConstantCurrentSchedule(_Schedule):
    """Baseline: one constant current while engaged (default: the safe Eq. 19 hold current)."""

    def __init__(self, config: SmaScheduleConfig | None = None, current_a: float | None = None) -> None:
        super().__init__(config)
        cfg = self.config
        self.current_a = cfg.hold_current_a if current_a is None else float(current_a)
        if not 0 < self.current_a <= cfg.max_rms_current_a:
            raise ValueError(f"ConstantCurrentSchedule: current must be in (0, {cfg.max_rms_current_a:.3f}] A, "
                             f"got {self.current_a}")

    def _current(self, temperature_c: float, std_c: float) -> tuple[float, float]:
        return self.current_a, steady_temperature_c(self.config.thermal, self.current_a)

    def _predicted_lock_s(self, temperature_c: float) -> float:
        cfg = self.config
        return time_to_reach_s(cfg.thermal, temperature_c, cfg.lock_temperature_c, self.current_a) \
            if temperature_c < cfg.lock_temperature_c else 0.0
