"""Injected sensor faults shared by every sensing device: stuck, NaN, noise burst."""
from __future__ import annotations

import math

import numpy as np


class SensorFault:
    """Per-device switch the simulator's fault plan turns on and off.  ``apply`` maps a true reading
    (scalar or array) to what the faulty sensor returns."""

    def __init__(self) -> None:
        self.mode: str | None = None       # None, "stuck", "nan", "noise", "stop"
        self.noise_std = 0.0
        self._stuck = None

    def set(self, mode: str | None, noise_std: float = 0.0) -> None:
        self.mode, self.noise_std, self._stuck = mode, noise_std, None

    def apply(self, value, rng: np.random.Generator):
        if self.mode is None or self.mode == "stop":     # stop: the device sends nothing (its firmware's job)
            return value
        if self.mode == "nan":
            return value * math.nan
        if self.mode == "stuck":
            if self._stuck is None:
                self._stuck = np.copy(value) if isinstance(value, np.ndarray) else value
            return self._stuck
        noise = rng.normal(0.0, self.noise_std, np.shape(value)) if np.ndim(value) else rng.normal(0.0, self.noise_std)
        return value + noise
