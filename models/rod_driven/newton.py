"""The damped Newton of the paper-000 statics, its work done in compiled kernels.

:func:`newton_advance` runs ``models.damped_newton.damped_newton(..., on_no_descent="creep")`` on the KKT
residual of :func:`kernels.kkt_system` with the solver's block norm, step for step: the same Armijo
backtracking by halving down to ``min_step``, the same chord rule (the Jacobian is kept while a full step
contracts the residual tenfold), the same creep step when no step descends.  It stops each time a Newton step
``J dz = -r`` is to be solved: the caller solves it with ``numpy.linalg.solve``, as ``damped_newton`` does (the
same LAPACK, a singular J named the same way), and hands the step back.

One difference in work, none in results: the Jacobian is built only when a step is about to be solved (the
residual of a Jacobian evaluation is the same, bit for bit, as that of a plain one), so a state that is
already converged costs one residual.
"""
from __future__ import annotations

import math

import numpy as np

from models.damped_newton import ARMIJO, CHORD_CONTRACTION, CONVERGED, ITERATION_LIMIT, NOT_FINITE
from models.jit import kernel

from .kernels import kkt_system

FD_STEP = 1e-7      # rad: forward-difference step of the load/SMA block of the Jacobian
NEED_STEP = -1      # newton_advance's answer while a step is to be solved (other answers: damped_newton codes)
# Flags and indices handed to other kernels are wrapped in bool()/int(): numba would compile a callee once more
# for every literal constant argument.


@kernel
def _abs_max(v, lo, hi):
    """max |v[lo:hi]| like ``np.max(np.abs(...))``: NaN if any entry is NaN; 0 for an empty range."""
    if hi <= lo:
        return 0.0
    m = abs(v[lo])
    if m != m:
        return m
    for i in range(lo + 1, hi):
        a = abs(v[i])
        if a != a:
            return a
        if a > m:
            m = a
    return m


@kernel
def block_norm(res, n):
    """max(|res[:n]|_inf, |res[n:]|_inf) as the Python ``max`` of the two block maxima (N m or m)."""
    a = _abs_max(res, int(0), n)
    b = _abs_max(res, n, res.shape[0])
    return b if b > a else a


@kernel
def _all_finite(v):
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


@kernel
def _take_step(z, step, alpha, trial):
    """trial = z + alpha * step, element by element."""
    for i in range(z.shape[0]):
        trial[i] = z[i] + alpha * step[i]


@kernel
def evaluate_kkt(z, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat, f,
                 ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, with_jacobian):
    """:func:`kernels.kkt_system` at the state z = (x, tau); x and tau are work copies of z's parts.  Returns Pi (J)."""
    n = x.shape[0]
    for i in range(n):
        x[i] = z[i]
    for k in range(tau.shape[0]):
        tau[k] = z[n + k]
    return kkt_system(x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                      Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, with_jacobian, FD_STEP)


@kernel
def newton_advance(z, step, take_step, progress, trial, x, tau, res, res_trial, D_in, A, seg_len, Fd, Cd, r, scos,
                   ssin, sk, spre, k_back, EIr, rcos, rsin, Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work,
                   g_pert, J, tol, max_iter, min_step):
    """Run the damped Newton from z (updated in place) until a step must be solved or the iteration ends.

    First call ``take_step=False``: evaluates z.  Then, while it returns NEED_STEP, the caller solves
    ``step = numpy.linalg.solve(J, -res)`` and calls again with ``take_step=True``.  Any other answer is the
    final ``models.damped_newton`` status.  progress (3,) carries [residual norm, iterations, Jacobian stale]
    between calls; trial ... g_pert are work arrays; on return P and Rs hold the disk poses at z.
    """
    n = x.shape[0]
    if take_step:
        current = progress[0]
        it = int(progress[1])
        jacobian_stale = progress[2] != 0.0
        it += 1
        merit = np.dot(res, res)
        alpha = 1.0
        accepted = False
        while alpha >= min_step:
            _take_step(z, step, alpha, trial)
            evaluate_kkt(trial, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                         Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res_trial, J, bool(False))
            if _all_finite(res_trial) and np.dot(res_trial, res_trial) <= (1.0 - ARMIJO * alpha) * merit:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:        # creep: the shortest step anyway
            _take_step(z, step, alpha, trial)
            evaluate_kkt(trial, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                         Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res_trial, J, bool(False))
        chord = accepted and alpha == 1.0 and block_norm(res_trial, n) <= CHORD_CONTRACTION * current
        for i in range(z.shape[0]):
            z[i] = trial[i]
            res[i] = res_trial[i]
        if not chord:
            jacobian_stale = True   # damped_newton re-evaluates z with its Jacobian; the residual is this one
        current = block_norm(res, n)
    else:
        evaluate_kkt(z, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat, f,
                     ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, bool(False))
        jacobian_stale = True
        current = block_norm(res, n)
        it = 0
    status = ITERATION_LIMIT
    if it < max_iter:
        if not math.isfinite(current):
            status = NOT_FINITE
        elif current <= tol:
            status = CONVERGED
        else:
            if jacobian_stale:
                evaluate_kkt(z, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                             Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, bool(True))
                jacobian_stale = False
            status = NEED_STEP
    if status != NEED_STEP and current <= tol:
        status = CONVERGED
    progress[0] = current
    progress[1] = it
    progress[2] = 1.0 if jacobian_stale else 0.0
    return status
