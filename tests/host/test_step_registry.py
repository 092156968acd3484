"""A step type added through the registry alone (host.sequence.registry): its fields, its cross-check and its
run defined here, validated with file:line, run on the embedded simulator of the yang-sma bench (the
simulated SMA driver reports the current it was sent), and listed by ``vsbench run --steps``; and every
registered type declares its fields as a frozen dataclass."""
from __future__ import annotations

import csv
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import pytest

import host.sequence.registry as registry
from host.sequence import load_sequence
from host.sequence.registry import StepType
from host.sequence.schema import StepFields, reference, spec
from host.sequence.validate import device_param, find_device
from protocol.tomlfile import FileError

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benches" / "yang-sma.toml"


@dataclass(frozen=True, kw_only=True)
class PulseFields(StepFields):
    role: list = spec("roles", classes=("sma",), help="the SMA drivers pulsed")
    current_a: float = spec("number", unit="A", lo=0.0, hi=10.0, help="pulse current")
    duration_s: float = spec("number", 0.3, "s", 0.05, 5.0, help="pulse length")


class Pulse(StepType):
    """A toy step: a current pulse on SMA drivers, then off; the drivers' reported current is its result."""

    type = "toy_pulse"
    Fields = PulseFields

    def check(self, f: PulseFields, c):
        for r in f.role:
            limit = device_param(c.bench, find_device(c.bench, r), "max_current")
            if f.current_a > limit:
                raise c.error(f"field current_a: {f.current_a:g} A above {r}'s max_current {limit:g} A", "current_a")

    def run(self, ctx, step, f: PulseFields, bindings):
        for r in f.role:
            ctx.by_role[r].set_current(f.current_a)
        ctx.event("toy_pulse", step=step.label, current_a=f.current_a)
        yield from ctx.wait(f.duration_s)
        seen = {r: ctx.by_role[r].current_a for r in f.role}
        for r in f.role:
            ctx.by_role[r].off()
        yield from ctx.wait(0.1)
        return {"reported_current_a": seen}


@pytest.fixture
def toy_step():
    registry.register(Pulse)
    try:
        yield Pulse
    finally:
        registry.unregister(Pulse)


def _sequence(tmp_path, current: str) -> Path:
    p = tmp_path / "pulse.toml"
    p.write_text(f'[sequence]\nname = "pulse"\nbench = "{BENCH}"\n\n'
                 f'[[steps]]\ntype = "toy_pulse"\nrole = ["sma:2"]\ncurrent_a = {current}\nduration_s = 0.4\n')
    return p


def test_a_toy_step_is_validated_with_file_and_line(toy_step, tmp_path):
    p = _sequence(tmp_path, "3.0")      # the bench's drivers allow 2.5 A
    with pytest.raises(FileError) as info:
        load_sequence(p)
    assert str(info.value).startswith(f"{p}:8: step 1 (toy_pulse): field current_a: 3 A above sma:2's max_current")
    p = _sequence(tmp_path, '"a lot"')  # the field's own kind (number), checked by the validator
    with pytest.raises(FileError, match=r":8: step 1 \(toy_pulse\): field current_a: expected a number \(A\)"):
        load_sequence(p)
    p.write_text(p.read_text().replace('current_a = "a lot"', "current_a = 1.0\ncolour = 1"))
    with pytest.raises(FileError, match=r":9: .*unknown field 'colour' \(fields of toy_pulse: name, role, current_a, "
                                        r"duration_s\)"):
        load_sequence(p)


def test_a_toy_step_runs_on_the_embedded_simulator(toy_step, tmp_path):
    from host.campaign.embedded import run_embedded

    seq, bench = load_sequence(_sequence(tmp_path, "1.2"))
    out = tmp_path / "run"
    done = run_embedded(seq, bench, out, plots=False)
    assert done.result.ok, done.result.reason
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    pulse = next(e for e in events if e["type"] == "toy_pulse")
    assert pulse["current_a"] == 1.2 and pulse["step"] == "1"
    summary = json.loads((out / "summary.json").read_text())
    (record,) = summary["steps"]
    assert record["type"] == "toy_pulse"
    assert record["result"]["reported_current_a"]["sma:2"] == pytest.approx(1.2, abs=0.05)
    # the simulated driver's STATUS (recorded per cycle) shows the pulse on sma2 alone, then 0 after the step
    with open(out / "signals.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    t0, t1 = record["t_start_s"], record["t_end_s"]
    during = [float(r["sma2.current[A]"]) for r in rows if t0 + 0.2 <= float(r["t_s"]) <= t0 + 0.4]
    assert during and all(abs(i - 1.2) < 0.05 for i in during)
    assert all(float(r["sma1.current[A]"]) == 0.0 for r in rows)
    assert float(rows[-1]["sma2.current[A]"]) == 0.0 and t1 - t0 >= 0.5


def test_a_toy_step_is_in_the_step_reference(toy_step):
    text = reference()
    assert "\ntoy_pulse\n    role [required] - the SMA drivers pulsed\n" in text
    assert "    current_a (A) [required] in [0, 10] - pulse current\n" in text
    assert "    duration_s (s) [0.3] in [0.05, 5] - pulse length\n" in text


def test_an_unregistered_toy_step_is_unknown(tmp_path):
    with pytest.raises(FileError, match="unknown step type 'toy_pulse'"):
        load_sequence(_sequence(tmp_path, "1.0"))


def test_registering_needs_frozen_fields_and_a_new_key():
    @dataclass
    class Loose:                     # not frozen, not StepFields
        x: float = spec("number", 1.0)

    class Bad(StepType):
        type = "bad"
        Fields = Loose

    with pytest.raises(TypeError, match="frozen dataclass"):
        registry.register(Bad)

    class Twice(StepType):
        type = "hold"
        Fields = PulseFields

    with pytest.raises(ValueError, match="already registered"):
        registry.register(Twice)


def test_every_registered_type_declares_frozen_dataclass_fields():
    types = registry.registered()
    assert len(types) >= 19
    for step_type in types:
        fields = step_type.Fields
        assert dataclasses.is_dataclass(fields) and fields.__dataclass_params__.frozen, step_type
        assert issubclass(fields, StepFields)
        assert step_type.specs(), step_type
        instance = fields(**{name: None for name in fields.specs()})
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(instance, next(iter(fields.specs())), 1)
