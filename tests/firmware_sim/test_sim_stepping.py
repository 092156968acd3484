"""Event stepping skips only ticks that do nothing: the frames on the bus are identical, bit for bit and
timestamp for timestamp, to ticking every device on every substep (``stepping="substep"``, the reference),
through commands, external loads, configuration, a reboot, bus and sensor faults, a watchdog fault and its
clearing, on every bench."""
from __future__ import annotations

from pathlib import Path

import pytest

from firmware_sim.simulator import Simulator
from firmware_sim.testing import EmbeddedRig, count_calls
from protocol.bench_file import load_bench
from protocol.clock import SimClock

ROOT = Path(__file__).resolve().parents[2]
BENCHES = ("yang-sma", "sun-erem", "isbister-endoscope", "twin-pivot", "pam-manipulator")


def _faults(bench) -> dict:
    first_sensor = next(d.name for d in bench.devices if d.device_class in ("loadcell", "daq", "tracker"))
    return {"drop_rate": 0.01, "delay_s": 0.0005, "jitter_s": 0.001,
            "sensor": [{"device": first_sensor, "mode": "noise", "start_s": 0.2, "end_s": 0.4, "noise_std": 0.01}]}


def scripted(bench_name: str, stepping: str) -> tuple[list, int]:
    bench = load_bench(ROOT / "benches" / f"{bench_name}.toml")
    with EmbeddedRig(bench, seed=3, faults=_faults(bench), stepping=stepping) as rig:
        ticks = count_calls(rig.sim.devices.values(), "tick")
        rig.start()
        for d in bench.of_class("motor"):
            rig.command("motor", d.node, mode=1, seq=1, position_setpoint=0.001 * (1 + d.node % 3) * (-1) ** d.node)
        for d in bench.of_class("regulator"):
            rig.command("regulator", d.node, pressure_setpoint=40000.0, vent=0)
        for d in bench.of_class("sma"):
            rig.command("sma", d.node, current_setpoint=1.0, enable=1)
        for d in bench.of_class("lock"):
            rig.command("lock", d.node, lock=1)
        rig.run(0.2)
        for k in range(60):                       # a tip load moving every 2 ms: sensors see it change
            rig.sim.plant.set_external_load((0.004 * k, 0.0, -0.002 * k))
            rig.run(0.002)
        rig.sim.plant.set_external_load((0.2, 0.0, 0.0))
        first = bench.devices[0]
        rig.nmt("STOP", target_class=rig.codec.spec.classes[first.device_class].id, target_node=first.node)
        rig.config(first.device_class, first.node, "WRITE", "status_period", 0.02, seq=1)
        rig.run(0.1)
        rig.nmt("RESET", target_class=rig.codec.spec.classes[first.device_class].id, target_node=first.node)
        rig.run(0.3)
        rig.nmt("START")
        rig.heartbeat = False                       # every operational device's watchdog fires
        rig.run(0.6)
        rig.heartbeat = True
        rig.nmt("CLEAR_FAULT")
        rig.run(0.2)
        return [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in rig.raw], ticks[0]


@pytest.mark.parametrize("bench_name", BENCHES)
def test_event_stepping_sends_the_frames_of_substep_stepping(bench_name):
    reference, ticks_every = scripted(bench_name, "substep")
    frames, ticks_event = scripted(bench_name, "event")
    assert len(reference) > 300
    assert frames == reference
    assert ticks_event < 0.8 * ticks_every        # and it did skip ticks


def test_a_device_with_its_own_tick_is_ticked_every_substep(monkeypatch):
    from firmware_sim import registry
    from firmware_sim.tracker import TrackerFirmware

    calls = []

    class OwnTick(TrackerFirmware):          # e.g. a CANopen node: only the per-substep tick
        def tick(self, t, dt):
            calls.append(t)
            super().tick(t, dt)

    monkeypatch.setitem(registry.FIRMWARE, "tracker", OwnTick)
    bench = load_bench(ROOT / "benches" / "sun-erem.toml")
    with EmbeddedRig(bench, stepping="event") as rig:
        ticked = {}
        for fw in rig.sim.devices.values():
            if not isinstance(fw, OwnTick):
                ticked[fw.name] = 0

                def counted(t, dt, _tick=fw.tick, name=fw.name):
                    ticked[name] += 1
                    _tick(t, dt)
                fw.tick = counted
        assert any(isinstance(fw, OwnTick) for fw in rig.sim.devices.values())
        rig.run(0.2)
    assert len(calls) == 200                     # every 1 ms substep
    assert min(ticked.values()) < 150            # while the others sleep between their due times


def test_unknown_stepping_is_refused(monkeypatch):
    bench = load_bench(ROOT / "benches" / "sun-erem.toml")
    with pytest.raises(ValueError, match="stepping 'fast'"):
        Simulator(bench, None, SimClock(), stepping="fast")
    monkeypatch.setenv("VSBENCH_SIM_STEPPING", "fast")
    with pytest.raises(ValueError, match="VSBENCH_SIM_STEPPING"):
        Simulator(bench, None, SimClock())
