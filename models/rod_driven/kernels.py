"""Numba kernels of the paper-000 statics: segment kinematics, generalized forces, Hessian.

Coordinates: x[2s] = a_s = theta_s cos phi_s, x[2s+1] = b_s = theta_s sin phi_s (singularity-free
replacement of Eq. (1)).  Segment transform (Eq. B1) in closed form with t = a^2 + b^2:
    p = l [a f1, b f1, f2],   R = exp([v]x),  v = (-b, a, 0),  f1 = (1-cos th)/t,  f2 = sin th / th.
Every function writes into caller-provided arrays (no allocation in the hot loop).  Gradients are of
the total potential Pi (J); generalized forces of Eq. (13) are Q = -grad Pi.
"""
from __future__ import annotations

import math

import numpy as np

from models.jit import kernel

_SERIES_T = 1e-2  # below this theta^2 the Taylor forms are used (error < 1e-15)


@kernel
def _coeffs(t):
    """f1, f2, f3 = (th - sin th)/th^3, g1 = df1/dt, g2 = df2/dt at t = theta^2."""
    if t < _SERIES_T:
        f1 = 0.5 - t / 24.0 + t * t / 720.0 - t * t * t / 40320.0 + t ** 4 / 3628800.0
        f2 = 1.0 - t / 6.0 + t * t / 120.0 - t * t * t / 5040.0 + t ** 4 / 362880.0
        f3 = 1.0 / 6.0 - t / 120.0 + t * t / 5040.0 - t * t * t / 362880.0
        g1 = -1.0 / 24.0 + t / 360.0 - t * t / 13440.0 + t * t * t / 907200.0
        g2 = -1.0 / 6.0 + t / 60.0 - t * t / 1680.0 + t * t * t / 90720.0
    else:
        th = math.sqrt(t)
        s, c = math.sin(th), math.cos(th)
        f1 = (1.0 - c) / t
        f2 = s / th
        f3 = (th - s) / (t * th)
        g1 = (th * s - 2.0 * (1.0 - c)) / (2.0 * t * t)
        g2 = (th * c - s) / (2.0 * t * th)
    return f1, f2, f3, g1, g2


@kernel
def forward_chain(x, seg_len, P, Rs, DPa, DPb, Wa, Wb):
    """Disk poses P (S+1, 3), Rs (S+1, 3, 3) in the base frame, and per-segment local derivatives.

    DPa/DPb (S, 3): dp/da, dp/db of segment s in the frame of its proximal disk.
    Wa/Wb (S, 3): angular-velocity Jacobian columns of that segment, same frame.
    """
    for i in range(3):
        P[0, i] = 0.0
        for j in range(3):
            Rs[0, i, j] = 1.0 if i == j else 0.0
    forward_chain_from(x, seg_len, P, Rs, DPa, DPb, Wa, Wb, int(0))   # int(): no literal-0 specialisation


@kernel
def forward_chain_from(x, seg_len, P, Rs, DPa, DPb, Wa, Wb, first):
    """:func:`forward_chain` for segments ``first``.. only: P[:first+1], Rs[:first+1] must already hold the
    poses of x (each segment's values depend only on its own coordinates and the pose of its base)."""
    S = x.shape[0] // 2
    l = seg_len
    for s in range(first, S):
        a = x[2 * s]
        b = x[2 * s + 1]
        t = a * a + b * b
        f1, f2, f3, g1, g2 = _coeffs(t)
        pl0 = l * a * f1
        pl1 = l * b * f1
        pl2 = l * f2
        DPa[s, 0] = l * (f1 + 2.0 * a * a * g1)
        DPa[s, 1] = l * 2.0 * a * b * g1
        DPa[s, 2] = l * 2.0 * a * g2
        DPb[s, 0] = l * 2.0 * a * b * g1
        DPb[s, 1] = l * (f1 + 2.0 * b * b * g1)
        DPb[s, 2] = l * 2.0 * b * g2
        Wa[s, 0] = -f3 * a * b
        Wa[s, 1] = 1.0 - f3 * b * b
        Wa[s, 2] = -f1 * b
        Wb[s, 0] = -1.0 + f3 * a * a
        Wb[s, 1] = f3 * a * b
        Wb[s, 2] = f1 * a
        # R = I + f2 K + f1 K^2, K = [[0,0,a],[0,0,b],[-a,-b,0]]
        r00 = 1.0 - f1 * a * a
        r01 = -f1 * a * b
        r02 = f2 * a
        r10 = -f1 * a * b
        r11 = 1.0 - f1 * b * b
        r12 = f2 * b
        r20 = -f2 * a
        r21 = -f2 * b
        r22 = 1.0 - f1 * t
        for i in range(3):
            q0 = Rs[s, i, 0]
            q1 = Rs[s, i, 1]
            q2 = Rs[s, i, 2]
            P[s + 1, i] = P[s, i] + q0 * pl0 + q1 * pl1 + q2 * pl2
            Rs[s + 1, i, 0] = 0.0 + q0 * r00 + q1 * r10 + q2 * r20
            Rs[s + 1, i, 1] = 0.0 + q0 * r01 + q1 * r11 + q2 * r21
            Rs[s + 1, i, 2] = 0.0 + q0 * r02 + q1 * r12 + q2 * r22


