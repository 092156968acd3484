"""Load-cell Kalman filter: variance against theory, NaN / stuck / outlier / saturation handling."""
from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from scipy.linalg import solve_discrete_are

from host.control.loadcell_filter import LoadcellFilter, LoadcellFilterConfig

DT = 0.01   # paper 002: NAU7802 sampled at 100 Hz


def test_random_walk_steady_variance_matches_the_closed_form():
    cfg = LoadcellFilterConfig(model="random_walk", noise_std_n=0.005, process_q=0.01)
    f = LoadcellFilter(cfg)
    rng = np.random.default_rng(0)
    for k in range(3000):
        e = f.step(k * DT, 1.0 + 0.005 * rng.standard_normal())
    qdt, r = cfg.process_q * DT, cfg.noise_std_n ** 2
    closed = (-qdt + math.sqrt(qdt * qdt + 4.0 * qdt * r)) / 2.0      # posterior P of the scalar Riccati
    assert e.std_n ** 2 == pytest.approx(closed, rel=1e-6)


def test_constant_velocity_steady_covariance_matches_the_dare():
    cfg = LoadcellFilterConfig(model="constant_velocity")
    f = LoadcellFilter(cfg)
    rng = np.random.default_rng(1)
    for k in range(3000):
        f.step(k * DT, 2.0 + cfg.noise_std_n * rng.standard_normal())
    F = np.array([[1.0, DT], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = Q_continuous_white_noise(dim=2, dt=DT, spectral_density=cfg.process_q)
    R = np.array([[cfg.noise_std_n ** 2]])
    prior = solve_discrete_are(F.T, H.T, Q, R)
    gain = prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R)
    posterior = (np.eye(2) - gain @ H) @ prior
    np.testing.assert_allclose(f.kf.P, posterior, rtol=1e-5)


def test_monte_carlo_error_variance_matches_the_filter_on_a_random_walk_force():
    cfg = LoadcellFilterConfig(model="random_walk", noise_std_n=0.005, process_q=0.02)
    rng = np.random.default_rng(2)
    errors = []
    for run in range(30):
        f = LoadcellFilter(cfg)
        force = 1.5
        for k in range(600):
            force += math.sqrt(cfg.process_q * DT) * rng.standard_normal()
            e = f.step(k * DT, force + cfg.noise_std_n * rng.standard_normal())
            if k > 300:
                errors.append(e.force_n - force)
    assert np.var(errors) == pytest.approx(e.std_n ** 2, rel=0.15)


def test_filtering_reduces_the_noise_of_a_constant_force_well_below_the_settle_band():
    f = LoadcellFilter(LoadcellFilterConfig.paper_002())
    rng = np.random.default_rng(3)
    est = [f.step(k * DT, 3.0 + 0.005 * rng.standard_normal()).force_n for k in range(2000)]
    tail = np.array(est[1000:])
    assert np.std(tail) < 0.6 * 0.005                # below the raw noise
    assert np.std(tail) <= 1.1 * f.kf.P[0, 0] ** 0.5  # and no worse than the filter claims
    assert abs(np.mean(tail) - 3.0) < 0.002          # well inside paper 002's +-0.01 N settle band


def test_nan_is_flagged_not_fused_and_the_estimate_goes_stale():
    f = LoadcellFilter(LoadcellFilterConfig(stale_s=0.1))
    assert not f.step(0.0, None).valid                 # nothing yet
    rng = np.random.default_rng(4)
    for k in range(100):
        e = f.step(k * DT, 1.0 + 0.005 * rng.standard_normal())
    assert e.valid and e.status == "ok"
    statuses, valids = [], []
    for k in range(100, 125):
        e = f.step(k * DT, float("nan"))
        statuses.append(e.status), valids.append(e.valid)
        assert math.isfinite(e.force_n) and abs(e.force_n - 1.0) < 0.02
    assert set(statuses) == {"nan"}
    assert valids[0] and not valids[-1]                 # fresh at first, stale after 0.1 s
    assert f.counts["nan"] == 25
    e = f.step(1.25, 1.0)
    assert e.valid and e.status == "ok"


def test_stuck_reading_is_flagged_and_invalid_until_it_moves():
    cfg = LoadcellFilterConfig(stuck_samples=8)
    f = LoadcellFilter(cfg)
    rng = np.random.default_rng(5)
    for k in range(50):
        f.step(k * DT, 2.0 + 0.005 * rng.standard_normal())
    statuses = [f.step((50 + k) * DT, 2.0031).status for k in range(12)]
    assert statuses[:7] == ["ok"] * 7 and statuses[7:] == ["stuck"] * 5
    assert not f.step(62 * DT, 2.0031).valid
    e = f.step(63 * DT, 2.0042)
    assert e.status == "ok" and e.valid


def test_single_spike_rejected_but_a_real_step_is_followed():
    cfg = LoadcellFilterConfig(max_outliers=5)
    f = LoadcellFilter(cfg)
    rng = np.random.default_rng(6)

    def noise():
        return 0.005 * rng.standard_normal()

    for k in range(200):
        f.step(k * DT, 1.0 + noise())
    e = f.step(200 * DT, 3.0)                              # a 2 N spike
    assert e.status == "outlier" and abs(e.force_n - 1.0) < 0.01
    e = f.step(201 * DT, 1.0 + noise())
    assert e.status == "ok" and abs(e.force_n - 1.0) < 0.01
    # a genuine 1 N step: rejected 4 times, then the filter restarts on it
    statuses = [f.step((202 + k) * DT, 2.0 + noise()).status for k in range(10)]
    assert statuses[:4] == ["outlier"] * 4 and statuses[4] == "ok"
    assert f.step(212 * DT, 2.0 + noise()).force_n == pytest.approx(2.0, abs=0.01)
    # scattered spikes never re-initialise; a run of them is a burst: invalid, estimate frozen
    statuses = []
    for k in range(20):
        e = f.step((213 + k) * DT, 2.0 + (5.0 if k % 2 else -4.0) * (1 + 0.1 * k))
        statuses.append(e.status)
        assert e.status in ("outlier", "saturated", "noisy") and abs(e.force_n - 2.0) < 0.05
    assert statuses[:cfg.burst_count - 1] == ["outlier"] * (cfg.burst_count - 1)
    assert set(statuses[cfg.burst_count - 1:]) == {"noisy"} and not e.valid


def test_a_noise_burst_is_never_fused_and_the_filter_recovers_after_it():
    """20 N std noise (clipped at full scale) on a steady 1 N: without the burst state, in-gate samples let
    through by the ageing prediction drag the constant-velocity estimate away (seen in HIL at 10.9 N)."""
    cfg = LoadcellFilterConfig.paper_002()
    f = LoadcellFilter(cfg)
    rng = np.random.default_rng(8)
    for k in range(100):
        f.step(k * DT, 1.0 + 0.005 * rng.standard_normal())
    during = [f.step((100 + k) * DT, float(np.clip(1.0 + 20.0 * rng.standard_normal(), -9.8113, 9.8113)))
              for k in range(300)]
    assert max(abs(e.force_n - 1.0) for e in during) < 0.05
    assert not any(e.valid for e in during[cfg.burst_count:])
    after = [f.step((400 + k) * DT, 1.0 + 0.005 * rng.standard_normal()) for k in range(40)]
    first_valid = next(i for i, e in enumerate(after) if e.valid)
    assert first_valid == cfg.clean_samples - 1
    assert after[-1].status == "ok" and after[-1].force_n == pytest.approx(1.0, abs=0.01)
    assert f.counts["noisy"] > 250


def test_burst_settings_are_checked():
    with pytest.raises(ValueError, match="max_outliers < burst_count <= burst_window"):
        LoadcellFilterConfig(max_outliers=5, burst_count=5)


def test_saturated_readings_are_not_fused():
    f = LoadcellFilter(LoadcellFilterConfig.paper_002())
    for k in range(50):
        f.step(k * DT, 9.0 + 0.001 * k)
    e = f.step(0.5, 9.81)
    assert e.status == "saturated" and e.force_n < 9.81


def test_bad_config_and_time_are_refused():
    with pytest.raises(ValueError, match="model must be"):
        LoadcellFilterConfig(model="ewma")
    with pytest.raises(ValueError, match="noise_std_n"):
        LoadcellFilterConfig(noise_std_n=0.0)
    f = LoadcellFilter()
    f.step(1.0, 0.1)
    with pytest.raises(ValueError, match="backwards"):
        f.step(0.5, 0.1)


@pytest.mark.parametrize("model", ["random_walk", "constant_velocity"])
def test_kept_interval_matrices_and_reciprocal_inverse_change_no_bit(model):
    # a clock in whole microseconds: a 10 ms loop alternates 0.009999/0.010001 s, with the odd other interval
    cfg = LoadcellFilterConfig(model=model, process_q=2000.0, full_scale_n=2000.0)
    fast, slow = LoadcellFilter(cfg), LoadcellFilter(cfg)
    slow._matrices.interval = slow._build_matrices     # every interval built afresh
    slow.kf.inv = np.linalg.inv
    rng = np.random.default_rng(5)
    t, force = 0.0, 10.0
    for k in range(4000):
        t = round(t + float(rng.choice([0.009999, 0.010001, 0.010001, 0.02, 0.0153])), 6)
        force += 0.01 * rng.standard_normal() + (5.0 if k % 700 == 0 else 0.0)
        reading = float(rng.choice([force + cfg.noise_std_n * rng.standard_normal(), math.nan, force + 30.0],
                                   p=[0.95, 0.025, 0.025]))
        reading = None if k % 50 == 7 else reading
        a, b = fast.step(t, reading), slow.step(t, reading)
        assert a == b and fast.kf.P.tobytes() == slow.kf.P.tobytes(), k
    assert fast.counts == slow.counts and fast.counts["ok"] > 3000
