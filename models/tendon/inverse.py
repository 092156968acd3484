"""Inverse statics for feedforward: tendon tensions (N, >= 0) that put the tip at a target.

A projected, regularised Gauss-Newton method: each step solves the bounded linear least-squares
problem  min |J d + r|^2 + w |t + d|^2,  0 <= t + d <= max_tension  (scipy ``lsq_linear``), with
r = (tip - target) / L and J = d tip / d T / L.  The Tikhonov weight w (``regularization``) is
small: among the many tension sets reaching a target (antagonistic co-tension is a near null
space) it picks the smallest ("min-norm"), at the cost of a tip error of order w.  J comes from
forward differences of warm-started forward solves at every iterate (Broyden updates were tried:
they zigzag along the null space); a warm start from a previous :class:`InverseResult` reuses its
Jacobian for the first step.  Steps are bounded by a trust
radius (N) adapted to how well the linear model predicted the merit: without it, the first
linear step fights the tip's geometric shortening with massive co-tension.  ``guess`` (tensions, or a previous
:class:`InverseResult`, which also carries its Jacobian) warm-starts a feedforward loop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.solution import Solution

from .robot import TendonRobot, solve_tendon


@dataclass(frozen=True)
class InverseResult:
    tensions: np.ndarray       # N
    solution: Solution         # forward solve at ``tensions``
    tip_error: float           # m, |tip - target|
    success: bool              # forward solve converged and tip_error <= tip_tolerance
    message: str
    forward_solves: int
    iterations: int = 0
    jacobian: np.ndarray | None = None   # d tip / d T (3, n), m/N, at the returned tensions


def inverse_tensions(robot: TendonRobot, target_tip, tip_force=(0.0, 0.0, 0.0), *, max_tension: float = 10.0,
                     guess=None, regularization: float = 1e-8, tip_tolerance: float = 1e-4,
                     max_iter: int = 40, fd_step: float = 1e-4, step_tolerance: float = 1e-7,
                     trust_radius: float = 1.0) -> InverseResult:
    """Tensions in [0, max_tension] N minimising |tip - target|^2 / L^2 + reg * |T|^2 / (1 N)^2."""
    from scipy.optimize import lsq_linear  # here, not at import: loading models.tendon must not cost 0.7 s

    target = np.asarray(target_tip, dtype=float).reshape(3)
    n = len(robot.tendons)
    L = robot.rod.length
    w = max(float(regularization), 0.0)
    jac = None
    prev_solution = None
    if isinstance(guess, InverseResult):
        jac = None if guess.jacobian is None else guess.jacobian / L
        prev_solution = guess.solution
        guess = guess.tensions
    t = np.zeros(n) if guess is None else np.clip(np.asarray(guess, dtype=float).reshape(n), 0.0, max_tension)
    count = 0

    def forward(tt, warm):
        nonlocal count
        count += 1
        return solve_tendon(robot, tt, tip_force, guess=warm)

    sol = forward(t, prev_solution)
    if not sol.converged:
        sol = forward(t, None)
    r = (sol.tip_position - target) / L
    merit = float(r @ r + w * t @ t)
    fresh = False
    message = "iteration limit"
    it = 0
    radius = trust_radius  # N: a linear model of the tip is trusted only this far
    last_jac = jac
    for it in range(1, max_iter + 1):
        if jac is None:
            jac = np.zeros((3, n))
            for j in range(n):
                tj = t.copy()
                h = -fd_step if tj[j] + fd_step > max_tension else fd_step
                tj[j] += h
                jac[:, j] = (forward(tj, sol).tip_position - sol.tip_position) / (h * L)
            fresh = True
        A = np.vstack([jac, np.sqrt(w) * np.eye(n)]) if w > 0 else jac
        b = np.concatenate([-r, -np.sqrt(w) * t]) if w > 0 else -r
        lo, hi = np.maximum(-t, -radius), np.minimum(max_tension - t, radius)
        d = lsq_linear(A, b, bounds=(np.minimum(lo, hi), hi), method="bvls").x
        if np.max(np.abs(d)) <= step_tolerance:
            if fresh:
                message = "converged"
                break
            jac = None  # confirm with a finite-difference Jacobian
            continue
        predicted = merit - float(np.sum((A @ d - b) ** 2))
        t_new = np.clip(t + d, 0.0, max_tension)
        s_new = forward(t_new, sol)
        accepted = False
        if s_new.converged:
            r_new = (s_new.tip_position - target) / L
            m_new = float(r_new @ r_new + w * t_new @ t_new)
            rho = (merit - m_new) / predicted if predicted > 0 else -1.0
            accepted = m_new < merit
            if rho > 0.75 and np.max(np.abs(d)) >= 0.99 * radius:
                radius = min(2.0 * radius, max_tension)
            elif rho < 0.25:
                radius = 0.25 * radius
        else:
            radius = 0.25 * radius
        if not accepted:
            if radius < step_tolerance:
                message = "no further descent"
                break
            if not fresh:
                jac = None  # a reused Jacobian went stale: recompute by differences
            continue
        step = t_new - t
        last_jac = jac
        jac = None  # recomputed by differences at the new point: Broyden updates zigzag in the null space
        was_fresh, fresh = fresh, False
        t, sol, r = t_new, s_new, r_new
        small = merit - m_new <= 1e-14 * max(merit, 1e-300)
        merit = m_new
        if (np.max(np.abs(step)) <= step_tolerance or small) and was_fresh:
            message = "converged"
            break
    err = float(np.linalg.norm(sol.tip_position - target))
    ok = bool(sol.converged and err <= tip_tolerance)
    msg = f"{message} after {it} iterations; tip error {err:.3e} m" + (
        "" if ok else " (target not reached within tolerance)"
    )
    final_jac = jac if jac is not None else last_jac
    return InverseResult(t.copy(), sol, err, ok, msg, count, it, None if final_jac is None else final_jac * L)
