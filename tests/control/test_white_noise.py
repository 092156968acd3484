"""Constant-velocity process noise: bit for bit filterpy's Q_continuous_white_noise(dim=2)."""
from __future__ import annotations

import numpy as np
from filterpy.common import Q_continuous_white_noise

from host.control.white_noise import constant_velocity_q


def test_same_bits_as_filterpy_over_many_intervals_and_densities():
    rng = np.random.default_rng(4)
    dts = np.concatenate([rng.uniform(1e-4, 1.0, 3000), 0.01 + rng.uniform(-2e-6, 2e-6, 3000), [1e-9, 3.0, 0.0]])
    for dt, q in zip(dts.tolist(), rng.choice([1e-3, 0.05, 1.0, 2000.0, 1e5], dts.size).tolist()):
        expected = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=q)
        assert constant_velocity_q(dt, q).tobytes() == expected.tobytes(), (dt, q)
