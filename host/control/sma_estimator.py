"""SMA spring temperature estimator: a filterpy Kalman filter on the lumped thermal model (paper 000 Eq. 19).

State x = T - T0 (K).  Over an interval dt at constant current I (zero-order hold, exact):

    x' = a x + b I^2,   a = exp(-dt / tau),   b = (1 - a) R / (h A)

Noise model (named assumptions, easy to calibrate):
- heating-power uncertainty: the resistance and convection vary with phase and airflow, taken as a
  relative std ``power_rel_std`` (10 %) of the I^2 R / (h A) rise: Q1 = (b I^2 power_rel_std)^2;
- unmodelled drift (ambient, draughts): white noise of intensity ``drift_k2_per_s`` on dT/dt,
  discretised exactly for the first-order system: Q2 = q tau / 2 (1 - a^2);
- a temperature sensor (thermocouple/thermistor), when fitted: white noise ``sensor_std_c`` (0.5 K).
Measurements whose innovation exceeds ``gate_sigma`` standard deviations are rejected and counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter

from models.sma_thermal import SmaThermalParams


@dataclass(frozen=True)
class SmaEstimatorConfig:
    thermal: SmaThermalParams = field(default_factory=SmaThermalParams)  # paper 000 Table 2 (+ assumed m c)
    power_rel_std: float = 0.10        # assumed: 10 % heating-power uncertainty (R(T), h of natural convection)
    drift_k2_per_s: float = 0.01       # assumed: slow unmodelled drift, ~0.1 K/sqrt(s)
    sensor_std_c: float = 0.5          # assumed: thermocouple / thermistor noise
    initial_std_c: float = 2.0         # assumed: spring at ambient +- 2 K at start
    gate_sigma: float = 5.0            # reject a measurement beyond this many innovation std

    def __post_init__(self) -> None:
        if self.power_rel_std < 0 or self.drift_k2_per_s < 0:
            raise ValueError("SmaEstimatorConfig: power_rel_std and drift_k2_per_s must be >= 0")
        if self.sensor_std_c <= 0 or self.initial_std_c <= 0 or self.gate_sigma <= 0:
            raise ValueError("SmaEstimatorConfig: sensor_std_c, initial_std_c and gate_sigma must be > 0")


@dataclass(frozen=True)
class TemperatureEstimate:
    t: float
    temperature_c: float
    std_c: float
    updated: bool          # a measurement was fused this step
    rejected: bool         # a measurement was offered and rejected (NaN or beyond the gate)


class SmaTemperatureEstimator:
    """Predict from commanded current, update with any measured temperature."""

    def __init__(self, config: SmaEstimatorConfig | None = None, temperature_c: float | None = None) -> None:
        self.config = config or SmaEstimatorConfig()
        p = self.config.thermal
        self._time_constant_s = p.time_constant_s          # the thermal model's constants (frozen params)
        self._conductance_w_k = p.conductance_w_k
        self.kf = KalmanFilter(dim_x=1, dim_z=1)
        self.kf.H = np.array([[1.0]])
        self.kf.R = np.array([[self.config.sensor_std_c ** 2]])
        # S is 1 x 1: its inverse is 1 / S, bit for bit what numpy.linalg.inv returns, without LAPACK
        self.kf.inv = np.reciprocal
        # the transition, control and process-noise matrices live in the filter and are rewritten in place
        # only when the interval or the current changes (most control cycles repeat both)
        self.kf.F, self.kf.B, self.kf.Q = np.array([[1.0]]), np.array([[0.0]]), np.array([[0.0]])
        self._u = np.array([[0.0]])
        self._z = np.array([[0.0]])
        self._model_key: tuple[float, float] | None = None     # (dt, current) the matrices are for
        self._model_dt: float | None = None                     # dt the transition and drift are for
        self._rise_k_per_a2 = self._drift_q = 0.0               # b and the drift part of Q of that dt
        self.rejected_count = 0
        self.reset(temperature_c)

    def reset(self, temperature_c: float | None = None, std_c: float | None = None) -> None:
        cfg = self.config
        t0 = cfg.thermal.ambient_c if temperature_c is None else float(temperature_c)
        self.kf.x = np.array([[t0 - cfg.thermal.ambient_c]])
        self.kf.P = np.array([[(cfg.initial_std_c if std_c is None else std_c) ** 2]])
        self._t: float | None = None

    @property
    def temperature_c(self) -> float:
        return float(self.kf.x[0, 0]) + self.config.thermal.ambient_c

    @property
    def std_c(self) -> float:
        return math.sqrt(float(self.kf.P[0, 0]))

    def process_variance(self, dt: float, current_a: float) -> float:
        """Q for one interval (K^2), from the documented noise model."""
        a, b, drift_q = self._interval_model(dt)
        return self._heating_variance(b, current_a) + drift_q

    def _interval_model(self, dt: float) -> tuple[float, float, float]:
        """(a, b, drift part of Q) of an interval ``dt`` s (the model in the module docstring)."""
        a = math.exp(-dt / self._time_constant_s)
        b = (1.0 - a) * self.config.thermal.resistance_ohm / self._conductance_w_k
        drift_q = self.config.drift_k2_per_s * self._time_constant_s / 2.0 * (1.0 - a * a)
        return a, b, drift_q

    def _heating_variance(self, b: float, current_a: float) -> float:
        """Heating-power part of Q (K^2) for the rise coefficient ``b`` and ``current_a``."""
        return (b * current_a ** 2 * self.config.power_rel_std) ** 2

    def _set_model(self, dt: float, current_a: float) -> None:
        """Write F, B and Q of (``dt``, ``current_a``) into the filter (unchanged ones are kept)."""
        kf = self.kf
        if dt != self._model_dt:
            a, self._rise_k_per_a2, self._drift_q = self._interval_model(dt)
            kf.F[0, 0], kf.B[0, 0] = a, self._rise_k_per_a2
            self._model_dt = dt
        kf.Q[0, 0] = self._heating_variance(self._rise_k_per_a2, current_a) + self._drift_q
        self._model_key = (dt, current_a)

    def predict(self, dt: float, current_a: float) -> None:
        """Propagate over ``dt`` s with ``current_a`` (rms) held."""
        if dt <= 0:
            return
        if (dt, current_a) != self._model_key:
            self._set_model(dt, current_a)
        self._u[0, 0] = current_a ** 2
        self.kf.predict(u=self._u)

    def update(self, measured_c: float) -> bool:
        """Fuse a measured temperature (degC); False (and counted) if NaN or beyond the gate."""
        z = float(measured_c)
        if not math.isfinite(z):
            self.rejected_count += 1
            return False
        innovation = z - self.temperature_c
        s = float(self.kf.P[0, 0] + self.kf.R[0, 0])
        if innovation * innovation > self.config.gate_sigma ** 2 * s:
            self.rejected_count += 1
            return False
        self._z[0, 0] = z - self.config.thermal.ambient_c
        self.kf.update(self._z, H=self.kf.H)   # z already (1, 1): H given, filterpy skips reshaping it
        return True

    def step(self, t: float, current_a: float, measured_c: float | None = None) -> TemperatureEstimate:
        """Advance to ``t`` (s).  ``current_a``: the current applied over the interval since the last step."""
        t = float(t)
        if self._t is not None and t < self._t:
            raise ValueError(f"SmaTemperatureEstimator.step: time went backwards ({t} < {self._t})")
        if self._t is not None:
            self.predict(t - self._t, float(current_a))
        self._t = t
        updated = rejected = False
        if measured_c is not None:
            updated = self.update(measured_c)
            rejected = not updated
        return TemperatureEstimate(t, self.temperature_c, self.std_c, updated, rejected)
