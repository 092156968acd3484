"""``solve_rod``: shooting solve of a Cosserat (or Kirchhoff) rod with cables, loads and warm start.

Unknowns: the section moment at the base M(0) (3,).  The section force N is known in closed form
(every external force is dead and cables are internal), so N(0) = tip force + weight + point forces.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.errors import InputError
from models.solution import Solution

from . import kernels
from .loads import Cable, RodLoads, SectionPreload
from .properties import RodProperties


@dataclass(frozen=True)
class RodSolverOptions:
    """n_steps: RK4 steps over the length (breakpoints of point loads and cable ends are added).
    model: "cosserat" (shear + extension) or "kirchhoff" (inextensible, unshearable).
    tolerance: on the dimensionless tip-wrench residual |dN| L^2/EI + |dM| L/EI (root-sum-square).
    max_iter: Newton iterations per solve.  continuation: load steps tried first when a direct solve
    fails (halved adaptively down to 1/``min_fraction``).  inner_tolerance: Newton step on the
    local strains (1/m).  model_jacobian: start a cold solve from the straight rod's first-order
    shooting Jacobian (Broyden-updated; replaced by finite differences if a step fails) instead
    of finite differences.
    """

    n_steps: int = 100
    model: str = "cosserat"
    tolerance: float = 1e-9
    max_iter: int = 30
    continuation: int = 4
    min_fraction: int = 1024
    inner_tolerance: float = 1e-11
    model_jacobian: bool = True

    def __post_init__(self) -> None:
        if self.model not in ("cosserat", "kirchhoff"):
            raise InputError(f"RodSolverOptions.model must be 'cosserat' or 'kirchhoff', got {self.model!r}")
        if int(self.n_steps) < 1:
            raise InputError("RodSolverOptions.n_steps must be >= 1")


def _grid(length: float, n_steps: int, breakpoints) -> np.ndarray:
    nodes = np.linspace(0.0, length, int(n_steps) + 1)
    snap = 1e-9 * length
    extra = []
    for b in breakpoints:
        if not (0.0 < b < length):
            continue
        k = int(np.argmin(np.abs(nodes - b)))
        if abs(nodes[k] - b) <= snap:
            nodes[k] = b
        else:
            extra.append(b)
    if extra:
        nodes = np.unique(np.concatenate([nodes, np.asarray(extra)]))
    return nodes


class RodProblem:
    """A packed problem: arrays for the kernels, rebuilt per load factor for continuation."""

    def __init__(self, rod: RodProperties, loads: RodLoads, cables, preload: SectionPreload | None,
                 options: RodSolverOptions):
        self.rod, self.loads, self.cables, self.preload, self.options = rod, loads, tuple(cables), preload, options
        L = rod.length
        for c in self.cables:
            if not isinstance(c, Cable):
                raise TypeError(f"cables must hold Cable, got {type(c).__name__}")
            if c.s_start < 0.0 or c.s_start >= L or (c.s_end is not None and c.s_end > L * (1 + 1e-12)):
                raise InputError(f"cable runs outside [0, {L}] m: s_start={c.s_start}, s_end={c.s_end}")
        for p in loads.point_loads:
            if not (0.0 <= p.s <= L):
                raise InputError(f"point load at s = {p.s} m is outside the rod [0, {L}] m")
        breaks = [p.s for p in loads.point_loads]
        for c in self.cables:
            breaks.append(c.s_start)
            if c.s_end is not None:
                breaks.append(c.s_end)
        self.s = _grid(L, options.n_steps, breaks)
        K = len(self.s)
        self.stage_s = np.empty(2 * K - 1)
        self.stage_s[0::2] = self.s
        self.stage_s[1::2] = 0.5 * (self.s[:-1] + self.s[1:])
        self.EI_min = float(min(rod.EI_x, rod.EI_y))
        self.fscale = L * L / self.EI_min
        self.mscale = L / self.EI_min
        nc = len(self.cables)
        self._cab_unit = np.zeros((max(nc, 0), 6))
        for i, c in enumerate(self.cables):
            self._cab_unit[i] = (c.offset, c.angle, c.twist_rate, c.s_start,
                                 (L * (1 + 1e-12) + 1.0) if c.s_end is None else c.s_end, c.tension)
        self._pre_unit = preload.sample(self.stage_s) if preload is not None else np.zeros((1, 6))
        # cable offsets r (x, y) and r' at every RK4 stage point
        self.geo = np.zeros((len(self.stage_s), nc, 4))
        for i, c in enumerate(self.cables):
            th = c.angle + c.twist_rate * self.stage_s
            self.geo[:, i, 0] = c.offset * np.cos(th)
            self.geo[:, i, 1] = c.offset * np.sin(th)
            self.geo[:, i, 2] = -c.offset * c.twist_rate * np.sin(th)
            self.geo[:, i, 3] = c.offset * c.twist_rate * np.cos(th)
        self.tsc = np.zeros((nc, 3))
        # workspace (reused by every integration of this problem)
        self.Y = np.zeros((K, 18))
        self.VU = np.zeros((K, 6))
        self.lengths = np.zeros(nc)
        self.y = np.zeros(18)
        self.y0 = np.zeros(18)
        self.kst = np.zeros((4, 18))
        self.yt = np.zeros(18)
        self.vu = np.zeros(6)
        self.vu0 = np.zeros(6)
        self.Jm = np.zeros((8, 6))  # 6x6 inner Jacobian/LU, pivot row, validity flag
        self.g = np.zeros(6)
        self.act = np.zeros(nc)
        self.qs = np.zeros((4, nc))
        self.res = np.zeros(6)
        self.rtrial = np.zeros(6)
        self.xt = np.zeros(3)
        self.J3 = np.zeros((3, 3))
        self.dx = np.zeros(3)
        self.info = np.zeros(4)
        self.set_load_factor(1.0)

    def set_load_factor(self, lam: float) -> None:
        """Pack loads, weight and cable tensions scaled by ``lam``."""
        rod, loads, L = self.rod, self.loads, self.rod.length
        self.lam = float(lam)
        par = np.zeros(kernels.NPAR)
        par[0:3] = rod.Kse
        par[3:6] = rod.Kbt
        f = lam * (rod.weight_per_length + np.asarray(loads.distributed_force))
        lmom = lam * np.asarray(loads.distributed_moment)
        par[6:9] = f
        par[9:12] = lmom
        par[12] = 1.0 if self.options.model == "kirchhoff" else 0.0
        par[13:16] = rod.u_star
        par[16] = 1.0 if self.preload is not None else 0.0
        par[17] = self.options.inner_tolerance
        self.par = par
        self.cab = self._cab_unit.copy()
        if len(self.cables):
            self.cab[:, 5] *= lam
        self.pre = self._pre_unit * lam
        K = len(self.s)
        jumps = np.zeros((K, 6))
        tipf = lam * np.asarray(loads.tip_force, dtype=float)
        tipm = lam * np.asarray(loads.tip_moment, dtype=float)
        tip_extra_m = np.zeros(3)
        n0 = tipf + f * L
        for p in loads.point_loads:
            F = lam * np.asarray(p.force)
            Mo = lam * np.asarray(p.moment)
            if p.s <= 0.0:
                continue  # taken by the base
            if p.s >= L:
                tipf = tipf + F
                n0 = n0 + F
                tip_extra_m += Mo
                continue
            k = int(np.argmin(np.abs(self.s - p.s)))
            jumps[k, 0:3] += F
            jumps[k, 3:6] += Mo
            n0 = n0 + F
        self.jumps = jumps
        self._jump_nodes = [int(k) for k in np.flatnonzero(np.any(jumps != 0.0, axis=1))]
        self.tipf = tipf
        self.tip_extra_m = tip_extra_m  # dead moments of point loads placed at the tip
        self.tipm = tipm
        self.follower = bool(loads.tip_moment_follower)
        if self.follower and np.any(tip_extra_m):
            raise InputError("a point moment at the tip cannot be combined with a follower tip moment")
        if not self.follower:
            self.tipm = tipm + tip_extra_m
        self.y0[0:3] = rod.p0
        self.y0[3:12] = rod.R0.reshape(-1)
        self.y0[12:15] = n0
        self.y0[15:18] = 0.0

    def default_guess(self) -> np.ndarray:
        """M(0) of the undeformed (straight or precurved as straight) rod under the current loads."""
        rod, L = self.rod, self.rod.length
        R0 = rod.R0
        e = R0[:, 2]
        f = self.par[6:9]
        m = (R0 @ self.tipm if self.follower else self.tipm.copy())
        m = m + np.cross(L * e, self.tipf) + np.cross(0.5 * L * L * e, f) + L * self.par[9:12]
        for k in self._jump_nodes:
            m = m + np.cross(self.s[k] * e, self.jumps[k, 0:3]) + self.jumps[k, 3:6]
        return m

    def model_jacobian(self) -> np.ndarray:
        """dM(L)/dM(0) of the straight rod to first order in N L^2 / EI (a starting Jacobian).

        J = I - hat(Q) hat(e) K^-1 (+ hat(m_tip) L K^-1 for a follower tip moment), with e the base
        tangent, K the base-frame bending/torsion stiffness and Q = int_0^L s N(s) ds.
        """
        rod, L = self.rod, self.rod.length
        R0 = rod.R0
        e = R0[:, 2]
        Kinv = R0 @ np.diag(1.0 / rod.Kbt) @ R0.T
        N0, f = self.y0[12:15], self.par[6:9]
        Q = 0.5 * L * L * N0 - f * L ** 3 / 3.0
        for k in self._jump_nodes:
            Q = Q - 0.5 * self.jumps[k, 0:3] * (L * L - self.s[k] ** 2)

        def hat(w):
            return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])

        J = np.eye(3) - hat(Q) @ hat(e) @ Kinv
        if self.follower:
            J = J + hat(R0 @ self.tipm) @ (L * Kinv)
        return J

    def shoot(self, x: np.ndarray, jacobian: np.ndarray | None = None, max_iter: int | None = None) -> np.ndarray:
        """Newton shooting from M(0) = x (modified in place), optionally from a known Jacobian
        dM(L)/dM(0) (3, 3); returns info [iter, residual, nint, status]; ``self.J3`` = last Jacobian."""
        opts = self.options
        if jacobian is None and opts.model_jacobian:
            jacobian = self.model_jacobian()
        jac_given = jacobian is not None
        if jac_given:
            self.J3[:] = jacobian
        delta = 1e-7 * self.EI_min / self.rod.length
        max_step = math.pi * self.EI_min / self.rod.length + 2.0 * float(np.linalg.norm(x))
        # initial strains for the inner Newton: those of the undeformed rod
        self.vu0[:] = 0.0
        self.vu0[2] = 1.0
        self.vu0[3:6] = self.rod.u_star
        try:
            kernels.shoot(x, self.y0, self.tipf, self.tipm, self.follower, self.s, self.par, self.cab, self.pre,
                          self.geo, self.jumps, opts.tolerance, opts.max_iter if max_iter is None else int(max_iter),
                          self.fscale, self.mscale, delta, max_step,
                          jac_given, self.Y, self.VU, self.lengths, self.y, self.kst, self.yt, self.vu, self.vu0,
                          self.Jm, self.g, self.act, self.qs, self.tsc, self.res, self.rtrial, self.xt, self.J3,
                          self.dx, self.info)
        except ZeroDivisionError:
            # the compiled kernels keep Python's division semantics: a degenerate state under an absurd load
            # (e.g. a strain blowing up to a zero stretch) is an integration failure, reported, never raised
            self.info[1] = math.inf
            self.info[3] = 3
        return self.info.copy()


_STATUS = {0: "converged", 1: "iteration limit reached", 2: "no descent (Newton/LM stalled)",
           3: "integration failed (constitutive solve or overflow)"}


def _rest_lengths(rod: RodProperties, cables) -> np.ndarray:
    out = np.zeros(len(cables))
    us = np.asarray(rod.u_star)
    for i, c in enumerate(cables):
        s_end = rod.length if c.s_end is None else c.s_end
        if not np.any(us):  # straight or helical route on a straight rod: closed form
            out[i] = (s_end - c.s_start) * math.hypot(1.0, c.offset * c.twist_rate)
            continue
        s = np.linspace(c.s_start, s_end, 401)
        th = c.angle + c.twist_rate * s
        r = c.offset * np.stack([np.cos(th), np.sin(th), np.zeros_like(s)], axis=1)
        rp = c.offset * c.twist_rate * np.stack([-np.sin(th), np.cos(th), np.zeros_like(s)], axis=1)
        q = np.array([0.0, 0.0, 1.0]) + np.cross(us, r) + rp
        speed = np.linalg.norm(q, axis=1)
        hstep = (s_end - c.s_start) / 400
        out[i] = hstep / 3 * (speed[0] + speed[-1] + 4 * speed[1:-1:2].sum() + 2 * speed[2:-1:2].sum())
    return out


def _as_guess(guess) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(M(0), Jacobian or None) from a Solution, its state, M(0) (3,) or [N(0), M(0)] (6,)."""
    if guess is None:
        return None, None
    if isinstance(guess, Solution):
        guess = guess.state
        if guess is None:
            return None, None
    arr = np.asarray(guess, dtype=float).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise InputError("guess must be finite")
    if arr.shape == (3,):
        return arr.copy(), None
    if arr.shape == (6,):
        return arr[3:6].copy(), None
    if arr.shape == (15,):
        jac = arr[6:15].reshape(3, 3).copy()
        return arr[3:6].copy(), (jac if np.any(jac) else None)
    raise InputError("guess must be a Solution, M(0) (3,), [N(0), M(0)] (6,) or a Solution.state (15,)")


