"""Mooney-Rivlin energy of the PAM's rubber bladder and the force it costs (paper 004 Eqs. 5-8).

W = C10 (I1 - 3) + C01 (I2 - 3) (incompressible, I3 = 1), Pa.  Stretches (notes 004 §2.4, best reading):
lambda1 = L/L0 = 1 - xi (axial), lambda2 = D/D0 = sqrt(1 - lambda1^2 cos^2 th0)/sin th0 (braid kinematics),
lambda3 = 1/(lambda1 lambda2).  The force is the virtual work of the wall volume V = A_b L0:

    bladder force (pull-positive contribution) = A_b dW/dlambda1,   A_b = pi((D0/2)^2 - (D0/2 - t0)^2)

so f_e = -A_b dW/dlambda1 is subtracted from the ideal force (Eq. 8).  In contraction dW/dlambda1 < 0 and
f_e = A_b |dW/dlambda1| (the notes' sign fix); beyond rest length the bladder pulls back (f_e < 0).
"""
from __future__ import annotations

import math

from models.jit import kernel


@kernel
def _stretches(lam1: float, theta0: float) -> tuple[float, float]:
    c2 = math.cos(theta0) ** 2
    s2 = 1.0 - lam1 * lam1 * c2
    lam2 = math.sqrt(s2 if s2 > 1e-12 else 1e-12) / math.sin(theta0)
    return lam2, 1.0 / (lam1 * lam2)


@kernel
def mooney_rivlin_energy_pa(lam1: float, theta0: float, c10: float, c01: float) -> float:
    """Strain-energy density W(lambda1) with the braid-kinematic lambda2, Pa."""
    lam2, lam3 = _stretches(lam1, theta0)
    a, b, c = lam1 * lam1, lam2 * lam2, lam3 * lam3
    return c10 * (a + b + c - 3.0) + c01 * (a * b + b * c + a * c - 3.0)


@kernel
def mooney_rivlin_slope_pa(lam1: float, theta0: float, c10: float, c01: float) -> float:
    """dW/dlambda1 along the braid kinematics, Pa (analytic)."""
    c2 = math.cos(theta0) ** 2
    s02 = math.sin(theta0) ** 2
    lam2, lam3 = _stretches(lam1, theta0)
    # lambda2^2 = (1 - l1^2 c2)/s02, so d(lambda2^2)/dl1 = -2 l1 c2/s02; lambda3^2 = 1/(l1^2 lambda2^2).
    a, b, c = lam1 * lam1, lam2 * lam2, lam3 * lam3
    da = 2.0 * lam1
    db = -2.0 * lam1 * c2 / s02
    dc = -c * (da / a + db / b)
    di1 = da + db + dc
    di2 = da * b + a * db + db * c + b * dc + da * c + a * dc
    return c10 * di1 + c01 * di2


@kernel
def bladder_force_n(xi: float, d0_m: float, theta0: float, wall_m: float, c10: float, c01: float) -> float:
    """f_e of Eq. (7)-(8), N: the force the bladder costs (subtract it from the ideal force)."""
    r = 0.5 * d0_m
    ri = r - wall_m
    area = math.pi * (r * r - ri * ri)
    return -area * mooney_rivlin_slope_pa(1.0 - xi, theta0, c10, c01)
