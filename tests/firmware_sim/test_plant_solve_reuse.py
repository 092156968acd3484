"""The rod-driven plant re-solves its model only when the model's own arguments change: with the SMA
springs hot past the end of the austenite ramp (friction constant while the wires still warm), the plant
keeps its equilibrium instead of solving again, and the bench sends exactly the frames it sends when every
change of the inputs is solved."""
from __future__ import annotations

from pathlib import Path

import models.rod_driven
from firmware_sim.testing import EmbeddedRig
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


def heated(reuse: bool, monkeypatch) -> tuple[list, int]:
    solves = [0]
    real = models.rod_driven.solve

    def counted(*args, **kwargs):
        solves[0] += 1
        return real(*args, **kwargs)
    monkeypatch.setattr(models.rod_driven, "solve", counted)
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    with EmbeddedRig(bench, seed=2, stepping="event") as rig:
        plant = rig.sim.plant
        if not reuse:                         # the reference: every input change solved
            update = plant.update

            def forgetful(t):
                plant._last_model_solve = None
                update(t)
            plant.update = forgetful
        rig.start()
        for d in bench.of_class("motor"):
            rig.command("motor", d.node, mode=1, seq=1, position_setpoint=0.001 * (1 + d.node % 3))
        for d in bench.of_class("sma"):          # springs already hot: the wires cool towards 2 A's ~100 degC
            fw = rig.sim.devices[d.name]
            fw.temperature_c = fw.body_temperature_c = 110.0
            rig.command("sma", d.node, current_setpoint=2.0, enable=1)
        rig.run(3.0)
        frames = [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in rig.raw]
    return frames, solves[0]


def test_an_unchanged_model_argument_is_not_solved_again_and_the_frames_are_the_same(monkeypatch):
    reference, solves_every = heated(False, monkeypatch)
    frames, solves = heated(True, monkeypatch)
    assert len(reference) > 3000
    assert frames == reference
    assert solves < 0.8 * solves_every
