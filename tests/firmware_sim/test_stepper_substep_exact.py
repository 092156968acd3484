"""The stepper's substep (``StepperFirmware.physics``, written for speed, coasting between the steps of a
slow rate move) is bit for bit the reference arithmetic below (the substep as first written, every
substep): the same steps, lost steps, carriage position, velocity, flags and frames after every substep,
and the same fractional step wherever it is ticked, through position and velocity moves, soft limits, the
limit-switch fault, injected saturation and loads that stall it."""
from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.motor import DISABLE, LIMIT_MARGIN_M, POSITION, VELOCITY, StepperFirmware
from firmware_sim.registry import make_firmware
from protocol.bench_file import load_bench
from protocol.codec import get_codec
from protocol.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
STATE = ("mode", "target", "x", "v", "steps", "missed_steps", "at_limit", "saturated", "following_error", "state",
         "fault_code")          # and the fractional step "frac", where the event-ticked stepper is ticked


class ReferenceStepper(StepperFirmware):
    """The stepper substep in its reference form (an independent statement of the same arithmetic)."""

    def physics(self, t: float, dt: float) -> None:
        m = self.model
        self.at_limit = False
        self.v = 0.0
        if self.mode == DISABLE:
            self.frac = 0.0
            return
        rate_cap = min(m.max_step_rate_hz, self.config["max_velocity"] / m.step_m)
        rate_cap, self.saturated = self.saturate(rate_cap, m.max_step_rate_hz)
        lo, hi = self.config["position_min"], self.config["position_max"]
        pos = self.steps * m.step_m
        if self.mode == POSITION:
            want = round(self.target / m.step_m) - self.steps
            rate = math.copysign(rate_cap, want) if want else 0.0
            self.following_error = self.target - pos
        else:
            rate = max(-rate_cap, min(rate_cap, self.target / m.step_m))
            if (pos >= hi and rate > 0) or (pos <= lo and rate < 0):
                rate, self.at_limit = 0.0, True
        self.frac += rate * dt
        n = int(self.frac) if self.frac >= 0 else -int(-self.frac)
        if self.mode == POSITION:
            want = round(self.target / m.step_m) - self.steps
            n = max(-abs(want), min(abs(want), n))
            if n == want:
                self.frac = 0.0
        self.frac -= n
        stalled = abs(self.external_force_n) > m.stall_force_n and (self.external_force_n > 0) != (rate > 0)
        if n:
            self.steps += n
            if stalled:
                self.missed_steps += abs(n)        # the carriage does not follow: open loop loses steps
            else:
                self.x += n * m.step_m
        moving = rate != 0.0 and (self.mode != POSITION or round(self.target / m.step_m) != self.steps or n != 0)
        self.v = rate * m.step_m if moving and not stalled else 0.0
        self._check_limits(t)


def _bits(value):
    return ("f", struct.pack("<d", value)) if isinstance(value, float) else (type(value).__name__, value)


def _pair():
    bench = load_bench(ROOT / "benches" / "isbister-endoscope.toml")
    entry = bench.of_class("motor")[0]
    spec, codec = load_spec(), get_codec()
    fast = make_firmware(bench, entry, spec, codec, 0)
    ref = ReferenceStepper(fast.entry, spec, codec, np.random.default_rng(0), fast.model, 0.0)
    assert type(fast) is StepperFirmware
    for fw in (fast, ref):                       # limits within reach of the script's targets
        fw.config["position_min"], fw.config["position_max"] = -0.002, 0.002
    return fast, ref


def _script(rng: np.random.Generator, n: int, stall: float):
    """``n`` substeps of random (mode, target, force, saturation) held for random stretches; loads about
    the stepper's stall force ``stall``, N."""
    out = []
    while len(out) < n:
        mode = int(rng.choice([POSITION, POSITION, VELOCITY, DISABLE]))
        target = {POSITION: float(rng.choice([0.0, -0.0, rng.uniform(-0.003, 0.003), rng.uniform(-5e-6, 5e-6)])),
                  VELOCITY: float(rng.choice([0.0, rng.uniform(-0.006, 0.006), rng.uniform(-1e-4, 1e-4)])),
                  DISABLE: 0.0}[mode]
        force = float(rng.choice([0.0, rng.uniform(-2.0, 2.0) * stall, stall, -100.0]))
        saturation = None if rng.random() < 0.7 else float(rng.uniform(0.05, 1.0))
        out += [(mode, target, force, saturation)] * int(rng.choice([1, 5, 50, 400, 1500]))
    return out[:n]


