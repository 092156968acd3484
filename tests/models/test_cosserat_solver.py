"""Cosserat core: warm start, continuation, honest non-convergence, tip-moment frames, cables,
preload hook, terminations, agreement with scipy's solve_bvp, large tendon loads."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.cosserat import Cable, PointLoad, RodLoads, RodProperties, RodSolverOptions, SectionPreload, solve_rod
from models.cosserat.bvp_reference import solve_rod_bvp

ANGLES = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)


def endoscope_rod(gravity=(-9.81, 0.0, 0.0)):
    return RodProperties.circular(length=0.24, diameter=1e-3, youngs_modulus=168e9, shear_modulus=64.6e9,
                                  density=7850.0, gravity=gravity)


def four_tendons(tensions, offset=8e-3, twist=0.0):
    return [Cable(offset=offset, angle=a, tension=t, twist_rate=twist) for a, t in zip(ANGLES, tensions)]


def test_warm_start_reproduces_cold_solution_in_fewer_integrations():
    rod = endoscope_rod()
    cold = solve_rod(rod, RodLoads(), four_tendons([3.0, 1.5, 0.0, 0.5]))
    assert cold.converged
    near = solve_rod(rod, RodLoads(), four_tendons([3.1, 1.4, 0.0, 0.5]))
    warm = solve_rod(rod, RodLoads(), four_tendons([3.1, 1.4, 0.0, 0.5]), guess=cold)
    assert warm.converged
    assert np.linalg.norm(warm.tip_position - near.tip_position) < 1e-9
    assert warm.internal["integrations"] < near.internal["integrations"]
    # the state vector and M(0) alone are accepted as guesses too
    for g in (cold.state, cold.state[:6], cold.state[3:6]):
        again = solve_rod(rod, RodLoads(), four_tendons([3.1, 1.4, 0.0, 0.5]), guess=g)
        assert np.linalg.norm(again.tip_position - near.tip_position) < 1e-9


def test_load_continuation_rescues_a_limited_newton():
    rod = RodProperties.circular(length=0.5, diameter=2e-3, youngs_modulus=200e9, shear_modulus=77e9)
    P = 8.0 * rod.EI_x / rod.length ** 2
    loads = RodLoads(tip_force=(0.0, -P, 0.0))
    ref = solve_rod(rod, loads)
    assert ref.converged and ref.internal["load_factor"] == 1.0
    limited = solve_rod(rod, loads, options=RodSolverOptions(max_iter=2, continuation=8))
    assert limited.converged, limited.message
    assert "continuation" in limited.message
    assert np.linalg.norm(limited.tip_position - ref.tip_position) < 1e-9


def test_non_convergence_is_reported_not_hidden():
    rod = RodProperties.circular(length=0.5, diameter=2e-3, youngs_modulus=200e9, shear_modulus=77e9)
    P = 10.0 * rod.EI_x / rod.length ** 2
    sol = solve_rod(rod, RodLoads(tip_force=(0.0, -P, 0.0)),
                    options=RodSolverOptions(max_iter=0, continuation=1, min_fraction=2))
    assert not sol.converged
    assert "not converged" in sol.message
    assert sol.residual > sol.tolerance


def test_global_and_follower_tip_moment_agree_in_plane_and_differ_out_of_plane():
    rod = endoscope_rod()
    M = 0.02
    g_plane = solve_rod(rod, RodLoads(tip_moment=(0.0, M, 0.0)))   # bending in the gravity plane (x-z)
    f_plane = solve_rod(rod, RodLoads(tip_moment=(0.0, M, 0.0), tip_moment_follower=True))
    assert g_plane.converged and f_plane.converged
    assert np.linalg.norm(g_plane.tip_position - f_plane.tip_position) < 1e-9
    g_out = solve_rod(rod, RodLoads(tip_moment=(M, M, 0.0)))       # bends out of the gravity plane
    f_out = solve_rod(rod, RodLoads(tip_moment=(M, M, 0.0), tip_moment_follower=True))
    # gravity makes the out-of-plane shape non-planar, so the two moment models part
    assert np.linalg.norm(g_out.tip_position - f_out.tip_position) > 1e-5
    # without gravity the bending stays planar and they agree again
    rod0 = endoscope_rod(gravity=(0.0, 0.0, 0.0))
    a = solve_rod(rod0, RodLoads(tip_moment=(M, M, 0.0)))
    b = solve_rod(rod0, RodLoads(tip_moment=(M, M, 0.0), tip_moment_follower=True))
    assert np.linalg.norm(a.tip_position - b.tip_position) < 1e-9


def test_matches_solve_bvp_on_the_same_problem():
    rod = endoscope_rod()
    cables = four_tendons([1.5, 3.0, 0.0, 0.0], twist=3.0)
    loads = RodLoads(tip_force=(0.02, 0.01, 0.0))
    ours = solve_rod(rod, loads, cables)
    ref = solve_rod_bvp(rod, loads, cables, tol=1e-6)
    assert ours.converged and ref.status == 0
    assert np.linalg.norm(ours.tip_position - ref.y[0:3, -1]) < 1e-6


def test_kirchhoff_and_cosserat_agree_for_a_slender_rod():
    rod = endoscope_rod()
    cables = four_tendons([1.0, 2.0, 0.0, 0.5])
    a = solve_rod(rod, RodLoads(), cables)
    b = solve_rod(rod, RodLoads(), cables, options=RodSolverOptions(model="kirchhoff"))
    diff = np.linalg.norm(a.tip_position - b.tip_position)
    assert 0.0 < diff < 1e-4
    assert np.allclose(b.internal["v"], [0.0, 0.0, 1.0])


def test_tendon_terminated_mid_length_leaves_distal_part_straight():
    rod = endoscope_rod(gravity=(0.0, 0.0, 0.0))
    L = rod.length
    sol = solve_rod(rod, RodLoads(), [Cable(offset=8e-3, angle=0.0, tension=2.0, s_end=0.5 * L)])
    assert sol.converged
    s, u = sol.internal["s"], sol.internal["u"]
    kappa = 2.0 * 8e-3 / rod.EI_y
    assert np.allclose(np.linalg.norm(u[s < 0.5 * L - 1e-9], axis=1), kappa, rtol=1e-8)
    assert np.allclose(u[s > 0.5 * L + 1e-9], 0.0, atol=1e-9)
    assert sol.internal["cable_lengths_m"][0] < 0.5 * L


def test_section_preload_moment_bends_like_an_end_moment():
    rod = endoscope_rod(gravity=(0.0, 0.0, 0.0))
    M = 0.01
    pre = SectionPreload(s=[0.0, rod.length], force=np.zeros((2, 3)), moment=[[0.0, -M, 0.0]] * 2)
    a = solve_rod(rod, RodLoads(), preload=pre)
    b = solve_rod(rod, RodLoads(tip_moment=(0.0, M, 0.0)))
    assert a.converged and b.converged
    assert np.linalg.norm(a.tip_position - b.tip_position) < 1e-9


def test_helical_tendon_twists_the_tip_and_is_drawn_in():
    rod = endoscope_rod(gravity=(0.0, 0.0, 0.0))
    straight = solve_rod(rod, RodLoads(), [Cable(offset=8e-3, angle=0.0, tension=3.0)])
    turn = 2 * math.pi / rod.length
    helix = solve_rod(rod, RodLoads(), [Cable(offset=8e-3, angle=0.0, tension=3.0, twist_rate=turn)])
    assert helix.converged
    # a helical route bends the rod out of the plane a straight one bends in, and twists it
    assert abs(straight.tip_position[1]) < 1e-12
    assert abs(helix.tip_position[1]) > 1e-3
    assert abs(helix.internal["u"][:, 2]).max() > 1e-3
    assert helix.internal["cable_displacements_m"][0] > 0.0
    assert helix.internal["cable_rest_lengths_m"][0] == pytest.approx(
        rod.length * math.hypot(1.0, 8e-3 * 2 * math.pi / rod.length))


def test_large_tendon_loads_on_a_steel_rod_converge():
    """Up to 200 N total tension on a 0.5 m, 2 mm steel rod (horizontal, with gravity)."""
    rod = RodProperties.circular(length=0.5, diameter=2e-3, youngs_modulus=200e9, shear_modulus=77e9,
                                 density=7850.0, gravity=(-9.81, 0.0, 0.0))
    for tensions in ([200.0, 0, 0, 0], [100.0, 100.0, 0, 0], [150.0, 0.0, 50.0, 0.0], [0.0, 120.0, 0.0, 80.0]):
        for twist in (0.0, 2.0):
            sol = solve_rod(rod, RodLoads(tip_force=(0.0, 0.5, 0.0)), four_tendons(tensions, twist=twist))
            assert sol.converged, (tensions, twist, sol.message)
            # section wrench at the tip equals the tip load: equilibrium holds
            assert np.linalg.norm(sol.internal["section_force"][-1] - [0.0, 0.5, 0.0]) < 1e-9
            assert np.linalg.norm(sol.internal["section_moment"][-1]) < 1e-8


def test_bad_inputs_are_refused():
    rod = endoscope_rod()
    with pytest.raises(ValueError, match="EA"):
        RodProperties(length=1.0, EA=-1.0, GA_x=1, GA_y=1, EI_x=1, EI_y=1, GJ=1)
    with pytest.raises(ValueError, match="outside the rod"):
        solve_rod(rod, RodLoads(point_loads=(PointLoad(1.0, (1.0, 0, 0)),)))
    with pytest.raises(ValueError, match="model"):
        RodSolverOptions(model="euler")
    with pytest.raises(ValueError, match="offset"):
        Cable(offset=-1e-3, angle=0.0)
    with pytest.raises(ValueError, match="guess"):
        solve_rod(rod, guess=np.zeros(5))
