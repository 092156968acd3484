"""Contractile and extensor PAM force as a function of pressure and length (paper 004 Eqs. 1-12).

``PamMuscle`` holds one muscle's geometry and force model; ``force_n(p, L)`` gives the axial force
magnitude, N: the pull of a contractile muscle, the push of an extensor.  Force models:

- ``"paper"`` (default): Eq. (10): 0 below the activation pressure p_a(xi), else
  f_ideal - f_e - f_r, clamped at 0 (notes 004 §2.5: the jump at p_a can give a negative force).
  A contractile muscle beyond its ideal stall (xi >= 1 - 1/(sqrt 3 cos theta0)) pulls 0 in every
  model: the fitted polynomial f_r (fitted on 0 <= xi <= 0.2) would otherwise extrapolate to
  hundreds of newtons there.  The clamp max(f, 0) is rounded (C1) within +-0.05 N of zero so the
  manipulator's equilibrium Newton does not stall where a muscle goes slack.
- ``"ideal"``: Eq. (4) minus the bladder term (Eq. 8), no fitted correction.
- ``"chou-hannaford"``: thick-walled Chou-Hannaford (wall = bladder thickness), no bladder energy.
- ``"tondu-lopez"``: Tondu-Lopez with end-effect factor k.

Extensor (theta0 > 54.74 deg): paper §II says only that its force is opposite to the contractile one; we
use the notes' reading: xi = (L0 - L)/L0 < 0 when extended and push = -(model force).  Whether the
paper's f_r/p_a apply to the extensor is not stated: by default they do not (``use_fitted_correction``).
Units: Pa, m, N.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.errors import InputError
from models.jit import kernel
from models.pam.bladder import bladder_force_n
from models.pam.braid import NEUTRAL_BRAID_ANGLE_RAD, chou_hannaford_thick_force_n, ideal_force_n, tondu_lopez_force_n
from models.pam.correction import FittedCorrection, activation_pressure_pa, correction_force_n

FORCE_MODELS = {"paper": 0, "ideal": 1, "chou-hannaford": 2, "tondu-lopez": 3}

# Layout of the float64 parameter vector the numba kernel reads (see PamMuscle.as_array).
(
    P_L0,
    P_D0,
    P_TH0,
    P_WALL,
    P_C10,
    P_C01,
    P_A1,
    P_A2,
    P_A3,
    P_B1,
    P_B2,
    P_B3,
    P_K1,
    P_K2,
    P_KTL,
    P_MODEL,
    P_SIGN,
    P_CORR,
) = range(18)
N_PARAMS = 18
SLACK_BAND_N = 0.05  # width of the C1 rounding of max(f, 0) where a muscle goes slack, N


@dataclass(frozen=True)
class PamMuscle:
    """One McKibben muscle.  ``extensor`` follows from the braid angle (> 54.74 deg)."""

    rest_length_m: float
    rest_diameter_m: float
    braid_angle_rad: float
    bladder_thickness_m: float = 0.0
    c10_pa: float = 610000.0        # paper 004 §II-A, from ref. [49] (unit Pa inferred)
    c01_pa: float = -22000.0        # printed "C20"; read as C01 (notes 004 §2.4)
    model: str = "paper"
    correction: FittedCorrection = field(default_factory=FittedCorrection)
    use_fitted_correction: bool = True
    tondu_end_factor: float = 1.0

    def __post_init__(self) -> None:
        if self.model not in FORCE_MODELS:
            raise InputError(f"PamMuscle.model: {self.model!r} is not one of {sorted(FORCE_MODELS)}")
        for name in ("rest_length_m", "rest_diameter_m", "braid_angle_rad"):
            if not getattr(self, name) > 0:
                raise InputError(f"PamMuscle.{name} must be > 0, got {getattr(self, name)}")
        if self.bladder_thickness_m < 0 or self.bladder_thickness_m >= 0.5 * self.rest_diameter_m:
            raise InputError("PamMuscle.bladder_thickness_m must be in [0, D0/2)")

    @property
    def extensor(self) -> bool:
        return self.braid_angle_rad > NEUTRAL_BRAID_ANGLE_RAD

    def as_array(self) -> np.ndarray:
        c = self.correction
        corr = self.use_fitted_correction
        out = np.zeros(N_PARAMS)
        out[:P_A1] = (self.rest_length_m, self.rest_diameter_m, self.braid_angle_rad, self.bladder_thickness_m,
                      self.c10_pa, self.c01_pa)
        out[P_A1:P_K1] = (*c.a, *c.b) if corr else (0.0,) * 6
        out[P_K1], out[P_K2] = (c.k1_kpa, c.k2_kpa) if corr else (0.0, 0.0)
        out[P_KTL] = self.tondu_end_factor
        out[P_MODEL] = FORCE_MODELS[self.model]
        out[P_SIGN] = -1.0 if self.extensor else 1.0
        out[P_CORR] = 1.0 if corr else 0.0
        return out

    def contraction(self, length_m: float) -> float:
        """xi = (L0 - L)/L0."""
        return (self.rest_length_m - length_m) / self.rest_length_m

    def force_n(self, pressure_pa: float, length_m: float) -> float:
        """Axial force magnitude at gauge pressure ``pressure_pa`` and length ``length_m``, N (>= 0)."""
        return float(muscle_force_n(self.as_array(), float(pressure_pa), float(length_m)))

    def force_slope_n_per_m(self, pressure_pa: float, length_m: float, step_m: float = 1e-6) -> float:
        """dF/dL at constant pressure (central difference), N/m."""
        return (self.force_n(pressure_pa, length_m + step_m) - self.force_n(pressure_pa, length_m - step_m)) / (
            2 * step_m
        )


@kernel
def muscle_force_n(prm: np.ndarray, pressure_pa: float, length_m: float) -> float:
    """Force magnitude of the muscle described by ``prm`` (PamMuscle.as_array), N, never negative."""
    xi = (prm[P_L0] - length_m) / prm[P_L0]
    d0, th0, wall = prm[P_D0], prm[P_TH0], prm[P_WALL]
    model = int(prm[P_MODEL])
    sign = prm[P_SIGN]
    if pressure_pa <= 0.0:
        return 0.0
    if sign > 0.0 and ideal_force_n(1.0, xi, d0, th0) <= 0.0:
        return 0.0  # contracted beyond the braid's stall (xi >= xi_max): no pull, whatever the fits say
    if model == 0:
        if prm[P_CORR] > 0.0 and pressure_pa < activation_pressure_pa(xi, prm[P_K1], prm[P_K2]):
            return 0.0
        f = (ideal_force_n(pressure_pa, xi, d0, th0) - bladder_force_n(xi, d0, th0, wall, prm[P_C10], prm[P_C01])
             - correction_force_n(pressure_pa, xi, prm[P_A1], prm[P_A2], prm[P_A3], prm[P_B1], prm[P_B2], prm[P_B3]))
    elif model == 1:
        f = ideal_force_n(pressure_pa, xi, d0, th0) - bladder_force_n(xi, d0, th0, wall, prm[P_C10], prm[P_C01])
    elif model == 2:
        f = chou_hannaford_thick_force_n(pressure_pa, xi, d0, th0, wall)
    else:
        f = tondu_lopez_force_n(pressure_pa, xi, d0, th0, prm[P_KTL])
    f *= sign
    # max(f, 0), rounded within +-SLACK_BAND_N so the equilibrium Newton sees a C1 force-length curve
    if f >= SLACK_BAND_N:
        return f
    if f <= -SLACK_BAND_N:
        return 0.0
    return (f + SLACK_BAND_N) ** 2 / (4.0 * SLACK_BAND_N)


def contractile_reference_muscle(**overrides) -> PamMuscle:
    """The characterisation PAM of paper 004 Figs. 5-7(a): L0 = 600 mm, D0 = 30 mm, theta0 = 35 deg."""
    kw = dict(rest_length_m=0.600, rest_diameter_m=0.030, braid_angle_rad=math.radians(35.0))
    kw.update(overrides)
    return PamMuscle(**kw)
