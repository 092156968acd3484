"""DAQ card, ICAN-4017-like: 8 analog inputs (ai0..ai7, STATUS + STATUS2) and 4 analog outputs.

``ai_true_v`` (8,) is set by the plant; readings add noise and are quantized by a ``resolution_bits``
converter over +/- ``input_range``.  ``ao_v`` (4,) are the outputs in force; safe state: outputs 0 V.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_sim.base import Firmware
from firmware_sim.params import Table
from firmware_sim.sensorfault import SensorFault


@dataclass(frozen=True)
class DaqModel:
    resolution_bits: int = 16      # assumed: ICAN-4017-class 16-bit converter
    noise_v: float = 1e-3          # assumed input noise, V (1 sigma)

    @classmethod
    def parse(cls, t: Table) -> "DaqModel":
        return cls(resolution_bits=t.integer("resolution_bits", 16, 8, 24), noise_v=t.number("noise_v", 1e-3, 0.0, 1.0))


class DaqFirmware(Firmware):
    device_class = "daq"
    host_heartbeat_wakes = False     # no dynamics: its ticks act only at its status instants
    is_actuator = True

    def _init_physics(self) -> None:
        self.ai_true_v = np.zeros(8)
        self.ao_v = np.zeros(4)
        self.sensor = SensorFault()
        self._last = np.zeros(8)

    def _reset_physics_outputs(self) -> None:
        self.ao_v[:] = 0.0

    def safe_state(self) -> None:
        self.ao_v[:] = 0.0

    def check_command(self, s: dict):
        rng = self.config["input_range"]
        for i in range(4):
            if abs(s[f"ao{i}"]) > rng:
                return self.pid("input_range"), s[f"ao{i}"]
        return None

    def apply_command(self, t: float, s: dict) -> None:
        for i in range(4):
            v, _ = self.saturate(float(s[f"ao{i}"]), self.config["input_range"])
            self.ao_v[i] = v

    def physics_wake(self, t: float) -> float:
        return math.inf                    # no dynamics: inputs are read when STATUS is due

    def readings(self) -> np.ndarray:
        rng = self.config["input_range"]
        lsb = 2 * rng / (2 ** self.model.resolution_bits)
        v = self.ai_true_v + self.rng.normal(0.0, self.model.noise_v, 8)
        v = self.sensor.apply(v, self.rng)
        return np.clip(np.round(v / lsb) * lsb, -rng, rng)

    def send_status(self, t: float) -> None:
        v = self.readings()
        if not np.all(np.isfinite(v)):
            self.raise_fault(t, "SENSOR", detail=int(np.argmax(~np.isfinite(v))), value=float("nan"))
            v = self._last
        self._last = v
        ai = np.asarray(v, dtype=float).tolist()       # Python floats: float(v[i]) of each input
        self._queue(t, "STATUS", ai0=ai[0], ai1=ai[1], ai2=ai[2], ai3=ai[3])
        self._queue(t, "STATUS2", ai4=ai[4], ai5=ai[5], ai6=ai[6], ai7=ai[7])

    def describe(self) -> dict:
        return {**super().describe(), "ai_true_v": self.ai_true_v.tolist(), "ao_v": self.ao_v.tolist()}
