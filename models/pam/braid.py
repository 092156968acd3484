"""Braid kinematics and the ideal (virtual-work) force of a McKibben PAM (paper 004 Eqs. 1-4).

Contraction ratio xi = (L0 - L)/L0 (> 0 contracted, < 0 extended beyond rest).  Braid angle theta is
measured from the muscle axis to the fibre; theta0 < arccos(1/sqrt(3)) = 54.7356 deg makes a contractile
muscle, theta0 above it an extensor.  SI throughout: Pa, m, N, rad.  The scalar kernels are numba
functions so the manipulator's hot loop can call them; they work from Python as well.
"""
from __future__ import annotations

import math

from models.jit import kernel

NEUTRAL_BRAID_ANGLE_RAD = math.acos(1.0 / math.sqrt(3.0))  # 54.7356 deg, paper 004 "54 deg 44'"


@kernel
def braid_angle_rad(theta0: float, xi: float) -> float:
    """Eq. (3): cos(theta) = (1 - xi) cos(theta0); inextensible fibre."""
    c = (1.0 - xi) * math.cos(theta0)
    if c > 1.0:
        c = 1.0
    return math.acos(c)


@kernel
def diameter_ratio(theta0: float, xi: float) -> float:
    """Eq. (2): D/D0 = sin(theta)/sin(theta0)."""
    c = (1.0 - xi) * math.cos(theta0)
    s2 = 1.0 - c * c
    return math.sqrt(s2 if s2 > 0.0 else 0.0) / math.sin(theta0)


@kernel
def ideal_force_n(pressure_pa: float, xi: float, d0_m: float, theta0: float) -> float:
    """Eq. (4): f = p pi D0^2/4 [3 (1-xi)^2 / tan^2 theta0 - 1/sin^2 theta0], N (pull positive).

    This is the thin-walled Chou-Hannaford force; it is negative (the muscle pushes) for an
    extensor (theta0 > 54.74 deg) near rest.
    """
    t = math.tan(theta0)
    s = math.sin(theta0)
    return pressure_pa * math.pi * d0_m * d0_m / 4.0 * (3.0 * (1.0 - xi) ** 2 / (t * t) - 1.0 / (s * s))


def max_contraction(theta0: float) -> float:
    """Ideal maximum contraction, where Eq. (4) vanishes: 1 - 1/(sqrt(3) cos theta0)."""
    return 1.0 - 1.0 / (math.sqrt(3.0) * math.cos(theta0))


@kernel
def chou_hannaford_thick_force_n(pressure_pa: float, xi: float, d0_m: float, theta0: float,
                                 wall_m: float) -> float:
    """Chou & Hannaford (1996) thick-walled form, as commonly cited, N (pull positive):

        f = p pi D0^2/4 [3 (1-xi)^2/tan^2 th0 - 1/sin^2 th0] + p pi [D0 t (2 sin th0 - 1/sin th0) - t^2]

    with t the bladder wall thickness; t = 0 gives Eq. (4).
    """
    s = math.sin(theta0)
    thin = ideal_force_n(pressure_pa, xi, d0_m, theta0)
    return thin + pressure_pa * math.pi * (d0_m * wall_m * (2.0 * s - 1.0 / s) - wall_m * wall_m)


@kernel
def tondu_lopez_force_n(pressure_pa: float, xi: float, d0_m: float, theta0: float,
                        end_factor: float) -> float:
    """Tondu & Lopez (2000): f = p pi r0^2 [a (1 - k xi)^2 - b], a = 3/tan^2 th0, b = 1/sin^2 th0, N.

    ``end_factor`` k >= 1 shortens the ideal stroke to account for the muscle's conical ends
    (k = 1 gives Eq. 4); the maximum contraction becomes (1 - sqrt(b/a))/k.
    """
    t = math.tan(theta0)
    s = math.sin(theta0)
    r0 = 0.5 * d0_m
    return pressure_pa * math.pi * r0 * r0 * (3.0 / (t * t) * (1.0 - end_factor * xi) ** 2 - 1.0 / (s * s))
