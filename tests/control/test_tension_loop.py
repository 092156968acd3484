"""Paper-002 tension loop composed as the runner will: load cell -> Kalman filter -> switching PID."""
from __future__ import annotations

import math

import numpy as np

from host.control.loadcell_filter import LoadcellFilter, LoadcellFilterConfig
from host.control.step_metrics import step_metrics
from host.control.switching_pid import SwitchingPid, SwitchingPidConfig

NOISE = 0.005      # N, the load-cell noise assumed by LoadcellFilterConfig


def tension_step(t_end=30.0, dt=0.01, nan_burst=None, seed=0):
    """One tendon 0 -> 3 N.  Test plant: the PID output is a carriage position (1 N per unit through
    the tendon stiffness) followed with a 0.5 s lag; the load cell adds white noise."""
    rng = np.random.default_rng(seed)
    lc = LoadcellFilter(LoadcellFilterConfig.paper_002(noise_std_n=NOISE))
    pid = SwitchingPid(SwitchingPidConfig.paper_002())
    pid.set_target(3.0)
    tension, a = 0.0, math.exp(-dt / 0.5)
    u, log = 0.0, []
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        raw = tension + NOISE * rng.standard_normal()
        if nan_burst and nan_burst[0] <= t < nan_burst[1]:
            raw = float("nan")
        est = lc.step(t, raw)
        if est.valid:                        # an invalid estimate never reaches the controller
            u = pid.step(t, est.force_n).output
        log.append((t, tension, est, u))
        tension = max(0.0, u + (tension - u) * a)
    return pid, lc, log


def test_tension_step_switches_once_at_the_band_and_settles_within_the_noise():
    pid, _, log = tension_step()
    t = np.array([r[0] for r in log])
    y = np.array([r[1] for r in log])
    m = step_metrics(t, y, 3.0, start=0.0, band=0.01, tail_s=5.0)
    assert len(pid.switches) == 1 and abs(pid.switches[0].error) <= 0.2
    assert abs(m.steady_state_error) < NOISE                  # within the load-cell noise
    assert math.isfinite(m.rise_time_s) and m.overshoot_pct < 25.0
    assert math.isfinite(m.settling_time_s)                   # paper 002: "stable within +-0.01 N"


def test_a_nan_burst_freezes_the_command_and_the_loop_recovers():
    pid, lc, log = tension_step(nan_burst=(10.0, 10.5))
    during = [r for r in log if 10.11 < r[0] < 10.5]
    assert during and all(not r[2].valid for r in during)     # stale after 0.1 s of NaN
    assert len({r[3] for r in during}) == 1                    # command held, never NaN
    assert all(math.isfinite(r[3]) for r in log)
    assert lc.counts["nan"] == 50
    assert abs(np.mean([r[1] for r in log[-500:]]) - 3.0) < NOISE
