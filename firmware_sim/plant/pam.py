"""Paper 004 plant: one extensor PAM (centre) and three contractile PAMs (at 35 mm, 120 deg apart) on
pressure regulators; the DAQ reads the contractile PAMs' contraction (wire displacement sensors); a
tracker reads the tip.

Stand-in solver: every muscle is a spring whose rest length follows its pressure (contractile
shorter, extensor longer: l_rest = L0 (1 -/+ c P)) with stiffness k0 + k_p P; the arm is one
constant-curvature segment whose muscle lengths are l_i = l - r c_i . u (extensor: l), and the
equilibrium minimises the muscle energy plus a bending energy k_b |u|^2 / 2 -- a linear least-squares
problem.  Coefficients are named assumptions chosen so that PCI = 70 kPa at baseline 15 kPa bends the
arm by roughly the paper's 90 deg maximum.  Muscle force = k (l - l_rest) (contractile pull
positive).  Gravity is left out.  ``solver = "standin"`` selects it.

Default ``solver = "model"``: ``models.pam.manipulator.solve`` (Cosserat backbone with gravity, paper-004
muscle forces, warm-started; preset ``model_preset``).  Its base frame: the arm hangs along +z (gravity
+z), +x toward PAM I, so a hung mass m is a tip force (0, 0, +m g).
"""
from __future__ import annotations

import math

import numpy as np

from firmware_sim.plant.base import Plant
from firmware_sim.plant.pcc import segment, tip_load_profile
from models.solution import Solution

ROLES = ("pam:e", "pam:c1", "pam:c2", "pam:c3")


class PamPlant(Plant):
    robot = "pam"

    def __init__(self, bench, devices, table) -> None:
        super().__init__(bench, devices, table)
        t = table
        self.solver = t.choice("solver", "model", ("standin", "model"))
        self.model_preset = t.text("model_preset", "pam-manipulator")
        self.L0 = t.number("rest_length_m", 0.600, 0.01, 5.0)          # manipulator length 600 mm (§IV)
        self.radius = t.number("pam_radius_m", 0.035, 1e-3, 1.0)        # contractile PAM centre at 35 mm
        self.c_contract = t.number("contraction_per_pa", 2.5e-6, 0.0, 1e-3)   # assumed: 25 % at 100 kPa
        self.c_extend = t.number("extension_per_pa", 5.0e-6, 0.0, 1e-3)       # assumed: 20 % at 40 kPa
        self.k0 = t.number("muscle_stiffness_n_m", 500.0, 1.0, 1e7)           # assumed
        self.kp = t.number("muscle_stiffness_per_pa", 0.05, 0.0, 10.0)        # assumed: stiffer with pressure
        self.k_bend = t.number("bending_stiffness_nm_rad", 0.3, 0.0, 1e4)     # assumed
        self.k_tip = t.number("tip_stiffness_n_m", 150.0, 0.01, 1e7)          # assumed (1 kg test, Fig. 15)
        self.disp_v_per_m = t.number("displacement_sensor_v_per_m", 50.0, 1e-3, 1e5)   # assumed
        self.points = t.integer("points", 20, 2, 200)
        t.done()
        beta = 2 * math.pi * np.arange(3) / 3
        self.C = np.stack([np.cos(beta), np.sin(beta)], axis=1)
        self.regs = [self.device(r, "regulator") for r in ROLES]
        self.daq = self.optional("daq", "daq")
        self.tracker = self.optional("tracker", "tracker")
        self.G = np.vstack([[1.0, 0.0, 0.0], np.column_stack([np.ones(3), -self.radius * self.C])])
        self._model = None
        if self.solver == "model":
            from models.pam.presets import PRESETS
            if self.model_preset not in PRESETS:
                raise t.error("model_preset", f"plant.model_preset: unknown PAM preset {self.model_preset!r} "
                                              f"(known: {', '.join(sorted(PRESETS))})")
            self._model = PRESETS[self.model_preset]()

    def read_inputs(self) -> np.ndarray:
        return np.array([r.pressure_pa for r in self.regs])

    def solve(self, inputs, tip_force, guess):
        if self.solver == "model":
            return self._solve_model(inputs, tip_force, guess)
        return self._standin(inputs, tip_force)

    def _solve_model(self, inputs, tip_force, guess):
        """``models.pam.manipulator.solve`` (Cosserat backbone + paper-004 muscle forces), warm-started;
        a failed solve counts in ``model_failures`` and holds the last equilibrium."""
        from models.pam.manipulator import PamInputs, solve

        args = PamInputs(tuple(float(max(0.0, p)) for p in inputs), tuple(float(f) for f in tip_force))
        warm = guess if guess is not None and guess.converged and guess.state is not None else None
        error = ""
        try:
            sol = solve(self._model, args, guess=warm)
        except (ValueError, ArithmeticError) as exc:
            sol, error = None, f"{type(exc).__name__}: {exc}"
        if sol is None or not sol.converged:
            error = sol.message if sol is not None else error
            if guess is not None:
                self.model_failed("held", error)
                return guess
            if sol is None:
                self.model_failed("standin", error)
                return self._standin(inputs, tip_force)
            self.model_failed("unconverged", error)
        internal = dict(sol.internal)
        internal["muscle_length_m"] = np.asarray(sol.internal["muscle_lengths_m"], float)
        internal["muscle_force_n"] = np.asarray(sol.internal["muscle_forces_n"], float)
        return Solution(shape=sol.shape, tip_position=sol.tip_position, tip_rotation=sol.tip_rotation,
                        residual=sol.residual, tolerance=sol.tolerance, iterations=sol.iterations,
                        converged=sol.converged, message=f"models.pam: {sol.message}", internal=internal,
                        state=sol.state)

    def _standin(self, inputs, tip_force):
        p = np.maximum(inputs, 0.0)
        rest = np.concatenate([[self.L0 * (1 + self.c_extend * p[0])], self.L0 * (1 - self.c_contract * p[1:])])
        k = self.k0 + self.kp * p
        W = np.diag(k)
        H = self.G.T @ W @ self.G + np.diag([0.0, self.k_bend, self.k_bend])
        sol = np.linalg.solve(H, self.G.T @ W @ rest)
        length, ux, uy = sol
        lengths = self.G @ sol
        force = k * (lengths - rest)
        force[0] = -force[0]                    # extensor: push positive
        shape, R = segment(length, ux, uy, self.points)
        shape = tip_load_profile(shape, np.asarray(tip_force) / self.k_tip)
        return Solution(shape=shape, tip_position=shape[-1].copy(), tip_rotation=R, residual=0.0, tolerance=1e-9,
                        iterations=1, converged=True, message="stand-in: pressure-dependent springs",
                        internal={"muscle_length_m": lengths, "muscle_force_n": force,
                                  "bend_rad": np.array([ux, uy])})

    def write_sensors(self, t: float, sol) -> None:
        if self.daq is not None:        # wire sensors read each contractile PAM's contraction L0 - L
            rest = self._model.contractile.rest_length_m if self._model is not None else self.L0
            self.daq.ai_true_v[:3] = (rest - sol.internal["muscle_length_m"][1:]) * self.disp_v_per_m
        if self.tracker is not None:
            self.tracker.markers_true[0] = sol.tip_position
