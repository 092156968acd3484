"""The paper's fitted shape correction and activation pressure (paper 004 Eqs. 9, 11, 12).

    f_r(p, xi) = (a1 xi^2 + a2 xi + a3) p + (b1 xi^2 + b2 xi + b3)      (Eq. 9, p in kPa, N)
    p_a(xi)   = k1 xi + k2                                              (Eq. 11, kPa)

Coefficients (Eq. 12, Eq. 11) were fitted to the Fig. 5 data of the 600 mm, D0 = 30 mm, theta0 = 35 deg
contractile PAM.  The paper states no units; kPa and N are the reading of notes 004 §2.5 (in Pa the terms
would be ~1e4 N).  These kernels take pressure in Pa and convert, so callers stay in SI.
"""
from __future__ import annotations

from dataclasses import dataclass

from models.jit import kernel

KPA = 1.0e3


@dataclass(frozen=True)
class FittedCorrection:
    """Eq. (9)/(12) polynomial and Eq. (11) activation line; paper 004 values (units inferred)."""

    a: tuple[float, float, float] = (-50.33, 12.03, 0.3163)   # Eq. 12, N/kPa
    b: tuple[float, float, float] = (1079.0, -342.8, 12.74)   # Eq. 12, N
    k1_kpa: float = 57.49                                     # Eq. 11, kPa per unit xi
    k2_kpa: float = 4.754                                     # Eq. 11, kPa

    def as_array(self):
        import numpy as np
        return np.array([*self.a, *self.b, self.k1_kpa, self.k2_kpa], dtype=np.float64)


NO_CORRECTION = FittedCorrection(a=(0.0, 0.0, 0.0), b=(0.0, 0.0, 0.0), k1_kpa=0.0, k2_kpa=0.0)


@kernel
def correction_force_n(pressure_pa: float, xi: float, a1: float, a2: float, a3: float,
                       b1: float, b2: float, b3: float) -> float:
    """Eq. (9): f_r = f(xi) p + g(xi), N, with p converted to kPa."""
    p_kpa = pressure_pa / KPA
    return (a1 * xi * xi + a2 * xi + a3) * p_kpa + (b1 * xi * xi + b2 * xi + b3)


@kernel
def activation_pressure_pa(xi: float, k1_kpa: float, k2_kpa: float) -> float:
    """Eq. (11): p_a = k1 xi + k2 (kPa), returned in Pa."""
    return (k1_kpa * xi + k2_kpa) * KPA


def fit_correction(pressures_pa, xis, measured_force_n, model_force_n) -> FittedCorrection:
    """Re-identify a1..b3 (Eq. 9) by least squares from isometric data.

    ``model_force_n`` are f_ideal - f_e at the same points; the residual force f_r = model - measured is
    fitted as (a1 xi^2 + a2 xi + a3) p_kPa + (b1 xi^2 + b2 xi + b3).  The activation line is left at the
    paper's values (it needs the zero-force pressures, fit them with a line in xi separately).
    """
    import numpy as np
    p = np.asarray(pressures_pa, float) / KPA
    x = np.asarray(xis, float)
    fr = np.asarray(model_force_n, float) - np.asarray(measured_force_n, float)
    design = np.column_stack([x * x * p, x * p, p, x * x, x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(design, fr, rcond=None)
    return FittedCorrection(a=tuple(float(c) for c in coef[:3]), b=tuple(float(c) for c in coef[3:]))
