"""Plant base: actuators -> robot -> sensors, re-solved only when its inputs change (at most every
``solve_period_s``), warm-started from the previous solution.

A robot's plant reads the actuator devices (motor positions, regulator pressures, SMA temperatures,
lock states), asks its solver for the quasi-static shape (``solve(inputs) -> models.solution.Solution``;
a stand-in or the robot's model), and writes what the sensors see (forces, voltages, marker positions).
Devices are found by their bench role; a missing role is a bench error with its file:line.
"""
from __future__ import annotations

import numpy as np

from firmware_sim.params import Table

MODEL_FAILURE_LOG = 50       # failed solves kept with their time and error (all are counted)


class Plant:
    robot = ""

    def __init__(self, bench, devices: dict, table: Table) -> None:
        self.bench = bench
        self.by_role = {fw.role: fw for fw in devices.values()}
        self.table = table
        self.solve_period_s = table.number("solve_period_s", 0.005, 1e-4, 1.0)
        self.change_tolerance = table.number("change_tolerance", 1e-6, 0.0, 1.0)   # 1 um, 1 uA, 1e-6 degC, 1 uPa
        self.external_load_n = np.zeros(3)
        self.solution = None
        self.solves = 0
        self.settled = True          # False: the last solve left an inner coupling open; re-solve next period
        self._inputs = None
        self._next_solve_t = -np.inf
        self.t = 0.0                 # simulated time of the current update
        self.model_failures = 0      # solves of the model plant that failed (fell back or held)
        self.last_model_error = ""
        self.model_failure_log: list[dict] = []   # the first MODEL_FAILURE_LOG of them, for the run's events

    def model_failed(self, fallback: str, error: str) -> None:
        """Record one failed model solve: ``fallback`` is what the plant used instead ("standin": the
        stand-in plant, whose numbers are the papers' but not the model's; "held": the last equilibrium).
        A run's host reports these (events ``plant_model_failure``, summary.json ``model_failures``)."""
        self.model_failures += 1
        self.last_model_error = error
        if len(self.model_failure_log) < MODEL_FAILURE_LOG:
            self.model_failure_log.append({"t_s": self.t, "fallback": fallback, "error": error[:300]})

    def failure_report(self) -> dict:
        """What a run's summary.json carries: count, stand-in fallbacks, last error, the first events."""
        return {"count": self.model_failures,
                "standin_fallbacks": sum(1 for e in self.model_failure_log if e["fallback"] == "standin"),
                "last_error": self.last_model_error, "first": list(self.model_failure_log)}

    def device(self, role: str, device_class: str):
        fw = self.by_role.get(role)
        if fw is None or fw.device_class != device_class:
            raise self.bench.source.error(("devices",), f"bench {self.bench.name}: robot {self.robot!r} needs a "
                                                        f"{device_class} device with role {role!r}")
        return fw

    def optional(self, role: str, device_class: str):
        fw = self.by_role.get(role)
        return fw if fw is not None and fw.device_class == device_class else None

    def set_external_load(self, force_n) -> None:
        """(3,) N at the tip, base frame; 0 removes it.  Takes effect at the next plant update."""
        f = np.zeros(3) if np.isscalar(force_n) and force_n == 0 else np.asarray(force_n, float).reshape(3)
        if not np.all(np.isfinite(f)):
            raise ValueError(f"set_external_load: force must be finite, got {force_n!r}")
        self.external_load_n = f.copy()
        self._next_solve_t = -np.inf

    # -- the loop ------------------------------------------------------------------------------
    def due(self, t: float) -> bool:
        """Whether :meth:`update` at ``t`` reads the actuators (its solve period has elapsed)."""
        return t >= self._next_solve_t

    def update(self, t: float) -> None:
        """Every ``solve_period_s``: re-solve if the inputs moved by more than ``change_tolerance``, and
        hand the sensors the new state (sensor devices add their own noise and sampling)."""
        if t < self._next_solve_t:
            return
        self.t = t
        self._next_solve_t = t + self.solve_period_s
        inputs = np.concatenate([np.atleast_1d(np.asarray(self.read_inputs(), float)), self.external_load_n])
        if (self._inputs is None or self.solution is None or not self.settled
                or np.abs(inputs - self._inputs).max() > self.change_tolerance):   # np.max's reduction, unwrapped
            self.solution = self.solve(inputs[:-3], self.external_load_n, self.solution)
            self.solves += 1
            self._inputs = inputs
            self.write_sensors(t, self.solution)

    def read_inputs(self) -> np.ndarray:
        raise NotImplementedError

    def solve(self, inputs: np.ndarray, tip_force: np.ndarray, guess):
        raise NotImplementedError

    def write_sensors(self, t: float, sol) -> None:
        raise NotImplementedError

    def truth(self) -> dict:
        sol = self.solution
        out = {"robot": self.robot, "external_load_n": self.external_load_n.copy(), "solves": self.solves}
        if sol is not None:
            out.update(tip_position=np.array(sol.tip_position), shape=np.array(sol.shape),
                       tip_rotation=np.array(sol.tip_rotation), converged=sol.converged, solver=sol.message)
            out.update({k: (np.array(v) if isinstance(v, (list, tuple, np.ndarray)) else v)
                        for k, v in sol.internal.items()})
        return out


class NullPlant(Plant):
    """``robot = "none"``: devices only, no robot between them (device tests, HIL of single devices).
    Sensors read what tests set on them (``true_force_n``, ``ai_true_v``, ``markers_true``)."""

    robot = "none"

    def __init__(self, bench, devices, table) -> None:
        super().__init__(bench, devices, table)
        table.done()

    def update(self, t: float) -> None:
        return

    def due(self, t: float) -> bool:
        return False

    def truth(self) -> dict:
        return {"robot": self.robot, "external_load_n": self.external_load_n.copy(), "solves": 0}
