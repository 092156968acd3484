"""models.twin_pivot.kernels: the Jacobian, which re-evaluates each column from its own joint on, equals full
forward-difference evaluations of ``residual`` bit for bit, and leaves the work arrays at the base state."""
from __future__ import annotations

import numpy as np
import pytest

from models.twin_pivot import kernels
from models.twin_pivot.presets import preset
from models.twin_pivot.solver import assemble

STEP = 1e-7
WORK = ("P", "R", "E", "span_len", "span_unit", "T", "normal", "angle", "scratch")


def _problem(name: str, seed: int):
    """Constant arguments of ``residual`` for a bent, loaded state with mixed friction levels and directions."""
    robot = preset(name)
    asm = assemble(robot)
    n, nc = robot.joints, robot.cables
    rng = np.random.default_rng(seed)
    F_ext = rng.normal(0.0, 0.05, (n + 1, 3))
    C_ext = rng.normal(0.0, 1e-3, (n + 1, 3))
    F_ext[0] = C_ext[0] = 0.0
    sdir = rng.choice([-1.0, 0.0, 1.0, 0.37], (n + 1, nc))
    args = (asm.axis, asm.L, asm.EI, asm.h, asm.m_disc, asm.m_rod, asm.holes, asm.end_disc, rng.uniform(0.0, 4.0, nc),
            robot.friction_mu0, robot.friction_mu1_per_rad, asm.fric_mask, sdir, robot.cable_linear_density_kg_m,
            asm.m_lock, np.array([0.0, 9.81, 0.0]), F_ext, C_ext, True)
    return robot, args, rng.normal(0.0, 0.08, n)


def _work(robot):
    n, nc = robot.joints, robot.cables
    return {"P": np.zeros((n + 1, 3)), "R": np.zeros((n + 1, 3, 3)), "E": np.zeros((n, 3)),
            "span_len": np.zeros((n, nc)), "span_unit": np.zeros((n, nc, 3)), "T": np.zeros((n, nc)),
            "normal": np.zeros((n + 1, nc)), "angle": np.zeros((n + 1, nc)), "scratch": np.zeros((6, n + 1, 3))}


def _full(beta, args, robot):
    """``residual`` from fresh work arrays: the residual and the state it leaves."""
    w = _work(robot)
    res = np.zeros(robot.joints)
    kernels.residual(beta.copy(), *args, res, *(w[k] for k in WORK))
    return res, w


@pytest.mark.parametrize("name,seed", [("twin-pivot-one-section", 0), ("twin-pivot", 1)])
def test_jacobian_equals_full_forward_differences_bit_for_bit(name, seed):
    robot, args, beta = _problem(name, seed)
    n = robot.joints
    res0, w = _full(beta, args, robot)
    J = np.zeros((n, n))
    b = beta.copy()
    kernels.jacobian(b, *args, res0, J, STEP, *(w[k] for k in WORK))
    expected = np.empty((n, n))
    for k in range(n):
        bp = beta.copy()
        bp[k] += STEP
        expected[:, k] = (_full(bp, args, robot)[0] - res0) / STEP
    assert np.array_equal(J, expected)
    assert np.array_equal(b, beta)
    _, base = _full(beta, args, robot)
    for key in WORK[:-1]:
        assert np.array_equal(w[key], base[key]), key
    assert np.array_equal(w["scratch"][4:], base["scratch"][4:])   # the body loads


@pytest.mark.parametrize("start", [0, 1, 7, 13, 19])
def test_residual_from_a_joint_on_equals_a_full_evaluation(start):
    robot, args, beta = _problem("twin-pivot-one-section", 2)
    _, w = _full(beta, args, robot)
    moved = beta.copy()
    moved[start:] += np.linspace(0.01, 0.05, robot.joints - start)
    res = np.zeros(robot.joints)
    kernels.residual_from(start, moved.copy(), *args, res, *(w[k] for k in WORK))
    expected, full = _full(moved, args, robot)
    assert np.array_equal(res, expected)
    for key in ("P", "R", "span_len", "T", "normal"):
        assert np.array_equal(w[key], full[key]), key


def test_a_repeated_evaluation_is_skipped_only_for_the_same_problem_angles_and_friction_levels():
    from models.twin_pivot.solver import _evaluate, _Problem

    robot = preset("twin-pivot-one-section")
    asm = assemble(robot)
    n, nc = robot.joints, robot.cables

    def problem(tensions):
        return _Problem(asm, np.asarray(tensions, float), np.array([0.0, 9.81, 0.0]), np.zeros((n + 1, 3)),
                        np.zeros((n + 1, 3)), np.ones((n + 1, nc)), robot.friction_mu0, robot.friction_mu1_per_rad,
                        robot.cable_linear_density_kg_m)

    def fresh(pb, beta):
        """The same evaluation from clean work arrays (the skip bypassed)."""
        asm.work["last"] = None
        return _evaluate(pb, beta, False)[0].copy(), asm.work["T"].copy()

    beta = np.linspace(0.0, 0.05, n)
    pb, other = problem([2.0, 0.5, 0.5]), problem([0.5, 2.0, 0.5])
    _evaluate(pb, beta, True)
    pb.sdir[3:9, 0] = -0.4                      # friction levels changed in place (as the stick solve does)
    res, T = _evaluate(pb, beta, False)[0].copy(), asm.work["T"].copy()
    assert np.array_equal(res, fresh(pb, beta)[0]) and np.array_equal(T, fresh(pb, beta)[1])
    other.sdir = pb.sdir.copy()
    fresh(other, beta)                          # another problem overwrote the work arrays
    assert np.array_equal(_evaluate(pb, beta, False)[0].copy(), fresh(pb, beta)[0])
    _evaluate(pb, beta, False)
    nudged = beta.copy()
    nudged[-1] += 1e-9
    assert np.array_equal(_evaluate(pb, nudged, False)[0].copy(), fresh(pb, nudged)[0])
