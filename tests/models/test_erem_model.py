"""Paper 001 eREM arm: section properties, energy minimisation, case a, Table 4 trend, calibration, inverse."""
import math
from dataclasses import replace

import numpy as np
import pytest

from models.erem import kernel as K
from models.erem.actuator import EremSection
from models.erem.arm import EremInputs, _pack, solve, total_potential_energy
from models.erem.calibration import (
    CASE_A_PRESSURES_PA,
    TABLE4_PRESSURES_PA,
    TABLE4_SIM_MM,
    calibrate_case_a,
    calibrate_lock_stiffness,
    case_a_values,
    table4_displacements_mm,
    tip_displacement_m,
)
from models.erem.inverse import inverse
from models.erem.presets import sun_erem, sun_erem_uncalibrated

ROBOT = sun_erem()


def test_section_properties_match_table_2_and_notes():
    s = EremSection()
    assert s.i_rod_m4 == pytest.approx(3.14 * 0.5e-3 ** 4 / 4, rel=1e-3)
    assert s.i_mesh_m4 == pytest.approx(3.14 * (7e-3 ** 4 - 6.5e-3 ** 4) / 4, rel=1e-3)
    assert s.i_rubber_m4 == pytest.approx(3.14 * (6.5e-3 ** 4 - 4.5e-3 ** 4) / 4, rel=1e-6)
    assert s.chamber_area_m2 == pytest.approx(78.54e-6, rel=1e-4)
    assert s.rod_ea_n == pytest.approx(21.99e3, rel=1e-3)
    assert s.rubber_ea_n == pytest.approx(78.6, abs=0.1)
    assert s.mesh_stiffness_n_per_m(200e3, 0.2) == pytest.approx(3 * 200e3 * 0.2 / (2 * math.pi * 81))


def test_erem_force_length_pressure_relation():
    s = ROBOT.section
    free = [s.free_length_m(p) for p in (0.0, 100e3, 200e3, 300e3)]
    assert free[0] == pytest.approx(s.rest_length_m)
    assert all(b > a for a, b in zip(free, free[1:]))
    for p in (100e3, 200e3):
        l0 = s.free_length_m(p)
        assert s.axial_force_n(p, l0) == pytest.approx(0.0, abs=1e-9)
        assert s.axial_force_n(p, l0 - 1e-3) > 0 > s.axial_force_n(p, l0 + 1e-3)  # pushes when shortened
        # the locked rod adds its stiffness against the lock length
        unlocked = s.axial_force_n(p, l0 + 1e-3)
        locked = s.axial_force_n(p, l0 + 1e-3, lock_length_m=l0, lock_stiffness_n=ROBOT.lock_stiffness_n)
        assert locked - unlocked == pytest.approx(-ROBOT.lock_stiffness_n * 1e-3 / s.rest_length_m)
    assert s.axial_stiffness_n(200e3, 0.24, locked=True) - s.axial_stiffness_n(200e3, 0.24) == pytest.approx(s.rod_ea_n)


