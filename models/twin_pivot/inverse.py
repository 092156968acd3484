"""Inverse kinetostatics for feedforward: cable tensions for a desired tip position (paper 003 robot).

Damped Gauss-Newton on the tip error with a forward-difference Jacobian (one warm-started forward
solve per cable), minimum-norm steps (the problem is redundant: 3K tensions, 3 coordinates) and the
tensions clipped to [0, max] (cables cannot push).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from models.errors import InputError
from models.solution import Solution

from .params import TwinPivotRobot
from .solver import TwinPivotInputs, solve


def inverse(robot: TwinPivotRobot, target_tip, base: TwinPivotInputs | None = None, guess=None,
            tip_tolerance_m: float = 1e-6, max_tension_n: float = 60.0, max_iter: int = 40,
            fd_step_n: float = 1e-4) -> tuple[TwinPivotInputs, Solution]:
    """Tensions (N) putting the tip at ``target_tip`` (m, world) under ``base``'s loads and friction mode.

    Returns (inputs, Solution at them) with residual = tip error (m), tolerance = ``tip_tolerance_m``
    and ``internal["inverse"]`` = {status, iterations, forward_residual}.
    """
    base = base or TwinPivotInputs()
    target = np.asarray(target_tip, dtype=float).reshape(-1)
    if target.size != 3 or not np.all(np.isfinite(target)):
        raise InputError("target_tip: expected 3 finite values (m)")
    t = np.full(robot.cables, 1.0) if guess is None else np.clip(np.asarray(guess, float).reshape(-1), 0, max_tension_n)

    def forward(tv, warm):
        inp = dataclasses.replace(base, tensions_n=tuple(float(v) for v in tv))
        return inp, solve(robot, inp, guess=warm)

    inputs, sol = forward(t, None)
    status, it, lam = "max iterations reached", 0, 1e-8
    for it in range(1, max_iter + 1):
        if not sol.converged:
            status = f"forward solve failed: {sol.message}"
            break
        err = sol.tip - target
        if np.linalg.norm(err) <= tip_tolerance_m:
            status, it = "converged", it - 1
            break
        J = np.empty((3, t.size))
        for k in range(t.size):
            tp = t.copy()
            tp[k] += fd_step_n
            J[:, k] = (forward(tp, sol.state)[1].tip - sol.tip) / fd_step_n
        free = ~(((t <= 0.0) & (J.T @ err > 0)) | ((t >= max_tension_n) & (J.T @ err < 0)))
        Jf = J[:, free]
        step = np.zeros_like(t)
        step[free] = -Jf.T @ np.linalg.solve(Jf @ Jf.T + lam * np.eye(3), err)
        accepted = False
        for _ in range(10):
            t_try = np.clip(t + step, 0.0, max_tension_n)
            inp_try, sol_try = forward(t_try, sol.state)
            if sol_try.converged and np.linalg.norm(sol_try.tip - target) < np.linalg.norm(err):
                accepted = True
                break
            step *= 0.5
        if not accepted:
            status = "no descent (target unreachable with tensions in bounds?)"
            break
        t, inputs, sol = t_try, inp_try, sol_try
    err_norm = float(np.linalg.norm(sol.tip - target))
    if sol.converged and err_norm <= tip_tolerance_m:
        status = "converged"
    internal = dict(sol.internal)
    internal["inverse"] = {"status": status, "iterations": it, "forward_residual": sol.residual,
                           "forward_converged": sol.converged}
    out = dataclasses.replace(sol, residual=err_norm, tolerance=tip_tolerance_m, converged=status == "converged",
                              message=f"inverse: {status}; forward: {sol.message}", internal=internal)
    return inputs, out