@kernel
def load_gradient(x, seg_len, Fd, Cd, P, Rs, DPa, DPb, Wa, Wb, out):
    """Write grad of the load potential (-sum F.P, couples as generalized forces) into ``out``.

    Fd (S+1, 3): force on each disk (N, base frame), Cd (S+1, 3): couple on each disk (N m).
    Returns the potential -sum_k Fd_k . P_k (J), couples excluded.
    """
    forward_chain(x, seg_len, P, Rs, DPa, DPb, Wa, Wb)
    S = x.shape[0] // 2
    pot = 0.0
    for k in range(S + 1):
        pot -= Fd[k, 0] * P[k, 0] + Fd[k, 1] * P[k, 1] + Fd[k, 2] * P[k, 2]
    load_gradient_on_chain(S, Fd, Cd, P, Rs, DPa, DPb, Wa, Wb, out)
    return pot


@kernel
def load_gradient_on_chain(S, Fd, Cd, P, Rs, DPa, DPb, Wa, Wb, out):
    """The gradient part of :func:`load_gradient` from the chain already in P ... Wb (the distal sweep)."""
    fs0 = 0.0
    fs1 = 0.0
    fs2 = 0.0
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    for i in range(S, 0, -1):
        # mom about P_i of everything distal to disk i (inclusive); fs = sum of forces on disks >= i
        if i < S:
            dx = P[i + 1, 0] - P[i, 0]
            dy = P[i + 1, 1] - P[i, 1]
            dz = P[i + 1, 2] - P[i, 2]
            m0 += dy * fs2 - dz * fs1
            m1 += dz * fs0 - dx * fs2
            m2 += dx * fs1 - dy * fs0
        m0 += Cd[i, 0]
        fs0 += Fd[i, 0]
        m1 += Cd[i, 1]
        fs1 += Fd[i, 1]
        m2 += Cd[i, 2]
        fs2 += Fd[i, 2]
        s = i - 1
        qa = 0.0
        qb = 0.0
        for c in range(3):
            fl = Rs[s, 0, c] * fs0 + Rs[s, 1, c] * fs1 + Rs[s, 2, c] * fs2
            ml = Rs[s, 0, c] * m0 + Rs[s, 1, c] * m1 + Rs[s, 2, c] * m2
            qa += DPa[s, c] * fl + Wa[s, c] * ml
            qb += DPb[s, c] * fl + Wb[s, c] * ml
        out[2 * s] = -qa
        out[2 * s + 1] = -qb


@kernel
def _sinc_half(t):
    """h = sin(th/2)/(th/2) and dh/dt at t = theta^2."""
    if t < _SERIES_T:
        h = 1.0 - t / 24.0 + t * t / 1920.0 - t * t * t / 322560.0
        dh = -1.0 / 24.0 + t / 960.0 - t * t / 107520.0
    else:
        u = 0.5 * math.sqrt(t)
        h = math.sin(u) / u
        dh = (u * math.cos(u) - math.sin(u)) / (8.0 * u * u * u)
    return h, dh


@kernel
def sma_gradient(x, seg_len, r, scos, ssin, sk, spre, out):
    """Add grad of the SMA spring energy sum 1/2 k max(0, l_s - l + pre)^2 to ``out``; return energy.

    l_s = sinc(theta/2) (l - r (a cos Om + b sin Om)) is the chord between the two anchors (Eqs. 15-16)
    of the spring of segment s (columns: up to 3 springs, k = 0 for none).
    """
    S = x.shape[0] // 2
    energy = 0.0
    for s in range(S):
        a = x[2 * s]
        b = x[2 * s + 1]
        t = a * a + b * b
        h, dh = _sinc_half(t)
        for q in range(scos.shape[1]):
            k = sk[s, q]
            if k == 0.0:
                continue
            lom = seg_len - r * (a * scos[s, q] + b * ssin[s, q])
            ls = h * lom
            e = ls - seg_len + spre[s, q]
            if e <= 0.0:
                continue
            energy += 0.5 * k * e * e
            out[2 * s] += k * e * (dh * 2.0 * a * lom - h * r * scos[s, q])
            out[2 * s + 1] += k * e * (dh * 2.0 * b * lom - h * r * ssin[s, q])
    return energy


