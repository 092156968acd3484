"""Paper 004 manipulator: mechanics checks, Fig. 16 after calibration, co-contraction stiffness, inverse."""
import math
from dataclasses import replace

import numpy as np
import pytest

from models.pam.calibration import (
    FIG16_TIPS_MM,
    calibrate_fig16,
    calibrate_fig16_with_gain,
    fig16_load_reduction,
    fig16_report,
    fig16_tips_mm,
)
from models.pam.inverse import inverse, inverse_for_stiffness
from models.pam.manipulator import (
    PamInputs,
    bending_angle_rad,
    muscle_forces_n,
    solve,
    tip_stiffness_n_per_m,
)
from models.pam.presets import pam_manipulator, pam_manipulator_ei_gain, pam_manipulator_uncalibrated

ROBOT = pam_manipulator()
GAIN = pam_manipulator_ei_gain()
KPA = 1e3


def test_unpressurised_weightless_arm_stays_straight():
    robot = replace(ROBOT, gravity_m_s2=(0.0, 0.0, 0.0))
    sol = solve(robot, PamInputs((0.0, 0.0, 0.0, 0.0)))
    assert sol.converged
    assert np.allclose(sol.tip_position, [0.0, 0.0, robot.length_m + robot.tip_offset_m], atol=1e-9)
    assert np.allclose(sol.internal["muscle_forces_n"], 0.0)


def test_hanging_weight_stretches_the_straight_arm():
    sol = solve(ROBOT, PamInputs((0.0, 0.0, 0.0, 0.0)))
    weight = ROBOT.mass_per_length_kg_m * 9.81 * ROBOT.length_m
    # mean axial force = end weight + half the distributed weight over EA (straight hanging rod, V7c)
    expected = ROBOT.length_m * (1 + (ROBOT.end_mass_kg * 9.81 + 0.5 * weight) / ROBOT.axial_stiffness_n)
    assert sol.internal["end_plate_position"][2] == pytest.approx(expected, rel=1e-6)


def test_planar_when_pc2_equals_pc3_and_bends_toward_pam_one():
    sol = solve(ROBOT, PamInputs((10 * KPA, 50 * KPA, 20 * KPA, 20 * KPA)))
    assert sol.converged
    assert abs(sol.tip_position[1]) < 1e-9
    assert sol.tip_position[0] > 0.1 and bending_angle_rad(sol) > 0
    lengths = sol.internal["muscle_lengths_m"]
    assert lengths[1] < lengths[0] < lengths[2] and lengths[2] == pytest.approx(lengths[3])
    # muscle forces are consistent with the deformed lengths (the named coupling)
    assert np.allclose(sol.internal["muscle_forces_n"], muscle_forces_n(ROBOT, sol.internal["pressures_pa"], lengths),
                       atol=1e-6)


def test_weightless_arm_bends_with_the_curvature_of_eq21():
    """Muscles alone: constant curvature u_y = r (Fc1 - Fc2)/EI (Eq. 21 with Fc2 = Fc3, notes §2.7)."""
    robot = replace(ROBOT, gravity_m_s2=(0.0, 0.0, 0.0), end_mass_kg=0.0)
    sol = solve(robot, PamInputs((10 * KPA, 50 * KPA, 20 * KPA, 20 * KPA)))
    F = sol.internal["muscle_forces_n"]
    ei = robot.bending_stiffness_nm2 + robot.bending_stiffness_gain_nm2_per_pa * 10 * KPA
    assert robot.rod(10 * KPA).EI_x == pytest.approx(ei)
    expected = robot.muscle_offset_m * (F[1] - F[2]) / ei
    u = sol.internal["u"]
    assert np.allclose(u[:, 1], expected, rtol=1e-6)
    assert np.allclose(u[:, [0, 2]], 0.0, atol=1e-9)
    m = sol.internal["muscle_tip_moment_nm"]
    assert m[1] == pytest.approx(robot.muscle_offset_m * (F[1] - F[2]), rel=1e-9)  # about +y: toward +x


