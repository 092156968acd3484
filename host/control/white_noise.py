"""Process noise of the constant-velocity model: a white-noise acceleration of spectral density q, integrated
exactly over an interval dt,

    Q = q [[dt^3 / 3, dt^2 / 2],
           [dt^2 / 2, dt      ]]        (state [position, velocity])

The same floating-point operations as ``filterpy.common.Q_continuous_white_noise(dim=2, dt, q)``, hence the
same bits, without its general block-diagonal assembly (scipy ``block_diag``), which costs ~20x the formula.
A filter stepped by a clock with microsecond jitter meets a new interval nearly every step.
"""
from __future__ import annotations

import numpy as np


def constant_velocity_q(dt: float, spectral_density: float) -> np.ndarray:
    """Q (2 x 2) of one interval ``dt`` s for the acceleration density ``spectral_density`` (unit^2/s^3)."""
    return np.array([[(dt ** 3) / 3.0, (dt ** 2) / 2.0],
                     [(dt ** 2) / 2.0, dt]]) * spectral_density
