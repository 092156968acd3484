"""Reproduce the Table 4 ordering study of docs/validation/sun-erem.md (paper 001).

Run from the repo root: python docs/validation/sun_erem_table4_study.py  (about 20 s)

1. eREM layout rotated about the arm axis, full model (models.erem), fixed +x load, s in mm.
2. An independent planar re-implementation of the same energy (scipy BFGS, no numba): it must reproduce
   the model's fixed-x row, then varies two modelling choices the paper leaves open -- stiffnesses
   evaluated at the deformed or at the unloaded lengths, and a factor beta on the braid's bending term
   of Eq. (17) with a, the Eq. (16) scale and E A re-fitted on case a for each beta.
"""
from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from models.erem.calibration import TABLE4_FORCE_N, TABLE4_PRESSURES_PA, table4_displacements_mm  # noqa: E402
from models.erem.presets import sun_erem  # noqa: E402

CASE_A = (np.array([200e3, 50e3, 50e3]), np.array([0.202, 0.069, 3.477]))


class PlanarArm:
    """Planar (bend in x-y) discrete extensible rod of three eREMs: eps_i = eps0 + a w cos(phi_i)."""

    def __init__(self, arm, pitch_radius_m, mesh_coefficient, rubber_ea_n, beta=1.0):
        s = arm.section
        self.n, self.lh = arm.n_segments, s.rest_length_m
        self.h = self.lh / self.n
        self.a, self.c, self.ea, self.beta = pitch_radius_m, mesh_coefficient, rubber_ea_n, beta
        self.ei = s.bending_constant_nm2
        self.im_am = s.i_mesh_m4 / s.a_mesh_m2
        self.area = s.chamber_area_m2
        self.cos_phi = np.cos(arm.angles_rad)

    def energy(self, x, p, force_x, frozen_lengths=None):
        """Total potential energy (J) and tip x (m) for state x = (eps0_k, w_k)."""
        e0, w = x[:self.n], x[self.n:]
        eps = e0[:, None] + self.a * w[:, None] * self.cos_phi[None, :]
        lengths = self.lh * (1 + eps) if frozen_lengths is None else np.broadcast_to(frozen_lengths, eps.shape)
        k1 = self.c * p * lengths ** 2 + self.ea
        k2 = self.beta * self.c * p * lengths ** 2 * self.im_am + self.ei
        u = self.h * np.sum(0.5 * k1 * eps ** 2 + 0.5 * k2 * w[:, None] ** 2 - p * self.area * eps)
        heading = np.concatenate([[0.0], np.cumsum(self.h * w)])[:-1] + self.h * w / 2
        tip_x = float(np.sum((1 + e0) * self.h * -np.sin(heading)))
        return u - force_x * tip_x, tip_x

    def solve(self, p, force_x=0.0, x0=None, frozen_lengths=None):
        x0 = np.zeros(2 * self.n) if x0 is None else x0
        res = minimize(lambda x: self.energy(x, p, force_x, frozen_lengths)[0], x0, method="BFGS",
                       options={"gtol": 1e-13, "maxiter": 5000})
        return res.x, self.energy(res.x, p, force_x, frozen_lengths)[1]

    def case_a(self):
        x, _ = self.solve(CASE_A[0])
        e0, w = x[:self.n].mean(), x[self.n:].mean()
        return np.array([e0 + self.a * w, e0 - 0.5 * self.a * w, w])

    def table4_mm(self, frozen=False):
        out = []
        for pressures in TABLE4_PRESSURES_PA.values():
            p = np.array(pressures, dtype=float)
            x0, tip0 = self.solve(p)
            eps = x0[:self.n, None] + self.a * x0[self.n:, None] * self.cos_phi[None, :]
            lengths = self.lh * (1 + eps) if frozen else None
            _, tip = self.solve(p, TABLE4_FORCE_N, x0, lengths)
            out.append((tip - tip0) * 1e3)
        return out


def main() -> None:
    arm = sun_erem()
    print("1. layout offset (deg): s unlocked / locked (mm), cases 1, 2, 3")
    for offset in (0, 30, 60, 90, 180):
        o = math.radians(offset)
        turned = replace(arm, angles_rad=tuple(o + k * 2 * math.pi / 3 for k in range(3)))
        rows = table4_displacements_mm(turned, "fixed-x")
        print(f"   {offset:3d}: " + "  ".join(f"{u:6.1f} / {lk:5.1f}" for u, lk in rows.values()))
    model_row = [u for u, _ in table4_displacements_mm(arm, "fixed-x").values()]
    s = arm.section
    planar = PlanarArm(arm, arm.pitch_radius_m, s.mesh_coefficient, s.rubber_ea_n)
    print("2. planar re-implementation, unlocked fixed-x (mm):", np.round(planar.table4_mm(), 2),
          "model:", np.round(model_row, 2))
    print("   stiffnesses frozen at the unloaded lengths:", np.round(planar.table4_mm(frozen=True), 2))
    params = np.array([arm.pitch_radius_m, s.mesh_coefficient, s.rubber_ea_n])
    for beta in (1, 10, 30, 100, 300):
        def residual(q, beta=beta):
            return (PlanarArm(arm, *q, beta=beta).case_a() - CASE_A[1]) / CASE_A[1]
        fit = least_squares(residual, params, x_scale=params, bounds=([0.005, 1e-6, 0.1], [0.033, 1.0, 500.0]))
        params = fit.x
        rows = PlanarArm(arm, *fit.x, beta=beta).table4_mm()
        print(f"   beta {beta:3d}: case-a residuals {np.round(100 * fit.fun, 1)} %, s = {np.round(rows, 1)} mm")


if __name__ == "__main__":
    main()
