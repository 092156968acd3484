"""Disk-by-disk kinetostatics of the twin-pivot cable robot (paper 003, assumed equations of notes §2.5).

``solve(robot, inputs, guess=None) -> Solution``: cable tensions at the force sensors in (F_SC, N), joint
angles beta (2N) out.  Friction at each intermediate disc: f = mu(theta) |N| with mu(theta) = mu0 + mu1
theta (variable coefficient, G5), N the hole's normal reaction, tension F_out = F_in - s f (Coulomb
point contact, G4).  Direction s per disc and cable (criterion G6): "loading" (+1: cables drawn in),
"unloading" (-1), "none" (frictionless), or "adaptive": s = +1 where the cable length distal to the disc
shrank since ``inputs.previous``, -1 where it grew, the previous s inside the stick band; where the sign
keeps flipping the cable sticks (a friction level in [-1, 1] that keeps its length inside the body).
Damped Newton with a forward-difference Jacobian; the adaptive criterion is iterated to a fixed point.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from models.damped_newton import STATUS as NEWTON_STATUS
from models.damped_newton import damped_newton
from models.errors import InputError
from models.solution import Solution

from . import kernels
from .params import TwinPivotRobot

FRICTION_MODES = ("none", "loading", "unloading", "adaptive")


@dataclass(frozen=True)
class TwinPivotInputs:
    """Inputs of one solve, SI.

    tensions_n: F_SC per cable (N, >= 0), cables section-major (section 1 cables first).
    payload_kg: mass hung at the tip disc centre.  tip_force_n: extra force on the tip disc (N, world).
    disc_forces_n / disc_couples_nm: {disc 1..2N: (3,)} external loads F_EX, M_EX (world frame).
    gravity: weights of discs, rods (at their arc centroid), cable spans and locking devices.
    friction: one of FRICTION_MODES.  previous: the Solution of the previous quasi-static state
    (needed by "adaptive"; without it the straight state is the reference).
    """

    tensions_n: tuple = (0.0,) * 6
    payload_kg: float = 0.0
    tip_force_n: tuple = (0.0, 0.0, 0.0)
    disc_forces_n: dict = field(default_factory=dict)
    disc_couples_nm: dict = field(default_factory=dict)
    gravity: bool = True
    friction: str = "loading"
    previous: object = None


@dataclass
class Assembled:
    robot: TwinPivotRobot
    axis: np.ndarray
    L: np.ndarray
    EI: np.ndarray
    h: np.ndarray
    m_disc: np.ndarray
    m_rod: np.ndarray
    holes: np.ndarray
    end_disc: np.ndarray
    fric_mask: np.ndarray
    m_lock: np.ndarray
    work: dict


@functools.lru_cache(maxsize=32)
def assemble(robot: TwinPivotRobot) -> Assembled:
    """Constant arrays of a robot (cached)."""
    n = robot.joints
    if n < 1 or robot.cables_per_section < 1:
        raise InputError("need at least one joint and one cable per section")
    tw = robot.joint_twist_rad
    axis = np.array([[math.cos(tw[j % len(tw)]), math.sin(tw[j % len(tw)]), 0.0] for j in range(n)])
    L = np.full(n, robot.rod_length_m)
    EI = np.full(n, robot.youngs_modulus_pa * robot.rod_inertia_m4)
    h = np.full(n + 1, robot.disc_thickness_m)
    m_disc = np.full(n + 1, robot.disc_mass_kg)
    m_disc[0] = 0.0
    m_rod = np.full(n, robot.rod_density_kg_m3 * math.pi / 4 * robot.rod_diameter_m ** 2 * robot.rod_length_m)
    joints_per_section = 2 * robot.segments_per_section
    holes, ends = [], []
    for k in range(robot.sections):
        for c in range(robot.cables_per_section):
            phi = k * robot.hole_angle_offset_rad + 2 * math.pi * c / robot.cables_per_section
            # phi_j measured from the disc's Y axis (nomenclature #63): hole at (r sin phi, r cos phi)
            holes.append((robot.hole_radius_m * math.sin(phi), robot.hole_radius_m * math.cos(phi)))
            ends.append((k + 1) * joints_per_section)
    fric = np.ones(n + 1)
    if robot.friction_discs == "even":
        fric[1::2] = 0.0
    elif robot.friction_discs != "all":
        raise InputError(f"friction_discs: {robot.friction_discs!r} is not 'all' or 'even'")
    fric[0] = 0.0
    nc = len(holes)
    work = {"res": np.zeros(n), "J": np.zeros((n, n)), "P": np.zeros((n + 1, 3)), "R": np.zeros((n + 1, 3, 3)),
            "E": np.zeros((n, 3)), "span_len": np.zeros((n, nc)), "span_unit": np.zeros((n, nc, 3)),
            "T": np.zeros((n, nc)), "normal": np.zeros((n + 1, nc)), "angle": np.zeros((n + 1, nc)),
            "scratch": np.zeros((6, n + 1, 3))}
    return Assembled(robot, axis, L, EI, h, m_disc, m_rod, np.array(holes), np.array(ends, dtype=np.int64),
                     fric, np.full(nc, robot.lock_device_mass_kg), work)


@dataclass
class _Problem:
    asm: Assembled
    F_sc: np.ndarray
    g: np.ndarray
    F_ext: np.ndarray
    C_ext: np.ndarray
    sdir: np.ndarray
    mu0: float
    mu1: float
    rho: float


def _loads(robot: TwinPivotRobot, inputs: TwinPivotInputs) -> tuple[np.ndarray, np.ndarray]:
    n = robot.joints
    F = np.zeros((n + 1, 3))
    C = np.zeros((n + 1, 3))
    tip = np.asarray(inputs.tip_force_n, dtype=float).reshape(-1)
    if tip.size != 3 or not np.all(np.isfinite(tip)):
        raise InputError("tip_force_n: expected 3 finite values (N)")
    if not (math.isfinite(inputs.payload_kg) and inputs.payload_kg >= 0):
        raise InputError("payload_kg: must be finite and >= 0")
    gdir = np.asarray(robot.gravity_direction, float)
    F[n] += tip + inputs.payload_kg * robot.gravity_m_s2 * gdir / np.linalg.norm(gdir)
    for table, target, name in (
        (inputs.disc_forces_n, F, "disc_forces_n"),
        (inputs.disc_couples_nm, C, "disc_couples_nm"),
    ):
        for k, v in table.items():
            if not 1 <= int(k) <= n:
                raise InputError(f"{name}: disc index {k} outside 1..{n}")
            v = np.asarray(v, dtype=float).reshape(-1)
            if v.size != 3 or not np.all(np.isfinite(v)):
                raise InputError(f"{name}[{k}]: expected 3 finite values")
            target[int(k)] += v
    return F, C


def check_tensions(robot: TwinPivotRobot, tensions) -> np.ndarray:
    t = np.asarray(tensions, dtype=float).reshape(-1)
    if t.size != robot.cables:
        raise InputError(f"tensions: expected {robot.cables} values ({robot.cables_per_section} per section x "
                         f"{robot.sections} sections), got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InputError("tensions: values must be finite")
    if np.any(t < 0):
        raise InputError("tensions: cables cannot push; values must be >= 0 N")
    return t


def _holds(w: dict, pb: _Problem, b: np.ndarray) -> bool:
    """True if the work arrays hold the state of ``residual`` for this problem, these angles and friction levels
    (the last evaluation was exactly this one: evaluating again would write the same numbers)."""
    last = w.get("last")
    return (last is not None and last[0] is pb and np.array_equal(last[1], b) and np.array_equal(last[2], pb.sdir))


def _evaluate(pb: _Problem, beta: np.ndarray, with_jacobian: bool):
    a, w = pb.asm, pb.asm.work
    b = np.ascontiguousarray(beta, dtype=float).copy()
    args = (a.axis, a.L, a.EI, a.h, a.m_disc, a.m_rod, a.holes, a.end_disc, pb.F_sc, pb.mu0, pb.mu1, a.fric_mask,
            pb.sdir, pb.rho, a.m_lock, pb.g, pb.F_ext, pb.C_ext, True)
    if not _holds(w, pb, b):
        w["last"] = None
        kernels.residual(b, *args, w["res"], w["P"], w["R"], w["E"], w["span_len"], w["span_unit"], w["T"],
                         w["normal"], w["angle"], w["scratch"])
        w["last"] = (pb, b.copy(), pb.sdir.copy())
    if with_jacobian:
        res0 = w["res"].copy()
        held, w["last"] = w["last"], None   # the columns overwrite the work arrays until the kernel restores them
        kernels.jacobian(b, *args, res0, w["J"], 1e-7, w["P"], w["R"], w["E"], w["span_len"], w["span_unit"], w["T"],
                         w["normal"], w["angle"], w["scratch"])
        w["res"][:] = res0
        w["last"] = held
    return w["res"], w["J"]


def _newton(pb, beta, tol, max_iter):
    """The shared damped Newton on the disc equilibria (a stale Jacobian is rebuilt before giving up)."""
    beta, norm, it, status = damped_newton(lambda b, jac: _evaluate(pb, b, jac), beta, tol=tol, max_iter=max_iter,
                                           min_step=1e-3, on_no_descent="stop")
    return beta, norm, it, NEWTON_STATUS[status]


def distal_lengths(asm: Assembled, span_len: np.ndarray) -> np.ndarray:
    """(n+1, nc) cable length distal to each disc (from disc d to the termination), m."""
    n, nc = span_len.shape
    out = np.zeros((n + 1, nc))
    for c in range(nc):
        last = asm.end_disc[c]
        out[:last, c] = np.cumsum(span_len[:last, c][::-1])[::-1]
    return out


def straight_lengths(robot: TwinPivotRobot) -> np.ndarray:
    """Distal cable lengths in the straight state, (n+1, nc) (a copy of a cached array)."""
    return _straight_lengths(robot).copy()


@functools.lru_cache(maxsize=32)
def _straight_lengths(robot: TwinPivotRobot) -> np.ndarray:
    asm = assemble(robot)
    pb = _Problem(asm, np.zeros(robot.cables), np.zeros(3), np.zeros((robot.joints + 1, 3)),
                  np.zeros((robot.joints + 1, 3)), np.zeros((robot.joints + 1, robot.cables)), 0.0, 0.0, 0.0)
    _evaluate(pb, np.zeros(robot.joints), False)
    return distal_lengths(asm, asm.work["span_len"].copy())


def _direction(robot, asm, mode, lengths_now, previous) -> np.ndarray:
    n, nc = robot.joints, robot.cables
    if mode == "none":
        return np.zeros((n + 1, nc))
    if mode == "loading":
        return np.ones((n + 1, nc))
    if mode == "unloading":
        return -np.ones((n + 1, nc))
    if previous is None:
        ref, s_prev = straight_lengths(robot), np.ones((n + 1, nc))
    else:
        ref, s_prev = previous.internal["distal_length_m"], previous.internal["friction_direction"]
    change = lengths_now - ref
    s = np.where(change < -robot.stick_band_m, 1.0, np.where(change > robot.stick_band_m, -1.0, s_prev))
    return s


def _stick_solve(pb, beta, undecided, ref, tol, max_iter):
    """Stick at the undecided discs: per cable one friction level sigma in [-1, 1] (the fraction of mu N
    that acts, signed) such that the cable does not slide through the base: its length inside the body
    stays at the previous state's.  Exact for one joint, a lumped approximation for many (assumption)."""
    from scipy.optimize import brentq

    asm = pb.asm
    cables = [c for c in range(undecided.shape[1]) if undecided[:, c].any()]
    levels, iters, state = {}, 0, {"beta": beta}

    def gap(sig, c):
        nonlocal iters
        pb.sdir[undecided[:, c], c] = sig
        b, _, k, _ = _newton(pb, state["beta"], tol, max_iter)
        iters += k
        state["beta"] = b
        return distal_lengths(asm, asm.work["span_len"].copy())[0, c] - ref[0, c]

    for _ in range(2):  # Gauss-Seidel over the sticking cables
        for c in cables:
            g_lo, g_hi = gap(-1.0, c), gap(1.0, c)
            if g_lo * g_hi > 0:
                levels[c] = -1.0 if abs(g_lo) < abs(g_hi) else 1.0
                gap(levels[c], c)
            else:
                levels[c] = brentq(lambda v: gap(v, c), -1.0, 1.0, xtol=1e-9)
                gap(levels[c], c)
        if len(cables) == 1:
            break
    beta, norm, k, msg = _newton(pb, state["beta"], tol, max_iter)
    return beta, norm, iters + k, msg, levels


