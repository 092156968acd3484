"""Forward statics of paper 000: ``solve(robot, inputs, guess=None) -> Solution``.

Unknowns z = (x, tau): curvature coordinates of every segment (2MN) and the equivalent rod forces
tau_{u,1}, tau_{u,2} (2M, Eq. 9) as Lagrange multipliers of the geometric constraint (Eq. 14).
Equations (Eq. 13/23 and 14): grad Pi(x) - A^T tau = 0, A x = D_in, with
Pi = bending (Eq. 8) + gravity (Eq. 11) + loads (Eq. 12) + SMA springs (Eq. 20) + friction (Eq. 21 as
the potential f |D - D_lock|, smoothed).  Damped Newton on the KKT system with a backtracking line
search on the residual norm (the Jacobian is kept while the residual contracts tenfold per full step);
non-convergence is reported in the Solution, never hidden.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.damped_newton import (
    ARMIJO,
    CHORD_CONTRACTION,
    CONVERGED,
    ITERATION_LIMIT,
    NOT_FINITE,
    SINGULAR,
    damped_newton,
)
from models.damped_newton import STATUS as NEWTON_STATUS
from models.errors import InputError
from models.solution import Solution

from . import kernels, sma_lock
from .model import AssembledRobot, assemble
from .params import RodDrivenRobot

REDUNDANCY_TOLERANCE_M = 1e-6
MIN_STEP = 1.0 / 1024     # shortest line-search step before Newton creeps


@dataclass(frozen=True)
class RodDrivenInputs:
    """Inputs of one solve, SI units.

    displacements_m: the 3M rod displacements [D11, D12, D13, D21, ...] (m); D_u3 must satisfy Eq. (6).
    sma_current_a: SMA current per module (A), or one value for all; 0 = unlocked.
    lock_friction_n: friction limit per rod and clamped disk, per module (N); overrides the current chain.
    tip_force_n: force on the end disk (N, base frame).  disk_forces_n / disk_couples_nm: optional
    {global disk index 1..MN: (3,)} extra loads (N, N m).
    gravity: include gravity of disks, backbone and rods.
    lock_reference: "unloaded" (default: sliding frozen at the configuration reached without external
    load and friction, the paper's procedure: configure, heat, then load), "straight" (the paper's literal
    D from the straight state) or an array of sliding displacements (m), one per clamp site.
    """

    displacements_m: tuple = (0.0,) * 6
    sma_current_a: float | tuple = 0.0
    lock_friction_n: tuple | None = None
    tip_force_n: tuple = (0.0, 0.0, 0.0)
    disk_forces_n: dict = field(default_factory=dict)
    disk_couples_nm: dict = field(default_factory=dict)
    gravity: bool = True
    lock_reference: object = "unloaded"


@dataclass(frozen=True)
class _Constants:
    """What every solve of one robot derives from its assembly, computed once per robot."""

    asm: AssembledRobot
    redundancy: tuple          # ((a, b) of Eq. (6)) per module, Python floats
    friction_gain: float       # f / F of Eq. (22): 2 mu cos(alpha) l1/l2
    spring_segment: np.ndarray  # (K,) segment, slot and module of every SMA spring slot
    spring_slot: np.ndarray
    spring_module: np.ndarray
    site_module: np.ndarray    # (C,) module of each clamp site


_constants_cache: list = [None, None]   # [robot, _Constants] of the last robot solved (held: its id stays valid)


def _constants(robot: RodDrivenRobot) -> _Constants:
    """The robot's solve constants; the last robot's are kept, keyed by identity (hashing a robot is dear)."""
    if _constants_cache[0] is robot:
        return _constants_cache[1]
    asm = assemble(robot)
    seg, slot = np.nonzero(asm.spring_slots >= 0)
    c = _Constants(
        asm=asm, redundancy=tuple((float(a), float(b)) for a, b in asm.redundancy),
        friction_gain=2.0 * robot.friction_coefficient * math.cos(robot.winding_angle_rad) * robot.lever_ratio,
        spring_segment=seg, spring_slot=slot, spring_module=asm.spring_slots[seg, slot],
        site_module=asm.sites[:, 0] if asm.sites.size else np.zeros(0, dtype=np.int64))
    _constants_cache[:] = [robot, c]
    return c


def _per_module(value, M: int, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(M, float(arr[0]))
    if arr.size != M:
        raise InputError(f"{name}: expected 1 or {M} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name}: values must be finite")
    return arr


def check_displacements(robot: RodDrivenRobot, displacements_m) -> np.ndarray:
    """Validate the 3M rod displacements; return them as (M, 3).  Raises InputError."""
    M = robot.modules
    d = np.asarray(displacements_m, dtype=float).reshape(-1)
    if d.size != 3 * M:
        raise InputError(f"displacements: expected {3 * M} values (3 rods x {M} modules), got {d.size}")
    values = d.tolist()
    if not all(map(math.isfinite, values)):
        raise InputError("displacements: values must be finite")
    if max(map(abs, values)) > robot.rod_travel_m:
        k = int(np.argmax(np.abs(d)))
        raise InputError(f"displacements: D{k // 3 + 1}{k % 3 + 1} = {d[k] * 1e3:.4g} mm is beyond the rods' travel "
                         f"(+/- {robot.rod_travel_m * 1e3:.4g} mm)")
    for u, (ra, rb) in enumerate(_constants(robot).redundancy):
        d1, d2, d3 = values[3 * u: 3 * u + 3]
        want = ra * d1 + rb * d2
        if abs(d3 - want) > REDUNDANCY_TOLERANCE_M:
            raise InputError(
                f"displacements: module {u + 1}: inconsistent redundant-rod displacement D{u + 1}3 = "
                f"{d3 * 1e3:.4g} mm; Eq. (6) requires D{u + 1}3 = {ra:.3g} D{u + 1}1 + "
                f"{rb:.3g} D{u + 1}2 = {want * 1e3:.4g} mm")
    return d.reshape(M, 3)


def disk_loads(robot: RodDrivenRobot, inputs: RodDrivenInputs) -> tuple[np.ndarray, np.ndarray]:
    """(S+1, 3) forces and couples on the disks (gravity included if on), N and N m."""
    asm = _constants(robot).asm
    S = robot.segments
    F = asm.gravity_disk_force.copy() if inputs.gravity else np.zeros((S + 1, 3))
    C = np.zeros((S + 1, 3))
    tip = np.asarray(inputs.tip_force_n, dtype=float).reshape(-1)
    if tip.size != 3 or not np.isfinite(tip).all():
        raise InputError("tip_force_n: expected 3 finite values (N)")
    F[S] += tip
    if not (inputs.disk_forces_n or inputs.disk_couples_nm):
        return F, C
    for table, target, name in (
        (inputs.disk_forces_n, F, "disk_forces_n"),
        (inputs.disk_couples_nm, C, "disk_couples_nm"),
    ):
        for k, v in table.items():
            if not 1 <= int(k) <= S:
                raise InputError(f"{name}: disk index {k} outside 1..{S}")
            v = np.asarray(v, dtype=float).reshape(-1)
            if v.size != 3 or not np.all(np.isfinite(v)):
                raise InputError(f"{name}[{k}]: expected 3 finite values")
            target[int(k)] += v
    return F, C


def lock_levels(robot: RodDrivenRobot, inputs: RodDrivenInputs) -> tuple[np.ndarray, np.ndarray]:
    """(friction limit per clamp per module (N), SMA thread tension per module (N))."""
    M = robot.modules
    if inputs.lock_friction_n is not None:
        f = _per_module(inputs.lock_friction_n, M, "lock_friction_n")
        if (f < 0).any():
            raise InputError("lock_friction_n: must be >= 0")
        gain = _constants(robot).friction_gain
        return f, (f / gain if gain > 0 else np.zeros(M))
    cur = _per_module(inputs.sma_current_a, M, "sma_current_a")
    if np.any(cur < 0):
        raise InputError("sma_current_a: must be >= 0")
    if np.any(cur > robot.sma_max_current_a):
        raise InputError(f"sma_current_a: {float(np.max(cur)):g} A is above the SMA drivers' rating "
                         f"({robot.sma_max_current_a:g} A)")
    tension = np.array([sma_lock.spring_tension_n(robot, c) for c in cur])
    f = np.array([sma_lock.clamp_friction_n(robot, c) for c in cur])
    return f, tension


def default_guess(robot: RodDrivenRobot, displacements_m) -> np.ndarray:
    """Uniform curvature per module satisfying Eq. (14) (minimum-norm solution), tau = 0."""
    asm = assemble(robot)
    d = np.asarray(displacements_m, dtype=float).reshape(robot.modules, 3)[:, :2].reshape(-1)
    x = np.linalg.lstsq(asm.A, d, rcond=None)[0]
    return np.concatenate([x, np.zeros(asm.n_tau)])


@dataclass
class _Problem:
    asm: AssembledRobot
    D: np.ndarray
    Fd: np.ndarray
    Cd: np.ndarray
    f_site: np.ndarray
    ref: np.ndarray
    sk: np.ndarray
    spre: np.ndarray
    eps: float


def _problem(robot, inputs, friction, tension, D, ref) -> _Problem:
    c = _constants(robot)
    asm = c.asm
    Fd, Cd = disk_loads(robot, inputs)
    f_site = friction[c.site_module] if asm.sites.size else np.zeros(0)
    sk = np.zeros_like(asm.scos)
    spre = np.zeros_like(asm.scos)
    ext = robot.sma_extension_m
    if ext > 0:
        t = np.asarray(tension, dtype=float)[c.spring_module]
        on = t > 0
        seg, slot = c.spring_segment[on], c.spring_slot[on]
        sk[seg, slot] = t[on] / ext
        spre[seg, slot] = ext
    return _Problem(asm, D, Fd, Cd, np.ascontiguousarray(f_site, dtype=float), np.ascontiguousarray(ref, dtype=float),
                    sk, spre, robot.friction_smoothing_m)


def _evaluate(pb: _Problem, z: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray, float]:
    asm, w = pb.asm, pb.asm.work
    n = asm.n_x
    x = z[:n].copy()
    tau = z[n:]
    energy = kernels.kkt_system(
        x, tau, pb.D, asm.A, asm.robot.segment_length_m, pb.Fd, pb.Cd, asm.robot.rod_radius_m,
        asm.scos, asm.ssin, pb.sk, pb.spre, asm.k_back, asm.EIr, asm.rcos, asm.rsin,
        asm.Smat, pb.f_site, pb.ref, pb.eps, w["P"], w["Rs"], w["DPa"], w["DPb"], w["Wa"], w["Wb"],
        w["g_work"], w["g_pert"], w["res"], w["J"], with_jacobian, kernels.FD_STEP)
    return w["res"], w["J"], energy


def _norm(res: np.ndarray, n: int) -> float:
    return max(float(np.max(np.abs(res[:n]))) if n else 0.0, float(np.max(np.abs(res[n:]))) if res.size > n else 0.0)


def _python_newton(pb: _Problem, z: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, float, int, str]:
    """The shared damped Newton on the KKT system; a step that does not descend still creeps 1/2048 forward."""
    n = pb.asm.n_x
    z, norm, it, status = damped_newton(lambda zz, jac: _evaluate(pb, zz, jac)[:2], z, tol=tol, max_iter=max_iter,
                                        norm=lambda res: _norm(res, n), min_step=MIN_STEP, on_no_descent="creep")
    _evaluate(pb, z, False)     # leave the disk poses of z in the work area
    return z, norm, it, NEWTON_STATUS[status]


_KERNEL_STATUS = {kernels.NEWTON_CONVERGED: CONVERGED, kernels.NEWTON_ITERATION_LIMIT: ITERATION_LIMIT,
                  kernels.NEWTON_NOT_FINITE: NOT_FINITE}


def _work(asm: AssembledRobot) -> dict:
    """The robot's solver work area, with the compiled Newton's own arrays added on first use."""
    w = asm.work
    if "trial" not in w:
        n, N = asm.n_x, asm.n_x + asm.n_tau
        w.update(trial=np.zeros(N), x=np.zeros(n), tau=np.zeros(asm.n_tau), res_trial=np.zeros(N),
                 progress=np.zeros(3))
    return w


def _newton(pb: _Problem, z: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, float, int, str]:
    """:func:`_python_newton` with its iteration in compiled kernels (the same iterates, the same numpy solve of
    each step); the work area ends at z's disk poses."""
    asm, w = pb.asm, _work(pb.asm)
    zk = np.array(z, dtype=float)
    res, J, progress = w["res"], w["J"], w["progress"]

    def advance(step, take_step: bool) -> int:
        return kernels.newton_advance(
            zk, step, take_step, progress, w["trial"], w["x"], w["tau"], res, w["res_trial"], pb.D, asm.A,
            asm.robot.segment_length_m, pb.Fd, pb.Cd, asm.robot.rod_radius_m, asm.scos, asm.ssin, pb.sk, pb.spre,
            asm.k_back, asm.EIr, asm.rcos, asm.rsin, asm.Smat, pb.f_site, pb.ref, pb.eps, w["P"], w["Rs"], w["DPa"],
            w["DPb"], w["Wa"], w["Wb"], w["g_work"], w["g_pert"], J, tol, max_iter, MIN_STEP, ARMIJO, CHORD_CONTRACTION)

    status = advance(w["trial"], False)
    while status == kernels.NEWTON_STEP:
        try:
            step = np.linalg.solve(J, -res)
        except np.linalg.LinAlgError:
            status = SINGULAR
            break
        status = advance(step, True)
    status = _KERNEL_STATUS.get(status, status)
    norm = float(progress[0])
    if norm <= tol:
        status = CONVERGED
    return zk, norm, int(progress[1]), NEWTON_STATUS[status]


