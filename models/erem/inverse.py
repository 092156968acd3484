"""Feedforward for the eREM arm: pressures (unlocked) or lock lengths (locked) for a desired tip position.

``inverse(robot, target_tip_m, ...)`` runs a damped Newton on three inputs with a finite-difference
Jacobian of warm-started forward solves.  Unlocked: the unknowns are the three pressures (clamped to
[0, P_max]).  Locked: pressures are held and the unknowns are the lock lengths (the rods' clamp positions,
which the linear motors set).  Either way the result carries the eREM lengths, the set-points the
paper's DSP takes (l_d,i over RS-232), and the forward Solution with its status.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.erem.arm import EremArm, EremInputs, solve
from models.errors import InputError
from models.solution import Solution


@dataclass(frozen=True)
class EremInverseResult:
    pressures_pa: tuple[float, float, float]
    lock_lengths_m: tuple[float, float, float] | None
    erem_lengths_m: tuple[float, float, float]
    solution: Solution
    tip_error_m: float
    converged: bool
    iterations: int
    message: str


def _forward(robot, x, mode, pressures, force, guess):
    if mode == "pressure":
        inp = EremInputs(tuple(float(v) for v in x), tip_force_n=force)
    else:
        inp = EremInputs(tuple(pressures), locked=(True,) * 3, lock_lengths_m=tuple(float(v) for v in x),
                         tip_force_n=force)
    return solve(robot, inp, guess=guess)


def inverse(robot: EremArm, target_tip_m, tip_force_n=(0.0, 0.0, 0.0), locked: bool = False,
            pressures_pa=None, guess_inputs=None, tol_m: float = 1e-6, max_iter: int = 30) -> EremInverseResult:
    """Inputs that put the tip at ``target_tip_m`` (m, base frame) under ``tip_force_n``.

    ``locked=False``: solve for pressures (Pa).  ``locked=True``: hold ``pressures_pa`` and solve for the
    lock lengths (m).  ``guess_inputs``: a starting point for the unknowns (warm start).
    """
    target = np.asarray(target_tip_m, float)
    mode = "length" if locked else "pressure"
    if locked and pressures_pa is None:
        raise InputError("inverse(locked=True) needs pressures_pa (the held pressures)")
    lh = robot.section.rest_length_m
    if guess_inputs is not None:
        x = np.asarray(guess_inputs, float).copy()
    elif mode == "pressure":
        x = np.full(3, 100e3)
    else:
        x = np.array(solve(robot, EremInputs(tuple(pressures_pa))).internal["erem_lengths_m"])
    lo, hi = (np.zeros(3), np.full(3, robot.max_pressure_pa)) if mode == "pressure" else (
        np.full(3, 0.5 * lh), np.full(3, lh + robot.max_elongation_m))
    step = 50.0 if mode == "pressure" else 1e-6
    sol = _forward(robot, x, mode, pressures_pa, tip_force_n, None)
    err = sol.tip_position - target
    it = 0
    while np.linalg.norm(err) > tol_m and it < max_iter:
        it += 1
        J = np.empty((3, 3))
        for j in range(3):
            xp = x.copy()
            d = step if x[j] + step <= hi[j] else -step  # stay inside the input limits
            xp[j] += d
            J[:, j] = (_forward(robot, xp, mode, pressures_pa, tip_force_n, sol.state).tip_position
                       - sol.tip_position) / d
        dx = np.linalg.lstsq(J, -err, rcond=None)[0]
        alpha = 1.0
        while True:
            xn = np.clip(x + alpha * dx, lo, hi)
            sn = _forward(robot, xn, mode, pressures_pa, tip_force_n, sol.state)
            en = sn.tip_position - target
            if sn.converged and np.linalg.norm(en) < np.linalg.norm(err) or alpha < 1e-3:
                break
            alpha *= 0.5
        if np.linalg.norm(en) >= np.linalg.norm(err):
            break
        x, sol, err = xn, sn, en
    e = float(np.linalg.norm(err))
    ok = bool(sol.converged and e <= tol_m)
    msg = "target reached" if ok else (f"target not reached: tip error {e * 1e3:.3f} mm"
                                       + (" (input limit)" if np.any((x <= lo) | (x >= hi)) else ""))
    pressures = tuple(float(v) for v in (x if mode == "pressure" else pressures_pa))
    locks = None if mode == "pressure" else tuple(float(v) for v in x)
    return EremInverseResult(pressures, locks, tuple(float(v) for v in sol.internal["erem_lengths_m"]), sol, e,
                             ok, it, msg)
