"""Position tracker (trakSTAR / OptiTrack-like): marker positions with Gaussian noise at the status
period, one STATUS frame per marker.  ``markers_true`` ((K, 3) m, base frame) is set by the plant."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_sim.base import Firmware
from firmware_sim.params import Table
from firmware_sim.sensorfault import SensorFault


@dataclass(frozen=True)
class TrackerModel:
    marker_count: int = 1
    noise_m: float = 0.5e-3           # assumed default; benches cite the tracker's accuracy
    stream_on_boot: bool = True       # assumed: the tracker streams once powered (COMMAND streaming=0 stops it)

    @classmethod
    def parse(cls, t: Table) -> "TrackerModel":
        return cls(marker_count=t.integer("marker_count", 1, 1, 16), noise_m=t.number("noise_m", 0.5e-3, 0.0, 0.1),
                   stream_on_boot=t.flag("stream_on_boot", True))


class TrackerFirmware(Firmware):
    device_class = "tracker"
    host_heartbeat_wakes = False     # no dynamics: its ticks act only at its status instants

    def _init_physics(self) -> None:
        self.power_on_config["marker_count"] = float(self.model.marker_count)
        self.markers_true = np.zeros((self.model.marker_count, 3))
        self.sensor = SensorFault()

    def _reset_physics_outputs(self) -> None:
        self.streaming = self.model.stream_on_boot

    def apply_command(self, t: float, s: dict) -> None:
        self.streaming = bool(s["streaming"])

    def physics_wake(self, t: float) -> float:
        return math.inf                    # no dynamics: markers are read when STATUS is due

    def send_status(self, t: float) -> None:
        if not self.streaming or self.sensor.mode == "stop":
            return
        pts = self.markers_true + self.rng.normal(0.0, self.model.noise_m, self.markers_true.shape)
        pts = self.sensor.apply(pts, self.rng)
        for k, (x, y, z) in enumerate(np.asarray(pts, dtype=float).tolist()):     # Python floats, row by row
            valid = (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
                     and abs(x) < 3.2 and abs(y) < 3.2 and abs(z) < 3.2)
            if not valid:
                x = y = z = 0.0
            self._queue(t, "STATUS", marker=k, valid=int(valid), x=x, y=y, z=z)

    def describe(self) -> dict:
        return {**super().describe(), "markers_true": self.markers_true.tolist()}
