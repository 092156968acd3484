"""Tendon-driven rod robots: routing, the two coupling fidelities, and the forward solve.

Coupling models (``TendonRobot.tendon_model``):

* ``"tip-moment"`` (paper 002, Eq. 10): each tendon only applies the moment of its tension about
  the centreline at the tip, L_i = T_i h, with the tendon force along -z of the undeformed rod.
  ``tip_moment_frame="global"`` keeps that moment fixed in the base frame (the paper's choice);
  ``"follower"`` rotates it with the tip.  The tendon's axial force is neglected, as in the paper.
* ``"distributed"`` (Rucker & Webster 2011): full routing -- the tendon force is distributed
  along its path (curvature of the path), with its compression of the rod and its termination
  force at ``s_end``; straight (twist_rate = 0) or helical routes.  Frictionless.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from models.cosserat import Cable, PointLoad, RodLoads, RodProperties, RodSolverOptions, solve_rod
from models.errors import InputError
from models.solution import Solution

TENDON_MODELS = ("tip-moment", "distributed")


@dataclass(frozen=True)
class TendonRoute:
    """One tendon: ``offset`` (m) from the centreline at ``angle`` (rad from local x about z) at the
    base, turning at ``twist_rate`` (rad/m; 0 = straight), terminated at ``s_end`` (m; None = tip)."""

    offset: float
    angle: float
    twist_rate: float = 0.0
    s_end: float | None = None
    name: str = ""

    def cable(self, tension: float) -> Cable:
        return Cable(offset=self.offset, angle=self.angle, tension=float(tension), twist_rate=self.twist_rate,
                     s_end=self.s_end)

    def offset_vector(self, s: np.ndarray | float) -> np.ndarray:
        """Local-frame offset r(s) (..., 3), m."""
        th = self.angle + self.twist_rate * np.asarray(s, dtype=float)
        return self.offset * np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=-1)


@dataclass(frozen=True)
class TendonRobot:
    """A rod with tendons.  ``assumptions`` names every value the source lacks, with its reason."""

    rod: RodProperties
    tendons: tuple
    tendon_model: str = "tip-moment"
    tip_moment_frame: str = "global"
    rod_model: str = "cosserat"
    n_steps: int = 100
    name: str = ""
    sources: dict = field(default_factory=dict)
    assumptions: dict = field(default_factory=dict)
    point_masses: tuple = ()   # ((s, kg), ...): discs, markers -- their weight is a dead point load

    def __post_init__(self) -> None:
        object.__setattr__(self, "tendons", tuple(self.tendons))
        if not self.tendons:
            raise InputError("a tendon robot needs at least one tendon")
        if self.tendon_model not in TENDON_MODELS:
            raise InputError(f"tendon_model must be one of {TENDON_MODELS}, got {self.tendon_model!r}")
        if self.tip_moment_frame not in ("global", "follower"):
            raise InputError(f"tip_moment_frame must be 'global' or 'follower', got {self.tip_moment_frame!r}")
        object.__setattr__(self, "point_masses", tuple((float(s), float(m)) for s, m in self.point_masses))
        for s, m in self.point_masses:
            if not (0.0 <= s <= self.rod.length and m >= 0.0):
                raise InputError(f"point mass {m} kg at s = {s} m: needs 0 <= s <= length and mass >= 0")
        for t in self.tendons:
            if t.s_end is not None and not (0.0 < t.s_end <= self.rod.length):
                raise InputError(f"tendon {t.name or t}: s_end {t.s_end} outside (0, {self.rod.length}] m")

    def with_(self, **changes) -> "TendonRobot":
        return replace(self, **changes)

    @property
    def options(self) -> RodSolverOptions:
        return RodSolverOptions(n_steps=self.n_steps, model=self.rod_model)


def _check_tensions(robot: TendonRobot, tensions) -> np.ndarray:
    t = np.asarray(tensions, dtype=float).reshape(-1)
    if t.shape != (len(robot.tendons),):
        raise InputError(f"expected {len(robot.tendons)} tensions, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InputError("tensions must be finite")
    if np.any(t < 0.0):
        raise InputError(f"tendons only pull: tensions must be >= 0 N, got {t.tolist()}")
    return t


def tip_moment(robot: TendonRobot, tensions) -> tuple[np.ndarray, bool]:
    """The tip-moment model's moment (base frame if global, tip frame if follower) and the flag."""
    t = _check_tensions(robot, tensions)
    L = robot.rod.length
    m_local = np.zeros(3)
    for T, route in zip(t, robot.tendons):
        s_end = L if route.s_end is None else route.s_end
        if s_end < L:
            raise InputError("the tip-moment model needs every tendon terminated at the tip")
        r = route.offset_vector(L)
        m_local += T * np.cross(r, [0.0, 0.0, -1.0])
    if robot.tip_moment_frame == "follower":
        return m_local, True
    return robot.rod.R0 @ m_local, False


