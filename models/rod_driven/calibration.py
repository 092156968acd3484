"""Calibration of the paper-000 unknowns from measured tip deflections (paper 000 §5.4-5.5).

The measured series (absolute tip x-deflection, D = 0, gravity on, a hanging load at the end disk,
SMA current applied before the load) are in ``MEASURED_1N`` / ``MEASURED_3N``.  ``fit`` adjusts named
robot parameters (e.g. ``modulus_scale``, ``sma_extension_m``, ``sma_thermal.h_w_m2k``) by bounded
least squares on the relative deflection errors; ``predict`` evaluates a series.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .params import RodDrivenRobot, with_params
from .solver import RodDrivenInputs, solve

# (tip load N, SMA current A) -> measured absolute tip x-deflection, m.  Paper 000 §5.4-5.5, Figs. 15-16.
MEASURED_1N = {(1.0, 0.0): 158.2e-3, (1.0, 0.5): 132.5e-3, (1.0, 1.0): 91.6e-3, (1.0, 2.0): 68.7e-3}
# 0 A and 2 A are printed (287 mm, 135 mm); 0.5 A and 1 A are derived from the printed stiffness
# increases 121 % and 192 % with K = dF/dx from Conf 0 (54 mm): x = 54 + 233 / ratio (notes §5).
MEASURED_3N = {(3.0, 0.0): 287.0e-3, (3.0, 0.5): 54e-3 + 233e-3 / 1.21,
               (3.0, 1.0): 54e-3 + 233e-3 / 1.92, (3.0, 2.0): 135.0e-3}
GRAVITY_ONLY_DEFLECTION_M = 54e-3  # Conf 0, §5.5 (Table 3 gives 53.6 mm)
PAPER_STIFFNESS_RATIO_3N_2A = 2.87  # "287 %", §5.5


def _get(robot, name: str) -> float:
    obj = robot
    for part in name.split("."):
        obj = getattr(obj, part)
    return float(obj)


def tip_deflection_m(robot: RodDrivenRobot, load_n: float, current_a: float) -> tuple[float, bool]:
    """Absolute tip deflection -x (m) under a hanging ``load_n`` at ``current_a`` (D = 0, gravity on)."""
    sol = solve(robot, RodDrivenInputs(tip_force_n=(-load_n, 0.0, 0.0), sma_current_a=current_a))
    return -float(sol.tip[0]), sol.converged


def relative_series(series: dict) -> dict:
    """Measured deflections relative to Conf 0 (gravity only, 54 mm), as Eq. (24) uses them."""
    return {k: v - GRAVITY_ONLY_DEFLECTION_M for k, v in series.items()}


def model_deflection_m(robot: RodDrivenRobot, load_n: float, current_a: float, relative: bool) -> tuple[float, bool]:
    """Model tip deflection, absolute or relative to the model's own Conf 0."""
    x, ok = tip_deflection_m(robot, load_n, current_a)
    if relative:
        x0, ok0 = tip_deflection_m(robot, 0.0, 0.0)
        return x - x0, ok and ok0
    return x, ok


def predict(robot: RodDrivenRobot, series: dict, relative: bool = False) -> dict:
    """(load, current) -> model deflection (m) for every key of ``series``."""
    return {key: model_deflection_m(robot, *key, relative)[0] for key in series}


def stiffness_ratio(robot: RodDrivenRobot, load_n: float = 3.0, current_a: float = 2.0) -> float:
    """K(current)/K(0 A) with K = load / (x_loaded - x_conf0) (Eq. 24), model values."""
    x0 = tip_deflection_m(robot, 0.0, 0.0)[0]
    x_off = tip_deflection_m(robot, load_n, 0.0)[0]
    x_on = tip_deflection_m(robot, load_n, current_a)[0]
    return (x_off - x0) / (x_on - x0)


@dataclass
class FitResult:
    robot: RodDrivenRobot
    values: dict           # fitted parameter values
    residuals: dict        # (load, current) -> (model - measured) / measured
    cost: float
    success: bool
    message: str


def fit(robot: RodDrivenRobot, series: dict, params: dict, relative: bool = False) -> FitResult:
    """Fit ``params`` = {name: (lower, upper)} (log-scaled if lower > 0) to the ``series`` deflections."""
    names = list(params)
    logs = [params[n][0] > 0 for n in names]

    def unpack(p):
        return {n: (math.exp(v) if lg else v) for n, v, lg in zip(names, p, logs)}

    def residuals(p):
        trial = with_params(robot, unpack(p))
        out = []
        for key, meas in series.items():
            model, ok = model_deflection_m(trial, *key, relative)
            out.append((model - meas) / meas if ok else 10.0)
        return np.array(out)

    p0 = np.array([math.log(_get(robot, n)) if lg else _get(robot, n) for n, lg in zip(names, logs)])
    lo = np.array([math.log(params[n][0]) if lg else params[n][0] for n, lg in zip(names, logs)])
    hi = np.array([math.log(params[n][1]) if lg else params[n][1] for n, lg in zip(names, logs)])
    p0 = np.clip(p0, lo + 1e-9, hi - 1e-9)
    res = least_squares(residuals, p0, bounds=(lo, hi), diff_step=1e-4, x_scale="jac")
    values = unpack(res.x)
    fitted = with_params(robot, values)
    r = residuals(res.x)
    return FitResult(fitted, values, dict(zip(series, r.tolist())), float(res.cost), bool(res.success), res.message)


# Lock-chain unknowns: the spring extension (times l1/l2), the effective heat-transfer coefficient of
# Eq. (19) (Table 2's 6.3 W/m^2K gives 973 degC at 2 A), the start of the austenite transition and the
# clamp pre-sliding width (the width of the regularised sign, bounded to 3 mm to stay "friction").
STAGE2_PARAMS = {"sma_extension_m": (1e-4, 0.5), "sma_thermal.h_w_m2k": (6.3, 2000.0),
                 "sma_austenite_start_c": (-60.0, 79.0), "friction_smoothing_m": (1e-5, 3e-3)}
# Multi-start points of the lock-chain fit (h, pre-sliding width, A_s): the cost has local minima
# where the transition saturates.
STAGE2_STARTS = ((25.0, 3e-5, 0.0), (25.0, 3e-4, 40.0), (60.0, 3e-5, 40.0), (60.0, 3e-4, 0.0))


def calibrate(robot: RodDrivenRobot, series: dict, relative: bool = False, stage2_params: dict | None = None,
              starts=STAGE2_STARTS) -> FitResult:
    """Two-stage fit: effective modulus on the 0 A point, then the lock chain on the heated points.

    ``starts``: (h, pre-sliding width, A_s) start points of the second stage; the best cost wins.
    ``None`` starts from the robot's own values only.
    """
    zero = {k: v for k, v in series.items() if k[1] == 0.0}
    heated = {k: v for k, v in series.items() if k[1] > 0.0}
    stage1 = fit(robot, zero, {"modulus_scale": (0.2, 2.0)}, relative)
    params = stage2_params or STAGE2_PARAMS
    candidates = [stage1.robot] if starts is None else [
        with_params(stage1.robot, {"sma_thermal.h_w_m2k": h, "friction_smoothing_m": e, "sma_austenite_start_c": a})
        for h, e, a in starts]
    stage2 = min((fit(c, heated, params, relative) for c in candidates), key=lambda r: r.cost)
    values = {**stage1.values, **stage2.values}
    residuals = {**stage1.residuals, **stage2.residuals}
    return FitResult(stage2.robot, values, residuals, stage1.cost + stage2.cost,
                     stage1.success and stage2.success, f"{stage1.message} / {stage2.message}")
