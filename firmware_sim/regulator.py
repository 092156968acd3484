"""Pneumatic pressure regulator, SMC ITV1051-like: 0-0.9 MPa, 12-bit setpoint, first-order response,
deadband, vent.  Safe state: hold the present pressure, or vent when ``safe_vent`` = 1."""
from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_sim.base import Firmware
from firmware_sim.params import Table
from firmware_sim.sensorfault import SensorFault


@dataclass(frozen=True)
class RegulatorModel:
    full_scale_pa: float = 900000.0       # ITV1051: 0.005-0.9 MPa set range (SMC catalogue class)
    resolution_bits: int = 12             # issue text: 12-bit
    time_constant_s: float = 0.1          # assumed: ITV1000-series response about 0.1 s into a small volume
    vent_time_constant_s: float = 0.05    # assumed: exhaust faster than fill
    deadband_pa: float = 1800.0           # assumed: 0.2 % of full scale (ITV sensitivity 0.2 % F.S.)
    supply_pressure_pa: float = 800000.0  # assumed shop-air supply; the output cannot exceed it
    noise_pa: float = 150.0               # assumed pressure-monitor noise (1 sigma)

    @classmethod
    def parse(cls, t: Table) -> "RegulatorModel":
        d = cls()
        return cls(full_scale_pa=t.number("full_scale_pa", d.full_scale_pa, 1e3, 1e7),
                   resolution_bits=t.integer("resolution_bits", d.resolution_bits, 4, 24),
                   time_constant_s=t.number("time_constant_s", d.time_constant_s, 1e-3, 10.0),
                   vent_time_constant_s=t.number("vent_time_constant_s", d.vent_time_constant_s, 1e-3, 10.0),
                   deadband_pa=t.number("deadband_pa", d.deadband_pa, 0.0, 1e5),
                   supply_pressure_pa=t.number("supply_pressure_pa", d.supply_pressure_pa, 1e3, 1e7),
                   noise_pa=t.number("noise_pa", d.noise_pa, 0.0, 1e5))


class RegulatorFirmware(Firmware):
    device_class = "regulator"
    is_actuator = True

    def _init_physics(self) -> None:
        self.pressure_pa = 0.0
        self.sensor = SensorFault()
        self._last_reading = 0.0

    def _reset_physics_outputs(self) -> None:
        self.setpoint_pa = 0.0
        self.venting = False
        self.holding = False
        self.saturated = False
        self.regulating = True

    def safe_state(self) -> None:
        if self.config.get("safe_vent", 0.0) >= 0.5:
            self.venting, self.holding, self.setpoint_pa = True, False, 0.0
        else:
            self.venting, self.holding, self.setpoint_pa = False, True, self._quantize(self.pressure_pa)

    def _quantize(self, p: float) -> float:
        lsb = self.model.full_scale_pa / (2 ** self.model.resolution_bits - 1)
        return round(p / lsb) * lsb

    def check_command(self, s: dict):
        if self.above(s["pressure_setpoint"], self.config["max_pressure"]):
            return self.pid("max_pressure"), s["pressure_setpoint"]
        return None

    def apply_command(self, t: float, s: dict) -> None:
        self.venting = bool(s["vent"])
        self.holding = False
        self.setpoint_pa = 0.0 if self.venting else self._quantize(float(s["pressure_setpoint"]))
        self.regulating = True

    def physics(self, t: float, dt: float) -> None:
        m = self.model
        if self.venting:
            self.pressure_pa *= math.exp(-dt / m.vent_time_constant_s)
            self.saturated = False
            return
        target = min(self.setpoint_pa, m.supply_pressure_pa)
        target, sat = self.saturate(target, m.full_scale_pa)
        self.saturated = sat or self.setpoint_pa > m.supply_pressure_pa
        err = target - self.pressure_pa
        if abs(err) > m.deadband_pa:
            self.regulating = True
        if self.regulating:
            self.pressure_pa = target - err * math.exp(-dt / m.time_constant_s)
            if abs(target - self.pressure_pa) < 0.05 * m.deadband_pa or m.deadband_pa == 0.0:
                self.regulating = m.deadband_pa == 0.0

    def physics_wake(self, t: float) -> float:
        """``inf`` while physics is a fixed point: vented to exactly 0 Pa, or holding inside the deadband."""
        if self.venting:
            return math.inf if self.pressure_pa == 0.0 and not self.saturated else t
        if self.regulating:
            return t
        target = min(self.setpoint_pa, self.model.supply_pressure_pa)
        target, sat = self.saturate(target, self.model.full_scale_pa)
        settled = abs(target - self.pressure_pa) <= self.model.deadband_pa
        return (
            math.inf if settled and self.saturated == (sat or self.setpoint_pa > self.model.supply_pressure_pa) else t
        )

    def send_status(self, t: float) -> None:
        reading = self.sensor.apply(self.pressure_pa + self.rng.normal(0.0, self.model.noise_pa), self.rng)
        if not math.isfinite(reading):
            self.raise_fault(t, "SENSOR", value=math.nan)
            reading = self._last_reading
        self._last_reading = reading
        self._queue(t, "STATUS", pressure=max(0.0, reading), pressure_setpoint=self.setpoint_pa,
                    venting=int(self.venting), saturated=int(self.saturated),
                    at_setpoint=int(abs(self.setpoint_pa - self.pressure_pa) <= max(self.model.deadband_pa, 1.0)),
                    holding=int(self.holding))

    def describe(self) -> dict:
        return {**super().describe(), "pressure_pa": self.pressure_pa}
