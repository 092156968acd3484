"""Tracker marker smoothing: one filterpy constant-velocity Kalman filter per marker (3D), plus averaging.

Trackers: trakSTAR (paper 000/001, error < 1 mm) and OptiTrack (paper 002, max RMS error 0.105 mm).
Noise model: white position noise ``noise_std_m`` per axis; marker motion with white acceleration of
spectral density ``process_q`` (m^2/s^3), discretised exactly (``host.control.white_noise``), so the
filter is the same at any frame rate.  A missing marker (NaN row: occluded, out of range) is predicted
only and flagged; after ``stale_s`` without a fix it is invalid, and the next fix restarts it.
``MarkerAverager`` gives paper 001's "average of 5 samples" for static captures.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from host.control.interval_matrices import IntervalMatrices
from host.control.white_noise import constant_velocity_q


@dataclass(frozen=True)
class TrackerFilterConfig:
    noise_std_m: float = 0.5e-3     # assumed: trakSTAR-like, half its < 1 mm error (paper 001)
    process_q: float = 1e-3         # assumed: m^2/s^3, quasi-static robots (~1 Hz smoothing bandwidth at 0.5 mm)
    gate_sigma: float = 6.0         # assumed: reject a marker jump beyond 6 sigma
    stale_s: float = 0.5            # assumed

    def __post_init__(self) -> None:
        for name in ("noise_std_m", "process_q", "gate_sigma", "stale_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TrackerFilterConfig: {name} must be > 0, got {getattr(self, name)}")

    @classmethod
    def optitrack(cls, **kw) -> "TrackerFilterConfig":
        """Paper 002: OptiTrack, max RMS error 0.105 mm."""
        return cls(**{"noise_std_m": 0.105e-3, **kw})


@dataclass(frozen=True)
class TrackerEstimate:
    t: float
    positions_m: np.ndarray      # (n_markers, 3)
    std_m: np.ndarray            # (n_markers,) position std (per axis)
    valid: np.ndarray            # (n_markers,) bool
    rejected: np.ndarray         # (n_markers,) bool: a fix was offered this step and refused


class TrackerFilter:
    """``step(t, positions)`` with an (n_markers, 3) array in m (NaN rows for missing markers)."""

    def __init__(self, n_markers: int, config: TrackerFilterConfig | None = None) -> None:
        if n_markers < 1:
            raise ValueError(f"TrackerFilter: n_markers must be >= 1, got {n_markers}")
        self.config = config or TrackerFilterConfig()
        self.n = n_markers
        self._filters = []
        self._matrices = IntervalMatrices(self._build_matrices)
        for _ in range(n_markers):
            kf = KalmanFilter(dim_x=6, dim_z=3)     # [x, y, z, vx, vy, vz]
            kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
            kf.R = np.eye(3) * self.config.noise_std_m ** 2
            self._filters.append(kf)
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._init = np.zeros(self.n, bool)
        self._last_fix = np.full(self.n, -math.inf)

    def _build_matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """F and Q of the constant-velocity model over ``dt`` s."""
        F = np.eye(6)
        F[:3, 3:] = np.eye(3) * dt
        q1 = constant_velocity_q(dt, self.config.process_q)
        Q = np.kron(q1, np.eye(3))       # state order [pos(3), vel(3)]
        return F, Q

    def step(self, t: float, positions_m) -> TrackerEstimate:
        cfg = self.config
        t = float(t)
        z_all = np.asarray(positions_m, float).reshape(self.n, 3)
        if self._t is not None and t < self._t:
            raise ValueError(f"TrackerFilter.step: time went backwards ({t} < {self._t})")
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        F, Q = self._matrices(dt) if dt > 0 else (None, None)
        rejected = np.zeros(self.n, bool)
        for i, kf in enumerate(self._filters):
            if dt > 0 and self._init[i]:
                kf.predict(F=F, Q=Q)
            z = z_all[i]
            if not np.all(np.isfinite(z)):
                continue
            if not self._init[i] or t - self._last_fix[i] > cfg.stale_s:   # new, or lost: restart on the fix
                kf.x = np.vstack([z.reshape(3, 1), np.zeros((3, 1))])
                kf.P = np.diag([cfg.noise_std_m ** 2] * 3 + [1.0] * 3)
                self._init[i], self._last_fix[i] = True, t
                continue
            y = z - kf.x[:3, 0]
            s = np.diag(kf.P)[:3] + cfg.noise_std_m ** 2
            if np.any(y * y > cfg.gate_sigma ** 2 * s):
                rejected[i] = True
                continue
            kf.update(z.reshape(3, 1), H=kf.H)     # z already (3, 1): filterpy skips reshaping it
            self._last_fix[i] = t
        pos = np.array([kf.x[:3, 0] for kf in self._filters])
        std = np.array([math.sqrt(kf.P[0, 0]) for kf in self._filters])
        valid = self._init & (t - self._last_fix <= cfg.stale_s)
        pos[~self._init] = np.nan
        return TrackerEstimate(t, pos, std, valid, rejected)


class MarkerAverager:
    """Mean of the last ``n`` complete frames (paper 001 averages 5 tracker samples per point)."""

    def __init__(self, n: int = 5) -> None:
        if n < 1:
            raise ValueError(f"MarkerAverager: n must be >= 1, got {n}")
        self.n = n
        self._frames: list[np.ndarray] = []

    def add(self, positions_m) -> None:
        """Add one frame; frames with any NaN are skipped."""
        a = np.asarray(positions_m, float)
        if np.all(np.isfinite(a)):
            self._frames.append(a.copy())
            del self._frames[:-self.n]

    @property
    def ready(self) -> bool:
        return len(self._frames) >= self.n

    def mean(self) -> np.ndarray:
        if not self._frames:
            raise ValueError("MarkerAverager.mean: no complete frame yet")
        return np.mean(self._frames, axis=0)
