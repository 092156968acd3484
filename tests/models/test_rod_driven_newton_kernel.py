"""The rod-driven statics' compiled Newton against the Python iteration it replaces (models.damped_newton on
the same KKT residual), and its Jacobian's chain reuse against a full recomputation per column."""
from __future__ import annotations

import numpy as np
import pytest

from models.rod_driven import RodDrivenInputs, kernels, solve, solver, unloaded_lock_reference
from models.rod_driven.model import assemble
from models.rod_driven.presets import preset

ROBOT = preset("yang-sma")
FREE = RodDrivenInputs(displacements_m=(4e-3, -2e-3, -2e-3, 2e-3, -4e-3, 2e-3), tip_force_n=(-1.0, 0.0, 0.0))
PLANT = dict(displacements_m=(3e-3, -1.5e-3, -1.5e-3, 1e-3, -2e-3, 1e-3), tip_force_n=(-0.5, 0.0, 0.0))


def _with_python_newton(monkeypatch, fn):
    with monkeypatch.context() as m:
        m.setattr(solver, "_newton", solver._python_newton)
        return fn()


def _assert_same(fast, slow):
    """The same iterates: the kernels do the Python iteration's floating-point operations in its order and
    solve each step with the same numpy call, so the results agree to the bit."""
    assert fast.iterations == slow.iterations
    assert fast.message == slow.message and fast.converged == slow.converged
    np.testing.assert_array_equal(fast.state, slow.state)
    np.testing.assert_array_equal(fast.shape, slow.shape)
    np.testing.assert_array_equal(fast.tip_rotation, slow.tip_rotation)
    np.testing.assert_array_equal(fast.internal["rod_forces_n"], slow.internal["rod_forces_n"])
    assert fast.residual == slow.residual


def _cases():
    ref = unloaded_lock_reference(ROBOT, RodDrivenInputs(**PLANT))
    locked = RodDrivenInputs(**PLANT, lock_friction_n=(5.0, 5.0), lock_reference=ref)
    warm_from = solve(ROBOT, RodDrivenInputs(**PLANT, lock_friction_n=(0.0, 0.0)))
    moved = dict(PLANT, tip_force_n=(-0.7, 0.1, 0.0))
    free = solve(ROBOT, RodDrivenInputs(**PLANT, lock_friction_n=(0.0, 0.0)))
    D = PLANT["displacements_m"]
    return {
        "cold free": lambda: solve(ROBOT, FREE),
        "cold locked (continuation in the smoothing)": lambda: solve(ROBOT, locked),
        "cold locked, unloaded reference": lambda: solve(ROBOT, RodDrivenInputs(**PLANT, sma_current_a=1.0)),
        "warm plant step": lambda: solve(ROBOT, RodDrivenInputs(**moved, lock_friction_n=(5.0, 5.0),
                                                                 lock_reference=ref), guess=warm_from.state),
        # far from the guess: backtracked steps and Jacobians rebuilt after weak contractions
        "locked, loaded from the free state": lambda: solve(ROBOT, RodDrivenInputs(
            displacements_m=D, tip_force_n=(-3.0, 1.0, 0.0), lock_friction_n=(5.0, 5.0), lock_reference=ref),
            guess=free.state),
        "locked from the straight state": lambda: solve(ROBOT, RodDrivenInputs(
            **PLANT, lock_friction_n=(2.0, 2.0), lock_reference="straight"), guess=free.state),
        "heavy tip load": lambda: solve(ROBOT, RodDrivenInputs(
            displacements_m=D, tip_force_n=(-6.0, 2.0, 1.0), lock_friction_n=(0.0, 0.0)), guess=free.state),
        "backtracking from a wild guess": lambda: solve(ROBOT, RodDrivenInputs(**PLANT, lock_friction_n=(0.0, 0.0)),
                                                        guess=5.0 * np.sin(1.7 * np.arange(48)), max_iter=30),
        "iteration limit": lambda: solve(ROBOT, FREE, max_iter=2),
        "iteration limit, locked": lambda: solve(ROBOT, locked, max_iter=3),
    }


@pytest.mark.parametrize("name", list(_cases()))
def test_the_compiled_newton_takes_the_python_iterations_steps(name, monkeypatch):
    run = _cases()[name]
    fast = run()
    slow = _with_python_newton(monkeypatch, run)
    _assert_same(fast, slow)
    if name == "iteration limit":
        assert fast.message == "max iterations reached" and fast.iterations == 2


def test_an_unsolvable_step_is_named_as_the_python_iteration_names_it(monkeypatch):
    def singular(a, b):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(np.linalg, "solve", singular)
    fast = solve(ROBOT, FREE)
    slow = _with_python_newton(monkeypatch, lambda: solve(ROBOT, FREE))
    assert fast.message == slow.message == "singular Jacobian" and not fast.converged
    _assert_same(fast, slow)


def test_an_already_converged_guess_takes_no_step_and_keeps_its_state():
    sol = solve(ROBOT, FREE)
    again = solve(ROBOT, FREE, guess=sol.state)
    assert again.iterations == 0 and again.converged
    np.testing.assert_array_equal(again.state, sol.state)
    np.testing.assert_array_equal(again.shape, sol.shape)


def test_the_jacobian_reusing_the_proximal_chain_equals_a_full_recomputation_per_column():
    asm = assemble(ROBOT)
    sol = solve(ROBOT, FREE)
    friction, tension = solver.lock_levels(ROBOT, FREE)
    D = np.ascontiguousarray(solver.check_displacements(ROBOT, FREE.displacements_m)[:, :2].reshape(-1))
    pb = solver._problem(ROBOT, FREE, friction, tension, D, np.zeros(asm.Smat.shape[0]))
    n, m = asm.n_x, asm.n_tau
    S = ROBOT.segments
    x = sol.state[:n] + 0.01 * np.sin(np.arange(n))      # a state away from symmetry: every column differs
    tau = sol.state[n:].copy()
    L, r, h = ROBOT.segment_length_m, ROBOT.rod_radius_m, 1e-7
    work = lambda: (np.zeros((S + 1, 3)), np.zeros((S + 1, 3, 3)), *(np.zeros((S, 3)) for _ in range(4)))  # noqa: E731
    P, Rs, DPa, DPb, Wa, Wb = work()
    g_work, g_pert, res, J = np.zeros(n), np.zeros(n), np.zeros(n + m), np.zeros((n + m, n + m))
    # bending and friction off: the x block of J is the forward difference of the load/SMA gradient alone
    kernels.kkt_system(x, tau, pb.D, asm.A, L, pb.Fd, pb.Cd, r, asm.scos, asm.ssin, pb.sk, pb.spre, 0.0,
                       np.zeros_like(asm.EIr), asm.rcos, asm.rsin, asm.Smat, np.zeros_like(pb.f_site), pb.ref, pb.eps,
                       P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, True, h)
    ref_chain = work()
    g0 = np.zeros(n)
    kernels.nonlocal_gradient(x, L, pb.Fd, pb.Cd, r, asm.scos, asm.ssin, pb.sk, pb.spre, *ref_chain, g0)
    np.testing.assert_array_equal(P, ref_chain[0])       # the chain of x is restored for the caller
    np.testing.assert_array_equal(Rs, ref_chain[1])
    want = np.zeros((n, n))
    for j in range(n):
        xp = x.copy()
        xp[j] += h
        g = np.zeros(n)
        kernels.nonlocal_gradient(xp, L, pb.Fd, pb.Cd, r, asm.scos, asm.ssin, pb.sk, pb.spre, *work(), g)
        want[:, j] = (g - g0) / h
    np.testing.assert_array_equal(J[:n, :n], want)
