"""Load-cell amplifier, NAU7802-like: 24-bit ADC at ``sample_rate`` (10-320 samples/s), bridge offset,
drift, noise; firmware tare (``offset``) and calibration (``scale``, N/count).

    raw = zero_offset + F / true_scale + drift * t + noise          (counts, clipped to 24 bits)
    force = (mean of the last ``averaging`` raw samples - offset) * scale      (N, tension positive)

``true_force_n`` is set by the plant.  Safe state: measurement continues.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from firmware_sim.base import Firmware
from firmware_sim.params import Table
from firmware_sim.sensorfault import SensorFault

ADC_MAX = 2 ** 23 - 1
ADC_MIN = -(2 ** 23)
EXACT_SUM_BOUND = 2 ** 53      # integers whose magnitudes sum below this add up exactly in float64


@dataclass(frozen=True)
class LoadCellModel:
    true_scale_n_per_count: float = 1.1696e-6   # assumed: 1 kg (9.81 N) cell spanning the 24-bit range
    zero_offset_counts: float = 15000.0         # assumed bridge imbalance (what tare removes)
    noise_counts: float = 40.0                  # assumed NAU7802 noise at gain 128, 80 SPS (~50 uN)
    drift_counts_per_s: float = 0.5             # assumed thermal drift of the bridge
    tare_samples: int = 16                      # samples averaged by TARE / CALIBRATE

    @classmethod
    def parse(cls, t: Table) -> "LoadCellModel":
        d = cls()
        return cls(true_scale_n_per_count=t.number("true_scale_n_per_count", d.true_scale_n_per_count, 1e-12, 1.0),
                   zero_offset_counts=t.number("zero_offset_counts", d.zero_offset_counts, ADC_MIN, ADC_MAX),
                   noise_counts=t.number("noise_counts", d.noise_counts, 0.0, 1e6),
                   drift_counts_per_s=t.number("drift_counts_per_s", d.drift_counts_per_s, -1e6, 1e6),
                   tare_samples=t.integer("tare_samples", d.tare_samples, 1, 1024))


class LoadCellFirmware(Firmware):
    device_class = "loadcell"
    host_heartbeat_wakes = False     # ticks act only at its sample and status instants

    def _init_physics(self) -> None:
        self.true_force_n = 0.0
        self.sensor = SensorFault()
        self.samples: deque = deque(maxlen=max(64, self.model.tare_samples))

    def _reset_physics_outputs(self) -> None:
        self.samples.clear()
        self.averaging = 1
        self.next_sample_t = self.boot_t
        self.new_sample = False
        self.saturated = False
        self.force_n = 0.0

    def _sample(self, t: float) -> None:
        m = self.model
        raw = (m.zero_offset_counts + self.true_force_n / m.true_scale_n_per_count + m.drift_counts_per_s * t
               + self.rng.normal(0.0, m.noise_counts))
        if self.sensor.mode == "noise":   # noise_std is in newtons (the sensor's SI unit): scale to counts
            raw += self.rng.normal(0.0, self.sensor.noise_std / abs(m.true_scale_n_per_count))
        else:
            raw = self.sensor.apply(raw, self.rng)  # stuck / NaN act on the ADC reading itself
        if not math.isfinite(raw):
            self.raise_fault(t, "SENSOR", value=math.nan)
            return
        raw = round(raw)
        self.saturated = raw >= ADC_MAX or raw <= ADC_MIN
        self.samples.append(min(ADC_MAX, max(ADC_MIN, raw)))
        self.new_sample = True

    def physics(self, t: float, dt: float) -> None:
        period = 1.0 / self.config["sample_rate"]
        while t >= self.next_sample_t - 1e-12:
            self._sample(self.next_sample_t)
            self.next_sample_t += period

    def physics_wake(self, t: float) -> float:
        return self.next_sample_t          # the ADC acts only at its sample instants

    def _mean_raw(self, n: int) -> float:
        """Mean of the last ``n`` raw samples (``float(np.mean(...))`` of them; the offset when there are
        none).  The samples are integers (24-bit ADC counts): while the sum of their magnitudes stays below
        2**53, every partial sum numpy's float64 mean forms is exact, so its result is the correctly rounded
        quotient of the exact integer sum by the count, which Python's ``int / int`` also is."""
        samples = self.samples
        if not samples:
            return self.config["offset"]
        if n == 1:
            last = samples[-1]
            if type(last) is int:
                return float(last)      # float(np.mean([last])): one integer, rounded once
        recent = list(samples)[-n:]
        if recent and all(type(v) is int for v in recent) and \
                len(recent) * max(max(recent), -min(recent)) < EXACT_SUM_BOUND:
            return sum(recent) / len(recent)
        return float(np.mean(recent))

    def check_command(self, s: dict):
        return None

    def apply_command(self, t: float, s: dict) -> None:
        self.averaging = int(s["averaging"])
        if int(s["action"]) == 1:
            self.config["offset"] = self._mean_raw(self.model.tare_samples)

    def special_op(self, t: float, op: int, value: float):
        ops, res = self.spec.config_ops, self.spec.config_results
        if op == ops["TARE"]:
            self.config["offset"] = self._mean_raw(self.model.tare_samples)
            return res["OK"], self.config["offset"]
        delta = self._mean_raw(self.model.tare_samples) - self.config["offset"]
        p = self.cls.params["scale"]
        if delta == 0 or not (p.minimum <= value / delta <= p.maximum):
            return res["OUT_OF_RANGE"], self.config["scale"]
        self.config["scale"] = value / delta
        return res["OK"], self.config["scale"]

    def send_status(self, t: float) -> None:
        raw = self._mean_raw(self.averaging)
        self.force_n = (raw - self.config["offset"]) * self.config["scale"]
        self._queue(t, "STATUS", force=self.force_n, raw_counts=int(round(self.samples[-1])) if self.samples else 0,
                    saturated=int(self.saturated), tared=int(self.config["offset"] != 0.0),
                    stale=int(not self.new_sample or self.fault_code == self.F["SENSOR"]))
        self.new_sample = False

    def describe(self) -> dict:
        return {**super().describe(), "true_force_n": self.true_force_n, "force_n": self.force_n}
