"""eREM threshold mode switching in closed loop on a simple eREM plant (paper 001 numbers)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from host.control.erem_mode import EremMode, EremModeConfig, EremModeController

POT_RES = 0.2e-3          # paper 001: potentiometer resolution 0.2 mm
STEP = 0.003175e-3        # paper 001: linear motor mm/step


class EremPlant:
    """Test plant (assumptions of this test, not of the controller):
    - regulator: first-order, tau 0.15 s, to the commanded pressure;
    - unlocked muscle: quasi-static l_eq = l0 + g P with g = 48 mm / 0.35 MPa (paper 001 Table 1) and a
      +-2.5 mm stick band (friction: the pneumatic stage's ~3 mm positioning error), first-order lag 0.2 s;
    - locked: l = l_lock + 0.95 (motor - motor_lock) step (rod clamp slightly compliant);
    - lock servo: the locked flag follows the lock command after 0.3 s (``never_locks`` for faults);
    - potentiometer: quantised at 0.2 mm, plus optional white noise."""

    def __init__(self, l0=0.200, never_locks=False, never_unlocks=False, noise_m=0.0, seed=0):
        self.l0, self.g = l0, 0.048 / 0.35e6
        self.length, self.pressure = l0, 0.0
        self.locked, self._lock_cmd_since, self._lock_cmd = False, 0.0, False
        self.motor, self.motor_lock, self.l_lock = 0, 0, l0
        self.never_locks, self.never_unlocks = never_locks, never_unlocks
        self.noise_m, self.rng = noise_m, np.random.default_rng(seed)
        self.band = 2.5e-3

    def read(self):
        length = self.length + (self.noise_m * self.rng.standard_normal() if self.noise_m else 0.0)
        return round(length / POT_RES) * POT_RES

    def advance(self, cmd, t, dt):
        if cmd.lock != self._lock_cmd:
            self._lock_cmd, self._lock_cmd_since = cmd.lock, t
        if t - self._lock_cmd_since >= 0.3:
            if cmd.lock and not self.locked and not self.never_locks:
                self.locked, self.motor_lock, self.l_lock = True, cmd.motor_target_steps, self.length
            elif not cmd.lock and self.locked and not self.never_unlocks:
                self.locked = False
        self.pressure += (cmd.pressure_pa - self.pressure) * (1 - math.exp(-dt / 0.15))
        self.motor = cmd.motor_target_steps
        if self.locked:
            self.length = self.l_lock + 0.95 * (self.motor - self.motor_lock) * STEP
        else:
            l_eq = self.l0 + self.g * self.pressure
            gap = l_eq - self.length
            if abs(gap) > self.band:
                goal = l_eq - math.copysign(self.band, gap)
                self.length += (goal - self.length) * (1 - math.exp(-dt / 0.2))


def run(ctrl, plant, targets, dt=0.01, t_per_target=20.0):
    """Step through targets; returns per-target (final true error, lock cycles) and all commands."""
    results, cmds, t = [], [], 0.0
    for target in targets:
        ctrl.set_target(target)
        for _ in range(int(t_per_target / dt)):
            cmd = ctrl.step(t, plant.read(), plant.locked)
            cmds.append(cmd)
            plant.advance(cmd, t, dt)
            t += dt
        results.append((abs(target - plant.length), ctrl.lock_cycles, cmd))
    return results, cmds


def test_several_targets_end_within_the_potentiometer_resolution_with_one_lock_each():
    ctrl = EremModeController(EremModeConfig.paper_001())
    plant = EremPlant()
    targets = [0.2153, 0.2301, 0.2286, 0.2087, 0.2440]
    results, cmds = run(ctrl, plant, targets)
    for (err, cycles, cmd), target in zip(results, targets):
        assert cmd.mode is EremMode.HOLD and cmd.done and cmd.converged, (target, cmd)
        assert err <= POT_RES, target                          # acceptance: <= 0.2 mm
        assert err <= 0.5 * POT_RES + 0.95 * STEP + 1e-9       # quantisation-limited
        assert cycles <= 1
    # the near target (1.5 mm from the previous one) refines without a new lock cycle
    assert results[2][1] == 0
    # the motor never exceeds its rated step rate
    pos = np.array([c.motor_target_steps for c in cmds])
    assert np.max(np.abs(np.diff(pos))) <= 300 * 0.01 + 1e-9
    assert all(abs(c.motor_rate_sps) <= 300 + 1e-9 for c in cmds)
    assert all(0.0 <= c.pressure_pa <= 0.35e6 for c in cmds)


def test_mode_sequence_follows_fig6_and_far_targets_unlock():
    ctrl = EremModeController()
    plant = EremPlant()
    run(ctrl, plant, [0.215, 0.235], t_per_target=20.0)
    seq = [(tr.from_mode, tr.to_mode) for tr in ctrl.transitions]
    P, L, F, H, U = EremMode.PNEUMATIC, EremMode.LOCKING, EremMode.FINE, EremMode.HOLD, EremMode.UNLOCKING
    assert seq == [(P, L), (L, F), (F, H), (H, U), (U, P), (P, L), (L, F), (F, H)]
    assert ctrl.transitions[3].reason == "new far target"
    # LOCKING is entered at |e| <= 5 mm, never above
    lock_entries = [tr for tr in ctrl.transitions if tr.to_mode is L]
    assert all("<= threshold" in tr.reason for tr in lock_entries)


def test_pressure_is_held_from_lock_command_to_done():
    ctrl = EremModeController()
    plant = EremPlant()
    _, cmds = run(ctrl, plant, [0.222])
    locked_part = [c for c in cmds if c.mode in (EremMode.LOCKING, EremMode.FINE, EremMode.HOLD)]
    assert locked_part and len({c.pressure_pa for c in locked_part}) == 1
    assert all(c.lock for c in locked_part)


def _lock_cycles_with_noise(hysteresis_m, seed):
    cfg = EremModeConfig(hysteresis_m=hysteresis_m)
    ctrl = EremModeController(cfg)
    plant = EremPlant(noise_m=0.4e-3, seed=seed)
    plant.band = 0.0
    # beyond the pneumatic range (l0 + 48 mm at 0.35 MPa): the pneumatic stage stalls at the regulator
    # limit with |e| -> 4.95 mm, right at the threshold; the motor must do the last 4.95 mm
    results, _ = run(ctrl, plant, [0.248 + 4.95e-3], t_per_target=30.0)
    return results[0][1], results[0][0]


def test_hysteresis_prevents_mode_chatter_with_noise_near_the_threshold():
    with_h = [_lock_cycles_with_noise(1.5e-3, s) for s in range(4)]
    without = [_lock_cycles_with_noise(0.0, s) for s in range(4)]
    assert all(cycles == 1 for cycles, _ in with_h)
    assert all(err <= POT_RES for _, err in with_h)
    assert max(cycles for cycles, _ in without) > 1          # the same run chatters without hysteresis


def test_lock_timeout_faults_and_latches_until_cleared():
    cfg = EremModeConfig(lock_timeout_s=0.8)
    ctrl = EremModeController(cfg)
    plant = EremPlant(never_locks=True)
    results, cmds = run(ctrl, plant, [0.215], t_per_target=10.0)
    cmd = results[0][2]
    assert cmd.mode is EremMode.FAULT and "lock timeout" in cmd.fault
    t_lock = next(tr.t for tr in ctrl.transitions if tr.to_mode is EremMode.LOCKING)
    t_fault = next(tr.t for tr in ctrl.transitions if tr.to_mode is EremMode.FAULT)
    assert t_fault - t_lock == pytest.approx(0.8, abs=0.011)
    # latched: a new target does not leave FAULT; motor still, lock released, pressure held
    held = cmd.pressure_pa
    ctrl.set_target(0.230)
    for k in range(50):
        c = ctrl.step(10.0 + k * 0.01, plant.read(), plant.locked)
        assert c.mode is EremMode.FAULT and not c.lock and c.motor_rate_sps == 0.0 and c.pressure_pa == held
    ctrl.clear_fault()
    c = ctrl.step(10.6, plant.read(), plant.locked)
    assert c.mode is EremMode.PNEUMATIC and c.fault is None       # flag already down: straight through


def test_unlock_timeout_faults():
    ctrl = EremModeController(EremModeConfig(unlock_timeout_s=0.5))
    plant = EremPlant(never_unlocks=True)
    results, _ = run(ctrl, plant, [0.215, 0.240], t_per_target=15.0)
    assert results[1][2].mode is EremMode.FAULT and "unlock timeout" in results[1][2].fault


def test_far_fine_error_beyond_hysteresis_unlocks_and_recovers():
    ctrl = EremModeController()
    plant = EremPlant()
    run(ctrl, plant, [0.215], t_per_target=15.0)
    assert ctrl.mode is EremMode.HOLD
    plant.l_lock -= 8e-3                              # the clamp slips 8 mm
    plant.length -= 8e-3
    t = 15.0
    for k in range(2000):
        cmd = ctrl.step(t, plant.read(), plant.locked)
        plant.advance(cmd, t, 0.01)
        t += 0.01
    reasons = [tr.reason for tr in ctrl.transitions]
    assert "error beyond threshold + hysteresis while locked" in reasons
    assert cmd.mode is EremMode.HOLD and abs(0.215 - plant.length) <= POT_RES


def test_nan_length_holds_everything():
    ctrl = EremModeController(target_m=0.21)
    c1 = ctrl.step(0.0, 0.200, False)
    c2 = ctrl.step(0.01, float("nan"), False)
    assert c2.mode is c1.mode and c2.pressure_pa == c1.pressure_pa and math.isnan(c2.error_m)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="threshold_m"):
        EremModeConfig(threshold_m=0.0)
    ctrl = EremModeController()
    with pytest.raises(ValueError, match="finite"):
        ctrl.set_target(float("inf"))
    ctrl.step(1.0, 0.2, False)
    with pytest.raises(ValueError, match="backwards"):
        ctrl.step(0.5, 0.2, False)


def test_mode_transitions_are_plain_json_records():
    import json
    ctrl = EremModeController()
    run(ctrl, EremPlant(), [0.215], t_per_target=10.0)
    records = [json.loads(json.dumps(tr.as_event())) for tr in ctrl.drain_transitions()]
    assert [r["to"] for r in records] == ["locking", "fine", "hold"]
    assert ctrl.transitions == []


def test_a_lock_left_engaged_is_released_before_pneumatic_control():
    ctrl = EremModeController(target_m=0.230)
    plant = EremPlant()
    plant.locked, plant._lock_cmd = True, True        # servo still locked from a previous run
    plant.motor_lock, plant.l_lock = 0, plant.length
    cmd = ctrl.step(0.0, plant.read(), plant.locked)
    assert cmd.mode is EremMode.UNLOCKING and not cmd.lock
    results, _ = run(ctrl, plant, [0.230], t_per_target=20.0)
    assert results[0][2].mode is EremMode.HOLD and results[0][0] <= POT_RES
