"""Tendon robots beyond the paper's cases: the notes' arc numbers, end loads, helical routes,
Kirchhoff rods, bounded inverse, the warm-started run-time solver."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.cosserat import RodProperties
from models.tendon import TendonRoute, WarmTendonSolver, base_to_paper, inverse_tensions, paper002, preset, solve_tendon


def weightless(robot):
    rod = robot.rod
    return robot.with_(rod=RodProperties(length=rod.length, EA=rod.EA, GA_x=rod.GA_x, GA_y=rod.GA_y, EI_x=rod.EI_x,
                                         EI_y=rod.EI_y, GJ=rod.GJ, mass_per_length=0.0))


def test_notes_pure_moment_arc_numbers():
    """Notes 002 validation case 3: d = 1 mm, E = 168 GPa, T2 = 3 N, no gravity -> (220.96, 0, 80.46) mm."""
    robot = weightless(preset("isbister-endoscope"))
    sol = solve_tendon(robot, [0, 3, 0, 0])
    tip = base_to_paper(sol.tip_position) * 1e3
    assert np.allclose(tip, [220.96, 0.0, 80.46], atol=0.01)
    kappa = 3.0 * 0.008 / robot.rod.EI_x
    L = robot.rod.length
    exact = np.array([math.sin(kappa * L), 0.0, 1 - math.cos(kappa * L)]) / kappa
    assert np.linalg.norm(base_to_paper(sol.tip_position) - exact) < 1e-6 * L


def test_end_load_trend_table3():
    """Notes 002 validation case 10: hanging loads (mN) lower the tip monotonically, for each case."""
    robot = preset("isbister-endoscope")
    for tensions in ([0, 0, 0, 0], [3, 0, 0, 0], [0, 3, 0, 0], [3, 3, 0, 3]):
        heights = []
        for load in paper002.TABLE3_END_LOAD_N:
            sol = solve_tendon(robot, tensions, tip_force=(-load, 0.0, 0.0))  # gravity is -x
            assert sol.converged
            heights.append(base_to_paper(sol.tip_position)[2])
        assert all(b < a for a, b in zip(heights, heights[1:]))


def test_helical_route_distributed_matches_solve_bvp_and_differs_from_straight():
    from models.cosserat.bvp_reference import solve_rod_bvp
    base = preset("isbister-endoscope", tendon_model="distributed")
    helix = base.with_(tendons=tuple(TendonRoute(t.offset, t.angle, twist_rate=math.pi / base.rod.length, name=t.name)
                                     for t in base.tendons))
    T = [0.0, 3.0, 0.0, 0.0]
    a = solve_tendon(base, T)
    b = solve_tendon(helix, T)
    assert b.converged
    assert np.linalg.norm(a.tip_position - b.tip_position) > 0.01
    ref = solve_rod_bvp(helix.rod, None, [r.cable(t) for r, t in zip(helix.tendons, T)], tol=1e-6)
    assert np.linalg.norm(ref.y[0:3, -1] - b.tip_position) < 1e-6


def test_helical_route_in_tip_moment_model_uses_the_tip_angle():
    """In the tip-moment model a helical route only changes where the tendon ends (its angle at L)."""
    base = preset("isbister-endoscope")
    quarter = base.with_(tendons=tuple(TendonRoute(t.offset, t.angle, twist_rate=0.5 * math.pi / base.rod.length)
                                       for t in base.tendons))
    a = solve_tendon(quarter, [0, 3, 0, 0])      # T2 ends where T3 starts: moves the tip sideways like T3
    b = solve_tendon(base, [0, 0, 3, 0])
    assert np.linalg.norm(a.tip_position - b.tip_position) < 1e-9


def test_kirchhoff_rod_model_close_to_cosserat():
    robot = preset("isbister-endoscope", tendon_model="distributed")
    a = solve_tendon(robot, [1.0, 2.0, 0, 0])
    b = solve_tendon(robot.with_(rod_model="kirchhoff"), [1.0, 2.0, 0, 0])
    assert b.converged
    assert 0.0 < np.linalg.norm(a.tip_position - b.tip_position) < 1e-4


def test_mid_length_termination_distributed():
    robot = preset("isbister-endoscope", tendon_model="distributed")
    L = robot.rod.length
    short = robot.with_(tendons=(TendonRoute(0.008, 0.0, s_end=0.5 * L),) + robot.tendons[1:])
    sol = solve_tendon(short, [3.0, 0, 0, 0])
    assert sol.converged
    # the distal half carries no tendon: it stays straight up to the sag of its own weight
    s, u = sol.internal["s"], sol.internal["u"]
    assert np.abs(u[s > 0.5 * L + 1e-9]).max() < 0.05 * np.abs(u[s < 0.5 * L - 1e-9]).max()
    with pytest.raises(ValueError, match="tip-moment model needs"):
        solve_tendon(short.with_(tendon_model="tip-moment"), [3.0, 0, 0, 0])
    with pytest.raises(ValueError, match="s_end"):
        robot.with_(tendons=(TendonRoute(0.008, 0.0, s_end=2 * L),))


def test_inverse_respects_the_tension_bound():
    robot = preset("isbister-endoscope")
    target = solve_tendon(robot, [0.0, 3.0, 0.0, 0.0]).tip_position
    res = inverse_tensions(robot, target, max_tension=1.0)
    assert np.all(res.tensions <= 1.0 + 1e-12) and np.all(res.tensions >= 0.0)
    assert res.tensions[1] == pytest.approx(1.0, abs=1e-6)  # saturated at the bound
    assert not res.success and res.tip_error > 0.01


def test_warm_solver_tracks_a_tension_ramp_like_cold_solves():
    robot = preset("isbister-endoscope", tendon_model="distributed")
    warm = WarmTendonSolver(robot)
    for k in range(6):
        T = [0.3 * k, 3.0 - 0.4 * k, 0.0, 0.1 * k]
        w = warm.solve(T)
        c = solve_tendon(robot, T)
        assert w.converged and np.linalg.norm(w.tip_position - c.tip_position) < 1e-9
        assert w.internal["integrations"] <= c.internal["integrations"] + 1
    assert warm.cold_retries == 0 and warm.solves == 6


def test_disc_weight_as_point_masses_matches_beam_superposition():
    from models.tendon.presets import ISBISTER_DISC_MASS_ESTIMATE, ISBISTER_DISC_S
    m = ISBISTER_DISC_MASS_ESTIMATE
    assert m == pytest.approx(0.56e-3, rel=0.01)  # 20 mm x 1.5 mm acrylic disc
    plain = preset("isbister-endoscope")
    heavy = preset("isbister-endoscope", disc_mass=m)
    assert len(heavy.point_masses) == 13 and "0.56" in heavy.assumptions["discs"]
    a = solve_tendon(plain, [0, 0, 0, 0])
    b = solve_tendon(heavy, [0, 0, 0, 0])
    EI, L = plain.rod.EI_x, plain.rod.length
    extra = sum(m * 9.81 * s * s * (3 * L - s) / (6 * EI) for s in ISBISTER_DISC_S)  # s = 0 adds nothing
    sag_a, sag_b = -base_to_paper(a.tip_position)[2], -base_to_paper(b.tip_position)[2]
    assert sag_b - sag_a == pytest.approx(extra, rel=0.03)
    with pytest.raises(ValueError, match="point mass"):
        plain.with_(point_masses=((2.0, 1e-3),))


def test_inverse_warm_started_from_previous_result_is_cheaper():
    robot = preset("isbister-endoscope", tendon_model="distributed")
    first = inverse_tensions(robot, solve_tendon(robot, [1.0, 2.0, 0.0, 0.0]).tip_position)
    assert first.success and first.jacobian is not None and first.jacobian.shape == (3, 4)
    target = solve_tendon(robot, [1.05, 1.95, 0.0, 0.0]).tip_position
    warm = inverse_tensions(robot, target, guess=first)
    cold = inverse_tensions(robot, target)
    assert warm.success and warm.tip_error < 1e-6
    assert np.allclose(warm.tensions, [1.05, 1.95, 0.0, 0.0], atol=1e-3)
    assert warm.forward_solves < cold.forward_solves