def solve_tendon(robot: TendonRobot, tensions, tip_force=(0.0, 0.0, 0.0), *, guess=None,
                 point_loads=(), options: RodSolverOptions | None = None) -> Solution:
    """Shape of the robot for tendon ``tensions`` (N, >= 0) and a dead ``tip_force`` (N, base frame).

    ``internal["tendon_displacements_m"]``: rest minus deformed path length of each tendon (m,
    positive = drawn in), ``internal["tensions_N"]``.  Warm-start with ``guess=previous_solution``.
    """
    t = _check_tensions(robot, tensions)
    opts = robot.options if options is None else options
    g = np.asarray(robot.rod.gravity)
    point_loads = tuple(point_loads) + tuple(PointLoad(s, tuple(m * g)) for s, m in robot.point_masses if m > 0.0)
    if robot.tendon_model == "tip-moment":
        m, follower = tip_moment(robot, t)
        loads = RodLoads(tip_force=tip_force, tip_moment=m, tip_moment_follower=follower,
                         point_loads=tuple(point_loads))
        sol = solve_rod(robot.rod, loads, (), guess=guess, options=opts)
        disp = path_displacements(robot, sol)
    else:
        loads = RodLoads(tip_force=tip_force, point_loads=tuple(point_loads))
        cables = [route.cable(T) for T, route in zip(t, robot.tendons)]
        sol = solve_rod(robot.rod, loads, cables, guess=guess, options=opts)
        disp = sol.internal["cable_displacements_m"].copy()
    sol.internal["tendon_displacements_m"] = disp
    sol.internal["tensions_N"] = t.copy()
    sol.internal["tendon_model"] = robot.tendon_model
    return sol


def path_displacements(robot: TendonRobot, sol: Solution) -> np.ndarray:
    """Rest minus deformed length of each tendon path (m) from a solution's strains (trapezoid on its nodes)."""
    s = sol.internal["s"]
    v, u = sol.internal["v"], sol.internal["u"]
    us = np.asarray(robot.rod.u_star)
    out = np.zeros(len(robot.tendons))
    for i, route in enumerate(robot.tendons):
        s_end = robot.rod.length if route.s_end is None else route.s_end
        mask = s <= s_end + 1e-12
        r = route.offset_vector(s)
        th = route.angle + route.twist_rate * s
        rp = route.offset * route.twist_rate * np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=1)
        q = v + np.cross(u, r) + rp
        q0 = np.array([0.0, 0.0, 1.0]) + np.cross(us, r) + rp
        out[i] = np.trapezoid(np.linalg.norm(q0[mask], axis=1) - np.linalg.norm(q[mask], axis=1), s[mask])
    return out


def arc_curvature(robot: TendonRobot, tension: float, index: int = 0) -> float:
    """Closed-form curvature T h / EI of one straight tendon without gravity, 1/m."""
    route = robot.tendons[index]
    EI = robot.rod.EI_x if abs(math.sin(route.angle)) > abs(math.cos(route.angle)) else robot.rod.EI_y
    return tension * route.offset / EI


@dataclass(frozen=True)
class TendonInputs:
    """Inputs of one tendon-robot solve: tendon tensions (N, >= 0, one per tendon) and a dead tip force
    (N, base frame)."""

    tensions_n: tuple[float, ...]
    tip_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)


def solve(robot: TendonRobot, inputs: TendonInputs, guess=None) -> Solution:
    """The uniform ``solve(robot, inputs, guess=None)`` of the tendon robot (see :func:`solve_tendon`)."""
    if len(inputs.tip_force_n) != 3 or not all(math.isfinite(float(f)) for f in inputs.tip_force_n):
        raise InputError(f"tip_force_n: expected 3 finite values (N), got {inputs.tip_force_n!r}")
    return solve_tendon(robot, inputs.tensions_n, inputs.tip_force_n, guess=guess)
