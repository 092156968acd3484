"""Tracker smoothing: covariance against the DARE, velocity tracking, occlusion, jumps, averaging."""
from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from scipy.linalg import solve_discrete_are

from host.control.tracker_filter import MarkerAverager, TrackerFilter, TrackerFilterConfig

DT = 1.0 / 80.0      # an 80 Hz tracker frame rate (assumed; the papers give none)


def test_steady_covariance_matches_the_per_axis_dare():
    cfg = TrackerFilterConfig()
    f = TrackerFilter(2, cfg)
    rng = np.random.default_rng(0)
    base = np.array([[0.1, 0.0, 0.2], [0.0, 0.05, 0.3]])
    for k in range(2000):
        est = f.step(k * DT, base + cfg.noise_std_m * rng.standard_normal(base.shape))
    F = np.array([[1.0, DT], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = Q_continuous_white_noise(dim=2, dt=DT, spectral_density=cfg.process_q)
    R = np.array([[cfg.noise_std_m ** 2]])
    prior = solve_discrete_are(F.T, H.T, Q, R)
    posterior = prior - prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R) @ H @ prior
    assert est.std_m == pytest.approx(np.full(2, np.sqrt(posterior[0, 0])), rel=1e-5)
    assert np.all(est.valid)


def test_smoothing_reduces_noise_and_tracks_a_moving_marker_without_lag():
    cfg = TrackerFilterConfig(noise_std_m=0.5e-3)
    f = TrackerFilter(1, cfg)
    rng = np.random.default_rng(1)
    v = np.array([2e-3, -1e-3, 0.5e-3])                 # m/s, a slow robot
    errs, raw = [], []
    for k in range(3000):
        truth = np.array([0.1, 0.2, 0.3]) + v * k * DT
        z = truth + cfg.noise_std_m * rng.standard_normal(3)
        est = f.step(k * DT, z[None, :])
        if k > 1500:
            errs.append(est.positions_m[0] - truth), raw.append(z - truth)
    errs, raw = np.array(errs), np.array(raw)
    assert np.all(np.abs(errs.mean(axis=0)) < 0.1e-3)       # no velocity lag in the mean
    assert np.all(errs.std(axis=0) < 0.6 * raw.std(axis=0))
    assert np.all(errs.std(axis=0) <= 1.1 * est.std_m[0])      # no worse than the filter claims


def test_occluded_marker_is_predicted_then_invalid_then_restarted():
    cfg = TrackerFilterConfig(stale_s=0.2)
    f = TrackerFilter(2, cfg)
    p = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]])
    for k in range(100):
        f.step(k * DT, p)
    hidden = p.copy()
    hidden[1] = np.nan
    valid = [f.step((100 + k) * DT, hidden).valid.copy() for k in range(30)]
    assert all(v[0] for v in valid)                          # the visible marker is unaffected
    assert valid[0][1] and not valid[-1][1]                   # predicted, then stale after 0.2 s
    moved = p.copy()
    moved[1] += 0.05                                          # reappears 50 mm away: restart on it
    est = f.step(130 * DT, moved)
    assert est.valid[1] and est.positions_m[1] == pytest.approx(moved[1])


def test_a_marker_jump_is_rejected_while_tracking():
    f = TrackerFilter(1)
    p = np.array([[0.1, 0.2, 0.3]])
    for k in range(200):
        f.step(k * DT, p)
    est = f.step(200 * DT, p + 0.02)
    assert est.rejected[0] and est.positions_m[0] == pytest.approx(p[0], abs=1e-4)


def test_marker_averager_gives_the_mean_of_the_last_n_complete_frames():
    avg = MarkerAverager(5)
    with pytest.raises(ValueError, match="no complete frame"):
        avg.mean()
    frames = [np.full((2, 3), float(k)) for k in range(7)]
    for k, fr in enumerate(frames):
        avg.add(fr)
        if k == 3:
            bad = fr.copy()
            bad[0, 0] = np.nan
            avg.add(bad)                                      # skipped
    assert avg.ready
    np.testing.assert_allclose(avg.mean(), np.full((2, 3), np.mean([2, 3, 4, 5, 6])))


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="n_markers"):
        TrackerFilter(0)
    with pytest.raises(ValueError, match="noise_std_m"):
        TrackerFilterConfig(noise_std_m=-1.0)
    f = TrackerFilter(1)
    f.step(1.0, [[0, 0, 0]])
    with pytest.raises(ValueError, match="backwards"):
        f.step(0.5, [[0, 0, 0]])


def test_kept_interval_matrices_change_no_bit():
    # a clock in whole microseconds: a 10 ms loop alternates 0.009999/0.010001 s, with the odd other interval
    fast, slow = TrackerFilter(2), TrackerFilter(2)
    slow._matrices.interval = slow._build_matrices     # every interval built afresh
    rng = np.random.default_rng(9)
    t, truth = 0.0, np.zeros((2, 3))
    for k in range(1500):
        t = round(t + float(rng.choice([0.009999, 0.010001, 0.010001, 0.03])), 6)
        truth += 1e-4 * rng.standard_normal((2, 3))
        frame = truth + 0.5e-3 * rng.standard_normal((2, 3))
        if k % 40 == 3:
            frame[k % 2] = np.nan                          # an occluded marker
        if k % 90 == 5:
            frame[0] += 0.05                               # a jump, rejected
        a, b = fast.step(t, frame), slow.step(t, frame)
        for name in ("positions_m", "std_m", "valid", "rejected"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), (k, name)
