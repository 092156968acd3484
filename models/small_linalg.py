"""Dense linear solves for the compiled kernels: small systems (3-60 unknowns), no allocation, no exceptions.

numba's ``np.linalg.solve`` calls LAPACK but compiles its error paths (string formatting, ``LinAlgError``) into
every caller, several seconds of a cold compile; a singular system there raises out of the kernel.  These
return False instead, so the caller can damp and retry.
"""
from __future__ import annotations

import numpy as np

from models.jit import kernel


@kernel
def _pivot(A, k, n):
    """Row of the largest |A[i, k]|, i >= k, swapped into row k (all n columns); -1 if it is 0 or not finite."""
    p = k
    amax = abs(A[k, k])
    for i in range(k + 1, n):
        if abs(A[i, k]) > amax:
            amax = abs(A[i, k])
            p = i
    if amax == 0.0 or not np.isfinite(amax):
        return -1
    if p != k:
        for j in range(n):
            tmp = A[k, j]
            A[k, j] = A[p, j]
            A[p, j] = tmp
    return p


@kernel
def _back_substitute(A, b, n):
    """b <- U^-1 b with U the upper triangle of A[:n, :n], in place."""
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, n):
            acc -= A[k, j] * b[j]
        b[k] = acc / A[k, k]


@kernel
def solve_small(A, b, n):
    """Gaussian elimination with partial pivoting on A[:n,:n] x = b[:n], in place; False if singular."""
    for k in range(n):
        p = _pivot(A, k, n)
        if p < 0:
            return False
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            fac = A[i, k] * inv
            if fac != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= fac * A[k, j]
                b[i] -= fac * b[k]
    _back_substitute(A, b, n)
    return True


@kernel
def lu_factor(A, n, prow):
    """LU with partial pivoting of A[:n,:n] in place (multipliers below the diagonal); pivot rows
    as floats in A[prow, :n].  False if singular."""
    for k in range(n):
        p = _pivot(A, k, n)
        if p < 0:
            return False
        A[prow, k] = p
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            fac = A[i, k] * inv
            A[i, k] = fac
            if fac != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= fac * A[k, j]
    return True


@kernel
def lu_solve(A, n, prow, b):
    """Solve with the factors of :func:`lu_factor`, b in place."""
    for k in range(n):
        p = int(A[prow, k])
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        for i in range(k + 1, n):
            b[i] -= A[i, k] * b[k]
    _back_substitute(A, b, n)
