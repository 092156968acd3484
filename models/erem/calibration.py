"""Calibration of the parameters paper 001 leaves out, from its own published numbers.

1. ``calibrate_case_a``: the eREM pitch radius a, the Eq. (16) mesh-coefficient scale and the rubber's
   effective axial stiffness E A, fitted so that case a (200/50/50 kPa, unlocked, no load) gives the
   paper's solved strains eps_1 = 0.202, eps_2 = eps_3 = 0.069 and curvature omega_0 = 3.477 rad/m.
   Three numbers, three unknowns: an exact fit, so case a is a calibration, not a validation.
2. ``calibrate_lock_stiffness``: the effective locked axial stiffness per eREM, fitted so that the
   locked tip displacement of Table 4 case 2 (the vertical arm, 2.5 N along x) is 50.68 mm.  Cases 1 and 3
   and all unlocked rows then test the model (docs/validation/sun-erem.md).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from models.erem.arm import EremArm, EremInputs, solve
from models.errors import InputError

CASE_A_PRESSURES_PA = (200e3, 50e3, 50e3)
CASE_A_TARGET = (0.202, 0.069, 3.477)          # eps_1, eps_2 (= eps_3), omega_0 (rad/m), paper 001 text
TABLE4_PRESSURES_PA = {1: (150e3, 50e3, 50e3), 2: (50e3, 50e3, 50e3), 3: (50e3, 150e3, 150e3)}  # Table 3
TABLE4_FORCE_N = 2.5
TABLE4_SIM_MM = {1: (88.08, 49.94), 2: (91.90, 50.68), 3: (73.62, 46.60)}   # (unlocked, locked) s_sim
TABLE4_EXP_MM = {1: (97.01, 52.77), 2: (98.93, 59.79), 3: (68.91, 47.14)}   # (unlocked, locked) s_exp


def case_a_values(robot: EremArm) -> tuple[float, float, float]:
    """(eps_1, eps_2, omega_0) of case a with ``robot``."""
    sol = solve(robot, EremInputs(CASE_A_PRESSURES_PA))
    st = sol.internal["strains"][0]
    return float(st[1]), float(st[2]), float(sol.internal["curvatures_rad_m"][0, 1])


def _with(robot: EremArm, x) -> EremArm:
    a, scale, ea = x
    return replace(robot, pitch_radius_m=a, section=replace(robot.section, mesh_scale=scale,
                                                            rubber_axial_stiffness_n=ea))


def calibrate_case_a(robot: EremArm, x0=(0.0255, 0.2, 62.0)) -> tuple[EremArm, dict]:
    """Fit (a, mesh_scale, E_rubber A_rubber) to case a.  Returns the robot and a report dict."""
    target = np.array(CASE_A_TARGET)

    def residual(x):
        return (np.array(case_a_values(_with(robot, x))) - target) / target

    fit = least_squares(residual, np.array(x0, float), bounds=([0.005, 0.0, 1.0], [0.033, 50.0, 500.0]),
                        xtol=1e-12, ftol=1e-12)
    out = _with(robot, fit.x)
    return out, {"pitch_radius_m": float(fit.x[0]), "mesh_scale": float(fit.x[1]),
                 "rubber_axial_stiffness_n": float(fit.x[2]), "relative_residual": fit.fun.tolist()}


def tip_displacement_m(robot: EremArm, pressures_pa, locked: bool, force_n: float = TABLE4_FORCE_N,
                       along: str = "x") -> float:
    """Table 4's s: tip displacement under ``force_n`` along +x, from the unloaded shape at the same
    pressures (locked: locks latched at the unloaded shape).  ``along`` "x" (component) or "norm"."""
    flags = (locked,) * 3
    free = solve(robot, EremInputs(tuple(pressures_pa)))
    lock = tuple(free.internal["erem_lengths_m"]) if locked else None
    loaded = solve(robot, EremInputs(tuple(pressures_pa), locked=flags, lock_lengths_m=lock,
                                     tip_force_n=(force_n, 0.0, 0.0)), guess=free.state)
    if not loaded.converged:
        raise RuntimeError(f"loaded solve did not converge: {loaded.message}")
    d = loaded.tip_position - free.tip_position
    return float(d[0] if along == "x" else np.linalg.norm(d))


def arm_stiffness_n_per_m(robot: EremArm, pressures_pa, locked: bool, force_n: float = TABLE4_FORCE_N) -> float:
    """Eq. (19): K_robot = F_e / s (s along x), N/m."""
    return force_n / tip_displacement_m(robot, pressures_pa, locked, force_n)


READINGS = ("fixed-x", "bend-direction", "tangent")


def _bend_sign(robot: EremArm, pressures_pa) -> float:
    """+1 if the unloaded arm bends toward +x (or is straight), else -1."""
    x = solve(robot, EremInputs(tuple(pressures_pa))).tip_position[0]
    return 1.0 if x >= -1e-9 else -1.0


def table4_displacements_mm(robot: EremArm, reading: str = "fixed-x") -> dict[int, tuple[float, float]]:
    """Table 4's s (mm) per case as (unlocked, locked) under one reading of the test:

    - ``fixed-x``: 2.5 N along +x in every case (the paper's words), large-deflection secant.
    - ``bend-direction``: 2.5 N horizontal toward the side the arm bends to (the arm's placement in
      Fig. 10 is not given), secant.
    - ``tangent``: the small-load (linear) compliance at the unloaded shape, times 2.5 N.
    """
    if reading not in READINGS:
        raise InputError(f"reading must be one of {READINGS}, got {reading!r}")
    out = {}
    for case, pressures in TABLE4_PRESSURES_PA.items():
        row = []
        for locked in (False, True):
            if reading == "tangent":
                small = 1e-3
                s = abs(tip_displacement_m(robot, pressures, locked, small)) * TABLE4_FORCE_N / small
            else:
                sign = _bend_sign(robot, pressures) if reading == "bend-direction" else 1.0
                s = abs(tip_displacement_m(robot, pressures, locked, sign * TABLE4_FORCE_N))
            row.append(s * 1e3)
        out[case] = (row[0], row[1])
    return out


def calibrate_lock_stiffness(robot: EremArm, case: int = 2, target_mm: float | None = None) -> tuple[EremArm, float]:
    """Fit ``lock_stiffness_n`` so the locked s of Table 4 ``case`` matches (default: the simulated value)."""
    target = (TABLE4_SIM_MM[case][1] if target_mm is None else target_mm) * 1e-3
    lo, hi = 1.0, 5e4
    for _ in range(60):
        mid = (lo * hi) ** 0.5
        s = tip_displacement_m(replace(robot, lock_stiffness_n=mid), TABLE4_PRESSURES_PA[case], True)
        lo, hi = (mid, hi) if s > target else (lo, mid)
    k = (lo * hi) ** 0.5
    return replace(robot, lock_stiffness_n=k), k
