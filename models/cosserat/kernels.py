"""Compiled hot loop of the Cosserat rod core: right-hand side, RK4 integration, shooting.

State y (18,): p (3, m), R (9, row-major, local->base), N (3, N), M (3, N*m).  N and M are the
*section* force and moment of the whole robot cross-section (rod + cables) in the base frame, M
about the centreline point: N' = -f, M' = -p' x N - l.  The rod's own strains follow from the
constitutive balance in the local frame (solved by Newton at every stage when cables act):

    R^T N = Kse (v - v*) + sum_i tau_i t_i + n_pre,   R^T M = Kbt (u - u*) + sum_i tau_i r_i x t_i + m_pre,

t_i = q_i / |q_i|, q_i = v + u x r_i + r_i' (cable i's tangent, local frame).  Kirchhoff variant:
v = v* = e3 (inextensible, unshearable), N is the constraint force.

par layout: 0-2 Kse diag, 3-5 Kbt diag, 6-8 distributed force f (base), 9-11 distributed moment l,
12 kirchhoff flag, 13-15 u*, 16 preload flag, 17 inner Newton tolerance.
cab rows: offset, angle, twist_rate, s_start, s_end, tension.  geo (2K-1, nc, 4): cable offsets r0, r1
and their s-derivatives at the RK4 stage points (node k -> 2k, midpoint -> 2k+1).
No allocation happens inside the loops: every buffer is passed in.
"""
from __future__ import annotations

import numpy as np

from models.jit import kernel
from models.small_linalg import lu_factor, lu_solve, solve_small

NPAR = 18
_MAX_INNER = 30