def _guess_vector(robot, D6, guess) -> np.ndarray:
    asm = _constants(robot).asm
    if guess is None:
        return default_guess(robot, D6)
    g = np.asarray(guess, dtype=float).reshape(-1)
    if g.size != asm.n_x + asm.n_tau or not np.isfinite(g).all():
        raise InputError(f"guess: expected {asm.n_x + asm.n_tau} finite values (a Solution.state)")
    return g.copy()


def unloaded_lock_reference(robot: RodDrivenRobot, inputs: RodDrivenInputs, guess=None) -> np.ndarray:
    """Sliding at the clamp sites (m) in the configuration reached before the lock and the loads."""
    asm = assemble(robot)
    base = RodDrivenInputs(displacements_m=inputs.displacements_m, gravity=inputs.gravity,
                           lock_friction_n=(0.0,) * robot.modules)
    sol = solve(robot, base, guess=guess)
    return asm.Smat @ sol.state[: asm.n_x]


def solve(robot: RodDrivenRobot, inputs: RodDrivenInputs, guess=None, max_iter: int = 100) -> Solution:
    """Equilibrium shape of the robot under ``inputs``; ``guess`` is an earlier ``Solution.state``.

    residual: max(|grad Pi - A^T tau|_inf in N m, |A x - D|_inf in m); tolerance ``robot.tolerance``.
    """
    asm = _constants(robot).asm
    D6 = check_displacements(robot, inputs.displacements_m)
    D = np.ascontiguousarray(D6[:, :2].reshape(-1))
    friction, tension = lock_levels(robot, inputs)
    C = asm.Smat.shape[0]
    locked = bool((friction > 0).any()) and C > 0
    ref_mode = inputs.lock_reference
    if isinstance(ref_mode, str):
        if ref_mode == "straight" or not locked:
            ref = np.zeros(C)
        elif ref_mode == "unloaded":
            ref = unloaded_lock_reference(robot, inputs)
        else:
            raise InputError(f"lock_reference: {ref_mode!r} is not 'unloaded', 'straight' or an array")
    else:
        ref = np.asarray(ref_mode, dtype=float).reshape(-1)
        if ref.size != C or not np.isfinite(ref).all():
            raise InputError(f"lock_reference: expected {C} finite sliding values (m)")
    pb = _problem(robot, inputs, friction, tension, D, ref)
    z0 = _guess_vector(robot, D6, guess)
    tol = robot.tolerance
    iters = 0
    if locked and guess is None:
        # continuation in the friction smoothing from a wide to the target width (cold starts only)
        for scale in (100.0, 10.0):
            pb.eps = robot.friction_smoothing_m * scale
            z0, _, k, _ = _newton(pb, z0, tol * 1e3, max_iter)
            iters += k
        pb.eps = robot.friction_smoothing_m
    z, norm, k, message = _newton(pb, z0, tol, max_iter)
    iters += k
    return _solution(robot, pb, z, norm, iters, message, friction, tension, inputs)


