"""Paper 003 twin-pivot kinetostatics: the notes' self-consistency cases V1-V9, V11 (body missing, so
closed forms and internal consistency only)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from models.twin_pivot import InputError, TwinPivotInputs, TwinPivotRobot, inverse, kernels, solve
from models.twin_pivot.presets import preset, preset_sources
from models.twin_pivot.solver import assemble

ROBOT = TwinPivotRobot()
FRICTIONLESS = dataclasses.replace(ROBOT, friction_mu0=0.0, friction_mu1_per_rad=0.0)


def _planar_chain(robot, betas_x):
    """Independent planar chain (y-z plane): disc centres for x-joint angles, y-joints straight."""
    h, L = robot.disc_thickness_m, robot.rod_length_m
    pts = [np.zeros(2)]
    ang = 0.0  # tangent angle from +z toward -y
    pos = np.zeros(2)  # (y, z)
    for b in betas_x:
        t = np.array([-math.sin(ang), math.cos(ang)])
        nrm = np.array([-math.cos(ang), -math.sin(ang)])  # bending side (-y when straight)
        pos = pos + h / 2 * t
        if abs(b) < 1e-12:
            pos = pos + L * t
        else:
            rho = L / b
            pos = pos + rho * (1 - math.cos(b)) * nrm + rho * math.sin(b) * t
        ang += b
        t = np.array([-math.sin(ang), math.cos(ang)])
        pos = pos + h / 2 * t
        pts.append(pos.copy())
    return np.array(pts)


def test_v1_straight_rest_state():
    sol = solve(ROBOT, TwinPivotInputs(tensions_n=(0,) * 6, gravity=False))
    assert sol.converged
    np.testing.assert_allclose(sol.state, 0.0, atol=1e-14)
    z = np.arange(ROBOT.joints + 1) * ROBOT.pitch_m
    np.testing.assert_allclose(sol.shape, np.column_stack([0 * z, 0 * z, z]), atol=1e-15)
    # a symmetric antagonistic set (equal tensions on every cable) keeps it straight, friction or not
    sol = solve(ROBOT, TwinPivotInputs(tensions_n=(5,) * 6, gravity=False, friction="loading"))
    np.testing.assert_allclose(sol.state, 0.0, atol=1e-12)


def test_v2_small_angle_single_joint():
    r = dataclasses.replace(FRICTIONLESS, sections=1, segments_per_section=1, cables_per_section=3)
    F = 0.05
    sol = solve(r, TwinPivotInputs(tensions_n=(F, 0, 0), gravity=False, friction="none"))
    expected = -F * r.hole_radius_m * r.rod_length_m / (r.youngs_modulus_pa * r.rod_inertia_m4)
    # joint 1 (about x) carries the cable at phi = 0 (on +y); joint 2 (about y) sees the others' zero
    assert sol.state[0] == pytest.approx(expected, rel=2e-3)


def test_frictionless_gravity_free_reduction_matches_constant_curvature_closed_form():
    F = 12.0
    sol = solve(FRICTIONLESS, TwinPivotInputs(tensions_n=(F, 0, 0, 0, 0, 0), gravity=False, friction="none"))
    assert sol.converged
    beta = sol.state
    k, L, r = FRICTIONLESS.joint_stiffness_nm_rad, FRICTIONLESS.rod_length_m, FRICTIONLESS.hole_radius_m

    def dl(b):  # derivative of the span length 2 (L/b + r) sin(b/2) (hole on the outside for b > 0)
        return 2 * L * (b / 2 * math.cos(b / 2) - math.sin(b / 2)) / b ** 2 + r * math.cos(b / 2)

    b_cc = brentq(lambda b: k * b + F * dl(b), -1.5, -1e-9)
    joints_sec1 = 2 * FRICTIONLESS.segments_per_section
    np.testing.assert_allclose(beta[0:joints_sec1:2], b_cc, atol=1e-10)  # uniform: constant curvature
    np.testing.assert_allclose(beta[1::2], 0.0, atol=1e-12)              # orthogonal pivots stay straight
    np.testing.assert_allclose(beta[joints_sec1:], 0.0, atol=1e-12)      # section 2 unloaded
    chain = _planar_chain(FRICTIONLESS, [beta[j] if j % 2 == 0 else 0.0 for j in range(FRICTIONLESS.joints)])
    np.testing.assert_allclose(sol.shape[:, 1:], chain, atol=1e-12)
    np.testing.assert_allclose(sol.shape[:, 0], 0.0, atol=1e-15)
    # disc centres of the bent section lie on one circle (constant curvature)
    pts = sol.shape[: joints_sec1 + 1: 2, 1:]
    A = np.column_stack([2 * pts, np.ones(len(pts))])
    cy, cz, c = np.linalg.lstsq(A, (pts ** 2).sum(axis=1), rcond=None)[0]
    radii = np.hypot(pts[:, 0] - cy, pts[:, 1] - cz)
    np.testing.assert_allclose(radii, radii[0], rtol=1e-9)


def test_v3_span_length_closed_form():
    F = 12.0
    sol = solve(FRICTIONLESS, TwinPivotInputs(tensions_n=(F, 0, 0, 0, 0, 0), gravity=False, friction="none"))
    b = sol.state[0]
    L, r = FRICTIONLESS.rod_length_m, FRICTIONLESS.hole_radius_m
    span = sol.internal["span_length_m"][0, 0]
    # cable at +y, bend toward +y (b < 0): the hole is on the inside, 2 (|rho| - r) sin(|b|/2)
    assert span == pytest.approx(2 * (L / b + r) * math.sin(b / 2), rel=1e-12)
    assert span == pytest.approx(L + r * b, rel=1e-2)


def test_v4_frictionless_tension_is_uniform():
    sol = solve(ROBOT, TwinPivotInputs(tensions_n=(8, 1, 2, 3, 0.5, 4), gravity=True, friction="none"))
    T = sol.internal["span_tension_n"]
    asm = assemble(ROBOT)
    for c, F in enumerate((8, 1, 2, 3, 0.5, 4)):
        np.testing.assert_allclose(T[: asm.end_disc[c], c], F, rtol=1e-14)


def test_v5_coulomb_loss_falls_toward_the_tip_and_follows_the_law():
    sol = solve(ROBOT, TwinPivotInputs(tensions_n=(15, 0, 0, 0, 0, 0), gravity=False, friction="loading"))
    T = sol.internal["span_tension_n"][:10, 0]
    assert np.all(np.diff(T) < 0)
    th = sol.internal["cable_hole_angle_rad"][1:10, 0]
    N = sol.internal["normal_force_n"][1:10, 0]
    mu = ROBOT.friction_mu0 + ROBOT.friction_mu1_per_rad * th
    np.testing.assert_allclose(T[1:], T[:-1] - mu * N, rtol=1e-9)
    # small angles: point contact ~ capstan exp(-mu theta) per disc
    np.testing.assert_allclose(T[-1] / T[0], np.prod(np.exp(-mu * th)), rtol=2e-3)


def _ramp(robot, tensions, friction="adaptive"):
    prev, tips = None, []
    for t in tensions:
        sol = solve(
            robot, TwinPivotInputs(tensions_n=(t, 0, 0, 0, 0, 0), gravity=False, friction=friction, previous=prev)
        )
        assert sol.converged, sol.message
        tips.append(sol.tip[1])
        prev = sol
    return np.array(tips), prev


def test_v6_friction_produces_hysteresis_between_loading_and_unloading():
    up = np.linspace(0, 15, 16)
    ramp = np.concatenate([up, up[::-1][1:]])
    tips, last = _ramp(ROBOT, ramp)
    loading, unloading = tips[:16], tips[15:][::-1]
    gap = unloading[1:-1] - loading[1:-1]
    assert np.all(gap > 1e-5)  # unloading bends more: friction now holds the bend
    assert gap.max() > 2e-3    # a loop of millimetres at the tip
    free, _ = _ramp(FRICTIONLESS, ramp)
    np.testing.assert_allclose(free[:16], free[15:][::-1], atol=1e-12)  # no loop without friction
    s = last.internal["friction_direction"][1:9, 0]
    assert np.all(s == -1.0)  # last step paid the cable out


def test_reversal_sticks_before_it_slides_back():
    up = np.linspace(0, 15, 16)
    tips, prev = _ramp(ROBOT, up)
    back = solve(
        ROBOT, TwinPivotInputs(tensions_n=(14.0, 0, 0, 0, 0, 0), gravity=False, friction="adaptive", previous=prev)
    )
    assert back.converged and "stick" in back.message
    slide = solve(ROBOT, TwinPivotInputs(tensions_n=(14.0, 0, 0, 0, 0, 0), gravity=False, friction="unloading"))
    # the stuck state keeps the cable length of the 15 N state; it lies between the loading branch and
    # the fully slid unloading branch at 14 N
    np.testing.assert_allclose(
        back.internal["distal_length_m"][0, 0], prev.internal["distal_length_m"][0, 0], atol=1e-9
    )
    assert tips[14] < back.tip[1] < slide.tip[1]


def test_direction_criterion_holds_the_last_sign_when_nothing_moves():
    a = solve(ROBOT, TwinPivotInputs(tensions_n=(10, 0, 0, 0, 0, 0), gravity=False, friction="adaptive"))
    same = solve(ROBOT, TwinPivotInputs(tensions_n=(10, 0, 0, 0, 0, 0), gravity=False, friction="adaptive", previous=a))
    np.testing.assert_array_equal(same.internal["friction_direction"], a.internal["friction_direction"])
    np.testing.assert_allclose(same.state, a.state, atol=1e-12)


def test_v7_rod_centroid_is_the_arc_centroid_and_continuous_at_the_series_switch():
    for b in (1e-6, 0.5e-2, 4.99e-2, 5.01e-2, 0.3, 1.2):
        *_, cb, cz, dcb, dcz = kernels._arc(b)
        s = np.linspace(0, b, 20001)
        yb = np.trapezoid((1 - np.cos(s)) / b, s) / b  # mean of rho (1 - cos s) with rho = 1/b, over s
        zz = np.trapezoid(np.sin(s) / b, s) / b
        assert cb == pytest.approx(yb, rel=1e-6, abs=1e-12)
        assert cz == pytest.approx(zz, rel=1e-6)
        h = 1e-6
        assert dcb == pytest.approx((kernels._arc(b + h)[4] - kernels._arc(b - h)[4]) / (2 * h), rel=1e-4, abs=1e-9)
        assert dcz == pytest.approx((kernels._arc(b + h)[5] - kernels._arc(b - h)[5]) / (2 * h), rel=1e-4, abs=1e-9)


def _potential(robot, beta, tensions, payload=0.0, span_len=None):
    """Independent potential: bending + cable (F x length inside) - gravity work of every component.

    Cable-span masses rho * l are frozen at ``span_len`` (the kernel's weights are forces of the
    current spans, not a variable mass).
    """
    sol_like = solve(robot, TwinPivotInputs(tensions_n=tensions, gravity=True, friction="none", payload_kg=payload),
                     guess=beta, max_iter=0)
    P = sol_like.shape
    asm = assemble(robot)
    g = robot.gravity_m_s2 * np.asarray(robot.gravity_direction)
    U = 0.5 * robot.joint_stiffness_nm_rad * np.sum(beta ** 2)
    U += sum(tensions[c] * sol_like.internal["distal_length_m"][0, c] for c in range(robot.cables))
    # discs
    U -= np.sum(robot.disc_mass_kg * P[1:] @ g) + payload * P[-1] @ g
    # rods at their arc centroid, from an independent integration of the arc points
    Rs = _rotations(robot, beta)
    for j, b in enumerate(beta):
        ax = asm.axis[j]
        bend = np.array([ax[1], -ax[0], 0.0])
        s = np.linspace(0, b, 401) if abs(b) > 1e-12 else np.zeros(401)
        L = robot.rod_length_m
        if abs(b) > 1e-12:
            pts = (L / b) * ((1 - np.cos(s))[:, None] * bend + np.sin(s)[:, None] * np.array([0, 0, 1.0]))
        else:
            pts = np.linspace(0, L, 401)[:, None] * np.array([0, 0, 1.0])
        c_loc = np.trapezoid(pts, dx=1.0, axis=0) / 400 + np.array([0, 0, robot.disc_thickness_m / 2])
        c = P[j] + Rs[j] @ c_loc
        U -= asm.m_rod[j] * c @ g
    # cable spans at their chord midpoints, locking devices at the termination holes
    holes = asm.holes
    for cab in range(robot.cables):
        last = asm.end_disc[cab]
        for sp in range(last):
            A = P[sp] + Rs[sp] @ np.array([*holes[cab], robot.disc_thickness_m / 2])
            B = P[sp + 1] + Rs[sp + 1] @ np.array([*holes[cab], -robot.disc_thickness_m / 2])
            ln = np.linalg.norm(B - A) if span_len is None else span_len[sp, cab]
            U -= robot.cable_linear_density_kg_m * ln * (0.5 * (A + B)) @ g
        U -= robot.lock_device_mass_kg * (P[last] + Rs[last] @ np.array([*holes[cab], 0.0])) @ g
    return U


def _rotations(robot, beta):
    asm = assemble(robot)
    Rs = [np.eye(3)]
    for j, b in enumerate(beta):
        u = asm.axis[j]
        K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
        Rs.append(Rs[-1] @ (np.eye(3) + math.sin(b) * K + (1 - math.cos(b)) * K @ K))
    return Rs


def test_v8_v11_residual_is_the_gradient_of_the_potential_with_gravity_cables_and_payload():
    rng = np.random.default_rng(7)
    beta = rng.normal(scale=0.15, size=ROBOT.joints)
    tensions = (6.0, 1.0, 2.0, 3.0, 0.5, 1.5)
    sol = solve(FRICTIONLESS, TwinPivotInputs(tensions_n=tensions, gravity=True, friction="none", payload_kg=0.02),
                guess=beta, max_iter=0)
    assert not sol.converged  # not an equilibrium: max_iter = 0 only evaluates
    res = _residual_at(FRICTIONLESS, beta, tensions, 0.02)
    spans = sol.internal["span_length_m"]
    h = 1e-6
    for j in (0, 1, 7, 12, ROBOT.joints - 1):
        bp, bm = beta.copy(), beta.copy()
        bp[j] += h
        bm[j] -= h
        grad = (_potential(FRICTIONLESS, bp, tensions, 0.02, spans)
                - _potential(FRICTIONLESS, bm, tensions, 0.02, spans)) / (2 * h)
        assert res[j] == pytest.approx(grad, rel=1e-5, abs=1e-8)


def _residual_at(robot, beta, tensions, payload):
    from models.twin_pivot.solver import _evaluate, _Problem
    asm = assemble(robot)
    n = robot.joints
    g = robot.gravity_m_s2 * np.asarray(robot.gravity_direction)
    F_ext = np.zeros((n + 1, 3))
    F_ext[n] = payload * g
    pb = _Problem(asm, np.asarray(tensions, float), g, F_ext, np.zeros((n + 1, 3)), np.zeros((n + 1, robot.cables)),
                  0.0, 0.0, robot.cable_linear_density_kg_m)
    return _evaluate(pb, beta, False)[0].copy()


def test_v8_gravity_sags_along_plus_y_and_v9_payload_adds_its_moment():
    stiff = dataclasses.replace(ROBOT, youngs_modulus_pa=ROBOT.youngs_modulus_pa * 1e4)
    base = solve(stiff, TwinPivotInputs(gravity=True))
    loaded = solve(stiff, TwinPivotInputs(gravity=True, payload_kg=0.05))
    assert base.tip[1] > 0 and loaded.tip[1] > base.tip[1]
    # stiff limit: beta -> 0, and joint 1's elastic moment grows by m g times the lever arm to the tip
    assert np.max(np.abs(loaded.state)) < 1e-3
    k = stiff.joint_stiffness_nm_rad
    lever = loaded.tip[2] - (stiff.disc_thickness_m / 2 + stiff.rod_length_m / 2)
    extra = k * (loaded.state[0] - base.state[0])
    assert abs(extra) == pytest.approx(0.05 * 9.81 * lever, rel=2e-3)
    soft = solve(ROBOT, TwinPivotInputs(gravity=True))
    assert soft.converged and soft.tip[1] > base.tip[1]


def test_never_converged_with_residual_above_tolerance():
    sol = solve(ROBOT, TwinPivotInputs(tensions_n=(20, 0, 0, 0, 10, 0)), max_iter=1)
    assert not (sol.converged and sol.residual > sol.tolerance)
    assert not sol.converged


def test_warm_start_and_cable_displacements():
    inp = TwinPivotInputs(tensions_n=(10, 0, 0, 0, 5, 0))
    cold = solve(ROBOT, inp)
    warm = solve(ROBOT, inp, guess=cold.state)
    assert warm.iterations == 0 and warm.converged
    d = cold.internal["cable_displacement_m"]
    assert d[0] < 0 < d[1]  # the pulled cable shortens inside the body, the opposite ones lengthen


@pytest.mark.parametrize("kw, fragment", [
    ({"tensions_n": (1, 2, 3)}, "expected 6 values"),
    ({"tensions_n": (1, -2, 3, 0, 0, 0)}, "cannot push"),
    ({"tensions_n": (1, float("nan"), 3, 0, 0, 0)}, "finite"),
    ({"friction": "sideways"}, "friction"),
    ({"payload_kg": -1.0}, "payload"),
    ({"disc_forces_n": {99: (0, 0, 1)}}, "disc index 99"),
])
def test_bad_inputs_are_rejected(kw, fragment):
    with pytest.raises(InputError, match=fragment):
        solve(ROBOT, TwinPivotInputs(**kw))


def test_every_parameter_is_named_as_an_assumption_or_cited():
    for name, src in preset_sources("twin-pivot").items():
        assert src.strip(), name
        assert "assumed" in src or "paper 003" in src or "numerical" in src, name
    assert preset("twin-pivot") == TwinPivotRobot()


def test_inverse_finds_tensions_for_a_reachable_tip():
    target = solve(ROBOT, TwinPivotInputs(tensions_n=(8, 0, 2, 0, 3, 1))).tip
    inputs, sol = inverse(ROBOT, target)
    assert sol.converged, sol.message
    assert sol.residual <= 1e-6
    assert min(inputs.tensions_n) >= 0
    np.testing.assert_allclose(solve(ROBOT, inputs).tip, target, atol=2e-6)


def test_random_tensions_converge_or_say_why():
    rng = np.random.default_rng(5)
    for _ in range(40):
        T = tuple(rng.uniform(0, 25, size=6) * (rng.uniform(size=6) < 0.6))
        for mode in ("none", "loading"):
            sol = solve(ROBOT, TwinPivotInputs(tensions_n=T, friction=mode, payload_kg=0.02))
            assert sol.converged, (T, mode, sol.message)
    # 'unloading' without a loading history can have no equilibrium (friction amplifies the tension
    # toward the tip); the solve then says so instead of claiming convergence
    sol = solve(ROBOT, TwinPivotInputs(tensions_n=(1.9, 24.1, 0.0, 19.3, 13.2, 0.0), friction="unloading"))
    assert not sol.converged and sol.residual > sol.tolerance
    assert "no descent" in sol.message or "iterations" in sol.message
