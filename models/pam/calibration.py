"""Calibration of what paper 004 leaves out, from its Fig. 16, and the paper's reported figures.

``calibrate_fig16`` fits the backbone bending stiffness EI and the tip offset (end plate + laser pointer)
so that the two unloaded Fig. 16 states land on the paper's model tips (least squares over both
states' x and z).  ``calibrate_fig16_with_gain`` also fits the extensor-pressure gain of EI (notes
§2.9 option b) so that under 1 kg state B's x displacement is 9 % smaller than A's, the one load
number Fig. 16 prints; B's z reduction (paper 14.8 %) and the Table 5 trends are then checks.
``fig16_report`` and ``constant_curvature_tip`` give the numbers tabulated in
docs/validation/pam-manipulator.md beside the paper's Fig. 10 / Table 3 mean errors.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from models.pam.manipulator import (
    PamInputs,
    PamManipulator,
    _uniform_lengths,
    bending_angle_rad,
    initial_forces_n,
    solve,
    tip_stiffness_n_per_m,
)
from models.pam.presets import with_calibration

KPA = 1e3
FIG16_STATES = {"A": (10 * KPA, 70 * KPA, 15 * KPA, 15 * KPA), "B": (13 * KPA, 70 * KPA, 17 * KPA, 17 * KPA)}
FIG16_TIPS_MM = {"A": (374.2, 427.5), "B": (371.1, 427.8)}       # (x, z) unloaded, paper's model
FIG16_LOAD_KG = 1.0
FIG16_DISPLACEMENT_REDUCTION = {"x": 0.09, "z": 0.148}            # B vs A under 1 kg (paper text)
FIG10_MEAN_ERRORS = {"e_px_mm": 19.2, "e_pz_mm": 19.1, "e_p_mm": 27.5, "e_theta_deg": 2.7,
                     "constant_curvature_e_p_mm": 123.8}           # Table 3 averages (per-row values missing)


def fig16_tips_mm(robot: PamManipulator) -> dict[str, np.ndarray]:
    """Unloaded (x, z) tips of the two Fig. 16 states, mm (B warm-started from A, as inflated)."""
    a = solve(robot, PamInputs(FIG16_STATES["A"]))
    b = solve(robot, PamInputs(FIG16_STATES["B"]), guess=a)
    if not (a.converged and b.converged):
        raise RuntimeError(f"Fig. 16 solve did not converge: {a.message}; {b.message}")
    return {"A": a.tip_position[[0, 2]] * 1e3, "B": b.tip_position[[0, 2]] * 1e3}


def calibrate_fig16(robot: PamManipulator, x0=(0.3, 0.03)) -> tuple[PamManipulator, dict]:
    """Fit (EI, tip offset) to both unloaded Fig. 16 tips.  Returns the robot and a report."""
    target = np.concatenate([FIG16_TIPS_MM["A"], FIG16_TIPS_MM["B"]])

    def residual(x):
        tips = fig16_tips_mm(with_calibration(robot, x[0], x[1]))
        return np.concatenate([tips["A"], tips["B"]]) - target

    fit = least_squares(residual, np.array(x0, float), bounds=([0.02, 0.0], [5.0, 0.15]),
                        x_scale=[0.1, 0.01], diff_step=1e-4, xtol=1e-10, ftol=1e-10)
    out = with_calibration(robot, fit.x[0], fit.x[1])
    return out, {"ei_nm2": float(fit.x[0]), "tip_offset_m": float(fit.x[1]),
                 "tip_errors_mm": fit.fun.reshape(2, 2).tolist()}


def fig16_load_reduction(robot: PamManipulator) -> tuple[float, float]:
    """1 - |d_B|/|d_A| for x and z under the Fig. 16 load (paper: 0.09 and 0.148)."""
    kxa, kza, a, _ = tip_stiffness_n_per_m(robot, FIG16_STATES["A"], FIG16_LOAD_KG)
    kxb, kzb, _, _ = tip_stiffness_n_per_m(robot, FIG16_STATES["B"], FIG16_LOAD_KG, guess=a)
    return 1.0 - kxa / kxb, 1.0 - kza / kzb


def calibrate_fig16_with_gain(robot: PamManipulator, gain_bracket=(0.0, 4e-5)) -> tuple[PamManipulator, dict]:
    """Fit the EI gain (N m^2/Pa) to B's 9 % smaller x displacement, with (EI, tip offset) refitted to the
    unloaded tips at each trial gain (Brent's method on the gain)."""
    from dataclasses import replace

    from scipy.optimize import brentq

    cache = {}

    def fitted(gain):
        key = round(gain, 15)
        if key not in cache:
            x0 = (max(0.02, robot.bending_stiffness_nm2 - gain * 11.5e3), robot.tip_offset_m or 0.03)
            cache[key] = calibrate_fig16(replace(robot, bending_stiffness_gain_nm2_per_pa=gain), x0=x0)
        return cache[key]

    def miss(gain):
        return fig16_load_reduction(fitted(gain)[0])[0] - FIG16_DISPLACEMENT_REDUCTION["x"]

    gain = brentq(miss, *gain_bracket, xtol=1e-9, rtol=1e-6)
    out, report = fitted(gain)
    report = dict(report, gain_nm2_per_pa=float(gain), load_reduction=fig16_load_reduction(out))
    return out, report


def constant_curvature_tip(robot: PamManipulator, pressures_pa) -> np.ndarray:
    """Baseline: weightless, uniformly bent arm under the muscle forces alone (constant curvature), m."""
    F = initial_forces_n(robot, pressures_pa)
    lengths = _uniform_lengths(robot, F, robot.rod(pressures_pa[0]).EI_x)
    r = robot.muscle_offset_m
    lc = lengths[0]
    # curvature about y from PAM I's shortening relative to the centreline (planar states)
    kappa = (lc - lengths[1]) / (r * robot.length_m)
    phi = kappa * robot.length_m * lc / robot.length_m
    if abs(phi) < 1e-12:
        tip = np.array([0.0, 0.0, lc])
    else:
        rad = lc / phi
        tip = np.array([rad * (1 - math.cos(phi)), 0.0, rad * math.sin(phi)])
    d3 = np.array([math.sin(phi), 0.0, math.cos(phi)])
    return tip + robot.tip_offset_m * d3


def fig16_report(robot: PamManipulator) -> dict:
    """Tips, errors against the paper's Fig. 16 model tips, bending angles, 1 kg stiffness of A and B."""
    out = {}
    guess = None
    for name in ("A", "B"):
        kx, kz, a, b = tip_stiffness_n_per_m(robot, FIG16_STATES[name], FIG16_LOAD_KG, guess=guess)
        guess = a
        tip = a.tip_position[[0, 2]] * 1e3
        err = tip - np.array(FIG16_TIPS_MM[name])
        cc = constant_curvature_tip(robot, FIG16_STATES[name])[[0, 2]] * 1e3
        out[name] = {"tip_mm": tip.tolist(), "e_px_mm": abs(err[0]), "e_pz_mm": abs(err[1]),
                     "e_p_mm": float(np.hypot(*err)), "bending_angle_deg": math.degrees(bending_angle_rad(a)),
                     "k_x_n_m": kx, "k_z_n_m": kz,
                     "dx_mm": float((b.tip_position[0] - a.tip_position[0]) * 1e3),
                     "dz_mm": float((b.tip_position[2] - a.tip_position[2]) * 1e3),
                     "constant_curvature_tip_mm": cc.tolist(),
                     "constant_curvature_e_p_mm": float(np.hypot(*(cc - np.array(FIG16_TIPS_MM[name]))))}
    return out