@kernel
def elastic_terms(x, k_back, EIr, rcos, rsin, r, seg_len, grad, H, with_hessian):
    """Set grad (and 2x2 Hessian blocks of H if with_hessian) of the bending energy; return the energy.

    U_s = 1/2 t [EI_ba / l + sum_rods EI_ro / (l + eta)], eta = -r (a cos w + b sin w)
    (notes §2.4: kappa_rod = theta / (l + eta), Q_el = -dU/dq).
    """
    S = x.shape[0] // 2
    energy = 0.0
    for s in range(S):
        a = x[2 * s]
        b = x[2 * s + 1]
        t = a * a + b * b
        S0 = k_back
        S1a = 0.0
        S1b = 0.0
        S2aa = 0.0
        S2ab = 0.0
        S2bb = 0.0
        for q in range(EIr.shape[1]):
            ei = EIr[s, q]
            if ei == 0.0:
                continue
            c = rcos[s, q]
            sn = rsin[s, q]
            L = seg_len - r * (a * c + b * sn)
            inv = 1.0 / L
            S0 += ei * inv
            S1a += ei * r * c * inv * inv
            S1b += ei * r * sn * inv * inv
            w = 2.0 * ei * r * r * inv * inv * inv
            S2aa += w * c * c
            S2ab += w * c * sn
            S2bb += w * sn * sn
        energy += 0.5 * t * S0
        grad[2 * s] = a * S0 + 0.5 * t * S1a
        grad[2 * s + 1] = b * S0 + 0.5 * t * S1b
        if with_hessian:
            H[2 * s, 2 * s] += S0 + 2.0 * a * S1a + 0.5 * t * S2aa
            H[2 * s, 2 * s + 1] += a * S1b + b * S1a + 0.5 * t * S2ab
            H[2 * s + 1, 2 * s] += a * S1b + b * S1a + 0.5 * t * S2ab
            H[2 * s + 1, 2 * s + 1] += S0 + 2.0 * b * S1b + 0.5 * t * S2bb
    return energy


@kernel
def friction_terms(x, Smat, f, ref, eps, grad, H, with_hessian):
    """Add grad (and Hessian) of sum_c f_c (sqrt(d_c^2 + eps^2) - eps), d_c = Smat_c . x - ref_c.

    The smooth |d| of the friction potential: -sgn(D) f dD = -d(f |D|) (Eq. 21, notes §7).  Its slope
    f d / sqrt(d^2 + eps^2) is a regularised sign: the friction force rises smoothly from 0 to +-f over
    a sliding of a few eps (stick with stiffness f/eps, then slip at f), so Newton never meets the jump
    of a bare sign().  Returns the friction potential (J).
    """
    C = Smat.shape[0]
    n = x.shape[0]
    energy = 0.0
    for c in range(C):
        if f[c] == 0.0:
            continue
        d = -ref[c]
        for i in range(n):
            d += Smat[c, i] * x[i]
        root = math.sqrt(d * d + eps * eps)
        energy += f[c] * (root - eps)
        slope = f[c] * d / root
        for i in range(n):
            grad[i] += slope * Smat[c, i]
        if with_hessian:
            curv = f[c] * eps * eps / (root * root * root)
            for i in range(n):
                si = Smat[c, i]
                if si == 0.0:
                    continue
                for j in range(n):
                    H[i, j] += curv * si * Smat[c, j]
    return energy


@kernel
def nonlocal_gradient(x, seg_len, Fd, Cd, r, scos, ssin, sk, spre, P, Rs, DPa, DPb, Wa, Wb, out):
    """grad of load + SMA potentials into ``out``; returns their energy (couples excluded)."""
    pot = load_gradient(x, seg_len, Fd, Cd, P, Rs, DPa, DPb, Wa, Wb, out)
    pot += sma_gradient(x, seg_len, r, scos, ssin, sk, spre, out)
    return pot


