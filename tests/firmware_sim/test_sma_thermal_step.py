"""The SMA driver's cached zero-order-hold update (``firmware_sim.sma_thermal_step.ThermalStep``) gives the
thermal model's own step bit for bit, for both models, on cache hits and misses alike."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from firmware_sim import sma_thermal_step
from firmware_sim.sma_thermal_step import ThermalStep
from models.sma_thermal import YANG_SMA_THERMAL, SmaThermalParams, step_temperature_c


def _bits(values) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def _inputs(seed: int, n: int):
    """Temperatures anywhere, currents and stretches mostly from a few values (as a driver sees them)."""
    rng = np.random.default_rng(seed)
    currents = [0.0, -0.0, 0.5, 1.0, 2.0, 3.7]
    stretches = [0.001, 0.002, 0.008, 0.009000000000000001, 0.02, 1.5]
    for _ in range(n):
        current = float(rng.choice(currents)) if rng.random() < 0.8 else float(rng.uniform(0.0, 3.0))
        dt = float(rng.choice(stretches)) if rng.random() < 0.8 else float(rng.uniform(1e-4, 0.05))
        yield float(rng.uniform(-20.0, 400.0)), float(rng.uniform(-20.0, 200.0)), current, dt


@pytest.mark.parametrize("cache_size", [256, 3])
def test_the_two_node_update_is_step_c_bit_for_bit(monkeypatch, cache_size):
    monkeypatch.setattr(sma_thermal_step, "CACHE_SIZE", cache_size)    # 3: the tables clear over and over
    step = ThermalStep(YANG_SMA_THERMAL)
    for wire, body, current, dt in _inputs(1, 4000):
        got = step.step(wire, body, current, dt)
        assert _bits(got) == _bits(YANG_SMA_THERMAL.step_c((wire, body), current, dt)), (wire, body, current, dt)


@pytest.mark.parametrize("params", [SmaThermalParams(), SmaThermalParams(h_w_m2k=68.2214, resistance_ohm=1.3)])
def test_the_one_node_update_is_step_temperature_c_bit_for_bit(params):
    step = ThermalStep(params)
    for wire, body, current, dt in _inputs(2, 4000):
        got = step.step(wire, body, current, dt)
        assert got[1] is body
        assert _bits(got[:1]) == _bits([step_temperature_c(params, wire, current, dt)]), (wire, current, dt)
