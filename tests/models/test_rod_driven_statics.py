"""Paper 000: gravity, loads, rod forces, S-shape and solver honesty (notes §5-6)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from models.rod_driven import RodDrivenInputs, RodDrivenRobot, solve
from models.rod_driven.model import assemble
from models.rod_driven.presets import preset

TABLE2 = RodDrivenRobot()
MM = 1e-3


@pytest.mark.parametrize("D_mm, load, tip_mm", [
    # the notes' independent re-implementation ("frictionless, all rods bend"), ±0.5 mm
    ([0, 0, 0, 0, 0, 0], 0.0, (-36.2, 0, 879.0)),
    ([4, -2, -2, 2, -4, 2], 0.0, (-208.7, 0, 852.2)),
    ([-4, 2, 2, -2, 4, -2], 0.0, (139.0, 0, 864.5)),
    ([2, 2, -4, 4, -2, -2], 0.0, (-121.6, -150.8, 855.3)),
    ([0, 0, 0, 0, 0, 0], -1.0, (-83.5, None, None)),
    ([0, 0, 0, 0, 0, 0], -3.0, (-172.9, None, None)),
])
def test_table2_model_matches_independent_reimplementation(D_mm, load, tip_mm):
    sol = solve(TABLE2, RodDrivenInputs(displacements_m=tuple(np.array(D_mm) * MM), tip_force_n=(load, 0, 0)))
    assert sol.converged
    for got, want in zip(sol.tip * 1e3, tip_mm):
        if want is not None:
            assert got == pytest.approx(want, abs=0.5)


def test_gravity_sags_toward_minus_x_and_stays_planar():
    sol = solve(TABLE2, RodDrivenInputs())
    assert sol.tip[0] < -0.02
    assert abs(sol.tip[1]) < 1e-9


def test_s_shape_under_single_direction_tip_load():
    sol = solve(preset("yang-sma"), RodDrivenInputs(tip_force_n=(-1.0, 0, 0)))
    a = sol.internal["curvature_ab"][:, 0].reshape(2, 11)
    b = sol.internal["curvature_ab"][:, 1].reshape(2, 11)
    # Eq. (14) with D = 0: every module's net bend is zero, so the tip tangent stays parallel to the base
    np.testing.assert_allclose(a.sum(axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(b.sum(axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(sol.tip_rotation[:, 2], [0, 0, 1], atol=1e-9)
    for m in range(2):  # S within each module: curvature changes sign once, base toward the load
        assert a[m, 0] < 0 < a[m, -1]
        assert np.count_nonzero(np.diff(np.sign(a[m]))) == 1
    # and it changes sign again between the modules (end of module 1 vs start of module 2)
    assert a[0, -1] > 0 > a[1, 0]


def test_loaded_deflection_grows_with_load_and_load_nearer_the_tip_deflects_more():
    r = preset("yang-sma")
    tips = [solve(r, RodDrivenInputs(tip_force_n=(-f, 0, 0))).tip[0] for f in (0.0, 0.5, 1.0, 3.0)]
    assert all(np.diff(tips) < 0)
    mid = solve(r, RodDrivenInputs(disk_forces_n={11: (-3.0, 0, 0)})).tip[0]
    end = solve(r, RodDrivenInputs(tip_force_n=(-3.0, 0, 0))).tip[0]
    assert end < mid < tips[0]


def test_mirror_loads_give_mirror_shapes_without_gravity():
    r = preset("yang-sma")
    # the rod pattern is symmetric about the x-z plane: +y and -y loads mirror exactly
    left = solve(r, RodDrivenInputs(tip_force_n=(0, 3.0, 0), gravity=False))
    right = solve(r, RodDrivenInputs(tip_force_n=(0, -3.0, 0), gravity=False))
    np.testing.assert_allclose(left.shape, right.shape * [1, -1, 1], atol=1e-9)
    # about the y-z plane only nearly (rods at 0 deg have no partner at 180 deg in module 1, so the
    # rod-length term l + eta of Eq. 8 differs at O(r theta / l)): Conf 2.2 vs 2.4 "near-mirror images"
    up = solve(r, RodDrivenInputs(tip_force_n=(3.0, 0, 0), gravity=False))
    down = solve(r, RodDrivenInputs(tip_force_n=(-3.0, 0, 0), gravity=False))
    diff = np.abs(up.shape - down.shape * [-1, 1, 1]).max()
    assert 0 < diff < 1e-4


def test_rod_force_multipliers_are_the_energy_derivative_along_the_displacement():
    """tau_{u,j} = dPi/dD_{u,j}: perturb D11 (with D13 = -D11 - D12) and compare to the potential."""
    r = TABLE2
    base = np.array([4, -2, -2, 2, -4, 2]) * MM

    def energy(D):
        sol = solve(r, RodDrivenInputs(displacements_m=tuple(D), tip_force_n=(-0.5, 0, 0)))
        from models.rod_driven.solver import _evaluate, _problem, lock_levels
        f, t = lock_levels(r, RodDrivenInputs())
        pb = _problem(r, RodDrivenInputs(displacements_m=tuple(D), tip_force_n=(-0.5, 0, 0)), f, t,
                      np.ascontiguousarray(D.reshape(2, 3)[:, :2].reshape(-1)), np.zeros(assemble(r).Smat.shape[0]))
        return _evaluate(pb, sol.state, False)[2], sol

    h = 1e-6
    dp = base.copy()
    dp[0] += h
    dp[2] -= h
    dm = base.copy()
    dm[0] -= h
    dm[2] += h
    Ep, _ = energy(dp)
    Em, _ = energy(dm)
    _, sol = energy(base)
    tau = sol.internal["tau_n"]
    # moving D11 up and D13 down is the independent coordinate D11 (D13 follows by Eq. 6)
    assert (Ep - Em) / (2 * h) == pytest.approx(tau[0, 0], rel=1e-4)
    forces = sol.internal["rod_forces_n"]
    np.testing.assert_allclose(forces.sum(axis=1), 0.0, atol=1e-9)  # zero-sum common mode
    free = solve(r, RodDrivenInputs(displacements_m=tuple(base), gravity=False)).internal["rod_forces_n"]
    assert free[0, 0] < 0  # without gravity the pushed rod (D11 = +4 mm) is in compression
    np.testing.assert_allclose(free[1], 0.0, atol=1e-9)  # module 2 is straight and unloaded (Conf 1.1)


def test_warm_start_converges_at_once_to_the_same_state():
    r = preset("yang-sma")
    inp = RodDrivenInputs(displacements_m=(5e-3, -2.5e-3, -2.5e-3, 5e-3, -10e-3, 5e-3), tip_force_n=(-1, 0, 0))
    cold = solve(r, inp)
    warm = solve(r, inp, guess=cold.state)
    assert warm.converged and warm.iterations <= 1
    np.testing.assert_allclose(warm.shape, cold.shape, atol=1e-9)


def test_never_converged_with_residual_above_tolerance():
    r = preset("yang-sma")
    sol = solve(r, RodDrivenInputs(tip_force_n=(-3, 0, 0), sma_current_a=2.0), max_iter=1)
    assert not sol.converged
    assert sol.residual > sol.tolerance
    tight = dataclasses.replace(r, tolerance=1e-30)
    sol = solve(tight, RodDrivenInputs(tip_force_n=(-1, 0, 0)))
    assert not (sol.converged and sol.residual > sol.tolerance)


def test_couple_on_the_tip_disk_is_balanced_by_the_constraint():
    """D = 0 fixes each module's net rotation, so a tip couple about y does no virtual work."""
    r = preset("yang-sma")
    plain = solve(r, RodDrivenInputs(gravity=False))
    couple = solve(r, RodDrivenInputs(gravity=False, disk_couples_nm={22: (0, 0.2, 0)}))
    assert couple.converged
    np.testing.assert_allclose(couple.shape, plain.shape, atol=1e-9)
    # but a couple at the mid disk of module 1 does bend module 1
    mid = solve(r, RodDrivenInputs(gravity=False, disk_couples_nm={5: (0, 0.2, 0)}))
    assert mid.converged and abs(mid.tip[0]) > 1e-3


