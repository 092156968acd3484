"""Paper 000: constraint, kinematics and the zero-gravity closed form (notes §6 cases 1-3)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.rod_driven import InputError, RodDrivenInputs, RodDrivenRobot, geometry, kernels, solve
from models.rod_driven.model import assemble

ROBOT = RodDrivenRobot()
MM = 1e-3


def _rotz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _roty(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def _trx(d):
    T = np.eye(4)
    T[0, 3] = d
    return T


def _paper_segment(theta, phi, seg_len):
    """Eq. (B1) literally: Rot_z(phi) Tr_x(l/theta) Rot_y(theta) Tr_x(-l/theta) Rot_z(-phi)."""
    if theta == 0.0:
        T = np.eye(4)
        T[2, 3] = seg_len
        return T
    return _rotz(phi) @ _trx(seg_len / theta) @ _roty(theta) @ _trx(-seg_len / theta) @ _rotz(-phi)


def _closed_form_disks(robot, D_mm):
    """Uniform curvature per module solved from Eq. (14) by hand, then Eq. (3) with Eq. (B1)."""
    w = geometry.rod_angles(robot)
    r, N, seg_len = robot.rod_radius_m, robot.disks_per_module, robot.segment_length_m
    D = np.asarray(D_mm, float).reshape(robot.modules, 3) * MM
    ab = np.zeros((robot.modules, 2))
    for u in range(robot.modules):
        # D_uj = -r N sum_{m<=u} (a_m cos w + b_m sin w), j = 1, 2
        Mx = -r * N * np.array([[math.cos(w[u, j]), math.sin(w[u, j])] for j in (0, 1)])
        total = np.linalg.solve(Mx, D[u, :2])
        ab[u] = total - ab[:u].sum(axis=0)
    T = np.eye(4)
    pts = [T[:3, 3].copy()]
    for u in range(robot.modules):
        theta = math.hypot(*ab[u])
        phi = math.atan2(ab[u, 1], ab[u, 0])
        for _ in range(N):
            T = T @ _paper_segment(theta, phi, seg_len)
            pts.append(T[:3, 3].copy())
    return np.array(pts)


def test_redundancy_coefficients_are_minus_one_for_both_modules():
    w = geometry.rod_angles(ROBOT)
    for u in range(2):
        a, b = geometry.redundancy_coefficients(*w[u])
        assert a == pytest.approx(-1.0, abs=1e-12)
        assert b == pytest.approx(-1.0, abs=1e-12)


def test_rod_angles_follow_table2():
    w = np.degrees(geometry.rod_angles(ROBOT))
    np.testing.assert_allclose(w, [[0, 120, 240], [60, 180, 300]], atol=1e-12)


@pytest.mark.parametrize("D_mm", [
    [4, -2, -2, 2, -4, 2],          # Conf 1.1
    [2, 2, -4, 4, -2, -2],          # Conf 1.3
    [0, 0, 0, 5, -10, 5],           # Conf 3.1
    [-10, 5, 5, -10, 20, -10],      # Conf 3.5
    [10, -5, -5, 0, 0, 0],          # Conf 3.8
    [3, 1, -4, -6, 1, 5],           # arbitrary, out of plane
])
def test_zero_gravity_disks_match_closed_form_arc(D_mm):
    sol = solve(ROBOT, RodDrivenInputs(displacements_m=tuple(np.array(D_mm) * MM), gravity=False))
    assert sol.converged
    expected = _closed_form_disks(ROBOT, D_mm)
    assert sol.shape.shape == expected.shape == (23, 3)
    np.testing.assert_allclose(sol.shape, expected, atol=1e-6)
    # uniform curvature within each module
    th = sol.internal["theta_rad"].reshape(2, 11)
    np.testing.assert_allclose(th, th[:, :1] * np.ones((1, 11)), atol=1e-9)


@pytest.mark.parametrize("D_mm, tip_mm, mid_mm", [
    ([4, -2, -2, 2, -4, 2], (-174.27, 0, 859.25), (-58.32, 0, 434.80)),
    ([2, 2, -4, 4, -2, -2], (-87.13, -150.92, 859.25), None),
    ([0, 0, 0, 5, -10, 5], (-141.31, 0, 848.12), (0, 0, 440)),
    ([-10, 5, 5, -10, 20, -10], (504.74, 0, 641.48), None),
    ([10, -5, -5, 0, 0, 0], (-282.63, 0, 816.25), (-141.31, 0, 408.12)),
])
def test_zero_gravity_matches_notes_kinematic_limit(D_mm, tip_mm, mid_mm):
    sol = solve(ROBOT, RodDrivenInputs(displacements_m=tuple(np.array(D_mm) * MM), gravity=False))
    np.testing.assert_allclose(sol.tip * 1e3, tip_mm, atol=0.05)
    if mid_mm is not None:
        np.testing.assert_allclose(sol.shape[11] * 1e3, mid_mm, atol=0.05)


def test_rod_displacements_reproduce_inputs():
    D = np.array([4, -2, -2, 2, -4, 2]) * MM
    sol = solve(ROBOT, RodDrivenInputs(displacements_m=tuple(D), tip_force_n=(-1, 0.5, 0)))
    np.testing.assert_allclose(sol.internal["rod_displacements_m"].reshape(-1), D, atol=1e-12)


def test_segment_kinematics_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    S = ROBOT.segments
    x = rng.normal(scale=0.05, size=2 * S)
    x[4:6] = [1e-9, -2e-9]  # a nearly straight segment exercises the series forms
    work = assemble(ROBOT).work
    Fd = rng.normal(size=(S + 1, 3))
    Cd = np.zeros((S + 1, 3))
    g = np.zeros(2 * S)
    pot = kernels.load_gradient(x, 0.04, Fd, Cd, work["P"], work["Rs"], work["DPa"], work["DPb"],
                                work["Wa"], work["Wb"], g)
    h = 1e-6
    for i in (0, 1, 5, 17, 2 * S - 1):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        tmp = np.zeros(2 * S)
        fp = kernels.load_gradient(
            xp, 0.04, Fd, Cd, work["P"], work["Rs"], work["DPa"], work["DPb"], work["Wa"], work["Wb"], tmp
        )
        fm = kernels.load_gradient(
            xm, 0.04, Fd, Cd, work["P"], work["Rs"], work["DPa"], work["DPb"], work["Wa"], work["Wb"], tmp
        )
        assert g[i] == pytest.approx((fp - fm) / (2 * h), rel=1e-6, abs=1e-9)
    assert np.isfinite(pot)


def test_rotation_stays_orthonormal_and_disks_one_segment_apart_in_arc_length():
    sol = solve(ROBOT, RodDrivenInputs(displacements_m=(-10e-3, 5e-3, 5e-3, -10e-3, 20e-3, -10e-3)))
    R = sol.tip_rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    chords = np.linalg.norm(np.diff(sol.shape, axis=0), axis=1)
    th = sol.internal["theta_rad"]
    np.testing.assert_allclose(chords, 0.04 * np.sinc(th / 2 / np.pi), atol=1e-12)


@pytest.mark.parametrize("D, fragment", [
    ((1e-3,) * 5, "expected 6 values"),
    ((4e-3, -2e-3, -2e-3, 2e-3, -4e-3, 3e-3), "inconsistent redundant-rod displacement"),
    ((float("nan"), 0, 0, 0, 0, 0), "finite"),
])
def test_bad_displacements_are_rejected_with_a_clear_message(D, fragment):
    with pytest.raises(InputError, match=fragment):
        solve(ROBOT, RodDrivenInputs(displacements_m=D))
