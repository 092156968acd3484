"""A host heartbeat does not wake the sensors (``Firmware.host_heartbeat_wakes`` False) under event
stepping: they are ticked less often than when every heartbeat wakes every device, and the frames are the
same bit for bit, through host heartbeats, their loss (every operational device's watchdog fires), a
reboot and the fault's clearing."""
from __future__ import annotations

from pathlib import Path

import pytest

from firmware_sim.daq import DaqFirmware
from firmware_sim.loadcell import LoadCellFirmware
from firmware_sim.testing import EmbeddedRig, count_calls
from firmware_sim.tracker import TrackerFirmware
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]
SENSORS = (LoadCellFirmware, DaqFirmware, TrackerFirmware)


def _scripted(stepping: str) -> tuple[list, int]:
    """Frames (timestamp, id, data) of a scripted yang-sma run and the number of sensor ticks."""
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=5, stepping=stepping) as rig:
        ticks = count_calls([fw for fw in rig.sim.devices.values() if isinstance(fw, SENSORS)], "tick")
        rig.start()
        for d in bench.of_class("motor"):
            rig.command("motor", d.node, mode=1, seq=1, position_setpoint=0.001 * (-1) ** d.node)
        rig.run(0.3)
        rig.sim.plant.set_external_load((-1.0, 0.0, 0.0))
        rig.run(0.2)
        rig.nmt("RESET", target_class=rig.codec.spec.classes["loadcell"].id, target_node=0)
        rig.run(0.2)
        rig.nmt("START")
        rig.run(0.1)
        rig.heartbeat = False                    # every operational device's watchdog fires
        rig.run(0.6)
        rig.heartbeat = True
        rig.nmt("CLEAR_FAULT")
        rig.run(0.1)
        rig.nmt("START")
        rig.run(0.2)
        return [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in rig.raw], ticks[0]


def test_sensors_sleep_through_host_heartbeats_with_the_same_frames(monkeypatch):
    frames, sensor_ticks = _scripted("event")
    reference, _ = _scripted("substep")
    for cls in SENSORS:
        monkeypatch.setattr(cls, "host_heartbeat_wakes", True)
    woken_frames, woken_ticks = _scripted("event")
    assert len(reference) > 1000
    assert frames == reference
    assert woken_frames == reference
    assert sensor_ticks < woken_ticks - 100     # each heartbeat woke several of them before


@pytest.mark.parametrize("cls", SENSORS)
def test_a_sensor_declares_that_heartbeats_need_not_wake_it(cls):
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=0) as rig:
        fw = next(fw for fw in rig.sim.devices.values() if type(fw) is cls)
        assert rig.sim._heartbeat_wakes(fw) is False
        assert all(rig.sim._heartbeat_wakes(d) for d in rig.sim.devices.values() if not isinstance(d, SENSORS))


def test_a_device_with_its_own_heartbeat_handling_is_still_woken(monkeypatch):
    monkeypatch.setattr(LoadCellFirmware, "on_host_heartbeat", lambda self, t, frame: None)
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=0) as rig:
        lc = next(fw for fw in rig.sim.devices.values() if type(fw) is LoadCellFirmware)
        assert rig.sim._heartbeat_wakes(lc) is True
