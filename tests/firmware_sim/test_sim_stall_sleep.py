"""A DC drive holding its position against the load of a self-locking screw sleeps under event stepping
(its PI integrator's constant wind-up added in closed form when it wakes), and the bus carries what the
per-substep stepping (the reference: every device, every substep, the wind-up summed substep by substep)
sends: the same frames at the same times, every decoded value within one wire step, through load changes
that wake it and a command that moves it again."""
from __future__ import annotations

from pathlib import Path

from firmware_sim.motor import DcMotorFirmware
from firmware_sim.testing import EmbeddedRig, count_calls
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


def held(stepping: str) -> tuple[list, int, list]:
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=5, stepping=stepping) as rig:
        calls = count_calls([fw for fw in rig.sim.devices.values() if isinstance(fw, DcMotorFirmware)], "physics")
        rig.start()
        for d in bench.of_class("motor"):      # the Conf 1.1 displacements of paper 000: rods in tension
            sp = {1: 0.004, 2: -0.002, 3: -0.002, 4: 0.002, 5: -0.004, 6: 0.002}.get(d.node, 0.001)
            rig.command("motor", d.node, mode=1, seq=1, position_setpoint=sp)
        rig.run(2.5)                             # moved, then stalled against the rods
        drives = [fw for fw in rig.sim.devices.values() if isinstance(fw, DcMotorFirmware)]
        windup = []
        for k in range(4):                       # tip loads: new rod forces wake the drives
            rig.sim.plant.set_external_load((-0.25 * k, 0.0, 0.0))
            rig.run(0.5)
            rig.sim.plant.set_external_load((-0.25 * k, 0.0, 0.0))   # wakes them all: integrators caught up
            rig.run(0.002)
            windup.append([(fw.integral, fw.i) for fw in drives])
        rod = bench.of_class("motor")[0]
        rig.command("motor", rod.node, mode=1, seq=2, position_setpoint=0.0)
        rig.run(1.0)
        status = [(m.timestamp, m.arbitration_id, rig.codec.decode(m).signals) for m in rig.raw
                  if rig.codec.decode(m).device_class == "motor"]
        return status, calls[0], windup


def test_a_stalled_drive_sleeps_and_sends_what_per_substep_stepping_sends():
    reference, physics_every, windup_every = held("substep")
    frames, physics_event, windup_event = held("event")
    assert len(reference) > 3000
    assert [(t, i) for t, i, _ in frames] == [(t, i) for t, i, _ in reference]
    for (_, _, got), (_, _, want) in zip(frames, reference):
        for name, value in want.items():
            step = 1e-3 if name in ("current", "following_error") else 1e-6    # wire resolution or better
            assert abs(got[name] - value) <= step, (name, got[name], value)
    assert physics_event < 0.8 * physics_every     # and the held drives did sleep
    for got, want in zip(windup_event, windup_every):   # the wind-up while asleep: summed in closed form
        for (integral, i), (integral_ref, i_ref) in zip(got, want):
            assert abs(integral - integral_ref) <= 1e-12 and abs(i - i_ref) <= 1e-12


def wound_up(stepping: str) -> tuple[float, float, int, list]:
    """One drive held 0.1 um short of its target against a 20 N load the screw cannot lift: its integrator
    winds up by ~5 uA per substep for 3 s, the other drives disabled; the plant frozen (fixed load)."""
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=5, stepping=stepping) as rig:
        rig.start()
        rod = bench.of_class("motor")[0]
        fw = rig.sim.devices[rod.name]
        rig.command("motor", rod.node, mode=1, seq=1, position_setpoint=0.001)
        rig.run(0.5)
        rig.sim.plant.update = lambda t: None
        fw.x, fw.profile, fw.profile_v, fw.omega, fw.v = 0.001 - 1e-7, 0.001, 0.0, 0.0, 0.0
        fw.i = fw.integral = 0.0
        fw.external_force_n = -20.0
        calls = [0]

        def counted(t, dt, _physics=fw.physics):
            calls[0] += 1
            _physics(t, dt)
        fw.physics = counted
        rig.run(3.0)
        currents = [rig.codec.decode(m).signals["current"] for m in rig.raw
                    if m.arbitration_id == rig.codec.encode("motor", "STATUS", rod.node, position=0.0, velocity=0.0,
                                                            current=0.0).arbitration_id]
        return fw.integral, fw.i, calls[0], currents


def test_the_wind_up_of_a_sleeping_stalled_drive_is_added_in_closed_form():
    integral_ref, i_ref, calls_every, currents_ref = wound_up("substep")
    integral, i, calls, currents = wound_up("event")
    assert 0.01 < abs(integral_ref) < 0.3                 # it did wind up (and stayed stalled)
    assert abs(integral - integral_ref) <= 1e-9 * abs(integral_ref)
    assert abs(i - i_ref) <= 1e-9 * abs(i_ref)
    assert currents == currents_ref                       # the STATUS current it reported while asleep
    assert calls < 0.5 * calls_every
