"""Paper 001 plant: three eREMs (pneumatic muscles with an embedded Ni-Ti rod) in parallel.  Each eREM
has a regulator (pressure), a lock servo that clamps its rod to a Haydon linear motor, and a membrane
potentiometer (its length, on the DAQ); a trakSTAR reads the tip.

Stand-in solver: unlocked, an eREM's length follows its pressure linearly, l = l0 (1 + eps_max P / P_max)
(paper 001 Table 1: l0 200 mm, eps_max 0.24 at 0.35 MPa; the paper's nonlinear Kirchhoff-rod model
replaces this when wired in).  Locked, the rod is clamped to the carriage: l = l_lock + (x - x_lock), and
the muscle pushes on the carriage with k (l_free - l), k = P_max A / l_max (named assumption).  The
three lengths give one constant-curvature arm (pitch radius ``pitch_radius_m``, assumed), and a tip
load deflects it through a tip stiffness that rises with the number of locked eREMs (paper 001
Table 4 case 1: 25.77 N/m unlocked, 47.38 N/m locked).  Gravity is left out.

Default ``solver = "model"``: ``models.erem.arm.solve`` (paper 001's extensible Kirchhoff rod,
warm-started, shape in the model's base frame) with the same lock bookkeeping (the muscle's push on a
clamped carriage is the model's ``axial_force_n``); the stand-in above is ``solver = "standin"``.
"""
from __future__ import annotations

import math

import numpy as np

from firmware_sim.plant.base import Plant
from firmware_sim.plant.pcc import segment, tip_load_profile
from models.solution import Solution