def solve_rod(rod: RodProperties, loads: RodLoads | None = None, cables=(), *,
              preload: SectionPreload | None = None, guess=None,
              options: RodSolverOptions | None = None) -> Solution:
    """Static equilibrium of the rod.  Returns a :class:`models.solution.Solution`.

    guess: a previous Solution (warm start), or its ``state``; None = the undeformed rod's M(0).
    On failure of the direct solve, load continuation (loads, weight, cable tensions and preload
    scaled from 0 to 1) is tried; a failure there is reported (converged False, message says why).
    """
    loads = RodLoads() if loads is None else loads
    options = RodSolverOptions() if options is None else options
    prob = RodProblem(rod, loads, cables, preload, options)
    x, jac = _as_guess(guess)
    x = prob.default_guess() if x is None else x
    info = prob.shoot(x, jac)
    total_iter, total_int = int(info[0]), int(info[2])
    message = _STATUS[int(info[3])]
    lam_reached = 1.0
    if info[3] != 0 or info[1] > options.tolerance:
        lam_reached, x, info, it_c, int_c, ok = _continuation(prob, options)
        total_iter += it_c
        total_int += int_c
        message = ("converged by load continuation" if ok else
                   f"not converged: load continuation stalled at load factor {lam_reached:.4g} "
                   f"({_STATUS[int(info[3])]})")
    return _solution(prob, x, info, total_iter, total_int, message, lam_reached)


