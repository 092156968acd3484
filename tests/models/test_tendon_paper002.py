"""Tendon robots: paper 002 signs and cases, the two coupling models, calibration, inverse."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.tendon import (
    base_to_paper,
    calibrate_youngs_modulus,
    inverse_tensions,
    paper002,
    paper_to_base,
    preset,
    solve_tendon,
    tip_moment,
    youngs_modulus_of,
)


@pytest.fixture(scope="module")
def robot():
    return preset("isbister-endoscope")


def tip_paper(robot, tensions):
    sol = solve_tendon(robot, tensions)
    assert sol.converged, sol.message
    return base_to_paper(sol.tip_position)


def test_preset_values_and_named_assumptions(robot):
    assert robot.rod.length == 0.24
    assert all(t.offset == 0.008 for t in robot.tendons) and len(robot.tendons) == 4
    assert youngs_modulus_of(robot) == pytest.approx(168e9)
    for key in ("diameter", "shear_modulus", "density"):
        assert "ASSUMED" in robot.assumptions[key]
    assert robot.tendon_model == "tip-moment" and robot.tip_moment_frame == "global"


def test_paper_tip_moment_is_eq10(robot):
    # m(l) = (0, L4 - L2, L1 - L3) in the paper frame, L_i = T_i h
    T = np.array([1.0, 2.0, 0.5, 3.0])
    m, follower = tip_moment(robot, T)
    h = 0.008
    assert not follower
    assert np.allclose(base_to_paper(m), [0.0, (T[3] - T[1]) * h, (T[0] - T[2]) * h], atol=1e-15)


@pytest.mark.parametrize("model", ["tip-moment", "distributed"])
def test_signs_which_tendon_lifts_lowers_moves_sideways(robot, model):
    r = robot.with_(tendon_model=model)
    rest = tip_paper(r, [0, 0, 0, 0])
    assert rest[2] < 0  # gravity sags the horizontal cantilever
    assert tip_paper(r, [0, 3, 0, 0])[2] > rest[2] + 0.05      # T2 lifts
    assert tip_paper(r, [0, 0, 0, 3])[2] < rest[2] - 0.05      # T4 lowers
    assert tip_paper(r, [3, 0, 0, 0])[1] > 0.05                # T1 moves to paper +y
    assert tip_paper(r, [0, 0, 3, 0])[1] < -0.05               # T3 mirrors it
    a, b = tip_paper(r, [1.5, 3, 0, 0]), tip_paper(r, [0, 3, 1.5, 0])
    assert np.allclose(a * [1, -1, 1], b, atol=1e-9)           # mirror about the vertical plane


def test_frames_round_trip():
    p = np.array([[0.1, 0.2, 0.3], [-1.0, 2.0, 5.0]])
    assert np.allclose(paper_to_base(base_to_paper(p)), p)
    assert np.allclose(paper_to_base([1.0, 0.0, 0.0]), [0.0, 0.0, 1.0])   # rod axis
    assert np.allclose(paper_to_base([0.0, 0.0, 1.0]), [1.0, 0.0, 0.0])   # up


def test_the_fifteen_combinations_and_table2_identities():
    cases = paper002.tension_combinations()
    assert len(cases) == 15 and len({c.tensions for c in cases}) == 15
    counts = {r: sum(c.region == r for c in cases) for r in ("In-Plane", "Semi-Out-of-Plane", "Out-of-Plane")}
    assert counts == {"In-Plane": 7, "Semi-Out-of-Plane": 4, "Out-of-Plane": 4}
    assert all(c.tensions[2] == 0.0 for c in cases)
    assert all(not (c.tensions[1] and c.tensions[3]) for c in cases)
    t2 = paper002.TABLE2_TIP_ERROR
    mean = sum(t2[r]["count"] * t2[r]["error_mm"] for r in counts) / 15
    assert mean == pytest.approx(t2["All"]["error_mm"], abs=0.02)
    assert paper002.CALIBRATION_OBJECTIVE_M / 15 * 1e3 == pytest.approx(t2["All"]["error_mm"], abs=0.01)
    for r in t2:
        assert t2[r]["error_mm"] / 240 * 100 == pytest.approx(t2[r]["percent"], abs=0.03)  # 10.9 mm is rounded


def test_global_and_follower_moments_agree_in_plane_not_out_of_plane(robot):
    fol = robot.with_(tip_moment_frame="follower")
    planar = [0, 3, 0, 0]
    assert np.linalg.norm(tip_paper(robot, planar) - tip_paper(fol, planar)) < 1e-9
    out = [3, 3, 0, 0]
    assert np.linalg.norm(tip_paper(robot, out) - tip_paper(fol, out)) > 1e-5


def test_models_agree_closely_on_the_paper_cases(robot):
    """Straight tendons: the distributed model = tip moment + tendon compression (+ gravity coupling)."""
    dist = robot.with_(tendon_model="distributed")
    for case in paper002.tension_combinations():
        d = np.linalg.norm(tip_paper(robot, case.tensions) - tip_paper(dist, case.tensions))
        assert d < 1e-3


def test_tendon_displacements_follow_bending(robot):
    for model in ("tip-moment", "distributed"):
        sol = solve_tendon(robot.with_(tendon_model=model), [0, 3, 0, 0])
        d = sol.internal["tendon_displacements_m"]
        # the pulled tendon is drawn in by about theta * h, the opposite one pays out as much
        theta = math.acos(np.clip(sol.tip_rotation[2, 2], -1, 1))
        assert d[1] == pytest.approx(theta * 0.008, rel=0.02)
        assert d[3] == pytest.approx(-theta * 0.008, rel=0.02)


def test_calibration_recovers_the_modulus_from_synthetic_tips(robot):
    """Paper 002 Sec. 3.2 procedure on synthetic data: tips made at 168 GPa plus 3 mm noise
    (the rig's repeatability floor), sweep 130-230 GPa, recover E."""
    cases = paper002.tension_combinations()
    tensions = [c.tensions for c in cases]
    rng = np.random.default_rng(2)
    true = robot
    tips = [solve_tendon(true, t).tip_position + rng.normal(0, 3e-3 / math.sqrt(3), 3) for t in tensions]
    start = robot.with_(rod=robot.rod)  # same robot, E to be found
    result = calibrate_youngs_modulus(start, tensions, tips, n_sweep=11)
    assert result.youngs_modulus == pytest.approx(168e9, rel=0.03)
    k = int(np.argmin(result.sweep_objective))
    assert 0 < k < len(result.sweep_objective) - 1  # an interior minimum of the sweep
    assert result.objective <= result.sweep_objective.min() + 1e-12
    assert result.mean_error < 5e-3


@pytest.mark.parametrize("model", ["tip-moment", "distributed"])
def test_inverse_reaches_reachable_targets_with_nonnegative_minimum_tensions(robot, model):
    r = robot.with_(tendon_model=model)
    for tensions in ([1.0, 2.0, 0.0, 0.0], [0.0, 0.0, 2.5, 1.0]):
        target = solve_tendon(r, tensions).tip_position
        res = inverse_tensions(r, target)
        assert res.success, res.message
        assert res.tip_error < 1e-6
        assert np.all(res.tensions >= 0.0)
        # minimum norm: no antagonistic co-tension
        assert res.tensions[0] * res.tensions[2] < 1e-6 and res.tensions[1] * res.tensions[3] < 1e-6
        assert np.allclose(res.tensions, tensions, atol=1e-3)


def test_inverse_reports_unreachable_targets(robot):
    res = inverse_tensions(robot, [0.0, 0.0, 0.5])  # beyond the rod's length
    assert not res.success
    assert res.tip_error > 0.2
    assert "not reached" in res.message


def test_bad_tensions_refused(robot):
    with pytest.raises(ValueError, match="only pull"):
        solve_tendon(robot, [-1, 0, 0, 0])
    with pytest.raises(ValueError, match="expected 4"):
        solve_tendon(robot, [1, 0, 0])
