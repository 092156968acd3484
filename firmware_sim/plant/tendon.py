"""Tendon/cable-driven plants: paper 002 (four tendons on a 240 mm music-wire rod, steppers on 8 mm
lead screws, load cells in line) and paper 003 (twin-pivot cable robot, DC motors, cable force sensors).

Default solver (``solver = "model"``): the robot's statics model -- paper 002: ``models.tendon``
(Cosserat rod, ``WarmTendonSolver``); paper 003: ``models.twin_pivot.solve`` (disk-by-disk
kinetostatics, preset ``twin-pivot-one-section`` for the three-motor bench) -- gives the shape and
the tendon path displacements delta(T) (m, drawn in positive) for the tensions T.  Each tendon is a
spring of stiffness k (tendon + load-cell compliance) stretched by the carriage travel x minus delta:
T = k max(0, x - slack - delta(T)), closed by a few quasi-Newton steps per update from the previous
update's tensions (Jacobian: constant-curvature estimate for paper 002; paper 003: the joints' linear compliance at
the straight state, ``straight_compliance``, for the boot-up update, then a finite difference of the model
there).  Shapes and markers are in the model's base frame.

Stand-in (``solver = "standin"``, kept for device tests and as a fast fallback): one constant-curvature
segment under the tendons' tip moment, exact for an unloaded Kirchhoff rod with tendons terminated at
the tip (Rucker & Webster 2011, pure moment): u = (L h / EI) sum_i T_i c_i, c_i = (cos beta_i, sin beta_i),
T_i = k max(0, x_i - h c_i . u) with the active set (taut tendons) iterated to consistency; a tip load
adds the cantilever deflection F / (3 EI / L^3) (x, y) and F_z / EA (z); no gravity, friction or
hysteresis.  The carriage sign: +x draws the tendon in; the tendon pulls the carriage back (-T).
"""
from __future__ import annotations

import math

import numpy as np

from firmware_sim.plant.base import Plant
from firmware_sim.plant.pcc import segment, tip_load_profile
from models.solution import Solution


