"""One damped Newton method for the models whose unknowns are solved as ``residual(z) = 0`` in Python.

    z, norm, iterations, status = damped_newton(evaluate, z0, tol=1e-9, max_iter=60, norm=max_abs,
                                                min_step=1e-3, on_no_descent="stop")
    STATUS[status]  # -> "converged", "max iterations reached", ...

``evaluate(z, with_jacobian)`` returns ``(residual, jacobian)`` (the Jacobian may be stale or ``None`` when
not asked for; both may be views into a work area: they are copied here).  Each iteration solves
``J dz = -r`` and backtracks (halving) from the full step until the squared residual falls by the Armijo
fraction ``1e-4 * alpha``, down to ``min_step``.  While full steps contract the residual tenfold the
Jacobian is kept (chord steps); otherwise it is rebuilt.  When no step down to ``min_step`` descends:
``on_no_descent = "creep"`` takes that shortest step anyway (Newton may still recover from it), ``"stop"``
first rebuilds a stale Jacobian and retries, and stops with ``NO_DESCENT`` if a fresh one fails too.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

CONVERGED, ITERATION_LIMIT, NOT_FINITE, SINGULAR, NO_DESCENT = range(5)
STATUS = {
    CONVERGED: "converged",
    ITERATION_LIMIT: "max iterations reached",
    NOT_FINITE: "residual not finite",
    SINGULAR: "singular Jacobian",
    NO_DESCENT: "line search failed: no descent (no equilibrium near this state?)",
}
ARMIJO = 1e-4
CHORD_CONTRACTION = 0.1


def max_abs(residual: np.ndarray) -> float:
    """The default convergence norm: the largest residual component."""
    return float(np.max(np.abs(residual))) if residual.size else 0.0


def damped_newton(evaluate: Callable[[np.ndarray, bool], tuple], z: np.ndarray, *, tol: float, max_iter: int,
                  norm: Callable[[np.ndarray], float] = max_abs, min_step: float = 1e-3,
                  on_no_descent: str = "stop") -> tuple[np.ndarray, float, int, int]:
    """Solve ``evaluate(z)[0] = 0`` from ``z``; returns (z, norm of the residual, iterations, status)."""
    if on_no_descent not in ("stop", "creep"):
        raise ValueError(f"on_no_descent: {on_no_descent!r} is not 'stop' or 'creep'")
    res, J = evaluate(z, True)
    res, J = np.array(res, dtype=float), np.array(J, dtype=float)
    fresh = True
    current = norm(res)
    it = 0
    status = ITERATION_LIMIT
    while it < max_iter:
        if not math.isfinite(current):
            status = NOT_FINITE
            break
        if current <= tol:
            status = CONVERGED
            break
        try:
            step = np.linalg.solve(J, -res)
        except np.linalg.LinAlgError:
            status = SINGULAR
            break
        it += 1
        merit = float(res @ res)
        alpha, accepted = 1.0, False
        while alpha >= min_step:
            trial = z + alpha * step
            r = evaluate(trial, False)[0]
            if np.all(np.isfinite(r)) and float(r @ r) <= (1.0 - ARMIJO * alpha) * merit:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            if on_no_descent == "creep":
                trial = z + alpha * step
                r = evaluate(trial, False)[0]
            elif not fresh:
                res, J = evaluate(z, True)
                res, J, fresh = np.array(res, dtype=float), np.array(J, dtype=float), True
                continue
            else:
                status = NO_DESCENT
                break
        z = trial
        if accepted and alpha == 1.0 and norm(r) <= CHORD_CONTRACTION * current:
            res, fresh = np.array(r, dtype=float), False
        else:
            res, J = evaluate(z, True)
            res, J, fresh = np.array(res, dtype=float), np.array(J, dtype=float), True
        current = norm(res)
    if current <= tol:
        status = CONVERGED
    return z, current, it, status
