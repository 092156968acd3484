"""The DAQ's and the tracker's STATUS frames against the numpy element-by-element code they replace
(``float(v[i])`` per input; ``np.all`` finiteness and range per marker), with readings in range, beyond it,
NaN and infinite, and with the sensor faults that change them (stuck, noise, NaN)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.link import link_pair
from firmware_sim.simulator import Simulator
from protocol.bench_file import parse_bench
from protocol.clock import SimClock
from protocol.tomlfile import TomlFile

BENCH = """
[bench]
name = "sensors"
robot = "none"
[[devices]]
name = "daq0"
class = "daq"
node = 0
role = "daq:0"
[[devices]]
name = "trk0"
class = "tracker"
node = 1
role = "tracker:0"
[devices.model]
marker_count = 3
noise_m = 0.0                  # readings exactly on the range limit stay there
"""


def _daq_reference(fw, t):
    v = fw.readings()
    if not np.all(np.isfinite(v)):
        fw.raise_fault(t, "SENSOR", detail=int(np.argmax(~np.isfinite(v))), value=float("nan"))
        v = fw._last
    fw._last = v
    fw._queue(t, "STATUS", **{f"ai{i}": float(v[i]) for i in range(4)})
    fw._queue(t, "STATUS2", **{f"ai{i + 4}": float(v[i + 4]) for i in range(4)})


def _tracker_reference(fw, t):
    if not fw.streaming or fw.sensor.mode == "stop":
        return
    pts = fw.markers_true + fw.rng.normal(0.0, fw.model.noise_m, fw.markers_true.shape)
    pts = fw.sensor.apply(pts, fw.rng)
    for k in range(pts.shape[0]):
        p = pts[k]
        valid = bool(np.all(np.isfinite(p)) and np.all(np.abs(p) < 3.2))
        x, y, z = (float(c) for c in p) if valid else (0.0, 0.0, 0.0)
        fw._queue(t, "STATUS", marker=k, valid=int(valid), x=x, y=y, z=z)


@pytest.fixture(scope="module")
def sim():
    sim_bus, _host_bus = link_pair("sensor-status-test")
    return Simulator(parse_bench(TomlFile.parse(BENCH, "sensors.toml")), sim_bus, SimClock(), seed=1)


def _frames(fw, send, seed: int, t: float) -> list:
    fw.outbox.clear()
    fw.rng = np.random.default_rng(seed)
    state = (fw.state, fw.fault_code, fw.sensor._stuck, getattr(fw, "_last", None))
    send(fw, t)
    frames = [(m.arbitration_id, bytes(m.data)) for m in fw.outbox]
    fw.outbox.clear()
    fw.state, fw.fault_code, fw.sensor._stuck = state[:3]
    if state[3] is not None:
        fw._last = state[3]
    return frames


def _values(rng: np.random.Generator, shape, span: float) -> np.ndarray:
    v = rng.uniform(-span, span, shape)
    special = rng.random(shape)
    v[special < 0.05] = math.nan
    v[(special >= 0.05) & (special < 0.08)] = math.inf
    v[(special >= 0.08) & (special < 0.1)] = -3.2
    v[(special >= 0.1) & (special < 0.12)] = 3.1999999
    return v


@pytest.mark.parametrize("mode", [None, "stuck", "noise", "nan"])
def test_status_frames_are_those_of_the_element_by_element_code(sim, mode):
    rng = np.random.default_rng(4)
    daq, trk = sim.devices["daq0"], sim.devices["trk0"]
    for fw in (daq, trk):
        fw.sensor.set(mode, 0.5)
    for k in range(600):
        daq.ai_true_v = _values(rng, 8, 12.0) if k % 3 else rng.uniform(-10.0, 10.0, 8)
        trk.markers_true = _values(rng, (3, 3), 3.4)
        assert _frames(daq, type(daq).send_status, k, 1.0) == _frames(daq, _daq_reference, k, 1.0)
        assert _frames(trk, type(trk).send_status, k, 1.0) == _frames(trk, _tracker_reference, k, 1.0)