def test_plant_style_warm_steps_with_a_cached_lock_reference():
    """The firmware plant's call: lock reference kept from the moment of locking, warm starts."""
    from models.rod_driven import unloaded_lock_reference
    r = preset("yang-sma")
    ref = unloaded_lock_reference(r, RodDrivenInputs())
    prev = solve(r, RodDrivenInputs(sma_current_a=1.0, lock_reference=ref))
    for load in np.linspace(0, -1.0, 5)[1:]:
        inp = RodDrivenInputs(sma_current_a=1.0, lock_reference=ref, tip_force_n=(load, 0, 0))
        warm = solve(r, inp, guess=prev.state)
        cold = solve(r, inp)
        assert warm.converged and warm.iterations <= 6
        np.testing.assert_allclose(warm.shape, cold.shape, atol=1e-8)
        assert warm.internal["rod_forces_n"].shape == (2, 3)
        prev = warm
    default = solve(r, RodDrivenInputs(sma_current_a=1.0, tip_force_n=(-1.0, 0, 0)))
    np.testing.assert_allclose(prev.shape, default.shape, atol=1e-8)  # same as the default reference


def test_random_inputs_all_converge():
    """Displacements up to +-15 mm, loads up to 3 N, every current level: the solver always converges."""
    r = preset("yang-sma")
    rng = np.random.default_rng(11)
    for _ in range(40):
        d = rng.uniform(-15e-3, 15e-3, size=4)
        D = (d[0], d[1], -d[0] - d[1], d[2], d[3], -d[2] - d[3])
        F = tuple(rng.uniform(-3, 3, size=3) * [1, 1, 0.3])
        sol = solve(
            r,
            RodDrivenInputs(
                displacements_m=D,
                tip_force_n=F,
                sma_current_a=float(rng.choice([0, 0.5, 1, 2])),
                gravity=bool(rng.integers(0, 2)),
            ),
        )
        assert sol.converged, (D, F, sol.message)
        assert sol.residual <= sol.tolerance


@pytest.mark.parametrize("load, x_mm", [(0.0, -47.9), (-1.0, -103.9), (-3.0, -207.4)])
def test_own_module_rods_only_variant_matches_independent_reimplementation(load, x_mm):
    r = dataclasses.replace(TABLE2, rods_of_distal_modules_bend=False)
    sol = solve(r, RodDrivenInputs(tip_force_n=(load, 0, 0)))
    assert sol.converged
    assert sol.tip[0] * 1e3 == pytest.approx(x_mm, abs=0.5)