def _continuation(prob: RodProblem, options: RodSolverOptions):
    lam, step = 0.0, 1.0 / max(1, options.continuation)
    prob.set_load_factor(0.0)
    x = prob.default_guess()
    info = prob.shoot(x)
    iters, nint = int(info[0]), int(info[2])
    x_prev, lam_prev = None, None
    ok = info[3] == 0
    x_good = x.copy()
    jac_good = prob.J3.copy() if np.any(prob.J3) else None
    while ok and lam < 1.0:
        target = min(1.0, lam + step)
        prob.set_load_factor(target)
        if x_prev is not None:  # secant predictor
            trial = x_good + (x_good - x_prev) * (target - lam) / (lam - lam_prev)
        else:
            trial = x_good + (prob.default_guess() - _guess_at(prob, lam))
        info = prob.shoot(trial, jac_good)
        iters += int(info[0])
        nint += int(info[2])
        if info[3] == 0 and info[1] <= options.tolerance:
            x_prev, lam_prev = x_good.copy(), lam
            x_good, lam = trial.copy(), target
            jac_good = prob.J3.copy() if np.any(prob.J3) else None
            step = min(2.0 * step, 1.0 - lam) if lam < 1.0 else step
        else:
            step *= 0.5
            if step < 1.0 / options.min_fraction:
                return _give_up(prob, lam, x_good, iters, nint)
    if not ok:
        return _give_up(prob, 0.0, x, iters, nint)
    if lam < 1.0:
        return _give_up(prob, lam, x_good, iters, nint)
    prob.set_load_factor(1.0)
    info = prob.shoot(x_good, jac_good)  # stores the final state (already converged: one integration)
    return 1.0, x_good, info, iters, nint + int(info[2]), bool(info[3] == 0)