def test_out_of_plane_bend_toward_the_stronger_pam():
    sol = solve(ROBOT, PamInputs((10 * KPA, 20 * KPA, 50 * KPA, 20 * KPA)))  # PAM II at 120 deg
    assert sol.converged
    direction = math.atan2(sol.tip_position[1], sol.tip_position[0])
    assert math.degrees(direction) == pytest.approx(120.0, abs=1.0)


@pytest.mark.parametrize("robot", [ROBOT, GAIN], ids=["preset", "ei-gain"])
def test_fig16_states_within_5_percent_of_length_after_calibration(robot):
    tips = fig16_tips_mm(robot)
    for name in ("A", "B"):
        err = np.linalg.norm(tips[name] - np.array(FIG16_TIPS_MM[name]))
        assert err < 0.05 * 600.0, (name, err)


def test_calibration_reproduces_the_presets():
    fitted, report = calibrate_fig16(pam_manipulator_uncalibrated())
    assert report["ei_nm2"] == pytest.approx(ROBOT.bending_stiffness_nm2, rel=1e-3)
    assert report["tip_offset_m"] == pytest.approx(ROBOT.tip_offset_m, rel=1e-3)
    fitted, report = calibrate_fig16_with_gain(pam_manipulator_uncalibrated())
    assert report["gain_nm2_per_pa"] == pytest.approx(GAIN.bending_stiffness_gain_nm2_per_pa, rel=1e-3)
    assert report["ei_nm2"] == pytest.approx(GAIN.bending_stiffness_nm2, rel=1e-3)
    assert report["load_reduction"][0] == pytest.approx(0.09, abs=1e-4)


@pytest.mark.parametrize("robot", [ROBOT, GAIN], ids=["preset", "ei-gain"])
def test_fig16_state_b_deflects_less_under_1kg(robot):
    rep = fig16_report(robot)
    assert abs(rep["B"]["dx_mm"]) < abs(rep["A"]["dx_mm"])
    assert abs(rep["B"]["dz_mm"]) < abs(rep["A"]["dz_mm"])
    # the load straightens the bent arm: tip moves back toward the axis and down
    assert rep["A"]["dx_mm"] < 0 and rep["A"]["dz_mm"] > 0


def test_ei_gain_variant_reproduces_fig16_reductions_and_table5_trend():
    rx, rz = fig16_load_reduction(GAIN)
    assert rx == pytest.approx(0.09, abs=0.002)       # calibrated
    assert 0.10 < rz < 0.25                            # paper 14.8 %
    # Table 5: k rises with PE at fixed contractile pressures, more at low PCI; k_z > k_x
    gains = []
    for pci in (40 * KPA, 70 * KPA):
        k = [tip_stiffness_n_per_m(GAIN, (pe, pci, 15 * KPA, 15 * KPA))[:2] for pe in (10 * KPA, 20 * KPA, 40 * KPA)]
        assert all(kz > kx for kx, kz in k)
        assert k[0][0] < k[1][0] < k[2][0] and k[0][1] < k[1][1] < k[2][1]
        gains.append(k[1][0] / k[0][0])
    assert gains[0] > gains[1]


@pytest.mark.parametrize("robot,state,levels", [
    (ROBOT, (20, 60, 20, 20), (0, 10, 20, 30, 40)),
    (GAIN, (20, 40, 20, 20), (10, 20, 30, 40)),
], ids=["preset", "ei-gain"])
def test_stiffness_at_a_fixed_tip_rises_monotonically_with_co_contraction(robot, state, levels):
    target = solve(robot, PamInputs(tuple(p * KPA for p in state))).tip_position
    kx, kz, guess = [], [], None
    for pe in levels:
        res = inverse(robot, target, pe * KPA, guess=guess)
        assert res.converged, res.message
        guess = res
        assert np.linalg.norm(res.solution.tip_position - target) < 1e-5
        k = tip_stiffness_n_per_m(robot, res.pressures_pa, guess=res.solution)
        kx.append(k[0])
        kz.append(k[1])
    assert all(b > a for a, b in zip(kx, kx[1:])), kx
    assert all(b > a for a, b in zip(kz, kz[1:])), kz