def solve(robot: TwinPivotRobot, inputs: TwinPivotInputs, guess=None, max_iter: int = 60) -> Solution:
    """Joint angles and shape for the sensor tensions of ``inputs``; ``guess`` = an earlier state (beta).

    residual: max |E I beta / L - Q| over the joints, N m; tolerance ``robot.tolerance``.
    """
    asm = assemble(robot)
    F_sc = check_tensions(robot, inputs.tensions_n)
    if inputs.friction not in FRICTION_MODES:
        raise InputError(f"friction: {inputs.friction!r} is not one of {', '.join(FRICTION_MODES)}")
    F_ext, C_ext = _loads(robot, inputs)
    gdir = np.asarray(robot.gravity_direction, float)
    g = robot.gravity_m_s2 * gdir / np.linalg.norm(gdir) if inputs.gravity else np.zeros(3)
    n, nc = robot.joints, robot.cables
    if guess is None:
        beta = np.zeros(n) if inputs.previous is None else np.asarray(inputs.previous.state, float).copy()
    else:
        beta = np.asarray(guess, dtype=float).reshape(-1).copy()
        if beta.size != n or not np.all(np.isfinite(beta)):
            raise InputError(f"guess: expected {n} finite joint angles (a Solution.state)")
    pb = _Problem(asm, F_sc, g, F_ext, C_ext, np.zeros((n + 1, nc)), robot.friction_mu0, robot.friction_mu1_per_rad,
                  robot.cable_linear_density_kg_m)
    iters, note = 0, ""
    if inputs.friction == "adaptive":
        pb.sdir = _direction(robot, asm, "adaptive", straight_lengths(robot) if inputs.previous is None else
                             inputs.previous.internal["distal_length_m"], inputs.previous)
        ref = straight_lengths(robot) if inputs.previous is None else inputs.previous.internal["distal_length_m"]
        settled, history = False, []
        for _ in range(8):
            beta, norm, k, msg = _newton(pb, beta, robot.tolerance, max_iter)
            iters += k
            s_new = _direction(
                robot, asm, "adaptive", distal_lengths(asm, asm.work["span_len"].copy()), inputs.previous
            )
            if np.array_equal(s_new, pb.sdir):
                settled = True
                break
            history.append(pb.sdir.copy())
            pb.sdir = s_new
        if not settled:
            # the sign flips back and forth: those discs stick (friction inside +-mu N)
            undecided = np.zeros_like(pb.sdir, dtype=bool)
            for old in history:
                undecided |= old != s_new
            undecided[:, F_sc <= 0.0] = False  # a slack cable carries no friction: its sign is moot
            if undecided.any():
                beta, norm, k, msg, sig = _stick_solve(pb, beta, undecided, ref, robot.tolerance, max_iter)
                note = "; stick: " + ", ".join(f"cable {c + 1} friction level {v:+.3f}" for c, v in sig.items())
            else:
                pb.sdir = s_new
                beta, norm, k, msg = _newton(pb, beta, robot.tolerance, max_iter)
            iters += k
    else:
        pb.sdir = _direction(robot, asm, inputs.friction, None, None)
        beta, norm, iters, msg = _newton(pb, beta, robot.tolerance, max_iter)
    return _solution(robot, pb, beta, norm, iters, msg + note)


