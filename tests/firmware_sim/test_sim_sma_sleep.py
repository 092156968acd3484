"""An SMA driver whose current has settled sleeps under event stepping and covers the substeps it slept
through in one exact zero-order-hold update: its temperatures follow the per-substep stepping (the
reference: every device, every substep) to rounding, the bench sends the same frames at the same times,
and an over-temperature limit inside the heating trips at the same substep."""
from __future__ import annotations

from pathlib import Path

from firmware_sim.sma import SmaDriverFirmware
from firmware_sim.testing import EmbeddedRig, count_calls
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


def heating(stepping: str, overtemp_c: float | None = None) -> tuple[list, int, list]:
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=4, stepping=stepping) as rig:
        smas = [fw for fw in rig.sim.devices.values() if isinstance(fw, SmaDriverFirmware)]
        calls = count_calls(smas, "physics")
        rig.heartbeat = True
        rig.run(0.1)
        if overtemp_c is not None:
            rig.config("sma", smas[0].node, "WRITE", "overtemp_limit", overtemp_c, seq=1)
            rig.run(0.01)
        rig.nmt("START")
        rig.run(0.01)
        for k, fw in enumerate(smas):
            rig.command("sma", fw.node, current_setpoint=2.0 - 0.5 * k, enable=1)
        rig.run(2.0)
        for fw in smas:
            rig.command("sma", fw.node, current_setpoint=0.0, enable=0)
        rig.run(1.0)
        temps = [(fw.temperature_c, fw.body_temperature_c) for fw in smas]
        frames = [(m.timestamp, m.arbitration_id, rig.codec.decode(m)) for m in rig.raw]
        return frames, calls[0], temps


def _same_frames(frames: list, reference: list) -> None:
    assert [(t, i) for t, i, _ in frames] == [(t, i) for t, i, _ in reference]
    for (_, _, got), (_, _, want) in zip(frames, reference):
        for name, value in want.signals.items():
            if value != value:                           # EMCY.value NaN: no value
                assert got.signals[name] != got.signals[name]
                continue
            assert abs(got.signals[name] - value) <= 1e-6 * max(1.0, abs(value)), (want.name, name)


def test_a_settled_sma_driver_sleeps_and_heats_as_per_substep_stepping():
    reference, calls_every, temps_every = heating("substep")
    frames, calls, temps = heating("event")
    assert len(reference) > 3000
    _same_frames(frames, reference)
    for got, want in zip(temps, temps_every):
        assert abs(got[0] - want[0]) < 1e-9 and abs(got[1] - want[1]) < 1e-9
    assert max(t[0] for t in temps_every) > 40.0          # it did heat
    assert calls < 0.5 * calls_every                      # and slept


def test_an_over_temperature_inside_the_heating_trips_at_the_same_substep():
    reference, _, _ = heating("substep", overtemp_c=60.0)
    frames, _, _ = heating("event", overtemp_c=60.0)
    trips = [t for t, _, f in reference if f.kind == "EMCY" and f.signals["fault_code"] != 0
             and f.device_class == "sma"]
    assert trips, "the limit is inside the heating"
    assert [t for t, _, f in frames if f.kind == "EMCY" and f.signals["fault_code"] != 0
            and f.device_class == "sma"] == trips
    _same_frames(frames, reference)