class TendonPlant(Plant):
    robot = "tendon"
    motor_role = "tendon"
    cell_role = "tension"
    solvers = ("standin", "model")
    default_preset = "isbister-endoscope"
    model_name = "models.tendon"

    def __init__(self, bench, devices, table) -> None:
        super().__init__(bench, devices, table)
        t = table
        self.solver = t.choice("solver", "model", self.solvers)
        self.model_preset = t.text("model_preset", self.default_preset)
        self.model_iterations = t.integer("model_iterations", 6, 1, 50)
        self.count = t.integer("tendons", 4, 1, 12)
        self.length_m = t.number("length_m", 0.24, 0.01, 5.0)
        self.offset_m = t.number("offset_m", 0.008, 1e-4, 0.5)
        first = t.number("first_angle_deg", 0.0, -360.0, 360.0)
        E = t.number("youngs_modulus_pa", 168e9, 1e6, 1e12)
        d = t.number("rod_diameter_m", 1.0e-3, 1e-5, 0.1)
        self.k_tendon = t.number("tendon_stiffness_n_m", 5000.0, 1.0, 1e9)
        self.slack_m = t.number("slack_m", 0.0, -0.1, 0.1)
        self.points = t.integer("points", 12, 2, 200)
        self.read_model_options(t)
        t.done()
        self.EI = E * math.pi * d ** 4 / 64.0
        self.EA = E * math.pi * d ** 2 / 4.0
        beta = np.radians(first) + 2 * math.pi * np.arange(self.count) / self.count
        self.C = np.stack([np.cos(beta), np.sin(beta)], axis=1)
        self.motors = [self.device(f"{self.motor_role}:{i}", "motor") for i in range(1, self.count + 1)]
        self.cells = [self.optional(f"{self.cell_role}:{i}", "loadcell") for i in range(1, self.count + 1)]
        self.tracker = self.optional("tracker", "tracker")
        self._warm = None
        self._tensions = np.zeros(self.count)
        self._delta = None                       # tendon displacements of the last model solve, m
        if self.solver == "model":
            self._init_model(t)

    def read_model_options(self, t) -> None:
        """Robot-specific ``[plant]`` keys of the model solver (read before unknown keys are refused)."""

    def _init_model(self, t) -> None:
        from models.tendon import WarmTendonSolver, preset

        try:
            robot = preset(self.model_preset)
        except (KeyError, ValueError) as exc:
            raise t.error("model_preset", f"plant.model_preset: {exc}") from None
        if len(robot.tendons) != self.count:
            raise t.error("tendons", f"plant.tendons = {self.count} but model preset {self.model_preset!r} has "
                                     f"{len(robot.tendons)} tendons")
        self._warm = WarmTendonSolver(robot)
        h = np.array([tr.offset for tr in robot.tendons])
        ang = np.array([tr.angle for tr in robot.tendons])
        C = np.stack([np.cos(ang), np.sin(ang)], axis=1) * h[:, None]
        # linear (constant-curvature) estimate of d(tendon displacement)/d(tension): the quasi-Newton Jacobian
        self._J = robot.rod.length / robot.rod.EI_x * C @ C.T

    def model_solve(self, tensions: np.ndarray, tip_force: np.ndarray):
        """One model solve at these tensions -> (Solution, tendon displacements (m, drawn in +))."""
        sol = self._warm.solve(tensions, tuple(float(f) for f in tip_force))
        delta = np.asarray(sol.internal["tendon_displacements_m"], float) if sol.converged else None
        return sol, delta

    def read_inputs(self) -> np.ndarray:
        return np.array([fw.x for fw in self.motors])

    def tensions(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        L, h, k = self.length_m, self.offset_m, self.k_tendon
        g = L * h * k / self.EI
        e = x - self.slack_m
        active = e > 0
        u = np.zeros(2)
        for it in range(1, 4 * self.count + 2):
            Ca = self.C[active]
            M = np.eye(2) + g * h * Ca.T @ Ca
            u = np.linalg.solve(M, g * Ca.T @ e[active]) if active.any() else np.zeros(2)
            stretch = e - h * self.C @ u
            new = stretch > 0
            if np.array_equal(new, active):
                break
            active = new
        T = k * np.maximum(0.0, e - h * self.C @ u)
        return T, u, it

    def solve(self, inputs, tip_force, guess):
        if self.solver == "model":
            return self._solve_model(inputs, tip_force, guess)
        T, u, iters = self.tensions(inputs)
        shape, R = segment(self.length_m, u[0], u[1], self.points)
        k_lat = 3.0 * self.EI / self.length_m ** 3
        shift = np.array([tip_force[0] / k_lat, tip_force[1] / k_lat, tip_force[2] * self.length_m / self.EA])
        shape = tip_load_profile(shape, shift)
        residual = float(np.linalg.norm(u - self.length_m * self.offset_m / self.EI * (self.C.T @ T)))
        return Solution(shape=shape, tip_position=shape[-1].copy(), tip_rotation=R, residual=residual,
                        tolerance=1e-9, iterations=iters, converged=residual <= 1e-9,
                        message="stand-in: constant curvature under tendon tip moments",
                        internal={"tension_n": T, "bend_rad": u, "tip_stiffness_n_m": k_lat})

    def _solve_model(self, inputs, tip_force, guess):
        """Tensions from carriage travel through the tendon stiffness, T = k max(0, x - slack - delta(T)),
        with delta the model's tendon displacements (warm-started): at most ``model_iterations``
        quasi-Newton steps per update from the previous update's tensions; the sensors get the tensions
        the returned shape was solved at."""
        k = self.k_tendon
        e = np.asarray(inputs, float) - self.slack_m
        T = self._tensions.copy()
        if self._delta is not None:      # predict from the last solve's displacements: often no 2nd solve
            r = T - k * np.maximum(0.0, e - self._delta)
            M = np.eye(self.count) + k * ((e - self._delta) > 0)[:, None] * self._J
            T = np.maximum(0.0, T - np.linalg.solve(M, r))
        sol, iters, used, self.settled = None, 0, T, False
        for iters in range(1, self.model_iterations + 1):
            used = T
            sol, delta = self.model_solve(used, tip_force)
            if not sol.converged:
                break
            self._delta = delta
            target = k * np.maximum(0.0, e - delta)
            r = T - target
            if np.max(np.abs(r)) < 1e-4:         # N: the springs close; else go on at the next update
                self.settled = True
                break
            active = (e - delta) > 0
            M = np.eye(self.count) + k * active[:, None] * self._J
            T = np.maximum(0.0, T - np.linalg.solve(M, r))
        if sol is None or not sol.converged:
            self.settled = True                  # hold the last equilibrium until the inputs move
            self.model_failed("held" if guess is not None else "standin",
                              sol.message if sol is not None else "no solve")
            return guess if guess is not None else self._standin_solution(inputs, tip_force)
        self._tensions = T                       # the best estimate: next update's start
        internal = dict(sol.internal)
        internal.update(tension_n=np.array(used, float), coupling_iterations=iters)   # the tensions of this shape
        return Solution(shape=sol.shape, tip_position=sol.tip_position, tip_rotation=sol.tip_rotation,
                        residual=sol.residual, tolerance=sol.tolerance, iterations=sol.iterations,
                        converged=sol.converged, message=f"{self.model_name}: {sol.message}", internal=internal,
                        state=sol.state)

    def _standin_solution(self, inputs, tip_force):
        solver, self.solver = self.solver, "standin"
        try:
            return self.solve(inputs, tip_force, None)
        finally:
            self.solver = solver

    def write_sensors(self, t: float, sol) -> None:
        T = sol.internal["tension_n"]
        for i, fw in enumerate(self.motors):
            fw.external_force_n = -float(T[i])
            if self.cells[i] is not None:
                self.cells[i].true_force_n = float(T[i])
        if self.tracker is not None:
            self.tracker.markers_true[0] = sol.tip_position


def straight_compliance(robot) -> np.ndarray:
    """(cables, cables) d(cable displacement drawn in)/d(tension), m/N, of a twin-pivot robot linearised at the
    straight state: each compliant joint j (axis a_j in the disc plane, rod L_j / EI_j) turns by
    beta_j = L_j / EI_j sum_c m_jc T_c under the cables that pass it, with the moment arm m_jc = (p_c x z) . a_j of
    hole p_c, and draws cable c in by m_jc beta_j; so J = sum_j L_j / EI_j m_j m_j^T.  No gravity, friction or
    cable-hole angles: the coupling's Newton matrix only, not its equilibrium.  Within about 10 % of the 1 N finite
    difference of the full model at the straight state for the bench's preset (``TwinPivotPlant.model_jacobian``),
    which costs four model solves: 0.6-1.4 s at load 1-5 on the 2-core machine while the kernels run interpreted,
    so the boot-up update uses this estimate and the finite difference waits for the next update."""
    from models.twin_pivot.solver import assemble

    a = assemble(robot)
    holes = np.asarray(a.holes, float)                              # (cables, 2): x, y in the disc frame
    arms = holes[None, :, 1] * a.axis[:, None, 0] - holes[None, :, 0] * a.axis[:, None, 1]   # (joints, cables)
    passes = np.arange(robot.joints)[:, None] < np.asarray(a.end_disc)[None, :]              # cable c spans joint j
    arms = np.where(passes, arms, 0.0)
    return (arms * (a.L / a.EI)[:, None]).T @ arms


class TwinPivotPlant(TendonPlant):
    """Paper 003 (body missing): cables ``cable:I``, sensors ``cabletension:I``.  Model: ``models.twin_pivot``
    (preset ``twin-pivot-one-section``: one 2-DOF section for the bench's three cable motors), sensor
    tensions in, joint angles out; cable friction mode ``model_friction`` ("adaptive" follows the cable's
    motion as in the model's hysteresis cases; "loading", "unloading", "none").  Gravity along the
    model's +y (paper 003 nomenclature #52, base axis z horizontal)."""

    robot = "twin-pivot"
    motor_role = "cable"
    cell_role = "cabletension"
    default_preset = "twin-pivot-one-section"
    model_name = "models.twin_pivot"

    def read_model_options(self, t) -> None:
        from models.twin_pivot import FRICTION_MODES

        self.model_friction = t.choice("model_friction", "loading", FRICTION_MODES)

    def _init_model(self, t) -> None:
        from models.twin_pivot import preset
        try:
            self._robot = preset(self.model_preset)
        except (KeyError, ValueError) as exc:
            raise t.error("model_preset", f"plant.model_preset: {exc.args[0]}") from None
        if self._robot.cables != self.count:
            raise t.error("tendons", f"plant.tendons = {self.count} but model preset {self.model_preset!r} has "
                                     f"{self._robot.cables} cables ({self._robot.sections} sections x "
                                     f"{self._robot.cables_per_section})")
        self._last = None
        # quasi-Newton Jacobian d(delta)/dT: the joints' linear compliance for the first update (the boot-up
        # equilibrium, before the heartbeats), then a finite difference of the model (model_jacobian)
        self._J = straight_compliance(self._robot)
        self._model_jacobian = False

    def model_jacobian(self) -> np.ndarray | None:
        """d(delta)/dT: finite difference of the model at the straight state (1 N steps, four solves); None if
        a solve failed."""
        zero = np.zeros(3)
        _, d0 = self._twin_solve(np.full(self.count, 0.5), zero, None)
        J = np.zeros((self.count, self.count))
        for j in range(self.count):
            T = np.full(self.count, 0.5)
            T[j] += 1.0
            _, dj = self._twin_solve(T, zero, None)
            if d0 is None or dj is None:
                return None
            J[:, j] = dj - d0
        return J

    def _twin_solve(self, tensions, tip_force, previous):
        from models.twin_pivot import InputError, TwinPivotInputs, solve

        args = TwinPivotInputs(tensions_n=tuple(float(max(0.0, v)) for v in tensions),
                               tip_force_n=tuple(float(f) for f in tip_force), friction=self.model_friction,
                               previous=previous)
        try:
            sol = solve(self._robot, args, guess=None if previous is None else previous.state)
            if not sol.converged and previous is not None:
                sol = solve(self._robot, args)
        except InputError as exc:
            self.last_model_error = str(exc)
            return None, None
        if not sol.converged:
            return sol, None
        return sol, -np.asarray(sol.internal["cable_displacement_m"], float)   # drawn in positive

    def model_solve(self, tensions, tip_force):
        sol, delta = self._twin_solve(tensions, tip_force, self._last)
        if sol is None:
            sol = Solution(shape=np.zeros((1, 3)), tip_position=np.zeros(3), tip_rotation=np.eye(3), residual=np.inf,
                     tolerance=0.0, iterations=0, converged=False, message=self.last_model_error)
        return sol, delta

    def _solve_model(self, inputs, tip_force, guess):
        if self._last is not None and not self._model_jacobian:     # the first update after the boot-up one
            J = self.model_jacobian()
            self._model_jacobian = True                              # tried once: a failure keeps the estimate
            if J is not None and np.all(np.isfinite(J)):
                self._J = J
        sol = super()._solve_model(inputs, tip_force, guess)
        if sol is not None and sol.converged and sol.message.startswith(self.model_name):
            self._last = sol          # the previous quasi-static state of the adaptive friction criterion
        return sol