def test_gradient_is_the_derivative_of_the_energy():
    inp = EremInputs((120e3, 40e3, 90e3), locked=(True, False, True), lock_lengths_m=(0.22, 0.21, 0.215),
                     tip_force_n=(0.7, -0.3, 0.4))
    sc, ep = _pack(ROBOT, inp, [0.1, 0.05, 0.075])
    rng = np.random.default_rng(1)
    U = np.column_stack([rng.uniform(0, 0.1, 10), rng.uniform(-2, 2, 10), rng.uniform(-3, 3, 10)])
    n = 10
    R = np.empty((n + 1, 3, 3))
    p = np.empty((n + 1, 3))
    Q = np.empty((n, 3, 3))
    g = np.empty((n, 3))
    K.gradient(U, sc, ep, R, p, Q, g)
    for k, j in [(0, 0), (3, 1), (9, 2), (5, 0), (7, 1)]:
        Up, Um = U.copy(), U.copy()
        Up[k, j] += 1e-6
        Um[k, j] -= 1e-6
        fd = (K.energy(Up, sc, ep, R, p, Q) - K.energy(Um, sc, ep, R, p, Q)) / 2e-6
        assert g[k, j] == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_case_a_strains_curvature_and_tip():
    sol = solve(ROBOT, EremInputs(CASE_A_PRESSURES_PA))
    assert sol.converged
    st = sol.internal["strains"]
    assert np.allclose(st, st[0])  # uniform along the arm (paper: U_0(k) the same at every node)
    assert st[0, 1] == pytest.approx(0.202, rel=0.02)
    assert st[0, 2] == pytest.approx(0.069, rel=0.02) and st[0, 3] == pytest.approx(0.069, rel=0.02)
    kap, om = sol.internal["curvatures_rad_m"][0]
    assert kap == pytest.approx(0.0, abs=1e-9)
    assert om == pytest.approx(3.477, rel=0.02)
    # notes 001 §5: exact-arc tip (-74.35, 205.15) mm
    assert np.linalg.norm(sol.tip_position[:2] * 1e3 - [-74.35, 205.15]) < 2.0
    assert abs(sol.tip_position[2]) < 1e-12
    assert np.allclose(sol.internal["erem_lengths_m"] * 1e3, [240.4, 213.8, 213.8], atol=0.3)


def test_solution_is_a_minimum_of_total_potential_energy():
    inp = EremInputs((150e3, 60e3, 90e3), tip_force_n=(1.0, 0.0, -0.5))
    sol = solve(ROBOT, inp)
    assert sol.converged
    j0 = total_potential_energy(ROBOT, inp, sol.state)
    assert j0 == pytest.approx(sol.internal["total_potential_energy_j"])
    rng = np.random.default_rng(7)
    for _ in range(20):
        d = rng.normal(size=sol.state.size) * 1e-3
        assert total_potential_energy(ROBOT, inp, sol.state + d) > j0


def test_out_of_plane_bend_away_from_the_pressurised_erem():
    sol = solve(ROBOT, EremInputs((50e3, 200e3, 50e3)))  # eREM 2 at 120 deg in the x-z plane
    assert sol.converged
    direction = math.degrees(math.atan2(sol.tip_position[2], sol.tip_position[0]))
    assert direction == pytest.approx(120.0 - 180.0, abs=0.5)  # away from eREM 2
    assert np.argmax(sol.internal["erem_lengths_m"]) == 1


def test_equal_pressures_give_a_straight_arm_that_lengthens_with_pressure():
    lengths = []
    for p in (50e3, 150e3, 250e3):
        sol = solve(ROBOT, EremInputs((p, p, p)))
        assert abs(sol.tip_position[0]) < 1e-12 and abs(sol.tip_position[2]) < 1e-12
        lengths.append(sol.tip_position[1])
    assert lengths[0] > 0.2 and lengths[0] < lengths[1] < lengths[2]


def test_load_deflects_along_the_force_and_locking_resists():
    free = solve(ROBOT, EremInputs((100e3, 100e3, 100e3)))
    loaded = solve(ROBOT, EremInputs((100e3, 100e3, 100e3), tip_force_n=(0.0, 0.0, 1.0)))
    locked = solve(ROBOT, EremInputs((100e3, 100e3, 100e3), locked=(True,) * 3, tip_force_n=(0.0, 0.0, 1.0)))
    assert loaded.converged and locked.converged
    dz = loaded.tip_position[2] - free.tip_position[2]
    dzl = locked.tip_position[2] - free.tip_position[2]
    assert dz > 0.01 and 0 < dzl < dz