def _give_up(prob: RodProblem, lam: float, x, iters: int, nint: int):
    """Continuation failed: report the last good state evaluated under the full loads."""
    prob.set_load_factor(1.0)
    x = np.array(x, dtype=float)
    info = prob.shoot(x, max_iter=0)
    info[3] = max(info[3], 1)
    return lam, x, info, iters, nint + int(info[2]), False


def _guess_at(prob: RodProblem, lam: float) -> np.ndarray:
    keep = prob.lam
    prob.set_load_factor(lam)
    g = prob.default_guess()
    prob.set_load_factor(keep)
    return g


def _solution(prob: RodProblem, x, info, iterations: int, integrations: int, message: str,
              lam_reached: float) -> Solution:
    rod = prob.rod
    Y, VU = prob.Y.copy(), prob.VU.copy()
    K = len(prob.s)
    R = Y[:, 3:12].reshape(K, 3, 3)
    v, u = VU[:, 0:3], VU[:, 3:6]
    Kse, Kbt = rod.Kse, rod.Kbt
    n_rod = np.matmul(R, ((v - np.array([0.0, 0.0, 1.0])) * Kse)[:, :, None])[:, :, 0]
    m_rod = np.matmul(R, ((u - np.asarray(rod.u_star)) * Kbt)[:, :, None])[:, :, 0]
    if prob.options.model == "kirchhoff":
        # the rod's force is the constraint force: the section force minus what the actuators carry
        n_rod = Y[:, 12:15] - _cable_section_force(prob, R, VU)
        if prob.preload is not None:
            n_rod = n_rod - np.matmul(R, prob.pre[0::2, 0:3][:, :, None])[:, :, 0]
    rest = _rest_lengths(rod, prob.cables)
    lengths = prob.lengths.copy()
    status = int(info[3])
    converged = status == 0 and lam_reached >= 1.0
    internal = {
        "s": prob.s.copy(),
        "section_force": Y[:, 12:15].copy(), "section_moment": Y[:, 15:18].copy(),
        "rod_force": n_rod, "rod_moment": m_rod, "v": v.copy(), "u": u.copy(),
        "base_reaction_force": -Y[0, 12:15].copy(), "base_reaction_moment": -Y[0, 15:18].copy(),
        "cable_lengths_m": lengths, "cable_rest_lengths_m": rest, "cable_displacements_m": rest - lengths,
        "rotations": R.copy(), "integrations": integrations, "load_factor": lam_reached,
        "tip_wrench_error": prob.res.copy(),
    }
    return Solution(shape=Y[:, 0:3].copy(), tip_position=Y[-1, 0:3].copy(), tip_rotation=R[-1].copy(),
                    residual=float(info[1]), tolerance=float(prob.options.tolerance), iterations=iterations,
                    converged=converged, message=message, internal=internal,
                    state=np.concatenate([Y[0, 12:15], np.asarray(x, dtype=float), prob.J3.reshape(-1)]))


