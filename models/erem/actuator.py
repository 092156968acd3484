"""eREM (elastic-rod-embedded pneumatic muscle) actuator relations of paper 001, Eqs. (7), (15)-(17).

Extending McKibben muscle with an axial Ni-Ti rod.  Per reference length (paper: "per unit length"):

    S       = pi (R - c)^2                                  air-chamber section (Eq. 7)
    F_mesh  = P (l_y^2 - 3 l^2) / (4 pi n^2)                braid force of the extending muscle [16]
    k_mesh  = dP/dl (l_y^2 - 3 l^2)/(4 pi n^2) + 3 P l/(2 pi n^2)     (Eq. 16, reconstructed; notes §2.5)
    K1      = l k_mesh + E_rubber A_rubber (+ E_rod A_rod locked)  (Eq. 15), N
    K2      = l k_mesh I_mesh/A_mesh + E_rubber I_rubber + E_rod I_rod (Eq. 17), N*m^2

The regulator holds pressure, so dP/dl = 0 (named in the preset).  ``mesh_scale`` multiplies the
3/(2 pi n^2) coefficient: the OCR of Eq. (16) is scrambled (π dropped, fractions 2n^2/4n^2 swapped), so the
coefficient is calibrated on the paper's case a.  The force-length-pressure relation of one eREM alone
(unloaded, free to extend) is the stationary point of its energy density:

    dE/deps = K1 eps + 1/2 dK1/deps eps^2 - P S (+ K_lock (eps - eps_lock)) = 0

and ``axial_force_n`` is the force the eREM exerts on its end caps at a given length and pressure,
the negative of that derivative (positive = pushes the caps apart).  SI: Pa, m, N.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from models.errors import InputError


@dataclass(frozen=True)
class EremSection:
    """Geometry and materials of one eREM (paper 001 Tables 1-2 unless marked)."""

    rest_length_m: float = 0.200            # l^, Table 1
    outer_radius_m: float = 6.5e-3          # R, Table 1
    rod_radius_m: float = 0.5e-3            # r, Table 1
    tube_thickness_m: float = 1.5e-3        # c, Table 1
    fibre_turns: float = 9.0                # n, Table 2
    e_rubber_pa: float = 1.45e6             # Table 2
    e_rod_pa: float = 28e9                  # Table 2 (martensite, taken isotropic and constant)
    i_mesh_m4: float = 483.5e-12            # Table 2 (= pi(7^4 - 6.5^4)/4 mm^4 with pi = 3.14)
    i_rubber_m4: float = 1079.375e-12       # Table 2 (= pi(6.5^4 - 4.5^4)/4 mm^4 with pi = 3.14)
    i_rod_m4: float = 0.049e-12             # Table 2
    a_mesh_m2: float = 3.14 * (7.0 ** 2 - 6.5 ** 2) * 1e-6   # derived: the tube Table 2's I_mesh implies
    mesh_scale: float = 1.0                 # multiplies 3/(2 pi n^2) in Eq. 16; calibrated (see presets)
    rubber_axial_stiffness_n: float | None = None  # E_rubber A_rubber override (calibrated); None = from c
    fibre_length_m: float | None = None     # l_y, uncoiled fibre (not given); only used by F_mesh

    @property
    def chamber_area_m2(self) -> float:
        """S = pi (R - c)^2 (Eq. 7)."""
        return math.pi * (self.outer_radius_m - self.tube_thickness_m) ** 2

    @property
    def rubber_area_m2(self) -> float:
        ro, ri = self.outer_radius_m, self.outer_radius_m - self.tube_thickness_m
        return math.pi * (ro * ro - ri * ri)

    @property
    def rubber_ea_n(self) -> float:
        if self.rubber_axial_stiffness_n is not None:
            return self.rubber_axial_stiffness_n
        return self.e_rubber_pa * self.rubber_area_m2

    @property
    def rod_ea_n(self) -> float:
        """E_rod A_rod, N (21.99 kN for the Table values)."""
        return self.e_rod_pa * math.pi * self.rod_radius_m ** 2

    @property
    def mesh_coefficient(self) -> float:
        """c in k_mesh = c P l: mesh_scale * 3/(2 pi n^2), 1/m."""
        return self.mesh_scale * 3.0 / (2.0 * math.pi * self.fibre_turns ** 2)

    @property
    def bending_constant_nm2(self) -> float:
        """E_rubber I_rubber + E_rod I_rod, N*m^2."""
        return self.e_rubber_pa * self.i_rubber_m4 + self.e_rod_pa * self.i_rod_m4

    def mesh_stiffness_n_per_m(self, pressure_pa: float, length_m: float) -> float:
        """k_mesh at regulated pressure (dP/dl = 0), N/m."""
        return self.mesh_coefficient * pressure_pa * length_m

    def mesh_force_n(self, pressure_pa: float, length_m: float) -> float:
        """F_mesh = P (l_y^2 - 3 l^2)/(4 pi n^2), N; needs ``fibre_length_m``."""
        if self.fibre_length_m is None:
            raise InputError("EremSection.fibre_length_m (l_y) is not set; the paper does not give it")
        return pressure_pa * (self.fibre_length_m ** 2 - 3 * length_m ** 2) / (4 * math.pi * self.fibre_turns ** 2)

    def axial_stiffness_n(self, pressure_pa: float, length_m: float, locked: bool = False) -> float:
        """K1 (Eq. 15), N.  ``locked`` adds the literal E_rod A_rod."""
        k1 = length_m * self.mesh_stiffness_n_per_m(pressure_pa, length_m) + self.rubber_ea_n
        return k1 + (self.rod_ea_n if locked else 0.0)

    def bending_stiffness_nm2(self, pressure_pa: float, length_m: float) -> float:
        """K2 (Eq. 17), N*m^2, both modes."""
        return (length_m * self.mesh_stiffness_n_per_m(pressure_pa, length_m) * self.i_mesh_m4 / self.a_mesh_m2
                + self.bending_constant_nm2)

    def axial_force_n(self, pressure_pa: float, length_m: float, lock_length_m: float | None = None,
                      lock_stiffness_n: float = 0.0) -> float:
        """Force the eREM exerts along its axis at ``length_m`` and ``pressure_pa`` (push positive), N.

        -dE/deps of the energy density: P S - K1 eps - 1/2 dK1/deps eps^2 [- K_lock (eps - eps_lock)].
        """
        lh = self.rest_length_m
        eps = length_m / lh - 1.0
        c = self.mesh_coefficient * pressure_pa
        k1 = c * length_m ** 2 + self.rubber_ea_n
        dk1 = 2.0 * c * lh * length_m
        f = pressure_pa * self.chamber_area_m2 - k1 * eps - 0.5 * dk1 * eps * eps
        if lock_length_m is not None:
            f -= lock_stiffness_n * (eps - (lock_length_m / lh - 1.0))
        return f

    def free_length_m(self, pressure_pa: float) -> float:
        """Length of one unloaded, unlocked eREM at ``pressure_pa`` (axial_force_n = 0), m."""
        lo, hi = self.rest_length_m * 0.5, self.rest_length_m * 3.0
        for _ in range(55):  # bracket 0.25 m wide -> 1e-17 m
            mid = 0.5 * (lo + hi)
            if self.axial_force_n(pressure_pa, mid) > 0:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)
