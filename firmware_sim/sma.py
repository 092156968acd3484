"""SMA current driver: a current-regulated PWM stage heating an SMA coil spring.

Temperature follows ``models.sma_thermal``: by default the one-node model with paper 000 Table 2 values
(its keys may be set in ``[devices.model]``); ``thermal_preset = "yang-sma"`` selects a named preset of
``models.sma_thermal.PRESETS`` instead (the two-node wire + body network the rod-driven lock chain uses:
the same object).  Either way an exact zero-order-hold update over each substep, so a constant current
gives the analytic step response; STATUS reports the wire temperature.  The driver's
current loop is first order (``current_time_constant_s``); the PWM duty needed is I R / V_supply and is
capped by ``max_duty`` (the current is then limited and ``limited`` is set).  Above ``overtemp_limit``
the driver latches FAULT OVER_TEMPERATURE and switches the current off (safe state: current off).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from firmware_sim.base import Firmware
from firmware_sim.params import Table
from firmware_sim.sma_thermal_step import ThermalStep
from models.sma_thermal import PRESETS, SmaThermalParams, TwoNodeSmaThermal


@dataclass(frozen=True)
class SmaDriverModel:
    thermal: SmaThermalParams | TwoNodeSmaThermal = SmaThermalParams()
    supply_voltage_v: float = 12.0            # assumed driver supply (paper 000: driver not specified)
    current_time_constant_s: float = 1e-3     # assumed current-loop response
    pwm_frequency_hz: float = 20000.0         # assumed; informative (the mean power is what heats)
    initial_temperature_c: float | None = None  # default: ambient

    @classmethod
    def parse(cls, t: Table) -> "SmaDriverModel":
        d = SmaThermalParams()
        preset = t.text("thermal_preset", None) if "thermal_preset" in t.raw else None
        if preset is not None:
            if preset not in PRESETS:
                raise t.error("thermal_preset", f"{t.label}.thermal_preset: {preset!r} is not one of "
                                                f"{', '.join(sorted(PRESETS))}")
            clash = [f.name for f in fields(SmaThermalParams) if f.name in t.raw]
            if clash:
                raise t.error(clash[0], f"{t.label}.{clash[0]}: not with thermal_preset (the preset sets the "
                                        "thermal parameters)")
            th = PRESETS[preset]
        else:
            thermal = {}
            for f in fields(SmaThermalParams):
                thermal[f.name] = t.number(f.name, getattr(d, f.name), -50.0 if f.name == "ambient_c" else 1e-9,
                                           1e6)
            th = SmaThermalParams(**thermal)
        init = t.number("initial_temperature_c", th.ambient_c, -50.0, 600.0)
        return cls(thermal=th,
                   supply_voltage_v=t.number("supply_voltage_v", 12.0, 0.1, 100.0),
                   current_time_constant_s=t.number("current_time_constant_s", 1e-3, 1e-6, 1.0),
                   pwm_frequency_hz=t.number("pwm_frequency_hz", 20000.0, 10.0, 1e6),
                   initial_temperature_c=init)


SLEEP_MAX_S = 0.02         # longest stretch of substeps a driver with a settled current covers in one update


class SmaDriverFirmware(Firmware):
    """Event stepping: once the current loop has settled (the current equals its target exactly), the
    temperature is a linear system under a constant input, so the driver sleeps between its frames and the
    plant's reads (``catches_up``: the simulator wakes it before each plant update) and covers the substeps
    it slept through in one exact zero-order-hold update; it sleeps only while the over-temperature limit is
    out of reach within the stretch (``SLEEP_MAX_S``, the wire's fastest rise bounded from its power and
    conduction)."""

    device_class = "sma"
    is_actuator = True
    catches_up = True

    def _init_physics(self) -> None:
        m = self.model
        self.temperature_c = m.initial_temperature_c if m.initial_temperature_c is not None else m.thermal.ambient_c
        self.body_temperature_c = self.temperature_c     # two-node model only (wire + body)
        self.current_a = 0.0
        self._physics_t = -math.inf
        self._settled: tuple | None = None     # inputs under which the current stays as it is (None: moving)
        self._sleep_until = -math.inf
        self._thermal_step = ThermalStep(m.thermal)
        self._decay: dict = {}                 # substep -> exp(-dt / current_time_constant_s)

    def _reset_physics_outputs(self) -> None:
        self.setpoint_a = 0.0
        self.enabled = False
        self.limited = False
        self.duty = 0.0

    def safe_state(self) -> None:
        self.enabled = False
        self.setpoint_a = 0.0

    def check_command(self, s: dict):
        if self.above(s["current_setpoint"], self.config["max_current"]):
            return self.pid("max_current"), s["current_setpoint"]
        return None

    def apply_command(self, t: float, s: dict) -> None:
        self.enabled = bool(s["enable"])
        self.setpoint_a = float(s["current_setpoint"]) if self.enabled else 0.0

    def _inputs(self) -> tuple:
        return (self.enabled, self.setpoint_a, self.saturation_limit, self.config["max_current"],
                self.config["max_duty"])

    def physics_wake(self, t: float) -> float:
        if self._settled is not None and self._settled == self._inputs():
            return self._sleep_until
        return t

    def _heat(self, current_a: float, dt: float) -> None:
        """Exact zero-order-hold update of the temperatures over ``dt`` at a constant current (the thermal
        model's ``step_c`` / ``step_temperature_c``, bit for bit)."""
        thermal = self._thermal_step
        if thermal.thermal is not self.model.thermal:
            thermal = self._thermal_step = ThermalStep(self.model.thermal)
        self.temperature_c, self.body_temperature_c = thermal.step(self.temperature_c, self.body_temperature_c,
                                                                   current_a, dt)

    def _fastest_rise_c_s(self) -> float:
        """An upper bound of the wire's heating rate near the present state, K/s (Joule heat plus conduction
        from the hotter neighbour, that difference doubled against its change within a stretch)."""
        th = self.model.thermal
        power = self.current_a ** 2 * th.resistance_ohm
        if isinstance(th, TwoNodeSmaThermal):
            g, c, other = th.wire_body_w_k, th.wire_capacity_j_k, self.body_temperature_c
        else:
            g, c, other = th.conductance_w_k, th.heat_capacity_j_k, th.ambient_c
        return (power + 2.0 * g * abs(other - self.temperature_c)) / c

    def physics(self, t: float, dt: float) -> None:
        if self._settled is not None:
            slept = round((t - self._physics_t) / dt) - 1
            if slept > 0:
                self._heat(self.current_a, slept * dt)   # the substeps slept through: the current held
        self._physics_t = t
        self._settled = None
        current = self.current_a
        before = (current, self.duty, self.limited)
        m = self.model
        config = self.config
        supply_v = m.supply_voltage_v
        R = m.thermal.resistance_ohm
        target = self.setpoint_a if self.enabled else 0.0
        cap = config["max_duty"] * supply_v / R
        if self.saturation_limit is None:
            sat = False
        else:
            target, sat = self.saturate(target, config["max_current"])
        self.limited = limited = sat or target > cap + 1e-12
        target = min(target, cap)
        if target == 0.0 and current < 1e-6:
            current = 0.0                # the driver's output stage is off: no residual current
        else:
            decay = self._decay.get(dt)
            if decay is None:
                decay = self._decay[dt] = math.exp(-dt / m.current_time_constant_s)
            current = target + (current - target) * decay
        self.current_a = current
        self.duty = duty = min(1.0, current * R / supply_v)
        self._heat(current, dt)
        limit = config["overtemp_limit"]
        if self.temperature_c > limit:
            self.raise_fault(t, "OVER_TEMPERATURE", detail=self.pid("overtemp_limit"), value=self.temperature_c)
            self.current_a = 0.0
            self.duty = 0.0
        elif (current, duty, limited) == before:
            rise = self._fastest_rise_c_s()
            if self.temperature_c + rise * SLEEP_MAX_S < limit:
                self._settled = self._inputs()     # (the substep reads the inputs; it never writes them)
                self._sleep_until = t + SLEEP_MAX_S

    def send_status(self, t: float) -> None:
        self._queue(t, "STATUS", current=self.current_a, duty=self.duty, temperature=self.temperature_c,
                    enabled=int(self.enabled), overtemp=int(self.temperature_c > self.config["overtemp_limit"]
                                                            or self.fault_code == self.F["OVER_TEMPERATURE"]),
                    limited=int(self.limited))

    def describe(self) -> dict:
        return {**super().describe(), "current_a": self.current_a, "temperature_c": self.temperature_c,
                "body_temperature_c": self.body_temperature_c}
