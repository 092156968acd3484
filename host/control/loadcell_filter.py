"""Load-cell force filtering: a filterpy Kalman filter with a documented noise model, plus validity checks.

Noise model (paper 002 rig: Phidgets 1 kg cantilever cell, NAU7802 24-bit ADC at 100 Hz):
- measurement: white, ``noise_std_n``.  The NAU7802's own floor at gain 128 and 80-100 SPS is of order
  100-200 nV rms, i.e. ~0.5 mN on a 1 mV/V cell at 3.3 V excitation; the assumed default 5 mN adds the
  cantilever's mechanical and wiring noise, and makes the paper's "stable within +-0.01 N" settle band
  +-2 sigma.  Calibrate it from a tared, unloaded record (std of the raw force).
- process: ``model="random_walk"`` (state F, dF ~ white with intensity ``process_q``, N^2/s), or
  ``model="constant_velocity"`` (state [F, dF/dt], d^2F/dt^2 white with spectral density ``process_q``,
  N^2/s^3, discretised exactly as filterpy's ``Q_continuous_white_noise`` does (``host.control.white_noise``),
  so any rate 10 Hz-1 kHz gives the same continuous-time filter).

Nothing unfiltered or unchecked reaches control: every reading is classified
    "ok"         fused,
    "nan"        NaN/inf: not fused,
    "saturated"  |F| >= full scale (1 kg ~ 9.81 N): not fused (the true force is unknown),
    "outlier"    innovation beyond ``gate_sigma``: not fused (after ``max_outliers`` in a row that agree with
                 each other within ``gate_sigma`` noise std, the filter re-initialises on them, taking
                 them as a genuine step),
    "stuck"      ``stuck_samples`` identical readings in a row (a live 24-bit ADC never repeats exactly):
                 not fused, and the estimate is invalid until the reading moves,
    "noisy"      a burst: ``burst_count`` of the last ``burst_window`` readings were rejected (saturated or
                 scattered outliers).  While it lasts nothing is fused (an in-gate reading amid the burst
                 is luck, not a measurement), the estimate is frozen with zero rate and invalid; it ends after
                 ``clean_samples`` readings in a row that agree with each other, on whose mean the filter
                 re-initialises.  (Without this, the gate widens as the prediction ages and the constant-
                 velocity state extrapolates from the first noisy sample let through.)
    "none"       no reading this step (predict only);
and ``valid`` is False when stuck, before the first fused reading, or when the last fused one is older
than ``stale_s``.  A controller must not act on an invalid estimate.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from host.control.interval_matrices import IntervalMatrices
from host.control.white_noise import constant_velocity_q

MODELS = ("random_walk", "constant_velocity")


@dataclass(frozen=True)
class LoadcellFilterConfig:
    model: str = "constant_velocity"
    noise_std_n: float = 0.005          # assumed (see module docstring)
    process_q: float = 0.05             # assumed: N^2/s^3 (cv): quasi-static tension (paper 002 rises take
                                        # 25-70 s); at 100 Hz the estimate's std is ~0.5x the raw noise
    full_scale_n: float = 9.81          # paper 002: 1 kg Phidgets load cell
    gate_sigma: float = 6.0             # assumed: a false rejection per ~5e8 samples of Gaussian noise
    max_outliers: int = 5               # assumed: 50 ms of consistent jump at 100 Hz is a real step
    stuck_samples: int = 8              # assumed: 8 exact repeats never happen with live ADC noise
    burst_window: int = 20              # assumed: 0.2 s at 100 Hz
    burst_count: int = 6                # assumed: > max_outliers, so a genuine step (5 agreeing outliers,
                                        # then re-initialised) never counts as a burst
    clean_samples: int = 20             # assumed: 0.2 s of agreeing readings end a burst
    stale_s: float = 0.1                # assumed: 10 missed samples at 100 Hz
    initial_std_n: float = 1.0          # before the first reading the force is unknown to ~1 N

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"LoadcellFilterConfig: model must be one of {MODELS}, got {self.model!r}")
        for name in ("noise_std_n", "process_q", "full_scale_n", "gate_sigma", "stale_s", "initial_std_n"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LoadcellFilterConfig: {name} must be > 0, got {getattr(self, name)}")
        if self.max_outliers < 1 or self.stuck_samples < 2:
            raise ValueError("LoadcellFilterConfig: max_outliers >= 1 and stuck_samples >= 2 needed")
        if not self.max_outliers < self.burst_count <= self.burst_window or self.clean_samples < 2:
            raise ValueError("LoadcellFilterConfig: max_outliers < burst_count <= burst_window and "
                             "clean_samples >= 2 needed")

    @classmethod
    def paper_002(cls, **kw) -> "LoadcellFilterConfig":
        """Paper 002 rig: 1 kg cell (9.81 N full scale) read at 100 Hz."""
        return cls(**kw)


@dataclass(frozen=True)
class LoadcellEstimate:
    t: float
    force_n: float
    rate_n_s: float
    std_n: float
    status: str
    valid: bool


class LoadcellFilter:
    """``step(t, reading_n)`` each sample (``None`` when no sample arrived) -> ``LoadcellEstimate``."""

    def __init__(self, config: LoadcellFilterConfig | None = None) -> None:
        self.config = config or LoadcellFilterConfig()
        n = 1 if self.config.model == "random_walk" else 2
        self.kf = KalmanFilter(dim_x=n, dim_z=1)
        self.kf.H = np.zeros((1, n))
        self.kf.H[0, 0] = 1.0
        self.kf.R = np.array([[self.config.noise_std_n ** 2]])
        # S is 1 x 1: its inverse is 1 / S, bit for bit what numpy.linalg.inv returns, without LAPACK
        self.kf.inv = np.reciprocal
        self.counts = {k: 0 for k in ("ok", "nan", "saturated", "outlier", "stuck", "noisy", "none")}
        self._matrices = IntervalMatrices(self._build_matrices)
        self.reset()

    def reset(self) -> None:
        n = self.kf.dim_x
        self.kf.x = np.zeros((n, 1))
        self.kf.P = np.eye(n) * self.config.initial_std_n ** 2
        self._t: float | None = None
        self._initialised = False
        self._last_fused_t: float | None = None
        self._last_raw: float | None = None
        self._repeat = 0
        self._outliers: list[float] = []
        self._rejected: deque[bool] = deque(maxlen=self.config.burst_window)   # per reading: rejected?
        self._noisy = False
        self._clean: list[float] = []

    def _build_matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """F and Q of the configured process model over ``dt`` s."""
        q = self.config.process_q
        if self.kf.dim_x == 1:
            return np.array([[1.0]]), np.array([[q * dt]])
        return np.array([[1.0, dt], [0.0, 1.0]]), constant_velocity_q(dt, q)

    def _init_on(self, z: float) -> None:
        self.kf.x[:] = 0.0
        self.kf.x[0, 0] = z
        self.kf.P = np.eye(self.kf.dim_x) * self.config.initial_std_n ** 2
        self.kf.P[0, 0] = self.config.noise_std_n ** 2
        self._initialised = True

    def step(self, t: float, reading_n: float | None) -> LoadcellEstimate:
        cfg = self.config
        t = float(t)
        if self._t is not None and t < self._t:
            raise ValueError(f"LoadcellFilter.step: time went backwards ({t} < {self._t})")
        if self._t is not None and t > self._t and self._initialised and not self._noisy:
            self.kf.F, self.kf.Q = self._matrices(t - self._t)   # set, not passed: filterpy then skips
            self.kf.predict()                                      # its scalar-Q check
        self._t = t
        status = self._classify_and_fuse(t, reading_n)
        self.counts[status] += 1
        fresh = self._last_fused_t is not None and t - self._last_fused_t <= cfg.stale_s
        valid = self._initialised and fresh and status not in ("stuck", "noisy")
        rate = float(self.kf.x[1, 0]) if self.kf.dim_x == 2 else 0.0
        return LoadcellEstimate(t, float(self.kf.x[0, 0]), rate, math.sqrt(float(self.kf.P[0, 0])),
                                status, valid)

    def _classify_and_fuse(self, t: float, reading_n: float | None) -> str:
        if reading_n is None:
            return "noisy" if self._noisy else "none"
        status = self._classify_reading(t, reading_n)
        if self._noisy:
            if status == "nan":                # a NaN breaks the run of agreeing readings
                self._clean = []
                return "noisy"
            return status
        self._rejected.append(status in ("saturated", "outlier"))     # NaN has its own status and goes stale
        if sum(self._rejected) >= self.config.burst_count:
            self._enter_burst()
            return "noisy"
        return status

    def _enter_burst(self) -> None:
        self._noisy = True
        self._clean = []
        self._outliers = []
        if self.kf.dim_x == 2:
            self.kf.x[1, 0] = 0.0          # freeze: no extrapolation from a rate the burst corrupted

    def _burst_reading(self, t: float, z: float) -> str:
        """During a burst: collect agreeing readings; after ``clean_samples`` of them, restart on their mean."""
        cfg = self.config
        band = 2.0 * cfg.gate_sigma * cfg.noise_std_n
        if abs(z) >= cfg.full_scale_n:
            self._clean = []
            return "noisy"
        self._clean.append(z)
        if max(self._clean) - min(self._clean) > band:
            self._clean = [z]
        if len(self._clean) < cfg.clean_samples:
            return "noisy"
        self._init_on(sum(self._clean) / len(self._clean))
        self._noisy = False
        self._rejected.clear()
        self._clean = []
        self._last_fused_t = t
        return "ok"

    def _classify_reading(self, t: float, reading_n: float) -> str:
        cfg = self.config
        z = float(reading_n)
        if not math.isfinite(z):
            return "nan"
        # stuck detection on the raw value, before anything else can hide it
        self._repeat = self._repeat + 1 if z == self._last_raw else 1
        self._last_raw = z
        if self._repeat >= cfg.stuck_samples:
            return "stuck"
        if self._noisy:
            return self._burst_reading(t, z)
        if abs(z) >= cfg.full_scale_n:
            return "saturated"
        if not self._initialised:
            self._init_on(z)
            self._last_fused_t = t
            return "ok"
        innovation = z - float(self.kf.x[0, 0])
        s = float(self.kf.P[0, 0]) + cfg.noise_std_n ** 2
        if innovation * innovation > cfg.gate_sigma ** 2 * s:
            self._outliers.append(z)
            if len(self._outliers) < cfg.max_outliers:
                return "outlier"
            recent = self._outliers[-cfg.max_outliers:]
            if max(recent) - min(recent) > 2.0 * cfg.gate_sigma * cfg.noise_std_n:
                return "outlier"           # scattered spikes, not a step: keep rejecting
            self._init_on(sum(recent) / len(recent))   # a consistent jump: a real step, restart on it
            self._rejected.clear()
        else:
            self.kf.update(np.array([[z]]), H=self.kf.H)   # z already (1, 1): filterpy skips reshaping it
        self._outliers = []
        self._last_fused_t = t
        return "ok"
