"""The damped Newton of the paper-000 statics as one compiled kernel.

:func:`damped_newton_kkt` is ``models.damped_newton.damped_newton(..., on_no_descent="creep")`` on the KKT
residual of :func:`kernels.kkt_system` with the solver's block norm, step for step: the same LAPACK solve
of ``J dz = -r``, the same Armijo backtracking by halving down to ``min_step``, the same chord rule (the
Jacobian is kept while a full step contracts the residual tenfold) and the same creep step when no step
descends.  One difference in work, none in results: the Jacobian is built only when a step is about to be
solved (the residual of a Jacobian evaluation is the same, bit for bit, as that of a plain one), so a state
that is already converged costs one residual.

A singular Jacobian (or, compiled, a non-finite one: numba's solve rejects it where numpy's would go on)
raises ``numpy.linalg.LinAlgError`` out of the kernel; the caller then repeats the solve with the Python
iteration, which names the failure as before.
"""
from __future__ import annotations

import math

import numpy as np

from models.damped_newton import ARMIJO, CHORD_CONTRACTION, CONVERGED, ITERATION_LIMIT, NOT_FINITE
from models.jit import kernel

from .kernels import kkt_system

FD_STEP = 1e-7   # rad: forward-difference step of the load/SMA block of the Jacobian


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
    a = _abs_max(res, 0, n)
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
def evaluate_kkt(z, x, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat, f, ref,
                 eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, with_jacobian):
    """:func:`kernels.kkt_system` at the state z = (x, tau); x is a work copy of z[:n].  Returns Pi (J)."""
    n = x.shape[0]
    for i in range(n):
        x[i] = z[i]
    return kkt_system(x, z[n:], D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                      Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, with_jacobian, FD_STEP)


@kernel
def damped_newton_kkt(z, trial, x, res, res_trial, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr,
                      rcos, rsin, Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, J, tol, max_iter,
                      min_step):
    """Solve the KKT system from z (updated in place); returns (residual norm, iterations, status).

    status: ``models.damped_newton`` codes (CONVERGED, ITERATION_LIMIT, NOT_FINITE).  trial, x, res,
    res_trial, P ... g_pert, J are work arrays; on return P and Rs hold the disk poses at z.
    """
    n = x.shape[0]
    evaluate_kkt(z, x, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat, f, ref,
                 eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, False)
    jacobian_stale = True       # J does not belong to z: build it before the next solve
    current = block_norm(res, n)
    it = 0
    status = ITERATION_LIMIT
    while it < max_iter:
        if not math.isfinite(current):
            status = NOT_FINITE
            break
        if current <= tol:
            status = CONVERGED
            break
        if jacobian_stale:
            evaluate_kkt(z, x, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat, f,
                         ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, True)
            jacobian_stale = False
        step = np.linalg.solve(J, -res)
        it += 1
        merit = np.dot(res, res)
        alpha = 1.0
        accepted = False
        while alpha >= min_step:
            _take_step(z, step, alpha, trial)
            evaluate_kkt(trial, x, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat,
                         f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res_trial, J, False)
            if _all_finite(res_trial) and np.dot(res_trial, res_trial) <= (1.0 - ARMIJO * alpha) * merit:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:        # creep: the shortest step anyway
            _take_step(z, step, alpha, trial)
            evaluate_kkt(trial, x, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin, Smat,
                         f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res_trial, J, False)
        chord = accepted and alpha == 1.0 and block_norm(res_trial, n) <= CHORD_CONTRACTION * current
        for i in range(z.shape[0]):
            z[i] = trial[i]
            res[i] = res_trial[i]
        if not chord:
            jacobian_stale = True
        current = block_norm(res, n)
    if current <= tol:
        status = CONVERGED
    return current, it, status