def test_table4_trend_locked_always_stiffer_and_vertical_case_least_stiff():
    """Table 4: locked stiffer in every case; case 2 (vertical arm) least stiff.  We reproduce the latter
    under the 'bend-direction' and 'tangent' readings (docs/validation/sun-erem.md: the literal fixed +x
    large-deflection reading makes case 1, which the load straightens, the softest)."""
    for reading in ("fixed-x", "bend-direction", "tangent"):
        rows = table4_displacements_mm(ROBOT, reading)
        for case, (s_unlocked, s_locked) in rows.items():
            assert s_locked < s_unlocked, (reading, case)
    for reading in ("bend-direction", "tangent"):
        rows = table4_displacements_mm(ROBOT, reading)
        assert rows[2][0] == max(r[0] for r in rows.values()), reading
        assert rows[2][1] == max(r[1] for r in rows.values()), reading
    # the calibrated row (case 2 locked) and the case-2 unlocked prediction vs the paper's simulation
    rows = table4_displacements_mm(ROBOT, "fixed-x")
    assert rows[2][1] == pytest.approx(TABLE4_SIM_MM[2][1], rel=0.01)
    assert rows[2][0] == pytest.approx(TABLE4_SIM_MM[2][0], rel=0.15)


def test_literal_eq15_lock_makes_the_arm_nearly_rigid():
    literal = replace(ROBOT, lock_stiffness_n=ROBOT.section.rod_ea_n)
    assert tip_displacement_m(literal, TABLE4_PRESSURES_PA[2], True) < 0.002  # vs 50.68 mm in Table 4


def test_calibration_reproduces_the_preset():
    fitted, report = calibrate_case_a(sun_erem_uncalibrated())
    assert report["pitch_radius_m"] == pytest.approx(ROBOT.pitch_radius_m, rel=1e-4)
    assert report["mesh_scale"] == pytest.approx(ROBOT.section.mesh_scale, rel=1e-3)
    assert report["rubber_axial_stiffness_n"] == pytest.approx(ROBOT.section.rubber_axial_stiffness_n, rel=1e-4)
    assert np.allclose(case_a_values(fitted), (0.202, 0.069, 3.477), rtol=1e-6)
    _, k = calibrate_lock_stiffness(fitted)
    assert k == pytest.approx(ROBOT.lock_stiffness_n, rel=1e-3)


def test_warm_start_reproduces_cold_solution_in_fewer_iterations():
    inp = EremInputs((180e3, 70e3, 40e3), tip_force_n=(1.0, 0.0, 0.3))
    cold = solve(ROBOT, inp)
    warm = solve(ROBOT, EremInputs((181e3, 70e3, 40e3), tip_force_n=(1.0, 0.0, 0.3)), guess=cold.state)
    assert warm.converged and warm.iterations <= cold.iterations
    assert np.linalg.norm(warm.tip_position - cold.tip_position) < 1e-3


@pytest.mark.parametrize("locked", [False, True])
def test_inverse_round_trip(locked):
    truth = EremInputs((170e3, 60e3, 110e3), tip_force_n=(0.5, 0.0, 0.0))
    target = solve(ROBOT, truth).tip_position
    if locked:
        res = inverse(ROBOT, target + [0.002, 0, 0], tip_force_n=(0.5, 0, 0), locked=True,
                      pressures_pa=truth.pressures_pa)
        assert res.lock_lengths_m is not None
    else:
        res = inverse(ROBOT, target, tip_force_n=(0.5, 0.0, 0.0))
        assert np.allclose(res.pressures_pa, truth.pressures_pa, rtol=1e-3)
    assert res.converged and res.tip_error_m < 1e-6
    assert len(res.erem_lengths_m) == 3


def test_inverse_reports_unreachable_target():
    res = inverse(ROBOT, (0.0, 0.5, 0.0))
    assert not res.converged and "not reached" in res.message


def test_bad_inputs_are_refused_with_names():
    with pytest.raises(ValueError, match="eREM 2.*400.0 kPa"):
        solve(ROBOT, EremInputs((100e3, 400e3, 0.0)))
    with pytest.raises(ValueError, match="pressures_pa needs 3"):
        EremInputs((1.0, 2.0))
    with pytest.raises(ValueError, match="lock_lengths_m must be finite and > 0"):
        EremInputs((1.0, 2.0, 3.0), locked=(True, True, True), lock_lengths_m=(0.2, -0.2, 0.2))