@kernel
# noqa reason (C901): numba kernel: flat per-node arithmetic, kept in one function for speed
def _strains(s, nb0, nb1, nb2, mb0, mb1, mb2, vu, par, cab, act, geo, pidx, Jm, g, q, tsc, reuse):  # noqa: C901
    """Solve the local constitutive balance for vu = (v, u) in place (warm start: vu on entry).

    geo[pidx, i] = (r0, r1, r0', r1') of cable i at this stage point (precomputed offsets).
    q[i] receives |q_i| (cable i's stretch ratio ds_i/ds); tsc (nc, 3) is scratch for the cable
    tangents.  Jm (8, 6) keeps the last LU factorisation (pivots in row 6, Jm[7, 0] = 1 when
    valid); with ``reuse`` the iteration is a chord method on it (no new Jacobian), falling back to
    Newton if that converges slowly.  Returns the inner iteration count, or -1 when the balance
    could not be solved.
    """
    kir = par[12] != 0.0
    nc = cab.shape[0]
    nact = 0
    for i in range(nc):
        if act[i] != 0.0:
            nact += 1
    if nact == 0:
        if kir:
            vu[0] = 0.0
            vu[1] = 0.0
            vu[2] = 1.0
        else:
            vu[0] = nb0 / par[0]
            vu[1] = nb1 / par[1]
            vu[2] = 1.0 + nb2 / par[2]
        vu[3] = par[13] + mb0 / par[3]
        vu[4] = par[14] + mb1 / par[4]
        vu[5] = par[15] + mb2 / par[5]
        for i in range(nc):
            q[i] = 0.0
        return 0
    if kir:
        vu[0] = 0.0
        vu[1] = 0.0
        vu[2] = 1.0
    tol = par[17]
    for it in range(_MAX_INNER):
        v0 = vu[0]
        v1 = vu[1]
        v2 = vu[2]
        u0 = vu[3]
        u1 = vu[4]
        u2 = vu[5]
        # residual: rod part + cables
        g[0] = par[0] * v0 - nb0
        g[1] = par[1] * v1 - nb1
        g[2] = par[2] * (v2 - 1.0) - nb2
        g[3] = par[3] * (u0 - par[13]) - mb0
        g[4] = par[4] * (u1 - par[14]) - mb1
        g[5] = par[5] * (u2 - par[15]) - mb2
        for i in range(nc):
            if act[i] == 0.0:
                q[i] = 0.0
                continue
            r0 = geo[pidx, i, 0]
            r1 = geo[pidx, i, 1]
            tau = cab[i, 5]
            # q = v + u x r + r'   (r2 = 0)
            q0 = v0 - u2 * r1 + geo[pidx, i, 2]
            q1 = v1 + u2 * r0 + geo[pidx, i, 3]
            q2 = v2 + u0 * r1 - u1 * r0
            nq = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
            if nq < 1e-12:
                return -1
            q[i] = nq
            t0 = q0 / nq
            t1 = q1 / nq
            t2 = q2 / nq
            tsc[i, 0] = t0
            tsc[i, 1] = t1
            tsc[i, 2] = t2
            g[0] += tau * t0
            g[1] += tau * t1
            g[2] += tau * t2
            g[3] += tau * (r1 * t2)
            g[4] += tau * (-r0 * t2)
            g[5] += tau * (r0 * t1 - r1 * t0)
        # converged?  (residual in strain units)
        gmax = 0.0
        for a in range(3 if kir else 0, 6):
            gmax = max(gmax, abs(g[a]) / par[a])
        if gmax <= tol:
            return it
        if reuse and it < 8 and Jm[7, 0] != 0.0:
            # chord step on the stored factors
            step = 0.0
            if kir:
                for a in range(3):
                    g[a] = -g[3 + a]
                lu_solve(Jm, 3, 6, g)
                for a in range(3):
                    vu[3 + a] += g[a]
                    step = max(step, abs(g[a]))
            else:
                for a in range(6):
                    g[a] = -g[a]
                lu_solve(Jm, 6, 6, g)
                for a in range(6):
                    vu[a] += g[a]
                    step = max(step, abs(g[a]))
            continue
        # Jacobian
        for a in range(6):
            for b in range(6):
                Jm[a, b] = 0.0
        for a in range(3):
            Jm[a, a] = par[a]
            Jm[3 + a, 3 + a] = par[3 + a]
        for i in range(nc):
            if act[i] == 0.0:
                continue
            r0 = geo[pidx, i, 0]
            r1 = geo[pidx, i, 1]
            t0 = tsc[i, 0]
            t1 = tsc[i, 1]
            t2 = tsc[i, 2]
            k = cab[i, 5] / q[i]
            A00 = k * (1.0 - t0 * t0)
            A01 = -k * t0 * t1
            A02 = -k * t0 * t2
            A11 = k * (1.0 - t1 * t1)
            A12 = -k * t1 * t2
            A22 = k * (1.0 - t2 * t2)
            # B = rhat A, rhat = [[0,0,r1],[0,0,-r0],[-r1,r0,0]]
            B00 = r1 * A02
            B01 = r1 * A12
            B02 = r1 * A22
            B10 = -r0 * A02
            B11 = -r0 * A12
            B12 = -r0 * A22
            B20 = -r1 * A00 + r0 * A01
            B21 = -r1 * A01 + r0 * A11
            B22 = -r1 * A02 + r0 * A12
            # dn/dv += A ; dn/du += B^T ; dm/dv += B ; dm/du += -B rhat
            if not kir:
                Jm[0, 0] += A00
                Jm[0, 1] += A01
                Jm[0, 2] += A02
                Jm[1, 0] += A01
                Jm[1, 1] += A11
                Jm[1, 2] += A12
                Jm[2, 0] += A02
                Jm[2, 1] += A12
                Jm[2, 2] += A22
                Jm[0, 3] += B00
                Jm[0, 4] += B10
                Jm[0, 5] += B20
                Jm[1, 3] += B01
                Jm[1, 4] += B11
                Jm[1, 5] += B21
                Jm[2, 3] += B02
                Jm[2, 4] += B12
                Jm[2, 5] += B22
                Jm[3, 0] += B00
                Jm[3, 1] += B01
                Jm[3, 2] += B02
                Jm[4, 0] += B10
                Jm[4, 1] += B11
                Jm[4, 2] += B12
                Jm[5, 0] += B20
                Jm[5, 1] += B21
                Jm[5, 2] += B22
            # rhat columns: col0 = (0,0,-r1), col1 = (0,0,r0), col2 = (r1,-r0,0)
            Jm[3, 3] += B02 * r1
            Jm[3, 4] -= B02 * r0
            Jm[3, 5] -= B00 * r1 - B01 * r0
            Jm[4, 3] += B12 * r1
            Jm[4, 4] -= B12 * r0
            Jm[4, 5] -= B10 * r1 - B11 * r0
            Jm[5, 3] += B22 * r1
            Jm[5, 4] -= B22 * r0
            Jm[5, 5] -= B20 * r1 - B21 * r0
        Jm[7, 0] = 0.0
        if kir:
            # unknowns u only: rows/cols 3..5 -> shift into the top-left 3x3 block
            for a in range(3):
                g[a] = -g[3 + a]
                for b in range(3):
                    Jm[a, b] = Jm[3 + a, 3 + b]
            if not lu_factor(Jm, 3, 6):
                return -1
            lu_solve(Jm, 3, 6, g)
            step = 0.0
            for a in range(3):
                vu[3 + a] += g[a]
                step = max(step, abs(g[a]))
        else:
            for a in range(6):
                g[a] = -g[a]
            if not lu_factor(Jm, 6, 6):
                return -1
            lu_solve(Jm, 6, 6, g)
            step = 0.0
            for a in range(6):
                vu[a] += g[a]
                step = max(step, abs(g[a]))
        Jm[7, 0] = 1.0
        if step <= tol:
            return it + 1
    return -1


