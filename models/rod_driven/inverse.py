"""Inverse statics for feedforward: rod displacements for a desired tip position (paper 000 robot).

Unknowns: the independent displacements D_{u,1}, D_{u,2} of every module (D_{u,3} from Eq. 6).
Damped Gauss-Newton (minimum-norm steps, Jacobian by forward differences of warm-started forward
solves) on tip(D) - target.  With 2M >= 3 unknowns the problem is redundant; the minimum-norm steps
stay near the starting displacements.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from models.errors import InputError
from models.solution import Solution

from .model import assemble
from .params import RodDrivenRobot
from .solver import RodDrivenInputs, solve


def _full(robot: RodDrivenRobot, d_indep: np.ndarray) -> np.ndarray:
    red = assemble(robot).redundancy
    d = d_indep.reshape(robot.modules, 2)
    d3 = red[:, 0] * d[:, 0] + red[:, 1] * d[:, 1]
    return np.column_stack([d, d3]).reshape(-1)


def inverse(robot: RodDrivenRobot, target_tip, base: RodDrivenInputs | None = None, guess=None,
            tip_tolerance_m: float = 1e-6, max_iter: int = 30, fd_step_m: float = 1e-6,
            max_displacement_m: float = 0.03) -> tuple[RodDrivenInputs, Solution]:
    """Displacements putting the tip at ``target_tip`` (m, base frame) under ``base``'s loads/current.

    ``guess``: starting displacements (3M, m) or None (zero).  Returns the inputs and the forward
    Solution at them, with residual = tip error (m), tolerance = ``tip_tolerance_m``, and
    ``internal["inverse"]`` = {status, iterations, forward_residual}.  Steps are clipped to
    ``max_displacement_m`` per rod (slider travel, assumed).
    """
    base = base or RodDrivenInputs()
    target = np.asarray(target_tip, dtype=float).reshape(-1)
    if target.size != 3 or not np.all(np.isfinite(target)):
        raise InputError("target_tip: expected 3 finite values (m)")
    M = robot.modules
    d = np.zeros(2 * M) if guess is None else np.asarray(guess, dtype=float).reshape(M, 3)[:, :2].reshape(-1).copy()

    def forward(dv, warm):
        inp = dataclasses.replace(base, displacements_m=tuple(float(v) for v in _full(robot, dv)))
        return inp, solve(robot, inp, guess=warm)

    inputs, sol = forward(d, None)
    status = "max iterations reached"
    it = 0
    lam = 1e-6
    for it in range(1, max_iter + 1):
        err = sol.tip - target
        if not sol.converged:
            status = f"forward solve failed: {sol.message}"
            break
        if np.linalg.norm(err) <= tip_tolerance_m:
            status = "converged"
            it -= 1
            break
        J = np.empty((3, d.size))
        for k in range(d.size):
            dp = d.copy()
            dp[k] += fd_step_m
            J[:, k] = (forward(dp, sol.state)[1].tip - sol.tip) / fd_step_m
        # minimum-norm damped step
        step = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(3), err)
        accepted = False
        for _ in range(8):
            d_try = np.clip(d + step, -max_displacement_m, max_displacement_m)
            inp_try, sol_try = forward(d_try, sol.state)
            if sol_try.converged and np.linalg.norm(sol_try.tip - target) < np.linalg.norm(err):
                accepted = True
                break
            step *= 0.5
        if not accepted:
            status = "no descent (target unreachable within the travel limits?)"
            break
        d, inputs, sol = d_try, inp_try, sol_try
    err_norm = float(np.linalg.norm(sol.tip - target))
    if err_norm <= tip_tolerance_m and sol.converged:
        status = "converged"
    internal = dict(sol.internal)
    internal["inverse"] = {"status": status, "iterations": it, "forward_residual": sol.residual,
                           "forward_converged": sol.converged}
    out = dataclasses.replace(sol, residual=err_norm, tolerance=tip_tolerance_m,
                              converged=status == "converged", message=f"inverse: {status}; forward: {sol.message}",
                              internal=internal)
    return inputs, out