def _cable_section_force(prob: RodProblem, R, VU) -> np.ndarray:
    """Sum of the cables' tension vectors tau t_i at each node, base frame (for the Kirchhoff rod force)."""
    out = np.zeros((len(prob.s), 3))
    for i, c in enumerate(prob.cables):
        s_end = prob.rod.length if c.s_end is None else c.s_end
        active = (prob.s >= c.s_start) & (prob.s <= s_end)
        th = c.angle + c.twist_rate * prob.s
        r = c.offset * np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=1)
        rp = c.offset * c.twist_rate * np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=1)
        q = VU[:, 0:3] + np.cross(VU[:, 3:6], r) + rp
        t = q / np.linalg.norm(q, axis=1)[:, None]
        out += np.where(active[:, None], prob.cab[i, 5] * np.einsum("kij,kj->ki", R, t), 0.0)
    return out


def warm_up() -> float:
    """Load (or compile) the numba kernels with a tiny solve; returns the time it took, ms.

    The first call of each kernel in a process reads numba's on-disk cache (or compiles it):
    call this before timing solves.
    """
    import time

    t0 = time.perf_counter()
    rod = RodProperties(length=1.0, EA=1e3, GA_x=1e3, GA_y=1e3, EI_x=1.0, EI_y=1.0, GJ=1.0)
    solve_rod(rod, RodLoads(tip_force=(0.1, 0.0, 0.0)), [Cable(offset=0.01, angle=0.0, tension=0.1)],
              options=RodSolverOptions(n_steps=2))
    return (time.perf_counter() - t0) * 1e3