def _run(drives, script, seen=None, tick_every: int = 7) -> None:
    """Substep the drives through the script: the first as event stepping ticks it (when its wake time is
    due, when its inputs change, and every ``tick_every`` substeps as a STATUS would), the others on every
    substep; after each substep all agree bit for bit (state, frames), the fractional step where the first
    was ticked (coasting, it adds the substeps it skipped when next ticked)."""
    dt, t = 0.001, 0.0
    previous = None
    wake = -math.inf
    event = drives[0]
    for step, inputs in enumerate(script):
        t += dt
        if inputs != previous:
            if seen is not None and event.state == event.S["FAULT"]:
                seen.add("fault")
            for fw in drives:
                fw.mode, fw.target, fw.external_force_n, fw.saturation_limit = inputs
                if fw.state == fw.S["FAULT"]:
                    fw.state, fw.fault_code = fw.S["OPERATIONAL"], 0
            previous = inputs
            wake = -math.inf
        ticked = t >= wake - 1e-6 or step % tick_every == 0
        if ticked:
            event.physics(t, dt)
            wake = event.physics_wake(t)
        for fw in drives[1:]:
            fw.physics(t, dt)
        keys = STATE + ("frac",) if ticked else STATE
        got = [([_bits(getattr(fw, k)) for k in keys],
                [(m.arbitration_id, bytes(m.data), m.timestamp) for m in fw.outbox]) for fw in drives]
        assert all(g == got[0] for g in got), step
        if seen is not None:
            seen.add(("mode", event.mode))
            seen |= {name for name, hit in (("at_limit", event.at_limit), ("saturated", event.saturated),
                                            ("lost steps", event.missed_steps > 0), ("moving", event.v != 0.0),
                                            ("asleep", wake == math.inf and event.mode == POSITION),
                                            ("coasting", event._coast is not None)) if hit}
        if abs(event.steps * event.model.step_m) > 0.002 + LIMIT_MARGIN_M:   # the limit switch (a fault): back
            for fw in drives:
                fw.steps, fw.x, fw.frac = 0, 0.0, 0.0
            wake = -math.inf


# to the soft limit at full speed (at_limit), then a position target beyond the limit switch (POSITION_LIMIT)
LIMITS = [(VELOCITY, 0.004, 0.0, None)] * 800 + [(POSITION, 0.003, 0.0, None)] * 1200


@pytest.mark.parametrize("seed, tick_every", [(1, 7), (2, 1), (3, 50)])
def test_the_fast_stepper_substep_is_the_reference_substep_bit_for_bit(seed, tick_every):
    drives = _pair()
    _run(drives, LIMITS + _script(np.random.default_rng(seed), 8000, drives[0].model.stall_force_n),
         tick_every=tick_every)


def test_a_slow_rate_move_coasts_between_steps_and_adds_the_same_fractions():
    """0.3 steps per substep down to 1e-3: the event-ticked stepper skips the substeps between steps."""
    drives = _pair()
    ticks = [0]
    physics = drives[0].physics

    def counted(t, dt):
        ticks[0] += 1
        physics(t, dt)
    drives[0].physics = counted
    step_m = drives[0].model.step_m
    script = [(VELOCITY, rate * step_m, 0.0, None) for rate in (300.0, -97.3, 11.0, 1.0) for _ in range(2500)]
    _run(drives, script, tick_every=10)
    assert ticks[0] < 0.2 * len(script)


def test_the_script_reaches_every_branch_of_the_substep():
    seen: set = set()
    fast, _ = _pair()
    _run([fast], LIMITS + _script(np.random.default_rng(1), 8000, fast.model.stall_force_n), seen)
    assert {("mode", m) for m in (POSITION, VELOCITY, DISABLE)} <= seen
    assert {"fault", "at_limit", "saturated", "lost steps", "moving", "asleep", "coasting"} <= seen, seen
