"""Statics of the three-eREM arm of paper 001 (Sun et al.): extensible Kirchhoff rod, minimum total potential energy.

``solve(robot, inputs, guess=None) -> Solution`` minimises the discrete total potential energy of
``models.erem.kernel`` (paper 001 Eqs. 5-9, 12) over the segment strains U_k = (eps0, kappa, omega).

Frames (paper 001 Fig. 7, notes §2.1): base at the origin, the unloaded arm along +y, eREM 1 at +x
(phi = 0), eREMs 2 and 3 at 120 and 240 deg in the x-z plane.  Pressurising eREM 1 bends the arm toward -x.

Modes, per eREM (``EremInputs.locked``):
- unlocked: the rod slides; the length follows from the pressure (Eq. 15 without the rod).
- locked: the rod is clamped to the linear motor; an axial spring ``EremArm.lock_stiffness_n`` (per
  reference length, N) acts on the eREM's strain measured from its lock length (the lock instant's length
  plus the motor's travel).  Eq. (15) literally adds E_rod A_rod = 22 kN measured from l^, which makes the
  arm ~100x stiffer than Table 4 (notes §7 pitfall 6); the preset calibrates an effective value instead.

Outputs: ``shape`` the N+1 backbone nodes (m), ``internal["erem_lengths_m"]`` (potentiometer readings,
integrated fibre lengths), ``internal["muscle_lengths_m"]`` (the same), ``internal["strains"]`` (N, 4):
eps0, eps_1..3 per segment, ``internal["curvatures_rad_m"]`` (N, 2): kappa, omega.  Residual: the largest
force (N) / moment (N*m) imbalance per segment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.erem import kernel as K
from models.erem.actuator import EremSection
from models.errors import InputError
from models.solution import Solution

PA_MAX_DEFAULT = 0.35e6  # Table 1


@dataclass(frozen=True)
class EremArm:
    """Robot parameters (SI).  See ``models.erem.presets.sun_erem`` for the cited values."""

    section: EremSection = field(default_factory=EremSection)
    pitch_radius_m: float = 0.0255          # a: eREM axis to arm axis (not given; calibrated on case a)
    angles_rad: tuple[float, float, float] = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
    n_segments: int = 10                    # N, paper 001 "N = 10"
    lock_stiffness_n: float = 60.0          # effective locked axial stiffness per eREM (calibrated)
    max_pressure_pa: float = PA_MAX_DEFAULT
    max_elongation_m: float = 0.048         # l_max, Table 1

    def __post_init__(self) -> None:
        if self.n_segments < 1:
            raise InputError(f"EremArm.n_segments must be >= 1, got {self.n_segments}")
        if not self.pitch_radius_m > 0:
            raise InputError(f"EremArm.pitch_radius_m must be > 0, got {self.pitch_radius_m}")
        if len(self.angles_rad) != 3:
            raise InputError("EremArm.angles_rad needs 3 angles")

    @property
    def length_m(self) -> float:
        return self.section.rest_length_m


@dataclass(frozen=True)
class EremInputs:
    """Gauge pressures (Pa), lock flags, lock lengths (m; None = the unloaded unlocked length at these
    pressures, i.e. lock after inflating), tip force (N, base frame)."""

    pressures_pa: tuple[float, float, float]
    locked: tuple[bool, bool, bool] = (False, False, False)
    lock_lengths_m: tuple[float, float, float] | None = None
    tip_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name, n in (("pressures_pa", 3), ("locked", 3), ("tip_force_n", 3)):
            if len(getattr(self, name)) != n:
                raise InputError(f"EremInputs.{name} needs {n} values, got {len(getattr(self, name))}")
        if self.lock_lengths_m is not None:
            if len(self.lock_lengths_m) != 3:
                raise InputError("EremInputs.lock_lengths_m needs 3 values")
            if any(not (math.isfinite(x) and x > 0) for x in self.lock_lengths_m):
                raise InputError(f"EremInputs.lock_lengths_m must be finite and > 0 m, got {self.lock_lengths_m}")
        if any(not math.isfinite(p) for p in self.pressures_pa):
            raise InputError(f"EremInputs.pressures_pa must be finite, got {self.pressures_pa}")


def validate_inputs(robot: EremArm, inputs: EremInputs) -> None:
    """Refuse pressures outside [0, P_max] (Table 1: 0.35 MPa)."""
    for i, p in enumerate(inputs.pressures_pa):
        if p < 0 or p > robot.max_pressure_pa:
            raise InputError(
                f"pressure of eREM {i + 1} is {p / 1e3:.1f} kPa; allowed 0..{robot.max_pressure_pa / 1e3:.0f} kPa"
            )


def _pack(robot: EremArm, inputs: EremInputs, lock_strains) -> tuple[np.ndarray, np.ndarray]:
    s = robot.section
    sc = np.zeros(K.N_SCALARS)
    sc[K.S_H] = s.rest_length_m / robot.n_segments
    sc[K.S_LHAT] = s.rest_length_m
    sc[K.S_AREA] = s.chamber_area_m2
    sc[K.S_CMESH] = s.mesh_coefficient
    sc[K.S_EA_RUB] = s.rubber_ea_n
    sc[K.S_EI_CONST] = s.bending_constant_nm2
    sc[K.S_IM_AM] = s.i_mesh_m4 / s.a_mesh_m2
    sc[K.S_A] = robot.pitch_radius_m
    sc[K.S_WX:K.S_WZ + 1] = inputs.tip_force_n
    ep = np.zeros((3, 4))
    ep[:, K.E_P] = inputs.pressures_pa
    ep[:, K.E_PHI] = robot.angles_rad
    for i in range(3):
        if inputs.locked[i]:
            ep[i, K.E_KLOCK] = robot.lock_stiffness_n
            ep[i, K.E_REF] = lock_strains[i]
    return sc, ep


def _unloaded_guess(robot: EremArm, pressures) -> np.ndarray:
    """Uniform U from each eREM's free elongation (a decent start for any input)."""
    s = robot.section
    eps = np.array([s.free_length_m(p) / s.rest_length_m - 1.0 for p in pressures])
    c = np.cos(robot.angles_rad)
    sn = np.sin(robot.angles_rad)
    a = robot.pitch_radius_m
    # least squares: eps_i = e0 + a (omega c_i - kappa s_i)
    A = np.column_stack([np.ones(3), -a * sn, a * c])
    u = np.linalg.lstsq(A, eps, rcond=None)[0]
    return np.tile(u, (robot.n_segments, 1))


