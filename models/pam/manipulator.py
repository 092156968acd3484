"""Statics of the PAM soft manipulator of paper 004: one extensor and three contractile PAMs on a Cosserat rod.

The backbone is the Cosserat rod of ``models.cosserat`` (extension, shear, bending, torsion, gravity,
tip load; paper 004 Eqs. 13-22).  The four muscles are internal actuators carried by the section
(``models.cosserat.Cable``): the extensor on the centreline pushing (negative tension), the contractile
PAMs I, II, III straight and parallel to the backbone at ``muscle_offset_m`` and 0/120/240 deg
(PAM I on +x), pulling.  For straight muscles on a planar arm this is exactly the paper's model: a
follower axial force Fp = Fe - sum Fc (Eq. 19) along the backbone and a bending moment from the
contractile forces' offsets (Eq. 21, with the notes' sign fixes: the arm bends toward PAM I).

Modelling choice (named, notes 004 §2.9 option a): ``coupling="deformed-length"`` recomputes each
muscle's force from its *deformed* length (the cable path length of the solved rod) by a Newton
iteration on the four forces, so that at a fixed shape the arm stiffens with co-contraction (the
paper's claim; with frozen forces the load response would not depend on the pressure level).
``coupling="rest-length"`` evaluates the forces at the rest length (xi = 0) instead, and
``solve(..., frozen_forces_n=F)`` holds the four forces at given values (e.g. those of the unloaded
equilibrium), for comparison.

Frames: base at the origin, the unloaded axis along +z pointing *down* (the manipulator hangs; notes
§2.7), x toward PAM I.  Gravity (0, 0, +g).  SI units; pressures in Pa (gauge).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from models.cosserat import Cable, RodLoads, RodProperties, RodSolverOptions, solve_rod
from models.errors import InputError
from models.pam.muscle import PamMuscle
from models.solution import Solution

G = 9.81
COUPLINGS = ("deformed-length", "rest-length")


@dataclass(frozen=True)
class PamManipulator:
    """Robot parameters (SI).  See ``models.pam.presets.pam_manipulator`` for the cited/assumed values."""

    length_m: float
    bending_stiffness_nm2: float
    axial_stiffness_n: float
    shear_stiffness_n: float
    torsional_stiffness_nm2: float
    mass_per_length_kg_m: float
    end_mass_kg: float
    contractile: PamMuscle
    extensor: PamMuscle
    muscle_offset_m: float = 0.035
    muscle_angles_rad: tuple[float, float, float] = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
    gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, G)
    coupling: str = "deformed-length"
    n_steps: int = 20          # RK4 steps of the core (tip within 1 um of 200 steps; paper: 20-point mesh)
    max_pressure_pa: float = 150e3
    tip_offset_m: float = 0.0   # rigid end plate + laser pointer beyond the muscles' end, along d3(L)
    # option (b) of notes 004 §2.9: backbone EI rising with the extensor pressure (an inflated beam),
    # EI(PE) = EI + gain * PE, N*m^2/Pa.  0 in the preset (no value in the text).
    bending_stiffness_gain_nm2_per_pa: float = 0.0

    def __post_init__(self) -> None:
        if self.coupling not in COUPLINGS:
            raise InputError(f"PamManipulator.coupling must be one of {COUPLINGS}, got {self.coupling!r}")
        if self.extensor.extensor is False or self.contractile.extensor is True:
            raise InputError("PamManipulator: extensor needs theta0 > 54.74 deg and contractile < 54.74 deg")

    def rod(self, extensor_pressure_pa: float = 0.0) -> RodProperties:
        """The backbone at extensor pressure ``extensor_pressure_pa`` (matters only with a gain)."""
        scale = 1.0 + self.bending_stiffness_gain_nm2_per_pa * extensor_pressure_pa / self.bending_stiffness_nm2
        ei = self.bending_stiffness_nm2 * scale
        return RodProperties(length=self.length_m, EA=self.axial_stiffness_n, GA_x=self.shear_stiffness_n,
                             GA_y=self.shear_stiffness_n, EI_x=ei, EI_y=ei, GJ=self.torsional_stiffness_nm2 * scale,
                             mass_per_length=self.mass_per_length_kg_m, gravity=self.gravity_m_s2)

    def muscles(self) -> tuple[PamMuscle, PamMuscle, PamMuscle, PamMuscle]:
        return (self.extensor, self.contractile, self.contractile, self.contractile)


@dataclass(frozen=True)
class PamInputs:
    """Gauge pressures (Pa): extensor PE and contractile PC_I, PC_II, PC_III; tip force (N, base frame)
    applied at the centre of the end plate."""

    pressures_pa: tuple[float, float, float, float]
    tip_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if len(self.pressures_pa) != 4:
            raise InputError(f"PamInputs.pressures_pa needs 4 values (pe, pc1, pc2, pc3), got {len(self.pressures_pa)}")
        if len(self.tip_force_n) != 3:
            raise InputError("PamInputs.tip_force_n needs 3 values")
        if any(not math.isfinite(p) for p in (*self.pressures_pa, *self.tip_force_n)):
            raise InputError("PamInputs: pressures and tip force must be finite")


def validate_inputs(robot: PamManipulator, inputs: PamInputs) -> None:
    names = ("extensor", "contractile I", "contractile II", "contractile III")
    for name, p in zip(names, inputs.pressures_pa):
        if p < 0 or p > robot.max_pressure_pa:
            raise InputError(f"{name} pressure is {p / 1e3:.1f} kPa; allowed 0..{robot.max_pressure_pa / 1e3:.0f} kPa")


def _cables(robot: PamManipulator, forces) -> list[Cable]:
    out = [Cable(offset=0.0, angle=0.0, tension=-float(forces[0]))]
    for ang, f in zip(robot.muscle_angles_rad, forces[1:]):
        out.append(Cable(offset=robot.muscle_offset_m, angle=float(ang), tension=float(f)))
    return out


def muscle_forces_n(robot: PamManipulator, pressures_pa, lengths_m) -> np.ndarray:
    """Force magnitudes (extensor push, contractile pulls) at the given muscle lengths, N."""
    return np.array([m.force_n(p, length) for m, p, length in zip(robot.muscles(), pressures_pa, lengths_m)])


def _force_slopes(robot: PamManipulator, pressures_pa, lengths_m, h: float = 1e-6) -> np.ndarray:
    return np.array([(m.force_n(p, length + h) - m.force_n(p, length - h)) / (2 * h)
                     for m, p, length in zip(robot.muscles(), pressures_pa, lengths_m)])


def _muscle_lengths(rod_solution: Solution) -> np.ndarray:
    return np.asarray(rod_solution.internal["cable_lengths_m"], dtype=float)


def _uniform_lengths(robot: PamManipulator, forces, ei: float | None = None) -> np.ndarray:
    """Muscle lengths of the weightless, uniformly bent arm under muscle forces alone (exact for
    constant curvature without shear): L_i = L (1 + eps + (u x rho_i)_z), EI u = sum T_i e_z x rho_i."""
    r = robot.muscle_offset_m
    rho = np.array([[0.0, 0.0]] + [[r * math.cos(a), r * math.sin(a)] for a in robot.muscle_angles_rad])
    tension = np.array([-forces[0], *forces[1:]])
    ei = robot.bending_stiffness_nm2 if ei is None else ei
    ux = -(tension * rho[:, 1]).sum() / ei
    uy = (tension * rho[:, 0]).sum() / ei
    eps = -tension.sum() / robot.axial_stiffness_n
    return robot.length_m * (1.0 + eps + ux * rho[:, 1] - uy * rho[:, 0])


def initial_forces_n(robot: PamManipulator, pressures_pa, iterations: int = 30) -> np.ndarray:
    """Muscle forces consistent with the uniform-bending lengths (``_uniform_lengths``): the cold start."""
    p = np.asarray(pressures_pa, float)
    ei = robot.rod(p[0]).EI_x
    F = muscle_forces_n(robot, p, [m.rest_length_m for m in robot.muscles()]) * 0.5
    for _ in range(iterations):
        Gv = F - muscle_forces_n(robot, p, _uniform_lengths(robot, F, ei))
        if np.max(np.abs(Gv)) < 1e-9:
            break
        J = np.empty((4, 4))
        for j in range(4):
            Fp = F.copy()
            Fp[j] += 1e-4
            J[:, j] = ((Fp - muscle_forces_n(robot, p, _uniform_lengths(robot, Fp, ei))) - Gv) / 1e-4
        try:
            step = np.linalg.solve(J, -Gv)
        except np.linalg.LinAlgError:
            break
        alpha = 1.0
        while alpha > 1e-3:
            Fn = np.maximum(F + alpha * step, 0.0)
            if np.max(np.abs(Fn - muscle_forces_n(robot, p, _uniform_lengths(robot, Fn, ei)))) < np.max(np.abs(Gv)):
                break
            alpha *= 0.5
        F = Fn
    return F


def _split_state(guess):
    """(forces (4,), rod state, dL/dF (4, 4) or None) from a Solution or its state."""
    if guess is None:
        return None, None, None
    state = guess.state if isinstance(guess, Solution) else guess
    if state is None:
        return None, None, None
    state = np.asarray(state, dtype=float).reshape(-1)
    if state.size != 4 + 15 + 16 or not np.all(np.isfinite(state)):
        raise InputError("guess must be a PAM manipulator Solution or its state (35 values)")
    sens = state[19:35].reshape(4, 4)
    return state[:4].copy(), state[4:19].copy(), (sens if np.any(sens) else None)


@dataclass
class _Attempt:
    sol: Solution
    F: np.ndarray
    L: np.ndarray
    mismatch: float
    iterations: int
    rod_solves: int
    sens: np.ndarray | None

    def ok(self, tol: float) -> bool:
        return bool(self.sol.converged and self.mismatch <= tol)


def _branch_jump(sol: Solution) -> bool:
    """A warm rod solve that needed load continuation restarted from the straight rod: it may have
    landed on another equilibrium branch, so the force iteration does not accept it."""
    return sol.internal.get("load_factor", 1.0) >= 1.0 and "continuation" in sol.message


MAX_FORCE_STEP_N = 50.0


def _rod_or_none(rod, loads, cables, guess, opts) -> Solution | None:
    """A trial rod solve; None if the core raised (e.g. an extreme trial force) instead of reporting."""
    try:
        return solve_rod(rod, loads, cables, guess=guess, options=opts)
    except (ZeroDivisionError, FloatingPointError, ValueError):
        return None


def _newton_forces(robot, rod, loads, opts, p, F, rod_guess, sens, tol, max_iter) -> _Attempt:
    """Newton iteration on the four muscle forces: G(F) = F - f(p, L(F)) = 0, dG/dF = I - diag(df/dL) dL/dF.

    dL/dF by finite differences of warm rod solves, then Broyden updates; backtracking on max |G|.
    """
    sol = solve_rod(rod, loads, _cables(robot, F), guess=rod_guess, options=opts)
    rod_solves, it = 1, 0
    L = _muscle_lengths(sol)
    Gv = F - muscle_forces_n(robot, p, L)
    mismatch = float(np.max(np.abs(Gv)))
    fresh = False
    while mismatch > tol and it < max_iter and sol.converged:
        it += 1
        if sens is None:
            sens = np.empty((4, 4))
            for j in range(4):
                dF = max(1e-4 * abs(F[j]), 1e-3)
                Fp = F.copy()
                Fp[j] += dF
                sj = solve_rod(rod, loads, _cables(robot, Fp), guess=sol, options=opts)
                rod_solves += 1
                sens[:, j] = (_muscle_lengths(sj) - L) / dF
            fresh = True
        D = _force_slopes(robot, p, L)
        try:
            step = np.linalg.solve(np.eye(4) - D[:, None] * sens, -Gv)
        except np.linalg.LinAlgError:
            break
        limit = max(MAX_FORCE_STEP_N, 2.0 * float(np.max(np.abs(F))))
        big = float(np.max(np.abs(step)))
        if big > limit:  # trust region on the forces
            step *= limit / big
        alpha, accepted = 1.0, False
        while alpha >= 1.0 / 16:  # backtracking (each trial is one warm rod solve)
            F_new = np.maximum(F + alpha * step, 0.0)
            sol_new = _rod_or_none(rod, loads, _cables(robot, F_new), sol, opts)
            rod_solves += 1
            if sol_new is not None and sol_new.converged and not _branch_jump(sol_new):
                L_new = _muscle_lengths(sol_new)
                G_new = F_new - muscle_forces_n(robot, p, L_new)
                m_new = float(np.max(np.abs(G_new)))
                if m_new < mismatch:
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            if fresh:
                break  # a fresh Jacobian did not help either: give up (the caller continues in pressure)
            sens = None  # the Broyden Jacobian went stale: rebuild it once
            continue
        dFv, dLv = F_new - F, L_new - L
        nrm = float(dFv @ dFv)
        if nrm > 0:  # Broyden update of dL/dF
            sens = sens + np.outer(dLv - sens @ dFv, dFv) / nrm
        fresh = False
        F, sol, L, Gv, mismatch = F_new, sol_new, L_new, G_new, m_new
    return _Attempt(sol, F, L, mismatch, it, rod_solves, sens)


def solve(robot: PamManipulator, inputs: PamInputs, guess=None, force_tol_n: float = 1e-7,
          max_iter: int = 20, frozen_forces_n=None, max_rod_solves: int = 200) -> Solution:
    """Static equilibrium of the manipulator; ``guess`` a previous Solution (or its state) to warm-start.

    Newton iteration on the four muscle forces (``_newton_forces``) from the guess, or from the
    uniform-bending estimate ``initial_forces_n`` when cold.  If that fails, pressures and tip load are
    raised from a quarter to their full values in steps (continuation), each step warm-started; the
    message says so; it gives up after ``max_rod_solves`` rod solves (reported, never hidden).
    ``frozen_forces_n`` holds the forces instead (no length coupling).
    """
    validate_inputs(robot, inputs)
    rod = robot.rod(inputs.pressures_pa[0])
    end_weight = robot.end_mass_kg * np.asarray(robot.gravity_m_s2)
    tip = np.asarray(inputs.tip_force_n, float)
    opts = RodSolverOptions(n_steps=robot.n_steps)
    p = np.asarray(inputs.pressures_pa, dtype=float)
    rest = np.array([m.rest_length_m for m in robot.muscles()])
    F, rod_guess, sens = _split_state(guess)
    coupled = robot.coupling == "deformed-length" and frozen_forces_n is None
    loads = RodLoads(tip_force=tuple(tip + end_weight))
    if not coupled:
        F = (np.asarray(frozen_forces_n, dtype=float).reshape(4).copy() if frozen_forces_n is not None
             else muscle_forces_n(robot, p, rest))
        sol = solve_rod(rod, loads, _cables(robot, F), guess=rod_guess, options=opts)
        L = _muscle_lengths(sol)
        out = _solution(robot, inputs, sol, F, L, 0.0, force_tol_n, 0, 1, None)
        out.internal["coupling"] = "frozen-forces" if frozen_forces_n is not None else robot.coupling
        return out
    if F is None:
        F = initial_forces_n(robot, p)
    att = _newton_forces(robot, rod, loads, opts, p, F, rod_guess, sens, force_tol_n, max_iter)
    total_solves, total_it, note = att.rod_solves, att.iterations, ""
    if not att.ok(force_tol_n):
        prev, lam, step = None, 0.0, 0.25
        while lam < 1.0 and step >= 1.0 / 64 and total_solves < max_rod_solves:
            target = min(1.0, lam + step)
            ld = RodLoads(tip_force=tuple(target * tip + end_weight))
            pl = target * p
            F0 = initial_forces_n(robot, pl) if prev is None else prev.F
            trial = _newton_forces(robot, rod, ld, opts, pl, F0, None if prev is None else prev.sol,
                                   None if prev is None else prev.sens, force_tol_n, max_iter)
            total_solves += trial.rod_solves
            total_it += trial.iterations
            if trial.ok(force_tol_n):
                prev, lam = trial, target
                step = min(2 * step, 0.5)
            else:
                step *= 0.5
        if prev is not None and lam >= 1.0:
            att, note = prev, "converged by pressure continuation"
        else:  # report the full-input attempt, honestly unconverged
            note = f"pressure continuation stalled at {lam:.3g} of the inputs"
    out = _solution(robot, inputs, att.sol, att.F, att.L, att.mismatch, force_tol_n, total_it, total_solves,
                    att.sens)
    if note:
        out = replace(out, message=note if out.converged else f"{out.message}; {note}")
    return out


def _tip_moment(robot: PamManipulator, F, tip_rotation) -> np.ndarray:
    """Eq. (21): moment of the contractile pulls -F_i d3 at offsets rho_i on the end plate, base frame, N*m.

    In the section this is the internal moment the muscles add; it bends the arm toward PAM I.
    """
    r = robot.muscle_offset_m
    m = np.zeros(3)
    for ang, f in zip(robot.muscle_angles_rad, F[1:]):
        rho = np.array([r * math.cos(ang), r * math.sin(ang), 0.0])
        m += np.cross(rho, [0.0, 0.0, -f])
    return np.asarray(tip_rotation) @ m


def _solution(robot, inputs, sol, F, L, mismatch, force_tol_n, it, rod_solves, sens) -> Solution:
    rest = np.array([m.rest_length_m for m in robot.muscles()])
    internal = dict(sol.internal)
    internal.update({
        "muscle_lengths_m": L.copy(),              # extensor, PAM I, II, III
        "muscle_forces_n": F.copy(),                # magnitudes: extensor push, contractile pull
        "muscle_contractions": (rest - L) / rest,   # xi = (L0 - L)/L0
        "net_axial_force_n": float(F[0] - F[1:].sum()),   # Fp, Eq. (19)
        "muscle_tip_moment_nm": _tip_moment(robot, F, sol.tip_rotation),  # Eq. (21), base frame
        "force_mismatch_n": mismatch,
        "rod_residual": float(sol.residual),
        "rod_solves": rod_solves,
        "coupling": robot.coupling,
        "pressures_pa": tuple(float(x) for x in inputs.pressures_pa),
    })
    # residual: the rod's dimensionless tip-wrench residual, or the force mismatch scaled so that
    # mismatch == force_tol_n counts as the tolerance
    tol = 1e-9
    residual = max(float(sol.residual), mismatch / force_tol_n * tol) if math.isfinite(mismatch) else math.inf
    converged = bool(sol.converged and residual <= max(sol.tolerance, tol))
    msg = sol.message if converged else (sol.message if not sol.converged else
                                         f"muscle forces not consistent with lengths: mismatch {mismatch:.3e} N")
    state = np.concatenate([F, np.asarray(sol.state, float).reshape(-1)[:15],
                            (sens if sens is not None else np.zeros((4, 4))).reshape(-1)])
    shape, tip = sol.shape, sol.tip_position
    if robot.tip_offset_m > 0.0:
        tip = tip + robot.tip_offset_m * sol.tip_rotation[:, 2]
        shape = np.vstack([shape, tip])
    internal["end_plate_position"] = sol.tip_position.copy()
    return Solution(shape=shape, tip_position=tip, tip_rotation=sol.tip_rotation,
                    residual=residual, tolerance=max(sol.tolerance, tol), iterations=int(sol.iterations) + it,
                    converged=converged, message=msg, internal=internal, state=state)


def bending_angle_rad(solution: Solution) -> float:
    """Tip-tangent angle from the unloaded (vertical) axis in the x-z plane: atan2(d3.x, d3.z)."""
    d3 = solution.tip_rotation[:, 2]
    return math.atan2(d3[0], d3[2])


def tip_stiffness_n_per_m(
    robot: PamManipulator, pressures_pa, load_kg: float = 1.0, guess=None
) -> tuple[float, float, Solution, Solution]:
    """Paper 004's stiffness: k_x = W/|x_B - x_A|, k_z = W/|z_B - z_A| (A unloaded, B under load_kg)."""
    a = solve(robot, PamInputs(tuple(pressures_pa)), guess=guess)
    w = load_kg * G
    b = solve(robot, PamInputs(tuple(pressures_pa), tip_force_n=(0.0, 0.0, w)), guess=a)
    if not (a.converged and b.converged):
        raise RuntimeError(f"stiffness solve did not converge: {a.message}; {b.message}")
    d = b.tip_position - a.tip_position
    return w / abs(d[0]), w / abs(d[2]), a, b