def _solution(robot, pb: _Problem, z, norm, iters, message, friction, tension, inputs) -> Solution:
    asm, w = pb.asm, pb.asm.work
    n = asm.n_x
    x = z[:n]
    P = w["P"].copy()     # _newton left the disk poses of z in the work area
    R_tip = w["Rs"][-1].copy()
    M = robot.modules
    tau = z[n:].reshape(M, 2)  # compression-positive equivalent forces (Eq. 9)
    f3 = -(tau[:, 0] + tau[:, 1]) / 3.0  # zero-sum common mode (an inextensible backbone leaves it free)
    rod_forces = np.empty((M, 3))     # tension positive: minus the compressions [tau_1 + f3, tau_2 + f3, f3]
    rod_forces[:, :2] = tau + f3[:, None]
    rod_forces[:, 2] = f3
    np.negative(rod_forces, out=rod_forces)
    a, b = x[0::2], x[1::2]
    theta = np.hypot(a, b)
    phi = np.where(theta > 1e-12, np.arctan2(b, a), 0.0)
    sliding = asm.Smat @ x if asm.Smat.size else np.zeros(0)
    temps = None
    if inputs.lock_friction_n is None:
        cur = _per_module(inputs.sma_current_a, M, "sma_current_a")
        temps = [sma_lock.temperature_c(robot, c) for c in cur]
    internal = {
        "rod_forces_n": rod_forces,
        "tau_n": tau.copy(),
        "theta_rad": theta, "phi_rad": phi, "curvature_ab": x.reshape(-1, 2).copy(),
        "rod_displacements_m": (asm.A_full @ x).reshape(M, 3),
        "clamp_sliding_m": sliding, "lock_reference_m": pb.ref.copy(),
        "clamp_friction_n": friction.copy(), "sma_tension_n": tension.copy(),
        "sma_temperature_c": temps,
    }
    return Solution(shape=P, tip_position=P[-1].copy(), tip_rotation=R_tip, residual=float(norm),
                    tolerance=robot.tolerance, iterations=int(iters), converged=message == "converged",
                    message=message, internal=internal, state=z.copy())