@kernel
def kkt_system(x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
               Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, with_jacobian, fd_step):
    """KKT residual res = [grad Pi - A^T tau ; A x - D_in] and (optionally) its Jacobian J.

    The elastic and friction blocks of J are analytic; the load/SMA block is a forward difference of
    the analytic load gradient (step ``fd_step`` rad).  Returns Pi (J).
    """
    n = x.shape[0]
    m = tau.shape[0]
    if with_jacobian:
        for i in range(n + m):
            for j in range(n + m):
                J[i, j] = 0.0
    energy = nonlocal_gradient(x, seg_len, Fd, Cd, r, scos, ssin, sk, spre, P, Rs, DPa, DPb, Wa, Wb, g_work)
    if with_jacobian:
        # columns last to first: perturbing segment j // 2 leaves the chain of the segments before it as it
        # was, so only the rest of the chain is recomputed (the same values a full recomputation gives)
        S = n // 2
        for j in range(n - 1, -1, -1):
            for i in range(n):
                g_pert[i] = 0.0
            xj = x[j]
            x[j] = xj + fd_step
            forward_chain_from(x, seg_len, P, Rs, DPa, DPb, Wa, Wb, j // 2)
            load_gradient_on_chain(S, Fd, Cd, P, Rs, DPa, DPb, Wa, Wb, g_pert)
            sma_gradient(x, seg_len, r, scos, ssin, sk, spre, g_pert)
            x[j] = xj
            for i in range(n):
                J[i, j] = (g_pert[i] - g_work[i]) / fd_step
        # restore the chain of the unperturbed state for the caller
        forward_chain(x, seg_len, P, Rs, DPa, DPb, Wa, Wb)
    for i in range(n):
        res[i] = g_work[i]
    g_el = g_pert
    energy += elastic_terms(x, k_back, EIr, rcos, rsin, r, seg_len, g_el, J, with_jacobian)
    for i in range(n):
        res[i] += g_el[i]
    energy += friction_terms(x, Smat, f, ref, eps, res, J, with_jacobian)
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += A[k, i] * tau[k]
        res[i] -= acc
    for k in range(m):
        acc = -D_in[k]
        for i in range(n):
            acc += A[k, i] * x[i]
        res[n + k] = acc
        if with_jacobian:
            for i in range(n):
                J[n + k, i] = A[k, i]
                J[i, n + k] = -A[k, i]
    return energy


# -- the damped Newton on the KKT system -----------------------------------------------------------------------
# newton_advance runs models.damped_newton.damped_newton(..., on_no_descent="creep") on the residual of
# kkt_system with the solver's block norm, step for step: the same Armijo backtracking by halving down to
# min_step, the same chord rule (the Jacobian is kept while a full step contracts the residual tenfold), the same
# creep step when no step descends.  It stops each time a Newton step J dz = -r is to be solved: the caller
# solves it with numpy.linalg.solve, as damped_newton does (the same LAPACK, a singular J named the same way),
# and hands the step back.  One difference in work, none in results: the Jacobian is built only when a step is
# about to be solved (a Jacobian evaluation's residual is the same, bit for bit, as a plain one's), so a state
# that is already converged costs one residual.  These kernels live in this file so that numba's cache, which
# checks only the file of the function it loads, is renewed with the kernels they call.
# Flags and indices handed to other kernels are wrapped in bool()/int(): numba would compile a callee once more
# for every literal constant argument.

FD_STEP = 1e-7      # rad: forward-difference step of the load/SMA block of the Jacobian
NEWTON_STEP = -1    # newton_advance's answers: a step is to be solved, or the final status
NEWTON_CONVERGED, NEWTON_ITERATION_LIMIT, NEWTON_NOT_FINITE = 0, 1, 2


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
                   g_pert, J, tol, max_iter, min_step, armijo, chord_contraction):
    """Run the damped Newton from z (updated in place) until a step must be solved or the iteration ends.

    First call ``take_step=False``: evaluates z.  Then, while it returns NEWTON_STEP, the caller solves
    ``step = numpy.linalg.solve(J, -res)`` and calls again with ``take_step=True``.  Any other answer is final:
    NEWTON_CONVERGED, NEWTON_ITERATION_LIMIT or NEWTON_NOT_FINITE.  progress (3,) carries [residual norm,
    iterations, Jacobian stale] between calls; trial ... g_pert are work arrays; on return P and Rs hold the disk
    poses at z.  armijo, chord_contraction: ``models.damped_newton``'s constants (passed, not compiled in).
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
            if _all_finite(res_trial) and np.dot(res_trial, res_trial) <= (1.0 - armijo * alpha) * merit:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:        # creep: the shortest step anyway
            _take_step(z, step, alpha, trial)
            evaluate_kkt(trial, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                         Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res_trial, J, bool(False))
        chord = accepted and alpha == 1.0 and block_norm(res_trial, n) <= chord_contraction * current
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
    status = NEWTON_ITERATION_LIMIT
    if it < max_iter:
        if not math.isfinite(current):
            status = NEWTON_NOT_FINITE
        elif current <= tol:
            status = NEWTON_CONVERGED
        else:
            if jacobian_stale:
                evaluate_kkt(z, x, tau, D_in, A, seg_len, Fd, Cd, r, scos, ssin, sk, spre, k_back, EIr, rcos, rsin,
                             Smat, f, ref, eps, P, Rs, DPa, DPb, Wa, Wb, g_work, g_pert, res, J, bool(True))
                jacobian_stale = False
            status = NEWTON_STEP
    if status != NEWTON_STEP and current <= tol:
        status = NEWTON_CONVERGED
    progress[0] = current
    progress[1] = it
    progress[2] = 1.0 if jacobian_stale else 0.0
    return status