@kernel
def rhs(s, y, dy, vu, par, cab, act, pre, geo, pidx, Jm, g, q, tsc, reuse):
    """dy = f(s, y); vu (local strains) warm-started and updated; q = cable stretch ratios."""
    # local section wrench = R^T N, R^T M
    nb0 = y[3] * y[12] + y[6] * y[13] + y[9] * y[14]
    nb1 = y[4] * y[12] + y[7] * y[13] + y[10] * y[14]
    nb2 = y[5] * y[12] + y[8] * y[13] + y[11] * y[14]
    mb0 = y[3] * y[15] + y[6] * y[16] + y[9] * y[17]
    mb1 = y[4] * y[15] + y[7] * y[16] + y[10] * y[17]
    mb2 = y[5] * y[15] + y[8] * y[16] + y[11] * y[17]
    if par[16] != 0.0:
        nb0 -= pre[pidx, 0]
        nb1 -= pre[pidx, 1]
        nb2 -= pre[pidx, 2]
        mb0 -= pre[pidx, 3]
        mb1 -= pre[pidx, 4]
        mb2 -= pre[pidx, 5]
    status = _strains(s, nb0, nb1, nb2, mb0, mb1, mb2, vu, par, cab, act, geo, pidx, Jm, g, q, tsc, reuse)
    v0 = vu[0]
    v1 = vu[1]
    v2 = vu[2]
    u0 = vu[3]
    u1 = vu[4]
    u2 = vu[5]
    # p' = R v
    pv0 = y[3] * v0 + y[4] * v1 + y[5] * v2
    pv1 = y[6] * v0 + y[7] * v1 + y[8] * v2
    pv2 = y[9] * v0 + y[10] * v1 + y[11] * v2
    dy[0] = pv0
    dy[1] = pv1
    dy[2] = pv2
    # R' = R uhat, row by row: [a, b, c] uhat = [b u2 - c u1, c u0 - a u2, a u1 - b u0]
    for rrow in range(3):
        a = y[3 + 3 * rrow]
        b = y[4 + 3 * rrow]
        c = y[5 + 3 * rrow]
        dy[3 + 3 * rrow] = b * u2 - c * u1
        dy[4 + 3 * rrow] = c * u0 - a * u2
        dy[5 + 3 * rrow] = a * u1 - b * u0
    dy[12] = -par[6]
    dy[13] = -par[7]
    dy[14] = -par[8]
    # M' = -p' x N - l
    dy[15] = -(pv1 * y[14] - pv2 * y[13]) - par[9]
    dy[16] = -(pv2 * y[12] - pv0 * y[14]) - par[10]
    dy[17] = -(pv0 * y[13] - pv1 * y[12]) - par[11]
    return status


