"""Paper 000 plant: six screw sliders push/pull six NiTi rods of a two-module robot; SMA springs lock
the rods by friction; load cells (and the DAQ's force-sensor voltages) read rod force; a trakSTAR
reads the tip (marker 0) and the end disk of module 1 (marker 1).

Stand-in solver (``solver = "standin"``, the default until the model is wired in): constant curvature
per module from the geometric constraint D_{u,j} = -r sum_{m<=u} theta_m cos(omega_{u,j} - phi_m)
(paper 000 Eq. 5 in mini-segment-free form; linear in u_m = theta_m (cos phi_m, sin phi_m), solved by
least squares), rod forces from moment balance EI_m theta_m / L_m (+ the tip load's moment) shared by the
module's rods (least-norm), a common-mode term (rods fighting the D-sum constraint) through an assumed
series compliance, and the tip load applied through a tip stiffness that grows with the lock level
(paper 000: 0.0129 N/mm at 0 A, x2.87 at 2 A).  The lock level is a smoothstep of the SMA temperature
between ``lock_start_c`` and ``lock_full_c`` (paper 000: G_T constant above 80 degC).  Gravity is left
out of the stand-in.  ``solver = "model"`` (the default now that the model has landed) uses
``models.rod_driven.solve`` (warm-started; with gravity, friction from the SMA temperature through the
model's lock chain); a failed solve counts in ``model_failures`` and holds the last equilibrium.
"""
from __future__ import annotations

import math

import numpy as np

from firmware_sim.plant.base import Plant
from firmware_sim.plant.pcc import chain, tip_load_profile
from models.solution import Solution


def smoothstep(x: float, a: float, b: float) -> float:
    if b <= a:
        return float(x >= b)
    u = min(1.0, max(0.0, (x - a) / (b - a)))
    return u * u * (3.0 - 2.0 * u)


