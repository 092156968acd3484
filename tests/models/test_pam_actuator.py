"""PAM actuator models vs the closed-form values of notes 004 (V1-V5) and the standard forms."""
import math

import numpy as np
import pytest

from models.pam.bladder import bladder_force_n, mooney_rivlin_energy_pa, mooney_rivlin_slope_pa
from models.pam.braid import (
    NEUTRAL_BRAID_ANGLE_RAD,
    braid_angle_rad,
    chou_hannaford_thick_force_n,
    diameter_ratio,
    ideal_force_n,
    max_contraction,
    tondu_lopez_force_n,
)
from models.pam.correction import FittedCorrection, activation_pressure_pa, correction_force_n, fit_correction
from models.pam.muscle import PamMuscle, contractile_reference_muscle

TH0 = math.radians(35.0)
D0 = 0.030
KPA = 1e3
C = FittedCorrection()


def fr(p_kpa, xi):
    return correction_force_n(p_kpa * KPA, xi, *C.a, *C.b)


def test_braid_kinematics_v1():
    assert math.degrees(braid_angle_rad(TH0, 0.1)) == pytest.approx(42.503, abs=1e-3)
    assert math.degrees(braid_angle_rad(TH0, 0.2)) == pytest.approx(49.056, abs=1e-3)
    assert diameter_ratio(TH0, 0.1) == pytest.approx(1.1779, abs=1e-4)
    assert diameter_ratio(TH0, 0.2) == pytest.approx(1.3169, abs=1e-4)
    assert math.degrees(NEUTRAL_BRAID_ANGLE_RAD) == pytest.approx(54 + 44 / 60, abs=0.01)


@pytest.mark.parametrize("xi,force", [(0.0, 217.66), (0.05, 175.49), (0.10, 135.48), (0.15, 97.63), (0.20, 61.95)])
def test_ideal_force_at_100_kpa_v2(xi, force):
    assert ideal_force_n(100 * KPA, xi, D0, TH0) == pytest.approx(force, abs=0.01)


def test_ideal_force_linear_in_pressure_and_zero_at_max_contraction():
    assert ideal_force_n(250 * KPA, 0.1, D0, TH0) == pytest.approx(2.5 * ideal_force_n(100 * KPA, 0.1, D0, TH0))
    xmax = max_contraction(TH0)
    assert xmax == pytest.approx(0.2952, abs=1e-4)
    assert ideal_force_n(100 * KPA, xmax, D0, TH0) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("xi,pa_kpa", [(0.0, 4.754), (0.1, 10.503), (0.2, 16.252)])
def test_activation_pressure_v3(xi, pa_kpa):
    assert activation_pressure_pa(xi, C.k1_kpa, C.k2_kpa) == pytest.approx(pa_kpa * KPA, abs=1e-6)


def test_force_is_zero_below_activation_pressure():
    m = contractile_reference_muscle()
    length = 0.6 * (1 - 0.1)  # xi = 0.1, p_a = 10.503 kPa
    assert m.force_n(10.4 * KPA, length) == 0.0
    assert m.force_n(0.0, length) == 0.0
    assert m.force_n(-5 * KPA, length) == 0.0


@pytest.mark.parametrize("p_kpa,xi,value", [(100, 0.0, 44.37), (100, 0.1, 90.85), (50, 0.05, 37.90), (20, 0.2, 1.52)])
def test_fitted_correction_v4(p_kpa, xi, value):
    assert fr(p_kpa, xi) == pytest.approx(value, abs=0.01)


def test_pressure_slope_cancels_near_xi_0148():
    """Notes 004 §2.5: d(f_ideal - f_r)/dp (N/kPa) is 1.860, 0.963, 0.339 at xi = 0, .05, .1, zero near .148."""
    def slope(xi):
        return (ideal_force_n(1 * KPA, xi, D0, TH0) - ideal_force_n(0.0, xi, D0, TH0)) - (fr(1, xi) - fr(0, xi))
    assert slope(0.0) == pytest.approx(1.860, abs=1e-3)
    assert slope(0.05) == pytest.approx(0.963, abs=1e-3)
    assert slope(0.10) == pytest.approx(0.339, abs=1e-3)
    xs = np.linspace(0.12, 0.18, 6001)
    root = xs[np.argmin([abs(slope(x)) for x in xs])]
    assert root == pytest.approx(0.148, abs=0.002)