@kernel
def _orthonormalize(y):
    """Gram-Schmidt on R's columns, third (tangent director) first."""
    # columns: c_j = (y[3+j], y[6+j], y[9+j])
    z0 = y[5]
    z1 = y[8]
    z2 = y[11]
    nz = np.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    z0 /= nz
    z1 /= nz
    z2 /= nz
    x0 = y[3]
    x1 = y[6]
    x2 = y[9]
    d = x0 * z0 + x1 * z1 + x2 * z2
    x0 -= d * z0
    x1 -= d * z1
    x2 -= d * z2
    nx = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0 /= nx
    x1 /= nx
    x2 /= nx
    # y = z x x
    y[3] = x0
    y[6] = x1
    y[9] = x2
    y[4] = z1 * x2 - z2 * x1
    y[7] = z2 * x0 - z0 * x2
    y[10] = z0 * x1 - z1 * x0
    y[5] = z0
    y[8] = z1
    y[11] = z2


@kernel
def runtime_flags(a):
    """(True, False, 0) as run-time values, not compile-time literals: a literal True/False/0 at a call site
    makes numba compile the callee (and all it calls) once per literal: the cold compile of a solve took 42 s
    with literals and 18 s without, for warm solves about 10 % slower (2.2 against 2.0 ms)."""
    yes = a.shape[0] >= 0
    return yes, not yes, np.int64(a.shape[0] * 0)


@kernel
# noqa reason (C901): numba kernel: flat per-node arithmetic, kept in one function for speed
def integrate(y, s_nodes, par, cab, pre, geo, jumps, store, Y, VU, lengths, kst, yt, vu, Jm, g, act, qs, tsc):  # noqa: C901
    """RK4 from s_nodes[0] to s_nodes[-1], y (18,) in place (initial -> final).

    jumps[k] (6,): point force and moment at node k (N jumps by -force, M by -moment when crossing
    it).  With ``store``, Y[k] and VU[k] get the state and strains at node k.  lengths[i] gets the
    deformed path length of cable i.  Returns 0, or -1 if a constitutive solve failed.
    """
    K = s_nodes.shape[0]
    nc = cab.shape[0]
    status = 0
    reuse, fresh, base = runtime_flags(s_nodes)
    for i in range(nc):
        lengths[i] = 0.0
    # strains at the base for a warm inner start
    for i in range(nc):
        act[i] = 1.0 if (cab[i, 3] <= s_nodes[0] < cab[i, 4]) else 0.0
    Jm[7, 0] = 0.0
    if rhs(s_nodes[0], y, kst[0], vu, par, cab, act, pre, geo, base, Jm, g, qs[0], tsc, fresh) < 0:
        status = -1
    if store:
        for j in range(18):
            Y[0, j] = y[j]
        for j in range(6):
            VU[0, j] = vu[j]
    for k in range(K - 1):
        s = s_nodes[k]
        h = s_nodes[k + 1] - s
        sm = s + 0.5 * h
        for i in range(nc):
            act[i] = 1.0 if (cab[i, 3] <= sm < cab[i, 4]) else 0.0
        st = rhs(s, y, kst[0], vu, par, cab, act, pre, geo, 2 * k, Jm, g, qs[0], tsc, fresh)
        for j in range(18):
            yt[j] = y[j] + 0.5 * h * kst[0, j]
        st2 = rhs(sm, yt, kst[1], vu, par, cab, act, pre, geo, 2 * k + 1, Jm, g, qs[1], tsc, reuse)
        for j in range(18):
            yt[j] = y[j] + 0.5 * h * kst[1, j]
        st3 = rhs(sm, yt, kst[2], vu, par, cab, act, pre, geo, 2 * k + 1, Jm, g, qs[2], tsc, reuse)
        for j in range(18):
            yt[j] = y[j] + h * kst[2, j]
        st4 = rhs(s + h, yt, kst[3], vu, par, cab, act, pre, geo, 2 * k + 2, Jm, g, qs[3], tsc, reuse)
        if st < 0 or st2 < 0 or st3 < 0 or st4 < 0:
            status = -1
        for j in range(18):
            y[j] += h / 6.0 * (kst[0, j] + 2.0 * kst[1, j] + 2.0 * kst[2, j] + kst[3, j])
        if store:
            for i in range(nc):
                if act[i] != 0.0:
                        lengths[i] += h / 6.0 * (qs[0, i] + 2.0 * qs[1, i] + 2.0 * qs[2, i] + qs[3, i])
        _orthonormalize(y)
        kk = k + 1
        if kk < K - 1:
            for j in range(3):
                y[12 + j] -= jumps[kk, j]
                y[15 + j] -= jumps[kk, 3 + j]
        if store:
            for j in range(18):
                Y[kk, j] = y[j]
            for j in range(6):
                VU[kk, j] = vu[j]
        if not np.isfinite(y[0] + y[1] + y[2] + y[15] + y[16] + y[17]):
            return -1
    return status


