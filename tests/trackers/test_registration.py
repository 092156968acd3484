"""register_tracker: the least-squares fit against closed forms, and on the simulated OptiTrack whose frame
is turned 30 deg about z and offset by (50, -20, 10) mm from the robot's base (the bench's [devices.model])."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from trackerrun import bench_variant, run_embedded, write_sequence

from host.trackers.registration import fit_similarity


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _angle_between_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(a @ b.T) - 1.0) / 2.0))))


def test_fit_recovers_an_exact_similarity_and_refuses_degenerate_points():
    rng = np.random.default_rng(3)
    base = rng.uniform(-0.1, 0.1, (6, 3))
    r = _rz(-75.0) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)     # a general proper rotation
    seen = 1.7 * base @ r.T + np.array([0.3, -0.2, 1.1])
    fit = fit_similarity(base, seen, with_scale=True)
    assert _angle_between_deg(fit.frame.rotation, r) < 1e-6
    assert np.allclose(fit.frame.offset_m, [0.3, -0.2, 1.1], atol=1e-9)
    assert fit.frame.scale == pytest.approx(1.7, rel=1e-9)
    assert np.max(fit.residuals_m) < 1e-9
    assert np.allclose(fit.frame.to_base(seen[2]), base[2], atol=1e-9)
    mirrored = base * np.array([1.0, 1.0, -1.0])          # a reflection is no rotation: the fit stays proper
    assert np.linalg.det(fit_similarity(base, mirrored).frame.rotation) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="collinear"):
        fit_similarity([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 0, 0], [1, 0, 0], [2, 0, 0]])


def test_register_tracker_recovers_the_simulated_tracker_frame(tmp_path):
    bench = bench_variant(tmp_path, drop_frame=True)       # no fixed registration: the fit is all there is
    seq = write_sequence(tmp_path, bench, """
[[steps]]
type = "register_tracker"
name = "register"
average_s = 1.0

[[steps]]
type = "measure_pose"
name = "tip-after"
average_s = 0.5
""")
    result, sim, summary, events = run_embedded(seq, tmp_path / "run")
    assert result.ok, result.reason
    reg = json.loads((tmp_path / "run" / "tracker_registration.json").read_text())
    rot = np.array(reg["tracker_from_base"]["rotation"])
    assert _angle_between_deg(rot, _rz(30.0)) < 0.5
    assert reg["angle_deg"] == pytest.approx(30.0, abs=0.5)
    assert np.allclose(reg["tracker_from_base"]["offset_m"], [0.050, -0.020, 0.010], atol=0.5e-3)
    assert len(reg["residuals_m"]) == 4 and max(reg["residuals_m"]) < 0.5e-3
    assert any(e["type"] == "tracker_registered" for e in events)
    # the tip after registration, in the base frame, against the plant's tip (the model frame)
    tip = np.array(summary["metrics"]["poses"][0]["tip_m"])
    truth = np.array(sim.devices["tracker"].markers_true[0])
    assert np.linalg.norm(tip - truth) < 3 * 0.105e-3          # within 3 sigma of the OptiTrack's noise


def test_register_tracker_from_tip_poses_against_the_model(tmp_path):
    """The robot bent through 5 poses (tendons pulled 3 mm: the tip spans +-21 mm); the model's tip at the measured
    tensions against the tracker's.  No tare: taring under the rest pose's gravity tension (0.07 N on the top
    tendon) would bias the model's rest tip by 1.8 mm."""
    bench = bench_variant(tmp_path, drop_frame=True)
    seq = write_sequence(tmp_path, bench, """
[[steps]]
type = "register_tracker"
name = "register"
using = "tip_poses"
roles = ["tendon:1", "tendon:2", "tendon:3"]
pose_setpoints_m = [0.0, 0.0, 0.0,  0.003, 0.0, 0.0,  0.0, 0.003, 0.0,  0.0, 0.0, 0.003,  0.0015, 0.0015, 0.0]
average_s = 0.3
settle_s = 0.3

[[steps]]
type = "measure_pose"
name = "tip-after"
average_s = 0.3
""")
    result, sim, summary, events = run_embedded(seq, tmp_path / "run")
    assert result.ok, result.reason
    reg = json.loads((tmp_path / "run" / "tracker_registration.json").read_text())
    assert reg["using"] == "tip_poses" and reg["poses"] == 5 and len(reg["residuals_m"]) == 5
    assert _angle_between_deg(np.array(reg["tracker_from_base"]["rotation"]), _rz(30.0)) < 0.5
    assert np.allclose(reg["tracker_from_base"]["offset_m"], [0.050, -0.020, 0.010], atol=0.5e-3)
    assert len([e for e in events if e["type"] == "registration_pose"]) == 5
    tip = np.array(summary["metrics"]["poses"][0]["tip_m"])            # at the last pose, registered
    truth = np.array(sim.devices["tracker"].markers_true[0])
    assert np.linalg.norm(tip - truth) < 3 * 0.105e-3
