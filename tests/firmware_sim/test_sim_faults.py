"""Fault injection: drop rate, delay + jitter, bus silence, reboot, sensor stuck / NaN / noise, saturation."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.faults import FaultPlan
from firmware_sim.testing import EmbeddedRig
from protocol.bench_file import load_bench
from protocol.spec import load_spec
from protocol.tomlfile import FileError

ROOT = Path(__file__).resolve().parents[2]
SPEC = load_spec()
F = {n: f.code for n, f in SPEC.faults.items()}


def bench():
    return load_bench(ROOT / "benches" / "yang-sma.toml")


def count_sent(faults, seconds=1.0, seed=0):
    with EmbeddedRig(bench(), seed=seed, faults=faults) as rig:
        rig.run(seconds)
        return rig.sim.frames_sent, rig.sim.frames_dropped, rig


def test_drop_rate_loses_that_fraction_of_frames():
    sent, dropped, _ = count_sent({"drop_rate": 0.25})
    total = sent + dropped
    assert total > 1500
    assert dropped / total == pytest.approx(0.25, abs=0.03)


def test_delay_and_jitter_shift_timestamps_within_bounds():
    with EmbeddedRig(bench(), seed=0, faults={"delay_s": 0.004, "jitter_s": 0.002}) as rig:
        rig.run(1.0)
        hbs = rig.of("sma", "HEARTBEAT", 0)
    # heartbeats are due on a 0.1 s grid after boot; each arrives 4..6 ms late
    lates = [(f.timestamp - 0.05) % 0.1 for f in hbs[1:]]
    assert lates and all(0.004 - 1e-9 <= x <= 0.006 + 0.001 for x in lates)
    assert len({round(x, 4) for x in lates}) > 1          # jitter varies


def test_bus_silence_window_has_no_frames():
    with EmbeddedRig(bench(), seed=0, faults={"silence": [{"start_s": 0.3, "end_s": 0.6}]}) as rig:
        rig.run(1.0)
        times = [f.timestamp for f in rig.frames]
    assert not [t for t in times if 0.3 <= t < 0.6]
    assert [t for t in times if t < 0.3] and [t for t in times if t >= 0.6]


def test_device_reboot_at_a_time():
    with EmbeddedRig(bench(), seed=0, faults={"reboot": [{"device": "rod12", "at_s": 0.5}]}) as rig:
        rig.start()
        rig.run(0.7)
        hbs = rig.of("motor", "HEARTBEAT", 1)
        boot = [h for h in hbs if h.signals["state"] == SPEC.states["BOOT"]]
        assert [round(h.timestamp, 6) for h in boot] == [0.0, 0.5]
        assert [f for f in rig.of("motor", "EMCY", 1) if f.signals["fault_code"] == F["REBOOTED"]]
        assert rig.sim.devices["rod12"].state == SPEC.states["PREOP"]     # back to PREOP, needs START
        assert rig.sim.devices["rod11"].state == SPEC.states["OPERATIONAL"]


def test_sensor_stuck_nan_and_noise_burst():
    faults = {"sensor": [{"device": "lc11", "mode": "stuck", "start_s": 0.2},
                         {"device": "lc12", "mode": "nan", "start_s": 0.3},
                         {"device": "lc13", "mode": "noise", "start_s": 0.2, "end_s": 0.5, "noise_std": 1e5}]}
    with EmbeddedRig(bench(), seed=0, faults=faults) as rig:
        rig.start()
        rig.run(0.8)
        stuck = [f.signals["raw_counts"] for f in rig.of("loadcell", "STATUS", 0, since=0.25)]
        assert len(set(stuck)) == 1
        free = [f.signals["raw_counts"] for f in rig.of("loadcell", "STATUS", 0)]
        assert len(set(free)) > 1
        e = [f for f in rig.of("loadcell", "EMCY", 1) if f.signals["fault_code"] == F["SENSOR"]]
        assert e and e[0].timestamp >= 0.3 and math.isnan(e[0].signals["value"])
        assert rig.sim.devices["lc12"].state == SPEC.states["FAULT"]
        assert all(f.signals["stale"] == 1 for f in rig.of("loadcell", "STATUS", 1, since=0.31))
        burst = np.std([f.signals["raw_counts"] for f in rig.of("loadcell", "STATUS", 2, since=0.21)
                        if f.timestamp < 0.5])
        calm = np.std([f.signals["raw_counts"] for f in rig.of("loadcell", "STATUS", 2, since=0.55)])
        assert burst > 1e4 > 10 * calm


def test_actuator_saturation_caps_the_sma_current():
    faults = {"saturation": [{"device": "sma1", "start_s": 0.4, "end_s": 0.8, "fraction": 0.2}]}
    with EmbeddedRig(bench(), seed=0, faults=faults) as rig:
        rig.start()
        rig.command("sma", 0, current_setpoint=1.0, enable=1)
        rig.run(1.0)
        cap = 0.2 * rig.bench.device("sma1").params["max_current"]
        during = rig.of("sma", "STATUS", 0, since=0.45)
        during = [f.signals for f in during if f.timestamp < 0.8]
        assert during and all(s["current"] == pytest.approx(cap, abs=1e-3) and s["limited"] == 1 for s in during)
        assert rig.last("sma", "STATUS", 0)["current"] == pytest.approx(1.0, abs=1e-3)


def test_fault_table_errors_name_file_and_line(tmp_path):
    text = (ROOT / "benches" / "yang-sma.toml").read_text()
    bad = text.replace("[faults]", '[faults]\ndrop_rate = 0.1\n[[faults.reboot]]\ndevice = "nosuch"\nat_s = 1.0\n', 1)
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    line = bad.splitlines().index('device = "nosuch"') + 1
    with pytest.raises(FileError) as err:
        EmbeddedRig(load_bench(path))
    assert f"bad.toml:{line}:" in str(err.value) and "nosuch" in str(err.value)
    with pytest.raises(FileError, match="fraction"):
        FaultPlan.parse(__import__("firmware_sim.params", fromlist=["Table"]).Table(
            None, ("faults",), {"saturation": [{"device": "sma1", "start_s": 0.0}]}), {"sma1": "sma"})
    with pytest.raises(FileError, match="applies to"):
        EmbeddedRig(bench(), faults={"sensor": [{"device": "sma1", "mode": "nan", "start_s": 0.0}]})


def test_host_start_time_base_counts_fault_times_from_the_first_nmt_start():
    faults = {"time_base": "host_start", "reboot": [{"device": "rod12", "at_s": 0.3}],
              "silence": [{"start_s": 0.5, "end_s": 0.6}]}
    with EmbeddedRig(bench(), seed=0, faults=faults) as rig:
        rig.heartbeat = True
        rig.run(1.0)                         # no START yet: nothing fires, however long the host takes
        assert rig.sim.fault_origin is None
        assert [h.timestamp for h in rig.of("motor", "HEARTBEAT", 1)
                if h.signals["state"] == SPEC.states["BOOT"]] == [0.0]
        rig.nmt("START")
        rig.run(1.0)
        origin = rig.sim.fault_origin
        assert origin == pytest.approx(1.0, abs=0.01)
        boots = [h.timestamp for h in rig.of("motor", "HEARTBEAT", 1) if h.signals["state"] == SPEC.states["BOOT"]]
        assert boots[1:] == [pytest.approx(origin + 0.3, abs=1e-6)]
        times = [f.timestamp for f in rig.frames]
        assert not [t for t in times if origin + 0.5 <= t < origin + 0.6]
        assert [t for t in times if origin + 0.4 <= t < origin + 0.5]


def test_unknown_time_base_is_refused_naming_the_key():
    with pytest.raises(FileError, match=r"faults\.time_base: 'wall' is not one of simulator, host_start"):
        EmbeddedRig(bench(), seed=0, faults={"time_base": "wall"})
