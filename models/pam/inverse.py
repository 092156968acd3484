"""Feedforward for the PAM manipulator: pressures for a desired tip position at a chosen stiffness level.

Co-contraction sets the stiffness: the extensor pressure PE is the stiffness level (Fig. 17 of paper
004 raises PE at a fixed tip and the arm stiffens).  ``inverse`` holds PE and solves the three contractile
pressures that put the tip at a 3-D target (damped Newton, finite-difference Jacobian of warm-started
forward solves).  ``inverse_for_stiffness`` searches PE (bisection) so that the paper's stiffness
k_x or k_z (1 kg tip load) reaches a requested value at the same tip.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.errors import InputError
from models.pam.manipulator import PamInputs, PamManipulator, solve, tip_stiffness_n_per_m
from models.solution import Solution


@dataclass(frozen=True)
class PamInverseResult:
    pressures_pa: tuple[float, float, float, float]   # pe, pc1, pc2, pc3
    solution: Solution
    tip_error_m: float
    converged: bool
    iterations: int
    message: str
    stiffness_n_per_m: tuple[float, float] | None = None   # (k_x, k_z) when asked for


def inverse(robot: PamManipulator, target_tip_m, extensor_pressure_pa: float, tip_force_n=(0.0, 0.0, 0.0),
            guess: PamInverseResult | None = None, tol_m: float = 1e-5, max_iter: int = 40,
            max_step_pa: float = 10e3, min_contractile_pa: float = 12e3) -> PamInverseResult:
    """Contractile pressures (PE held at ``extensor_pressure_pa``) putting the tip at ``target_tip_m`` (m).

    ``min_contractile_pa``: lower bound of the contractile pressures.  Below about 11 kPa the paper's
    force model (Eq. 10: f_r's constant b3 = 12.74 N) gives a slack muscle, a dead zone where the tip no
    longer depends on that pressure; the paper's own procedure never goes below its 15 kPa baseline.
    """
    target = np.asarray(target_tip_m, float)
    lo, hi = min_contractile_pa, robot.max_pressure_pa
    if guess is not None:
        x = np.array(guess.pressures_pa[1:], float)
        warm = guess.solution
    else:
        x = np.array([50e3, 15e3, 15e3])
        warm = None

    def fwd(xc, g):
        return solve(robot, PamInputs((extensor_pressure_pa, *xc), tip_force_n=tuple(tip_force_n)), guess=g)

    sol = fwd(x, warm)
    err = sol.tip_position - target
    it = 0
    step = 20.0  # Pa
    while np.linalg.norm(err) > tol_m and it < max_iter:
        it += 1
        J = np.empty((3, 3))
        for j in range(3):
            xp = x.copy()
            d = step if x[j] + step <= hi else -step
            xp[j] += d
            J[:, j] = (fwd(xp, sol).tip_position - sol.tip_position) / d
        dx = np.linalg.lstsq(J, -err, rcond=None)[0]
        big = float(np.max(np.abs(dx)))
        if big > max_step_pa:  # trust region: stay on the branch of the warm start
            dx *= max_step_pa / big
        alpha = 1.0
        improved = False
        while alpha >= 1.0 / 64:
            xn = np.clip(x + alpha * dx, lo, hi)
            sn = fwd(xn, sol)
            en = sn.tip_position - target
            if sn.converged and np.linalg.norm(en) < np.linalg.norm(err):
                improved = True
                break
            alpha *= 0.5
        if not improved:
            break
        x, sol, err = xn, sn, en
    e = float(np.linalg.norm(err))
    ok = bool(sol.converged and e <= tol_m)
    at_limit = bool(np.any((x <= lo) | (x >= hi)))
    msg = (
        "target reached"
        if ok
        else f"target not reached: tip error {e * 1e3:.3f} mm" + (" (pressure limit)" if at_limit else "")
    )
    return PamInverseResult((float(extensor_pressure_pa), *(float(v) for v in x)), sol, e, ok, it, msg)


def inverse_for_stiffness(robot: PamManipulator, target_tip_m, stiffness_n_per_m: float, axis: str = "x",
                          pe_range_pa=(0.0, 40e3), load_kg: float = 1.0, tol_n_per_m: float = 0.05,
                          max_iter: int = 30) -> PamInverseResult:
    """Pressures holding the tip at ``target_tip_m`` with k_x (or k_z) = ``stiffness_n_per_m``.

    Bisection on PE over ``pe_range_pa`` (k rises with co-contraction); reports failure if the requested
    stiffness is outside what that range gives at this tip.
    """
    if axis not in ("x", "z"):
        raise InputError(f"axis must be 'x' or 'z', got {axis!r}")
    idx = 0 if axis == "x" else 1

    def at(pe, guess):
        res = inverse(robot, target_tip_m, pe, guess=guess)
        if not res.converged:
            return res, None
        k = tip_stiffness_n_per_m(robot, res.pressures_pa, load_kg, guess=res.solution)[:2]
        return res, k

    lo_pe, hi_pe = pe_range_pa
    r_lo, k_lo = at(lo_pe, None)
    r_hi, k_hi = at(hi_pe, r_lo if r_lo.converged else None)
    if k_lo is None or k_hi is None:
        bad = r_lo if k_lo is None else r_hi
        return PamInverseResult(bad.pressures_pa, bad.solution, bad.tip_error_m, False, bad.iterations,
                                f"tip not reachable at the ends of the PE range: {bad.message}")
    if not (k_lo[idx] <= stiffness_n_per_m <= k_hi[idx]):
        return PamInverseResult(
            r_hi.pressures_pa,
            r_hi.solution,
            r_hi.tip_error_m,
            False,
            0,
            f"k_{axis} = {stiffness_n_per_m:.2f} N/m is outside {k_lo[idx]:.2f}..{k_hi[idx]:.2f} N/m "
            f"for PE {lo_pe / 1e3:.0f}..{hi_pe / 1e3:.0f} kPa at this tip",
            tuple(k_hi),
        )
    best = (r_lo, k_lo)
    for it in range(max_iter):
        mid = 0.5 * (lo_pe + hi_pe)
        r_mid, k_mid = at(mid, best[0])
        if k_mid is None:
            return PamInverseResult(r_mid.pressures_pa, r_mid.solution, r_mid.tip_error_m, False, it, r_mid.message)
        best = (r_mid, k_mid)
        if abs(k_mid[idx] - stiffness_n_per_m) <= tol_n_per_m:
            break
        lo_pe, hi_pe = (mid, hi_pe) if k_mid[idx] < stiffness_n_per_m else (lo_pe, mid)
    r, k = best
    ok = abs(k[idx] - stiffness_n_per_m) <= tol_n_per_m
    return PamInverseResult(r.pressures_pa, r.solution, r.tip_error_m, ok, it + 1,
                            "target and stiffness reached" if ok else "stiffness tolerance not reached", tuple(k))