def _minimise(robot, inputs, lock_strains, guess, tol, max_iter):
    sc, ep = _pack(robot, inputs, lock_strains)
    n = robot.n_segments
    if guess is not None:
        U = np.array(guess, dtype=np.float64).reshape(n, 3).copy()
    else:
        U = _unloaded_guess(robot, inputs.pressures_pa)
    it, res = K.newton(U, sc, ep, tol, max_iter)
    return U, sc, ep, it, res


def lock_lengths_after_inflation(robot: EremArm, pressures_pa) -> tuple[float, float, float]:
    """The eREM lengths of the unloaded, unlocked arm at ``pressures_pa`` (where the locks latch), m."""
    sol = solve(robot, EremInputs(tuple(pressures_pa)))
    return tuple(float(x) for x in sol.internal["erem_lengths_m"])


def solve(robot: EremArm, inputs: EremInputs, guess=None, tol: float = 1e-9, max_iter: int = 50) -> Solution:
    """Static equilibrium (minimum total potential energy) of the arm.  ``guess``: a previous ``state``."""
    validate_inputs(robot, inputs)
    lh = robot.section.rest_length_m
    lock_lengths = inputs.lock_lengths_m
    if any(inputs.locked) and lock_lengths is None:
        lock_lengths = lock_lengths_after_inflation(robot, inputs.pressures_pa)
    lock_strains = [0.0, 0.0, 0.0] if lock_lengths is None else [x / lh - 1.0 for x in lock_lengths]
    U, sc, ep, it, res = _minimise(robot, inputs, lock_strains, guess, tol, max_iter)
    return _solution(robot, inputs, U, sc, ep, it, res, tol, lock_lengths)


def _solution(robot, inputs, U, sc, ep, it, res, tol, lock_lengths) -> Solution:
    n = robot.n_segments
    R = np.empty((n + 1, 3, 3))
    p = np.empty((n + 1, 3))
    Q = np.empty((n, 3, 3))
    J = K.energy(U, sc, ep, R, p, Q)
    h = sc[K.S_H]
    strains = np.empty((n, 4))
    strains[:, 0] = U[:, 0]
    for i in range(3):
        strains[:, i + 1] = U[:, 0] + robot.pitch_radius_m * (U[:, 2] * math.cos(robot.angles_rad[i])
                                                              - U[:, 1] * math.sin(robot.angles_rad[i]))
    lengths = h * (1.0 + strains[:, 1:]).sum(axis=0)
    finite = bool(np.all(np.isfinite(U))) and math.isfinite(res)
    converged = finite and res <= tol
    internal = {
        "erem_lengths_m": lengths,
        "muscle_lengths_m": lengths,
        "strains": strains,
        "curvatures_rad_m": U[:, 1:].copy(),
        "total_potential_energy_j": float(J),
        "backbone_length_m": float(h * (1.0 + U[:, 0]).sum()),
        "locked": tuple(bool(x) for x in inputs.locked),
        "lock_lengths_m": None if lock_lengths is None else tuple(float(x) for x in lock_lengths),
        "pressures_pa": tuple(float(x) for x in inputs.pressures_pa),
    }
    msg = "minimum of total potential energy" if converged else (
        "Newton did not reach the tolerance" if finite else "solver diverged (non-finite state)")
    return Solution(shape=p.copy(), tip_position=p[n].copy(), tip_rotation=R[n].copy(), residual=float(res),
                    tolerance=tol, iterations=int(it), converged=converged, message=msg, internal=internal,
                    state=U.reshape(-1).copy())


def total_potential_energy(robot: EremArm, inputs: EremInputs, state, lock_lengths_m=None) -> float:
    """J at an arbitrary state (for checks that the solution is a minimum), J."""
    lh = robot.section.rest_length_m
    ll = lock_lengths_m if lock_lengths_m is not None else inputs.lock_lengths_m
    lock_strains = [0.0] * 3 if ll is None else [x / lh - 1.0 for x in ll]
    sc, ep = _pack(robot, inputs, lock_strains)
    n = robot.n_segments
    U = np.asarray(state, float).reshape(n, 3)
    R = np.empty((n + 1, 3, 3))
    p = np.empty((n + 1, 3))
    Q = np.empty((n, 3, 3))
    return float(K.energy(U, sc, ep, R, p, Q))
