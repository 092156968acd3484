"""The robot's backbone for the page: points along it in the base frame, m, base first.

Two sources, both the robot's model in ``models/`` as the simulator's plant uses it:

- ``plant_shape(sim)``: an embedded run's plant solution itself (the simulated robot), read in the runner's
  thread between two simulator steps;
- ``ModelShape(bench)``: the same plant model re-solved from measured signals (a live bus, a replay): the
  bench's simulated firmware objects are given the measured actuator values (motor positions, SMA
  temperatures and currents, regulator pressures, lock positions) and the plant solves for the shape under
  the tip load in force.  Assumption: the measured values stand for the true ones (sensor noise and the
  plant's own lock bookkeeping at the time of locking are not reproduced), so this shape is the model's
  answer to what was measured, not a measurement; the tracker's markers, drawn beside it, are.
"""
from __future__ import annotations

import math
from typing import Callable

# bench -> (firmware objects by device name, plant): how the bench's plant is built.  The host does not
# import the simulator; the composition root that starts the view (host.cli.view_plant) provides this.
PlantBuilder = Callable[[object], tuple[dict, object]]
_plant_builder: PlantBuilder | None = None


def use_plant_builder(builder: PlantBuilder | None) -> None:
    """Set how :class:`ModelShape` builds a bench's plant (None: model shapes unavailable)."""
    global _plant_builder
    _plant_builder = builder


def plant_shape(sim) -> list[list[float]] | None:
    """The embedded simulator's current backbone (K, 3) in m, or None before a first solve."""
    sol = getattr(sim.plant, "solution", None)
    if sol is None:
        return None
    return _points(sol.shape)


SHAPE_RESOLUTION_DIGITS = 5     # points in m rounded to 10 um: finer than any drawing, a third of the JSON


def _points(shape) -> list[list[float]] | None:
    pts = [[round(float(v), SHAPE_RESOLUTION_DIGITS) for v in row] for row in shape]
    if len(pts) < 2 or not all(math.isfinite(v) for row in pts for v in row):
        return None
    return pts


class ModelShape:
    """Backbone of ``bench``'s robot from measured signals (``shape(signals, load_n)``), via its plant.

    ``available`` is False (with ``reason``) for a bench whose plant cannot be built here (a robot of
    ``"none"``, a model that does not load); ``shape`` then returns None."""

    # signal of the measured value -> firmware attribute the plant reads, per device class
    ATTRIBUTES = {"motor": (("position", "x"),),
                  "sma": (("temperature", "temperature_c"), ("current", "current_a")),
                  "regulator": (("pressure", "pressure_pa"),),
                  "lock": (("position", "position_rad"),)}

    def __init__(self, bench) -> None:
        self.bench = bench
        self.available = False
        self.reason = ""
        self._guess = None
        self.failures = 0
        if _plant_builder is None:
            self.reason = "no model shape: no plant builder was given (host.view.shape.use_plant_builder)"
            return
        try:
            self.devices, self.plant = _plant_builder(bench)
        except Exception as exc:  # a bench without a plant model still gets its table, plots and markers
            self.reason = f"no model shape for robot {bench.robot!r}: {exc}"
            return
        if bench.robot == "none":
            self.reason = "bench robot 'none' has no backbone"
            return
        self.available = True

    def shape(self, signals: dict, load_n=(0.0, 0.0, 0.0)) -> list[list[float]] | None:
        """Solve the plant at the measured ``signals`` (``<device>.<signal>`` -> value) and ``load_n`` (N)."""
        if not self.available:
            return None
        import numpy as np

        for name, fw in self.devices.items():
            for sig, attr in self.ATTRIBUTES.get(fw.device_class, ()):
                v = signals.get(f"{name}.{sig}")
                if isinstance(v, (int, float)) and math.isfinite(v):
                    setattr(fw, attr, float(v))
        try:
            inputs = np.atleast_1d(np.asarray(self.plant.read_inputs(), float))
            sol = self.plant.solve(inputs, np.asarray(load_n, float).reshape(3), self._guess)
        except Exception:  # a solve that fails leaves the last shape on the page; counted, never raised
            self.failures += 1
            return None
        self._guess = sol
        return _points(sol.shape)