def _solution(robot, pb, beta, norm, iters, msg) -> Solution:
    asm, w = pb.asm, pb.asm.work
    _evaluate(pb, beta, False)
    span_len = w["span_len"].copy()
    lengths = distal_lengths(asm, span_len)
    straight = straight_lengths(robot)
    _evaluate(pb, beta, False)  # restore the work arrays of this state
    T = w["T"].copy()
    tip_T = np.array([T[asm.end_disc[c] - 1, c] for c in range(robot.cables)])
    internal = {
        "beta_rad": beta.copy(),
        "span_tension_n": T, "tip_tension_n": tip_T,
        "normal_force_n": w["normal"].copy(), "cable_hole_angle_rad": w["angle"].copy(),
        "span_length_m": span_len, "distal_length_m": lengths,
        # length of each cable inside the body minus the straight value; the actuator draws in -delta
        "cable_displacement_m": lengths[0] - straight[0],
        "friction_direction": pb.sdir.copy(),
    }
    converged = msg.startswith("converged")
    return Solution(shape=w["P"].copy(), tip_position=w["P"][-1].copy(), tip_rotation=w["R"][-1].copy(),
                    residual=float(norm), tolerance=robot.tolerance, iterations=int(iters), converged=converged,
                    message=msg, internal=internal, state=beta.copy())
