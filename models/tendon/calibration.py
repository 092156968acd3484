"""Calibration of the backbone modulus E from measured tips (paper 002 Sec. 3.2, Fig. 8), as code.

Objective (the paper's): total error = sum over tension combinations of |tip_model(E) - tip_meas|.
The paper swept E over 130-230 GPa; here a grid sweep is refined by a bounded scalar minimisation.
Because the diameter is assumed, it is really EI that is identified: E_fit * I(d_assumed).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from models.cosserat import RodProperties

from .robot import TendonRobot, solve_tendon


@dataclass(frozen=True)
class CalibrationResult:
    youngs_modulus: float          # Pa, the optimum
    objective: float               # m, summed tip error at the optimum
    mean_error: float              # m, objective / number of cases
    sweep_E: np.ndarray            # Pa
    sweep_objective: np.ndarray    # m
    bending_stiffness: float       # N*m^2, E_fit * I (what the data identify)


def with_modulus(robot: TendonRobot, youngs_modulus: float) -> TendonRobot:
    """The robot with E scaled to ``youngs_modulus`` (G scaled alike: fixed Poisson ratio)."""
    rod = robot.rod
    k = youngs_modulus / youngs_modulus_of(robot)
    new_rod = replace(rod, EA=rod.EA * k, GA_x=rod.GA_x * k, GA_y=rod.GA_y * k, EI_x=rod.EI_x * k,
                      EI_y=rod.EI_y * k, GJ=rod.GJ * k)
    return replace(robot, rod=new_rod)


def _diameter_sq(rod: RodProperties) -> float:
    # for a solid circle EA / EI = 16 / d^2
    return 16.0 * rod.EI_x / rod.EA


def youngs_modulus_of(robot: TendonRobot) -> float:
    rod = robot.rod
    return rod.EA / (np.pi * 0.25 * _diameter_sq(rod))


def total_tip_error(robot: TendonRobot, tension_sets, measured_tips, youngs_modulus: float) -> float:
    """Sum of |tip(E) - measured| over the cases, m."""
    r = with_modulus(robot, youngs_modulus)
    total, guess = 0.0, None
    for t, meas in zip(tension_sets, measured_tips):
        sol = solve_tendon(r, t, guess=guess)
        if not sol.converged:
            raise RuntimeError(f"solve did not converge for tensions {t} at E = {youngs_modulus:.4g} Pa")
        guess = sol
        total += float(np.linalg.norm(sol.tip_position - np.asarray(meas, dtype=float)))
    return total


def calibrate_youngs_modulus(robot: TendonRobot, tension_sets, measured_tips,
                             E_range=(130e9, 230e9), n_sweep: int = 21) -> CalibrationResult:
    """Sweep E over ``E_range`` (Pa), then refine the best bracket; returns the fit and the sweep."""
    grid = np.linspace(E_range[0], E_range[1], n_sweep)
    obj = np.array([total_tip_error(robot, tension_sets, measured_tips, E) for E in grid])
    k = int(np.argmin(obj))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, n_sweep - 1)]
    from scipy.optimize import minimize_scalar  # here: importing models.tendon must not cost 0.7 s

    res = minimize_scalar(lambda E: total_tip_error(robot, tension_sets, measured_tips, E),
                          bounds=(lo, hi), method="bounded", options={"xatol": 1e5})
    E_best, f_best = (float(res.x), float(res.fun)) if res.fun <= obj[k] else (float(grid[k]), float(obj[k]))
    EI = with_modulus(robot, E_best).rod.EI_x
    return CalibrationResult(E_best, f_best, f_best / len(tension_sets), grid, obj, EI)