@kernel
def tip_residual(x, y, y0, tipf, tipm, follower, s_nodes, par, cab, pre, geo, jumps, store, Y, VU, lengths,
                 kst, yt, vu, vu0, Jm, g, act, qs, tsc, res):
    """Integrate from base state y0 with M(0) = x; res (6,) = tip wrench mismatch. Returns status."""
    for j in range(18):
        y[j] = y0[j]
    y[15] = x[0]
    y[16] = x[1]
    y[17] = x[2]
    for j in range(6):
        vu[j] = vu0[j]
    st = integrate(y, s_nodes, par, cab, pre, geo, jumps, store, Y, VU, lengths, kst, yt, vu, Jm, g, act, qs, tsc)
    for j in range(3):
        res[j] = y[12 + j] - tipf[j]
    if follower:
        for j in range(3):
            res[3 + j] = y[15 + j] - (y[3 + 3 * j] * tipm[0] + y[4 + 3 * j] * tipm[1] + y[5 + 3 * j] * tipm[2])
    else:
        for j in range(3):
            res[3 + j] = y[15 + j] - tipm[j]
    if not np.isfinite(res[3] + res[4] + res[5]):
        return -1
    return st


@kernel
def _scaled_norm(res, fscale, mscale):
    a = 0.0
    for j in range(3):
        a += (res[j] * fscale) ** 2 + (res[3 + j] * mscale) ** 2
    return np.sqrt(a)