class EremPlant(Plant):
    robot = "erem"

    def __init__(self, bench, devices, table) -> None:
        super().__init__(bench, devices, table)
        t = table
        self.solver = t.choice("solver", "model", ("standin", "model"))
        self.l0 = t.number("rest_length_m", 0.200, 0.01, 2.0)             # Table 1
        self.eps_max = t.number("max_strain", 0.24, 0.0, 2.0)             # Table 1 (48 mm)
        self.p_max = t.number("max_pressure_pa", 0.35e6, 1e3, 1e7)        # Table 1
        self.inner_radius = t.number("inner_radius_m", 5.0e-3, 1e-4, 0.1)  # R - c = 6.5 - 1.5 mm (Table 1)
        self.pitch_radius = t.number("pitch_radius_m", 0.020, 1e-3, 0.5)   # assumed (not given)
        first = t.number("first_angle_deg", 90.0, -360.0, 360.0)          # assumed layout
        self.k_unlocked = t.number("tip_stiffness_unlocked_n_m", 25.77, 0.01, 1e6)   # Table 4 case 1, exp.
        self.k_locked = t.number("tip_stiffness_locked_n_m", 47.38, 0.01, 1e6)       # Table 4 case 1, exp.
        self.pot_v_per_m = t.number("potentiometer_v_per_m", 10.0 / 0.3, 1e-3, 1e5)  # assumed 0-300 mm -> 0-10 V
        self.points = t.integer("points", 10, 2, 200)                     # N = 10 segments (text)
        t.done()
        self.k_axial = self.p_max * math.pi * self.inner_radius ** 2 / (self.eps_max * self.l0)
        beta = np.radians(first) + 2 * math.pi * np.arange(3) / 3
        self.C = np.stack([np.cos(beta), np.sin(beta)], axis=1)
        self.regs = [self.device(f"pressure:{i}", "regulator") for i in (1, 2, 3)]
        self.motors = [self.device(f"linear:{i}", "motor") for i in (1, 2, 3)]
        self.locks = [self.optional(f"lock:{i}", "lock") for i in (1, 2, 3)]
        self.daq = self.optional("daq", "daq")
        self.tracker = self.optional("tracker", "tracker")
        self.lengths = np.full(3, self.l0)
        self._lock_ref = [None, None, None]     # (length at lock, carriage at lock)
        # rows: l_i = l - a (C_i . u)  ->  [1, -a cos, -a sin] @ (l, ux, uy)
        self.G = np.column_stack([np.ones(3), -self.pitch_radius * self.C])
        self._model = None

    def free_length(self, p: float) -> float:
        return self.l0 * (1.0 + self.eps_max * max(0.0, p) / self.p_max)

    def read_inputs(self) -> np.ndarray:
        p = [r.pressure_pa for r in self.regs]
        x = [m.x for m in self.motors]
        locked = [float(lk.locked) if lk else 0.0 for lk in self.locks]
        return np.array(p + x + locked)

    def solve(self, inputs, tip_force, guess):
        if self.solver == "model":
            return self._solve_model(inputs, tip_force, guess)
        return self._standin(inputs, tip_force)

    def _solve_model(self, inputs, tip_force, guess):
        """``models.erem.arm.solve`` (discrete extensible Kirchhoff rod), warm-started: pressures, lock
        flags, and for a locked eREM the length it had when the lock closed plus the carriage travel
        since.  The muscle's push on a clamped carriage is ``EremSection.axial_force_n`` at that length."""
        from models.erem.arm import EremInputs, solve
        from models.erem.presets import sun_erem

        if self._model is None:
            self._model = sun_erem()
        p, x, locked = inputs[0:3], inputs[3:6], inputs[6:9] > 0.5
        pmax = self._model.max_pressure_pa
        lock_len = []
        for i in range(3):
            if locked[i]:
                if self._lock_ref[i] is None:
                    self._lock_ref[i] = (self.lengths[i], x[i])
                l_lock, x_lock = self._lock_ref[i]
                lock_len.append(float(l_lock + (x[i] - x_lock)))
            else:
                self._lock_ref[i] = None
                lock_len.append(float(self.lengths[i]))
        args = EremInputs(tuple(float(min(max(v, 0.0), pmax)) for v in p), tuple(bool(v) for v in locked),
                          tuple(lock_len), tuple(float(f) for f in tip_force))
        warm = guess.state if guess is not None and guess.converged and guess.state is not None else None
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
        self.lengths = np.asarray(sol.internal["erem_lengths_m"], float).copy()
        sec = self._model.section
        force = np.array([sec.axial_force_n(float(min(max(p[i], 0.0), pmax)), float(self.lengths[i]))
                          if locked[i] else 0.0 for i in range(3)])     # the muscle's push on the clamp
        internal = dict(sol.internal)
        internal.update(erem_length_m=self.lengths.copy(), rod_force_n=force, locked=locked.astype(float))
        return Solution(shape=sol.shape, tip_position=sol.tip_position, tip_rotation=sol.tip_rotation,
                        residual=sol.residual, tolerance=sol.tolerance, iterations=sol.iterations,
                        converged=sol.converged, message=f"models.erem: {sol.message}", internal=internal,
                        state=sol.state)

    def _standin(self, inputs, tip_force):
        p, x, locked = inputs[0:3], inputs[3:6], inputs[6:9]
        force = np.zeros(3)
        for i in range(3):
            free = self.free_length(p[i])
            if locked[i] > 0.5:
                if self._lock_ref[i] is None:
                    self._lock_ref[i] = (self.lengths[i], x[i])
                l_lock, x_lock = self._lock_ref[i]
                self.lengths[i] = l_lock + (x[i] - x_lock)
                force[i] = self.k_axial * (free - self.lengths[i])
            else:
                self._lock_ref[i] = None
                self.lengths[i] = free
        length, ux, uy = np.linalg.solve(self.G, self.lengths)
        shape, R = segment(length, ux, uy, self.points)
        n_locked = float(np.sum(locked > 0.5))
        k_tip = self.k_unlocked + (self.k_locked - self.k_unlocked) * n_locked / 3.0
        shape = tip_load_profile(shape, np.asarray(tip_force) / k_tip)
        return Solution(shape=shape, tip_position=shape[-1].copy(), tip_rotation=R, residual=0.0, tolerance=1e-9,
                        iterations=1, converged=True, message="stand-in: linear eREMs, constant curvature",
                        internal={"erem_length_m": self.lengths.copy(), "rod_force_n": force,
                                  "locked": locked.copy(), "tip_stiffness_n_m": k_tip,
                                  "muscle_force_n": np.array([r.pressure_pa for r in self.regs])
                                  * math.pi * self.inner_radius ** 2})

    def write_sensors(self, t: float, sol) -> None:
        force = sol.internal["rod_force_n"]
        for i, m in enumerate(self.motors):
            m.external_force_n = float(force[i])
        if self.daq is not None:
            self.daq.ai_true_v[:3] = sol.internal["erem_length_m"] * self.pot_v_per_m
        if self.tracker is not None:
            self.tracker.markers_true[0] = sol.tip_position