def test_frozen_forces_lose_the_co_contraction_stiffening():
    """Notes 004 §2.9: with the muscle forces frozen at the unloaded equilibrium (and no EI gain), two
    co-contraction levels holding the same tip respond to the load almost alike; the length coupling
    makes them differ."""
    robot = ROBOT
    target = solve(robot, PamInputs((20 * KPA, 60 * KPA, 20 * KPA, 20 * KPA))).tip_position
    load = PamInputs((0, 0, 0, 0), tip_force_n=(0.0, 0.0, 9.81))
    frozen_dx, coupled_dx = [], []
    for pe in (0.0, 40 * KPA):
        res = inverse(robot, target, pe)
        assert res.converged
        unloaded = res.solution
        loaded_input = PamInputs(res.pressures_pa, tip_force_n=load.tip_force_n)
        frozen = solve(robot, loaded_input, guess=unloaded, frozen_forces_n=unloaded.internal["muscle_forces_n"])
        coupled = solve(robot, loaded_input, guess=unloaded)
        assert frozen.internal["coupling"] == "frozen-forces"
        frozen_dx.append(frozen.tip_position[0] - target[0])
        coupled_dx.append(coupled.tip_position[0] - target[0])
    assert abs(frozen_dx[1] / frozen_dx[0] - 1) < 0.02
    assert abs(coupled_dx[1]) < abs(coupled_dx[0]) * 0.97
    assert abs(coupled_dx[0]) < abs(frozen_dx[0])  # the muscles' force-length slopes stiffen the arm


def test_inverse_for_stiffness_reaches_the_requested_level():
    target = solve(ROBOT, PamInputs((20 * KPA, 60 * KPA, 20 * KPA, 20 * KPA))).tip_position
    lo = tip_stiffness_n_per_m(ROBOT, inverse(ROBOT, target, 0.0).pressures_pa)[0]
    hi = tip_stiffness_n_per_m(ROBOT, inverse(ROBOT, target, 40 * KPA).pressures_pa)[0]
    want = 0.5 * (lo + hi)
    res = inverse_for_stiffness(ROBOT, target, want, axis="x", pe_range_pa=(0.0, 40 * KPA))
    assert res.converged, res.message
    assert res.stiffness_n_per_m[0] == pytest.approx(want, abs=0.05)
    assert np.linalg.norm(res.solution.tip_position - target) < 1e-5
    out = inverse_for_stiffness(ROBOT, target, 500.0, axis="x", pe_range_pa=(0.0, 40 * KPA))
    assert not out.converged and "outside" in out.message


def test_warm_start_matches_cold_solve():
    cold = solve(ROBOT, PamInputs((12 * KPA, 55 * KPA, 18 * KPA, 16 * KPA), tip_force_n=(0.5, 0.0, 2.0)))
    warm = solve(ROBOT, PamInputs((12 * KPA, 55 * KPA, 18 * KPA, 16 * KPA), tip_force_n=(0.5, 0.0, 2.0)),
                 guess=solve(ROBOT, PamInputs((12 * KPA, 54 * KPA, 18 * KPA, 16 * KPA))))
    assert cold.converged and warm.converged
    assert np.allclose(cold.tip_position, warm.tip_position, atol=1e-7)


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="contractile II pressure is 200.0 kPa"):
        solve(ROBOT, PamInputs((0.0, 10 * KPA, 200 * KPA, 0.0)))
    with pytest.raises(ValueError, match="4 values"):
        PamInputs((1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="coupling"):
        replace(ROBOT, coupling="frozen")