@kernel
# noqa reason (C901): numba kernel: flat per-node arithmetic, kept in one function for speed
def shoot(x, y0, tipf, tipm, follower, s_nodes, par, cab, pre, geo, jumps, tol, max_iter, fscale, mscale,  # noqa: C901
          delta, max_step, jac_given, Y, VU, lengths, y, kst, yt, vu, vu0, Jm, g, act, qs, tsc, res, rtrial, xt,
          J3, dx, info):
    """Newton shooting on M(0) = x (3,), in place; backtracking line search, LM fallback.

    Jacobian J3 = dM(L)/dM(0): taken from the caller when ``jac_given`` (warm start), otherwise by
    forward differences; Broyden-updated after each accepted step and recomputed by differences
    when a step built on an updated Jacobian fails.  On return J3 holds the last Jacobian.
    Residual norm = sqrt(sum (fscale*dN)^2 + (mscale*dM)^2) (dimensionless).  max_step bounds |dx|.
    info[0] = iterations, info[1] = residual, info[2] = integrations, info[3] = status (0 converged,
    1 iteration limit, 2 no descent, 3 integration failure).  Y, VU, lengths hold the returned x's
    integration (the finite-difference perturbations do not store).
    """
    nint = 0
    store, probe, _ = runtime_flags(s_nodes)
    st = tip_residual(x, y, y0, tipf, tipm, follower, s_nodes, par, cab, pre, geo, jumps, store, Y, VU, lengths,
                      kst, yt, vu, vu0, Jm, g, act, qs, tsc, res)
    nint += 1
    nr = _scaled_norm(res, fscale, mscale)
    status = 0
    it = 0
    have_j = jac_given
    stored_ok = True
    nrt = nr
    if st < 0 or not np.isfinite(nr):
        status = 3
    while status == 0 and nr > tol:
        if it >= max_iter:
            status = 1
            break
        it += 1
        fresh = False
        if not have_j:
            for c in range(3):
                for j in range(3):
                    xt[j] = x[j]
                xt[c] += delta
                tip_residual(xt, y, y0, tipf, tipm, follower, s_nodes, par, cab, pre, geo, jumps, probe, Y, VU,
                             lengths, kst, yt, vu, vu0, Jm, g, act, qs, tsc, rtrial)
                nint += 1
                for j in range(3):
                    J3[j, c] = (rtrial[3 + j] - res[3 + j]) / delta
            have_j = True
            fresh = True
        # Newton step; LM-regularised when singular
        for j in range(3):
            dx[j] = -res[3 + j]
        for a in range(3):
            for b in range(3):
                Jm[a, b] = J3[a, b]
        ok = solve_small(Jm, dx, 3)
        if not ok:
            # (J^T J + mu I) dx = -J^T r
            mu = 0.0
            for a in range(3):
                for b in range(3):
                    mu += J3[a, b] * J3[a, b]
            mu = 1e-6 * mu + 1e-300
            for a in range(3):
                acc = 0.0
                for b in range(3):
                    acc -= J3[b, a] * res[3 + b]
                    t = 0.0
                    for c in range(3):
                        t += J3[c, a] * J3[c, b]
                    Jm[a, b] = t
                Jm[a, a] += mu
                dx[a] = acc
            if not solve_small(Jm, dx, 3):
                if fresh:
                    status = 2
                    break
                have_j = False
                continue
        ndx = np.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
        if ndx > max_step:
            for j in range(3):
                dx[j] *= max_step / ndx
        alpha = 1.0
        accepted = False
        for ls in range(12 if fresh else 3):
            for j in range(3):
                xt[j] = x[j] + alpha * dx[j]
            st = tip_residual(xt, y, y0, tipf, tipm, follower, s_nodes, par, cab, pre, geo, jumps, store, Y, VU,
                              lengths, kst, yt, vu, vu0, Jm, g, act, qs, tsc, rtrial)
            nint += 1
            stored_ok = False
            nrt = _scaled_norm(rtrial, fscale, mscale)
            if st >= 0 and np.isfinite(nrt) and nrt < (1.0 - 1e-4 * alpha) * nr:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            if fresh:
                status = 2
                break
            have_j = False
            continue
        stored_ok = True
        # Broyden update with the step taken: J += (dr - J ds) ds^T / (ds^T ds)
        ss = 0.0
        for j in range(3):
            dx[j] *= alpha
            ss += dx[j] * dx[j]
        if ss > 0.0:
            for a in range(3):
                jd = 0.0
                for b in range(3):
                    jd += J3[a, b] * dx[b]
                corr = (rtrial[3 + a] - res[3 + a] - jd) / ss
                for b in range(3):
                    J3[a, b] += corr * dx[b]
        for j in range(3):
            x[j] = xt[j]
        for j in range(6):
            res[j] = rtrial[j]
        nr = nrt
    if not stored_ok:
        # the last stored integration was a rejected trial: store the returned state again
        st = tip_residual(x, y, y0, tipf, tipm, follower, s_nodes, par, cab, pre, geo, jumps, store, Y, VU, lengths,
                          kst, yt, vu, vu0, Jm, g, act, qs, tsc, res)
        nint += 1
        nr = _scaled_norm(res, fscale, mscale)
    info[0] = it
    info[1] = nr
    info[2] = nint
    info[3] = status
