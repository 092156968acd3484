"""Paper 000: SMA chain (Eqs. 17, 19, 22) and the friction lock (Eq. 21), notes §6 cases 12, 13, 15."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.rod_driven import RodDrivenInputs, RodDrivenRobot, sma_lock, solve
from models.rod_driven.calibration import with_params
from models.rod_driven.params import citations
from models.rod_driven.presets import PRESETS, preset, preset_sources

TABLE2 = RodDrivenRobot()


@pytest.mark.parametrize("current, temp", [(0.5, 79.6), (1.0, 258.3), (2.0, 973.1)])
def test_eq19_steady_temperatures_with_table2_values(current, temp):
    assert sma_lock.temperature_c(TABLE2, current) == pytest.approx(temp, abs=0.1)


def test_spring_rate_and_friction_law():
    assert sma_lock.spring_rate_n_m(TABLE2, 35e9) == pytest.approx(100.0, rel=1e-3)  # 0.1 N/mm
    # f = 2 mu cos(alpha) (l1/l2) F = (l1/l2) F with Table 2's mu = 1, alpha = pi/3
    r = with_params(TABLE2, {"lever_ratio": 2.5})
    for current in (0.3, 0.6, 2.0):
        assert sma_lock.clamp_friction_n(r, current) == pytest.approx(2.5 * sma_lock.spring_tension_n(r, current))


def test_shear_modulus_is_35_gpa_above_80_degc_and_monotone_below():
    assert sma_lock.shear_modulus_pa(TABLE2, 80.0) == pytest.approx(35e9)
    assert sma_lock.shear_modulus_pa(TABLE2, 300.0) == pytest.approx(35e9)
    temps = np.linspace(0, 90, 50)
    g = [sma_lock.shear_modulus_pa(TABLE2, t) for t in temps]
    assert all(np.diff(g) >= 0)
    assert g[0] == pytest.approx(TABLE2.sma_shear_martensite_pa)


def test_no_tension_and_no_friction_at_zero_current():
    for name in PRESETS:
        r = preset(name)
        assert sma_lock.spring_tension_n(r, 0.0) == 0.0
        assert sma_lock.clamp_friction_n(r, 0.0) == 0.0


def test_friction_grows_with_current_in_the_calibrated_preset():
    r = preset("yang-sma")
    f = [sma_lock.clamp_friction_n(r, i) for i in (0.0, 0.5, 1.0, 2.0)]
    assert all(np.diff(f) > 0)
    for i in (0.5, 2.0):  # the temperature form a dynamic plant uses agrees at steady state
        T = sma_lock.temperature_c(r, i)
        assert sma_lock.clamp_friction_at_temperature_n(r, T) == pytest.approx(sma_lock.clamp_friction_n(r, i))


def test_zero_friction_recovers_the_frictionless_solution():
    r = preset("yang-sma")
    free = solve(r, RodDrivenInputs(tip_force_n=(-1, 0, 0)))
    zero = solve(r, RodDrivenInputs(tip_force_n=(-1, 0, 0), lock_friction_n=(0.0, 0.0)))
    np.testing.assert_allclose(zero.shape, free.shape, atol=1e-12)


def test_locking_limit_freezes_the_shape_under_load():
    """f -> inf on every pair: the clamp sliding stays at its lock reference, the load barely deflects."""
    r = with_params(TABLE2, {"friction_smoothing_m": 1e-5})
    unloaded = solve(r, RodDrivenInputs())
    incr = []
    for f in (0.0, 1.0, 10.0, 100.0):
        sol = solve(r, RodDrivenInputs(tip_force_n=(-3, 0, 0), lock_friction_n=f))
        assert sol.converged
        incr.append(abs(sol.tip[0] - unloaded.tip[0]))
    assert all(np.diff(incr) < 0)
    assert incr[-1] < 1e-3 * incr[0] * 10  # within 1 % of the unlocked increment
    locked = solve(r, RodDrivenInputs(tip_force_n=(-3, 0, 0), lock_friction_n=100.0))
    np.testing.assert_allclose(locked.internal["clamp_sliding_m"], locked.internal["lock_reference_m"], atol=5e-5)


def test_friction_resists_sliding_in_both_directions():
    r = preset("yang-sma")
    for load in (-2.0, 2.0):
        free = solve(r, RodDrivenInputs(tip_force_n=(load, 0, 0), gravity=False))
        held = solve(r, RodDrivenInputs(tip_force_n=(load, 0, 0), gravity=False, sma_current_a=1.0))
        assert abs(held.tip[0]) < abs(free.tip[0])
        assert np.sign(held.tip[0]) == np.sign(load)


def test_lock_reference_straight_versus_unloaded():
    """The paper's literal D (from straight) also resists the gravity sag; the default locks the sag."""
    r = preset("yang-sma")
    free = solve(r, RodDrivenInputs())
    sag_locked = solve(r, RodDrivenInputs(sma_current_a=2.0))
    straight = solve(r, RodDrivenInputs(sma_current_a=2.0, lock_reference="straight"))
    # only the SMA springs' own stiffness changes the shape: "little effect on the configuration"
    assert sag_locked.tip[0] == pytest.approx(free.tip[0], abs=0.5e-3)
    assert abs(straight.tip[0]) < abs(free.tip[0])


def test_solution_reports_temperature_tension_and_friction():
    r = preset("yang-sma")
    sol = solve(r, RodDrivenInputs(sma_current_a=(0.5, 2.0), tip_force_n=(-1, 0, 0)))
    assert sol.converged
    assert sol.internal["sma_temperature_c"][1] > sol.internal["sma_temperature_c"][0] > 20.0
    f = sol.internal["clamp_friction_n"]
    assert f[1] > f[0] > 0


def test_every_preset_parameter_has_a_source():
    for name in PRESETS:
        sources = preset_sources(name)
        missing = [k for k, v in sources.items() if not v.strip()]
        assert not missing, f"{name}: no source for {missing}"
    assert "calibrated" in preset_sources("yang-sma")["modulus_scale"]
    assert "Table 2" in citations(TABLE2)["segment_length_m"]
    assert math.isclose(preset("yang-sma").segment_length_m, 0.04)