class RodDrivenPlant(Plant):
    robot = "rod-driven"

    def __init__(self, bench, devices, table) -> None:
        super().__init__(bench, devices, table)
        t = table
        self.solver = t.choice("solver", "model", ("standin", "model"))
        self.model_preset = t.text("model_preset", "yang-sma")
        self.module_length_m = t.number("module_length_m", 0.44, 0.01, 5.0)     # 11 disks x 40 mm (Table 2)
        self.rod_radius_m = t.number("rod_radius_m", 0.015, 1e-3, 0.5)           # r = 15 mm (Table 2)
        self.youngs_pa = t.number("youngs_modulus_pa", 160e9, 1e6, 1e12)          # E, Table 2
        self.backbone_i_m4 = t.number("backbone_i_m4", 0.785e-12, 1e-18, 1e-6)    # I_ba, Table 2
        self.rod_i_m4 = t.number("rod_i_m4", 0.2485e-12, 1e-18, 1e-6)             # I_ro, Table 2
        self.series_stiffness = t.number("series_stiffness_n_m", 2.0e4, 1.0, 1e9)  # assumed slider+lever+sensor
        self.tip_stiffness0 = t.number("tip_stiffness_unlocked_n_m", 12.9, 0.01, 1e6)   # 0.0129 N/mm, §5.5
        self.lock_ratio = t.number("tip_stiffness_ratio_locked", 2.87, 1.0, 100.0)      # 287 % at 2 A, §5.5
        self.axial_stiffness = t.number("axial_stiffness_n_m", 1.0e4, 1.0, 1e9)         # assumed
        self.lock_start_c = t.number("lock_start_c", 40.0, -50.0, 600.0)   # assumed austenite start
        self.lock_full_c = t.number("lock_full_c", 80.0, -50.0, 600.0)     # G_T constant above 80 degC (Eq. 18)
        self.lock_friction_max_n = t.number("lock_friction_max_n", 5.0, 0.0, 1e4)   # assumed per-rod limit
        self.sensor_v_per_n = t.number("force_sensor_v_per_n", 0.1, 1e-6, 100.0)   # assumed MBZY-1 + amplifier
        self.points_per_module = t.integer("points_per_module", 11, 1, 200)
        t.done()
        self.motors = [[self.device(f"rod:{m}:{j}", "motor") for j in (1, 2, 3)] for m in (1, 2)]
        self.cells = [[self.optional(f"rodforce:{m}:{j}", "loadcell") for j in (1, 2, 3)] for m in (1, 2)]
        self.smas = [self.optional(f"sma:{m}", "sma") for m in (1, 2)]
        self.daq = self.optional("daq", "daq")
        self.tracker = self.optional("tracker", "tracker")
        om = np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
        self.omega = np.stack([om, om + math.pi / 3])                  # omega_{2,1} = pi/3 (Table 2)
        self.A = [np.stack([np.cos(o), np.sin(o)], axis=1) for o in self.omega]   # (3, 2)
        E = self.youngs_pa
        self.EI = [E * (self.backbone_i_m4 + 6 * self.rod_i_m4), E * (self.backbone_i_m4 + 3 * self.rod_i_m4)]
        self._model = None
        self._constants = None            # see _model_constants
        self._lock_ref = None
        self._last_model_solve = None     # (arguments, solution) of the last converged model solve
        if self.solver == "model":
            try:
                self._robot()
            except (ImportError, KeyError, ValueError) as exc:
                raise t.error("solver", f"plant.solver = \"model\": models.rod_driven preset "
                                        f"{self.model_preset!r} unavailable ({exc})") from None

    def read_inputs(self) -> np.ndarray:
        d = [fw.x for row in self.motors for fw in row]
        temps = [s.temperature_c if s else 20.0 for s in self.smas]
        currents = [s.current_a if s else 0.0 for s in self.smas]
        return np.array(d + temps + currents)

    def lock_levels(self, temps) -> np.ndarray:
        return np.array([smoothstep(T, self.lock_start_c, self.lock_full_c) for T in temps])

    def solve(self, inputs, tip_force, guess):
        lock = self.lock_levels(inputs[6:8])
        if self.solver == "model":
            return self._solve_model(inputs, tip_force, guess, lock)
        return self._standin(inputs, tip_force, lock)

    def _standin(self, inputs, tip_force, lock):
        D = inputs[:6].reshape(2, 3)
        r, L = self.rod_radius_m, self.module_length_m
        pinv = [np.linalg.pinv(A) for A in self.A]
        u1 = pinv[0] @ (-D[0] / r)
        u2 = pinv[1] @ (-D[1] / r - self.A[1] @ u1)
        n = self.points_per_module
        shape, R, ends = chain([L, L], [u1, u2], n)
        k_tip = self.tip_stiffness0 * (1.0 + (self.lock_ratio - 1.0) * float(np.mean(lock)))
        shift = np.array([tip_force[0] / k_tip, tip_force[1] / k_tip, tip_force[2] / self.axial_stiffness])
        shape = tip_load_profile(shape, shift)
        tip = shape[-1]
        mid = shape[n]
        # rod forces: bending moment of each module plus the tip load's moment about the module base
        bases = [np.zeros(3), mid]
        tau = np.zeros((2, 3))
        for m in (1, 0):      # module 2 first: its rods also act across module 1
            M = np.cross(tip - bases[m], tip_force)
            bend = self.EI[m] / L * (u1 if m == 0 else u2) - np.array([M[1], -M[0]])
            if m == 0:
                bend = bend - r * (self.A[1].T @ tau[1])
            tau[m] = (2.0 / (3.0 * r)) * (self.A[m] @ bend)
            geometric = -r * (self.A[m] @ (u1 if m == 0 else u1 + u2))
            tau[m] -= self.series_stiffness * float(np.mean(D[m] - geometric))   # pushed rods: compression
        resid = float(np.max(np.abs(np.concatenate([D[0] + r * self.A[0] @ u1,
                                                    D[1] + r * self.A[1] @ (u1 + u2)]))))
        internal = {"rod_force_n": tau.reshape(6), "lock_level": lock, "tip_stiffness_n_m": k_tip,
                    "lock_friction_n": lock * self.lock_friction_max_n, "module_end_m": mid.copy(),
                    "sma_temperature_c": np.array(inputs[6:8]), "constraint_mismatch_m": resid}
        return Solution(shape=shape, tip_position=tip.copy(), tip_rotation=R, residual=0.0, tolerance=1e-9,
                        iterations=1, converged=True, message="stand-in: constant curvature per module",
                        internal=internal)

    def _solve_model(self, inputs, tip_force, guess, lock):
        """``models.rod_driven.solve`` warm-started; SMA temperature -> clamp friction through the model's
        own lock chain (G_T(T), Eq. 17, Eq. 22); the lock reference is frozen when a module's friction
        switches on (the model's time-stepping recipe).  Slider positions that break Eq. (6) are projected
        onto it and the mismatch loads the rods through the series compliance, as in the stand-in."""
        from models.rod_driven import InputError, RodDrivenInputs, solve, unloaded_lock_reference

        robot = self._robot()
        sliders = np.asarray(inputs[:6], dtype=float).tolist()
        d, mismatch = self._projected_displacements(sliders)
        friction = np.array(self._clamp_friction(inputs[6:8]))
        base = dict(displacements_m=tuple(d), tip_force_n=tuple(map(float, tip_force)))
        if friction[0] > 0 or friction[1] > 0:
            if self._lock_ref is None:
                self._lock_ref = unloaded_lock_reference(robot, RodDrivenInputs(**base))
            args = RodDrivenInputs(**base, lock_friction_n=tuple(friction), lock_reference=self._lock_ref)
        else:
            self._lock_ref = None
            args = RodDrivenInputs(**base, lock_friction_n=(0.0, 0.0))
        # the model's own arguments as they were at the last converged solve (an SMA temperature that moved
        # outside the austenite ramp, a current that changed nothing): the same equilibrium, no solve
        key = (tuple(sliders), base["tip_force_n"], tuple(friction.tolist()),
               None if self._lock_ref is None else self._lock_ref.tobytes())
        last = self._last_model_solve
        if last is not None and last[0] == key and guess is last[1]:
            return self._with_lock_state(guess, inputs, lock)
        warm = getattr(guess, "state", None) if guess is not None and guess.converged else None
        try:
            sol = solve(robot, args, guess=warm)
            if not sol.converged and warm is not None:
                sol = solve(robot, args)
        except InputError as exc:
            self.model_failed("standin", f"InputError: {exc}")
            return self._standin(inputs, tip_force, lock)
        if not sol.converged:
            if guess is not None:
                self.model_failed("held", sol.message)
                return guess                       # hold the last equilibrium rather than a wrong one
            self.model_failed("unconverged", sol.message)
        tau = np.asarray(sol.internal["rod_forces_n"], float).reshape(2, 3).copy()
        for u in range(2):
            tau[u, 2] -= self.series_stiffness * mismatch[u]      # pushed past Eq. (6): compression
        n = robot.disks_per_module
        internal = dict(sol.internal)
        internal.update(rod_force_n=tau.reshape(6), lock_level=lock, module_end_m=np.asarray(sol.shape)[n].copy(),
                        lock_friction_n=friction, sma_temperature_c=np.array(inputs[6:8]),
                        constraint_mismatch_m=max(abs(mismatch[0]), abs(mismatch[1])))
        out = Solution(shape=sol.shape, tip_position=sol.tip_position, tip_rotation=sol.tip_rotation,
                       residual=sol.residual, tolerance=sol.tolerance, iterations=sol.iterations,
                       converged=sol.converged, message=f"models.rod_driven: {sol.message}", internal=internal,
                       state=sol.state)
        self._last_model_solve = (key, out) if sol.converged else None
        return out

    def _projected_displacements(self, sliders: list) -> tuple[list, list]:
        """The six slider displacements (m) with D_u3 projected onto Eq. (6), and D_u3's mismatch per module."""
        d = list(sliders)
        mismatch = [0.0, 0.0]
        for u, (ra, rb) in enumerate(self._model_constants()[0]):
            want = ra * d[3 * u] + rb * d[3 * u + 1]
            mismatch[u] = d[3 * u + 2] - want
            d[3 * u + 2] = want
        return d, mismatch

    def _clamp_friction(self, temps) -> list:
        """Friction limit per rod and clamped disk of each module (N) at SMA temperatures ``temps`` (degC):
        the model's lock chain, G_T(T) - G_T(ambient) -> spring rate -> Eq. (22)."""
        from models.rod_driven import sma_lock

        robot = self._robot()
        _, g0, gain_ext = self._model_constants()
        return [gain_ext * sma_lock.spring_rate_n_m(robot, max(0.0, sma_lock.shear_modulus_pa(robot, T) - g0))
                for T in np.asarray(temps, dtype=float).tolist()]

    def _model_constants(self) -> tuple:
        """(Eq. (6) coefficients per module, G_T at ambient (Pa), 2 mu cos(alpha) l1/l2 x extension (m))."""
        if self._constants is None:
            from models.rod_driven import sma_lock
            from models.rod_driven.model import assemble

            robot = self._robot()
            red = tuple((float(a), float(b)) for a, b in assemble(robot).redundancy)
            g0 = sma_lock.shear_modulus_pa(robot, robot.sma_thermal.ambient_c)
            gain = 2.0 * robot.friction_coefficient * math.cos(robot.winding_angle_rad) * robot.lever_ratio
            self._constants = (red, g0, gain * robot.sma_extension_m)
        return self._constants

    def _with_lock_state(self, sol: Solution, inputs, lock) -> Solution:
        """``sol`` again (what a warm solve from it returns after no Newton step), with the SMA readings of
        ``inputs`` in its internal state."""
        internal = dict(sol.internal)
        internal.update(lock_level=lock, sma_temperature_c=np.array(inputs[6:8]))
        out = Solution(shape=sol.shape, tip_position=sol.tip_position, tip_rotation=sol.tip_rotation,
                       residual=sol.residual, tolerance=sol.tolerance, iterations=0, converged=True,
                       message=sol.message, internal=internal, state=sol.state)
        self._last_model_solve = (self._last_model_solve[0], out)
        return out

    def _robot(self):
        if self._model is None:
            from models.rod_driven import preset
            self._model = preset(self.model_preset)
        return self._model

    def write_sensors(self, t: float, sol) -> None:
        tau = np.asarray(sol.internal["rod_force_n"], float).reshape(6)
        k = 0
        for m in range(2):
            for j in range(3):
                self.motors[m][j].external_force_n = float(tau[k])   # tension pulls the slider (+D)
                cell = self.cells[m][j]
                if cell is not None:
                    cell.true_force_n = float(tau[k])
                k += 1
        if self.daq is not None:
            self.daq.ai_true_v[:6] = tau * self.sensor_v_per_n
        if self.tracker is not None:
            mk = self.tracker.markers_true
            mk[0] = sol.tip_position
            if mk.shape[0] > 1:
                mk[1] = sol.internal["module_end_m"]