def test_mooney_rivlin_v5_values_and_analytic_slope():
    c10, c01 = 610e3, -22e3
    assert mooney_rivlin_energy_pa(0.9, TH0, c10, c01) == pytest.approx(51.50e3, abs=10)
    for xi, slope_kpa in ((0.05, -550.6), (0.1, -882.6), (0.2, -1307.5)):
        assert mooney_rivlin_slope_pa(1 - xi, TH0, c10, c01) == pytest.approx(slope_kpa * KPA, abs=100)
    for lam in (0.8, 0.95, 1.0, 1.07):
        h = 1e-6
        fd = (mooney_rivlin_energy_pa(lam + h, TH0, c10, c01) - mooney_rivlin_energy_pa(lam - h, TH0, c10, c01)) / (
            2 * h
        )
        assert mooney_rivlin_slope_pa(lam, TH0, c10, c01) == pytest.approx(fd, rel=1e-6, abs=1e-3)


def test_bladder_force_sign_and_zero_at_rest():
    wall = 1e-3
    area = math.pi * (0.015 ** 2 - 0.014 ** 2)
    assert bladder_force_n(0.0, D0, TH0, wall, 610e3, -22e3) == pytest.approx(0.0, abs=1e-9)
    assert bladder_force_n(0.1, D0, TH0, wall, 610e3, -22e3) == pytest.approx(area * 882.64e3, rel=1e-4)
    assert bladder_force_n(-0.05, D0, TH0, wall, 610e3, -22e3) < 0  # beyond rest the bladder pulls back


def test_standard_forms_reduce_to_eq4():
    for xi in (0.0, 0.1, -0.05):
        ideal = ideal_force_n(80 * KPA, xi, D0, TH0)
        assert chou_hannaford_thick_force_n(80 * KPA, xi, D0, TH0, 0.0) == pytest.approx(ideal)
        assert tondu_lopez_force_n(80 * KPA, xi, D0, TH0, 1.0) == pytest.approx(ideal)
    k = 1.25
    a, b = 3 / math.tan(TH0) ** 2, 1 / math.sin(TH0) ** 2
    assert tondu_lopez_force_n(80 * KPA, (1 - math.sqrt(b / a)) / k, D0, TH0, k) == pytest.approx(0.0, abs=1e-9)
    # wall thickness lowers the force of a contractile muscle (theta0 < 45 deg makes 2 sin - 1/sin < 0)
    assert chou_hannaford_thick_force_n(80 * KPA, 0.1, D0, TH0, 1e-3) < ideal_force_n(80 * KPA, 0.1, D0, TH0)


def test_full_paper_force_equals_sum_of_terms():
    m = contractile_reference_muscle(bladder_thickness_m=0.5e-3)
    xi, p = 0.05, 60 * KPA
    expected = ideal_force_n(p, xi, D0, TH0) - bladder_force_n(xi, D0, TH0, 0.5e-3, 610e3, -22e3) - fr(60, xi)
    assert m.force_n(p, 0.6 * (1 - xi)) == pytest.approx(expected)
    assert m.force_slope_n_per_m(p, 0.6 * (1 - xi)) > 0  # contracting (shorter) lowers the pull


def test_extensor_pushes_and_stalls_at_max_extension():
    th = math.radians(70.0)
    ext = PamMuscle(0.6, 0.04, th, model="ideal", use_fitted_correction=False)
    assert ext.extensor
    p = 10 * KPA
    push0 = ext.force_n(p, 0.6)
    assert push0 == pytest.approx(p * math.pi * 0.04 ** 2 / 4 * (1 / math.sin(th) ** 2 - 3 / math.tan(th) ** 2))
    stall = 0.6 / (math.sqrt(3) * math.cos(th))
    assert ext.force_n(p, stall * 0.99) > 0.05
    assert ext.force_n(p, stall * 1.001) <= 0.05  # C1 rounding of max(f, 0) within 0.05 N
    assert ext.force_n(p, stall * 1.05) == 0.0
    assert ext.force_n(p, 0.65) < push0  # push falls as it extends


def test_fit_correction_recovers_coefficients():
    rng = np.random.default_rng(3)
    p = rng.uniform(10e3, 100e3, 60)
    xi = rng.uniform(0, 0.2, 60)
    model = np.array([ideal_force_n(a, b, D0, TH0) for a, b in zip(p, xi)])
    measured = model - np.array([correction_force_n(a, b, *C.a, *C.b) for a, b in zip(p, xi)])
    fitted = fit_correction(p, xi, measured, model)
    assert np.allclose(fitted.a, C.a, rtol=1e-6) and np.allclose(fitted.b, C.b, rtol=1e-6)


def test_bad_muscle_parameters_are_named():
    with pytest.raises(ValueError, match="model"):
        PamMuscle(0.6, 0.03, TH0, model="hill")
    with pytest.raises(ValueError, match="rest_diameter_m"):
        PamMuscle(0.6, 0.0, TH0)
