"""The SMA driver's exact zero-order-hold temperature update, with the parts that depend on one input only
kept: the state transition over a stretch depends only on its length, the steady state only on the current,
and a driver sees few of either (its substep, the stretches it sleeps through, its current setpoints), so
each is computed once per value by the thermal model's own functions.  The update that combines them is the
model's own (``TwoNodeSmaThermal.relax_c``; ``step_temperature_c``'s last line for one node), so the
temperatures are those of ``step_c`` / ``step_temperature_c`` bit for bit."""
from __future__ import annotations

import math

from models.sma_thermal import SmaThermalParams, TwoNodeSmaThermal, steady_temperature_c

CACHE_SIZE = 256        # values kept per table (substeps and stretches; currents); cleared when full


class ThermalStep:
    """``step(wire_c, body_c, current_a, dt_s) -> (wire_c, body_c)`` for one thermal model (the body
    temperature is carried through unchanged by the one-node model)."""

    def __init__(self, thermal: SmaThermalParams | TwoNodeSmaThermal) -> None:
        self.thermal = thermal
        self.two_node = isinstance(thermal, TwoNodeSmaThermal)
        self._transition: dict = {}      # dt -> exp(M dt) (two nodes) or exp(-dt / tau) (one node)
        self._steady: dict = {}          # current -> steady (wire, body) or steady wire temperature, degC

    def step(self, wire_c: float, body_c: float, current_a: float, dt_s: float) -> tuple[float, float]:
        e = self._transition.get(dt_s)
        if e is None:
            e = _remember(self._transition, dt_s, self._transition_of(dt_s))
        ss = self._steady.get(current_a)
        if ss is None:
            ss = _remember(self._steady, current_a, self._steady_of(current_a))
        if self.two_node:
            return self.thermal.relax_c((wire_c, body_c), ss, e)
        return ss + (wire_c - ss) * e, body_c

    def _transition_of(self, dt_s: float):
        th = self.thermal
        if self.two_node:
            return th.transition(dt_s)
        return math.exp(-dt_s / th.time_constant_s)

    def _steady_of(self, current_a: float):
        th = self.thermal
        return th.steady_state_c(current_a) if self.two_node else steady_temperature_c(th, current_a)


def _remember(table: dict, key: float, value):
    if len(table) >= CACHE_SIZE:
        table.clear()
    table[key] = value
    return value
