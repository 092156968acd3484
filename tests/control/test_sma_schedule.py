"""SMA thermal step response, boost-then-hold scheduling against the constant-current baseline."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from host.control.sma_estimator import SmaEstimatorConfig, SmaTemperatureEstimator
from host.control.sma_schedule import (
    BoostHoldSchedule,
    ConstantCurrentSchedule,
    SmaPhase,
    SmaScheduleConfig,
    cooling_time_s,
)
from models.sma_thermal import SmaThermalParams, steady_temperature_c, step_temperature_c

P = SmaThermalParams()


def test_thermal_step_response_matches_the_ode_and_eq19():
    # m c dT/dt = I^2 R - h A (T - T0), integrated numerically, against the model's exact ZOH step.
    current = 0.7
    sol = solve_ivp(lambda t, T: [(current ** 2 * P.resistance_ohm - P.conductance_w_k * (T[0] - P.ambient_c))
                                  / P.heat_capacity_j_k], (0, 400), [P.ambient_c], rtol=1e-10, atol=1e-10,
                    dense_output=True)
    temp = P.ambient_c
    for k in range(1, 401):
        temp = step_temperature_c(P, temp, current, 1.0)
        assert temp == pytest.approx(sol.sol(k)[0], abs=1e-6)
    # Eq. (19) steady values quoted in the paper-000 notes (d_s = 0.5 mm)
    assert steady_temperature_c(P, 0.5) == pytest.approx(79.6, abs=0.1)
    assert steady_temperature_c(P, 1.0) == pytest.approx(258.3, abs=0.1)


def simulate(schedule, t_end, dt=0.01, true=P, estimator=None, sensor_std=None, release_at=None, seed=0):
    """Close the loop on the true thermal model; the schedule sees the estimate (or the truth)."""
    rng = np.random.default_rng(seed)
    temp, current = true.ambient_c, 0.0
    schedule.engage(0.0)
    log = []
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        if release_at is not None and abs(t - release_at) < dt / 2:
            schedule.release(t)
        if estimator is not None:
            meas = temp + sensor_std * rng.standard_normal() if sensor_std else None
            est = estimator.step(t, current, meas)
            cmd = schedule.step(t, est.temperature_c, est.std_c)
            log.append((t, temp, est.temperature_c, cmd))
        else:
            cmd = schedule.step(t, temp)
            log.append((t, temp, temp, cmd))
        current = cmd.current_a
        temp = step_temperature_c(true, temp, current, dt)
    return log


def test_boost_hold_never_exceeds_max_and_beats_the_constant_current_baseline():
    cfg = SmaScheduleConfig()
    boost, base = BoostHoldSchedule(cfg), ConstantCurrentSchedule(cfg)
    log_b = simulate(boost, 40.0)
    log_c = simulate(base, 400.0, dt=0.05)
    assert max(r[1] for r in log_b) <= cfg.max_temperature_c
    assert max(r[1] for r in log_b) <= cfg.hold_temperature_c + 1e-9      # deadbeat aim: no overshoot
    assert max(r[1] for r in log_c) <= cfg.max_temperature_c
    assert boost.time_to_lock_s is not None and base.time_to_lock_s is not None
    assert boost.time_to_lock_s < base.time_to_lock_s
    # boost at the driver limit is the analytic fastest: tau ln((Ts - T0)/(Ts - Tlock)) at 2 A
    ts = steady_temperature_c(P, 2.0)
    fastest = P.time_constant_s * math.log((ts - P.ambient_c) / (ts - cfg.lock_temperature_c))
    assert boost.time_to_lock_s == pytest.approx(fastest, abs=0.011)
    # the baseline's Eq. 19 hold current: the analytic first-order time to the lock temperature
    th = cfg.hold_temperature_c
    assert base.time_to_lock_s == pytest.approx(
        P.time_constant_s * math.log((th - P.ambient_c) / (th - cfg.lock_temperature_c)), abs=0.051)
    # holding: settles at the hold temperature with the Eq. 19 hold current
    assert log_b[-1][1] == pytest.approx(cfg.hold_temperature_c, abs=1e-6)
    assert log_b[-1][3].current_a == pytest.approx(cfg.hold_current_a, rel=1e-6)
    assert log_b[-1][3].phase is SmaPhase.LOCKED


def test_current_and_duty_respect_the_driver_limits():
    cfg = SmaScheduleConfig(driver_max_current_a=2.0, driver_max_duty=0.5)
    log = simulate(BoostHoldSchedule(cfg), 30.0)
    assert max(r[3].current_a for r in log) == pytest.approx(2.0 * math.sqrt(0.5))
    assert all(0.0 <= r[3].duty <= 0.5 + 1e-12 and r[3].current_a <= 2.0 * math.sqrt(0.5) + 1e-12 for r in log)
    # duty at the peak current carries the same heating: duty * I_peak^2 = I_rms^2
    for r in log[:: 200]:
        assert r[3].duty * r[3].peak_current_a ** 2 == pytest.approx(r[3].current_a ** 2)


def test_with_model_error_and_estimator_max_is_respected_simulated_and_estimated():
    # The true spring has 15 % more resistance and 10 % less convection than the model.
    true = SmaThermalParams(resistance_ohm=1.15, h_w_m2k=6.3 * 0.9)
    cfg = SmaScheduleConfig(max_temperature_c=95.0, hold_temperature_c=85.0)
    est = SmaTemperatureEstimator(SmaEstimatorConfig(sensor_std_c=0.5))
    log = simulate(BoostHoldSchedule(cfg), 60.0, true=true, estimator=est, sensor_std=0.5)
    assert max(r[1] for r in log) <= cfg.max_temperature_c                # simulated
    assert max(r[2] for r in log) <= cfg.max_temperature_c                # estimated
    assert log[-1][1] == pytest.approx(85.0, abs=2.0)                      # the estimator corrects the hold


def test_sensorless_with_model_error_needs_and_gets_the_robust_ceiling():
    true = SmaThermalParams(resistance_ohm=1.15, h_w_m2k=6.3 * 0.9)     # steady rise 1.28x the model's
    naive = SmaScheduleConfig(max_temperature_c=95.0)
    log = simulate(BoostHoldSchedule(naive), 120.0, true=true, estimator=SmaTemperatureEstimator())
    assert max(r[1] for r in log) > naive.max_temperature_c       # the estimator alone cannot see a bias
    robust = SmaScheduleConfig(max_temperature_c=100.0, model_gain_uncertainty=0.3)
    log = simulate(BoostHoldSchedule(robust), 600.0, dt=0.05, true=true, estimator=SmaTemperatureEstimator())
    assert max(r[1] for r in log) <= robust.max_temperature_c     # simulated, to steady state
    assert max(r[2] for r in log) <= robust.max_temperature_c     # estimated
    assert log[-1][3].phase is SmaPhase.LOCKED


def test_uncertain_estimate_lowers_the_aim_below_the_maximum():
    cfg = SmaScheduleConfig(max_temperature_c=100.0, hold_temperature_c=95.0, sigma_margin=3.0)
    sched = BoostHoldSchedule(cfg)
    sched.engage(0.0)
    assert sched.step(0.0, 20.0, 4.0).aim_temperature_c == pytest.approx(100.0 - 12.0)
    assert sched.step(0.01, 20.0, 0.5).aim_temperature_c == pytest.approx(95.0)


def test_predicted_time_to_lock_and_to_unlock_match_the_closed_loop():
    cfg = SmaScheduleConfig()
    sched = BoostHoldSchedule(cfg)
    sched.engage(0.0)
    predicted_lock = sched.step(0.0, P.ambient_c).time_to_lock_s
    sched.reset()
    log = simulate(sched, 80.0, release_at=40.0)
    assert sched.time_to_lock_s == pytest.approx(predicted_lock, abs=0.011)
    at_release = next(r for r in log if r[0] >= 40.0)
    predicted_unlock = at_release[3].time_until_unlocked_s
    assert predicted_unlock == pytest.approx(cooling_time_s(P, at_release[1], cfg.unlock_temperature_c))
    assert sched.unlocked_at_s is not None
    assert sched.unlocked_at_s - 40.0 == pytest.approx(predicted_unlock, abs=0.011)
    # paper 000 §5.5: release takes 22-29 s; the assumed unlock temperature is meant to land there
    assert 20.0 <= predicted_unlock <= 31.0
    after = [r for r in log if r[0] > 40.0]
    assert all(r[3].current_a == 0.0 for r in after)
    assert after[0][3].phase is SmaPhase.COOLING and log[-1][3].phase is SmaPhase.OFF


def test_nan_temperature_switches_the_current_off():
    sched = BoostHoldSchedule()
    sched.engage(0.0)
    assert sched.step(0.0, 20.0).current_a > 0
    assert sched.step(0.01, float("nan")).current_a == 0.0


def test_bad_configs_are_refused():
    with pytest.raises(ValueError, match="unlock < lock <= hold < max"):
        SmaScheduleConfig(hold_temperature_c=120.0, max_temperature_c=100.0)
    with pytest.raises(ValueError, match="cannot reach"):
        SmaScheduleConfig(driver_max_current_a=0.4)
    with pytest.raises(ValueError, match="below the 80.0 degC lock"):
        SmaScheduleConfig(model_gain_uncertainty=0.5)
    with pytest.raises(ValueError, match="current must be"):
        ConstantCurrentSchedule(SmaScheduleConfig(), current_a=5.0)


def test_phase_changes_are_recorded_as_plain_events():
    import json
    sched = BoostHoldSchedule()
    simulate(sched, 80.0, release_at=40.0)
    records = [json.loads(json.dumps(p.as_event())) for p in sched.drain_phase_changes()]
    assert [(r["from"], r["to"]) for r in records] == [
        ("off", "heating"), ("heating", "locked"), ("locked", "cooling"), ("cooling", "off")]
    assert records[1]["temperature_c"] >= 80.0 and records[3]["temperature_c"] <= 70.0
