"""Numba kernel of the twin-pivot kinetostatics: joint residuals for given joint angles.

Joint j (0-based) is a NiTi rod of length L bent into a circular arc of angle beta_j about the unit
axis u_j (in the disc plane) between disc j (proximal) and disc j+1.  Disc j+1's centre is
    P_{j+1} = P_j + R_j (0,0,h/2) + R_j p(beta) + R_{j+1} (0,0,h/2),  R_{j+1} = R_j Rot(u_j, beta),
    p(beta) = L (1-cos b)/b * (u x z) + L sin b / b * z       (the virtual revolute at the axis
intersection, nomenclature #51, is this transform with a = (L/b) tan(b/2)).
Residual (virtual work): r_j = E I / L beta_j - Q_j, Q_j = sum over loads distal to joint j of
F . dq/dbeta_j (+ couples . axis), including the rod-centroid (CoG shift) term of joint j itself.
"""
from __future__ import annotations

import math

import numpy as np

from models.jit import kernel


@kernel
def _arc(b):
    """(1-cos b)/b, sin b / b, and their derivatives; centroid coefficients cb, cz and derivatives."""
    t = b * b
    if abs(b) < 5e-2:
        f1 = b / 2.0 - b * t / 24.0 + b * t * t / 720.0 - b * t ** 3 / 40320.0
        f2 = 1.0 - t / 6.0 + t * t / 120.0 - t ** 3 / 5040.0
        d1 = 0.5 - t / 8.0 + t * t / 144.0 - 7.0 * t ** 3 / 40320.0
        d2 = -b / 3.0 + b * t / 30.0 - b * t * t / 840.0
        cb = b / 6.0 - b * t / 120.0 + b * t * t / 5040.0 - b * t ** 3 / 362880.0
        cz = 0.5 - t / 24.0 + t * t / 720.0 - t ** 3 / 40320.0
        dcb = 1.0 / 6.0 - t / 40.0 + t * t / 1008.0 - 7.0 * t ** 3 / 362880.0
        dcz = -b / 12.0 + b * t / 180.0 - b * t * t / 6720.0
    else:
        s, c = math.sin(b), math.cos(b)
        f1 = (1.0 - c) / b
        f2 = s / b
        d1 = (b * s - (1.0 - c)) / t
        d2 = (b * c - s) / t
        cb = (b - s) / t
        cz = (1.0 - c) / t
        dcb = ((1.0 - c) * b - 2.0 * (b - s)) / (t * b)
        dcz = (b * s - 2.0 * (1.0 - c)) / (t * b)
    return f1, f2, d1, d2, cb, cz, dcb, dcz


@kernel
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def residual(beta, axis, L, EI, h, m_disc, m_rod, holes, end_disc, F_sc, mu0, mu1, fric_mask, sdir,
             rho_cable, m_lock, g, F_ext, C_ext, with_cables,
             res, P, R, E, span_len, span_unit, T, normal, angle, scratch):
    """Joint residuals ``res`` (n,), N m, plus the chain (P, R, E) and cable state (per span).

    holes (nc, 2): hole (x, y) in every disc frame; end_disc (nc,): termination disc of each cable;
    sdir (n+1, nc): friction direction at each disc (+1 cable drawn proximally, -1 paid out, 0 stick);
    fric_mask (n+1,): 1 where a disc has friction.  Spans are indexed by their proximal disc.
    """
    residual_from(0, beta, axis, L, EI, h, m_disc, m_rod, holes, end_disc, F_sc, mu0, mu1, fric_mask, sdir,
                  rho_cable, m_lock, g, F_ext, C_ext, with_cables,
                  res, P, R, E, span_len, span_unit, T, normal, angle, scratch)


@kernel
# noqa reason (C901): numba kernel: flat per-joint arithmetic, kept in one function for speed
def residual_from(start, beta, axis, L, EI, h, m_disc, m_rod, holes, end_disc, F_sc, mu0, mu1,  # noqa: C901
                  fric_mask, sdir, rho_cable, m_lock, g, F_ext, C_ext, with_cables,
                  res, P, R, E, span_len, span_unit, T, normal, angle, scratch):
    """``residual`` when only ``beta[start:]`` differ from the state the work arrays hold.

    Joint ``start`` moves disc ``start + 1`` and everything distal to it, so the chain of joints
    ``< start``, the spans ``< start``, the tensions at discs ``< start`` and the loads on bodies ``< start``
    are kept as they are (the same numbers a full evaluation would give, bit for bit); everything from there
    on, and the backward recursion over all joints, is recomputed in the same order as a full evaluation.
    ``start = 0`` is the full evaluation.
    """
    n = beta.shape[0]
    nc = holes.shape[0]
    for i in range(3):
        P[0, i] = 0.0
        for k in range(3):
            R[0, i, k] = 1.0 if i == k else 0.0
    dPw = scratch[0]
    uw = scratch[1]
    C = scratch[2]
    dCw = scratch[3]
    fb = scratch[4]
    mb = scratch[5]
    for i in range(start, n + 1):
        for q in range(3):
            fb[i, q] = 0.0
            mb[i, q] = 0.0
    Rl = np.empty((3, 3))
    loc = np.empty(3)
    for j in range(start, n):
        b = beta[j]
        ux, uy = axis[j, 0], axis[j, 1]
        bx, by = uy, -ux  # bending direction u x z
        f1, f2, d1, d2, cb, cz, dcb, dcz = _arc(b)
        s, c = math.sin(b), math.cos(b)
        # Rodrigues about (ux, uy, 0): R = I + s K + (1 - c) K^2, K = [[0,0,uy],[0,0,-ux],[-uy,ux,0]]
        oc = 1.0 - c
        Rl[0, 0] = 1.0 - oc * uy * uy
        Rl[0, 1] = oc * ux * uy
        Rl[0, 2] = s * uy
        Rl[1, 0] = oc * ux * uy
        Rl[1, 1] = 1.0 - oc * ux * ux
        Rl[1, 2] = -s * ux
        Rl[2, 0] = -s * uy
        Rl[2, 1] = s * ux
        Rl[2, 2] = 1.0 - oc * (ux * ux + uy * uy)
        Lj = L[j]
        # CC end (bottom face of disc j+1) in frame j
        loc[0] = Lj * f1 * bx
        loc[1] = Lj * f1 * by
        loc[2] = h[j] / 2.0 + Lj * f2
        for i in range(3):
            acc = P[j, i]
            for k in range(3):
                acc += R[j, i, k] * loc[k]
            E[j, i] = acc
            for k in range(3):
                acc2 = 0.0
                for q in range(3):
                    acc2 += R[j, i, q] * Rl[q, k]
                R[j + 1, i, k] = acc2
        for i in range(3):
            P[j + 1, i] = E[j, i] + R[j + 1, i, 2] * h[j + 1] / 2.0
            dPw[j, i] = R[j, i, 0] * Lj * d1 * bx + R[j, i, 1] * Lj * d1 * by + R[j, i, 2] * Lj * d2
            uw[j, i] = R[j, i, 0] * ux + R[j, i, 1] * uy
            C[j, i] = (
                P[j, i] + R[j, i, 0] * Lj * cb * bx + R[j, i, 1] * Lj * cb * by + R[j, i, 2] * (h[j] / 2.0 + Lj * cz)
            )
            dCw[j, i] = R[j, i, 0] * Lj * dcb * bx + R[j, i, 1] * Lj * dcb * by + R[j, i, 2] * Lj * dcz
    # body loads: force and moment about the disc centre
    tmp = np.empty(3)
    arm = np.empty(3)
    force = np.empty(3)
    for bdy in range(max(1, start), n + 1):
        for i in range(3):
            fb[bdy, i] += m_disc[bdy] * g[i] + F_ext[bdy, i]
            mb[bdy, i] += C_ext[bdy, i]
    for j in range(max(1, start), n):  # rod j hangs on its proximal disc j (the base carries rod 0)
        for i in range(3):
            force[i] = m_rod[j] * g[i]
            arm[i] = C[j, i] - P[j, i]
        _cross(arm, force, tmp)
        for i in range(3):
            fb[j, i] += force[i]
            mb[j, i] += tmp[i]
    A = np.empty(3)
    B = np.empty(3)
    first_span = max(0, start - 1)  # span start-1 ends on body start: its (unchanged) loads are added again
    for cab in range(nc):
        hx, hy = holes[cab, 0], holes[cab, 1]
        last = end_disc[cab]
        for sp in range(first_span, last):
            for i in range(3):
                A[i] = P[sp, i] + R[sp, i, 0] * hx + R[sp, i, 1] * hy + R[sp, i, 2] * h[sp] / 2.0
                B[i] = P[sp + 1, i] + R[sp + 1, i, 0] * hx + R[sp + 1, i, 1] * hy - R[sp + 1, i, 2] * h[sp + 1] / 2.0
            ln = math.sqrt((B[0] - A[0]) ** 2 + (B[1] - A[1]) ** 2 + (B[2] - A[2]) ** 2)
            span_len[sp, cab] = ln
            for i in range(3):
                span_unit[sp, cab, i] = (B[i] - A[i]) / ln
            # cable weight, half on each end disc (a taut span hangs from both holes)
            w = 0.5 * rho_cable * ln
            for i in range(3):
                force[i] = w * g[i]
            for bdy, pt in ((sp, A), (sp + 1, B)):
                if bdy == 0 or bdy < start:
                    continue
                for i in range(3):
                    arm[i] = pt[i] - P[bdy, i]
                _cross(arm, force, tmp)
                for i in range(3):
                    fb[bdy, i] += force[i]
                    mb[bdy, i] += tmp[i]
        # locking device at the termination hole
        if last >= start:
            for i in range(3):
                force[i] = m_lock[cab] * g[i]
                arm[i] = R[last, i, 0] * hx + R[last, i, 1] * hy
            _cross(arm, force, tmp)
            for i in range(3):
                fb[last, i] += force[i]
                mb[last, i] += tmp[i]
        # tension propagation from the sensor (span 0) to the termination disc
        T[0, cab] = F_sc[cab] if with_cables else 0.0
        for d in range(max(1, start), last):
            uin = span_unit[d - 1, cab]
            uout = span_unit[d, cab]
            cs = uin[0] * uout[0] + uin[1] * uout[1] + uin[2] * uout[2]
            cs = min(1.0, max(-1.0, cs))
            th = math.acos(cs)
            angle[d, cab] = th
            mu = (mu0 + mu1 * th) * fric_mask[d]
            Tin = T[d - 1, cab]
            Tout = Tin
            nrm = 0.0
            for _ in range(100):  # fixed point F_out = F_in - s mu |N(F_out)|, to round-off
                prev_out = Tout
                zx, zy, zz = R[d, 0, 2], R[d, 1, 2], R[d, 2, 2]
                vx = Tout * uout[0] - Tin * uin[0]
                vy = Tout * uout[1] - Tin * uin[1]
                vz = Tout * uout[2] - Tin * uin[2]
                ax_ = vx * zx + vy * zy + vz * zz
                vx -= ax_ * zx
                vy -= ax_ * zy
                vz -= ax_ * zz
                nrm = math.sqrt(vx * vx + vy * vy + vz * vz)
                Tout = max(0.0, Tin - sdir[d, cab] * mu * nrm)
                if abs(Tout - prev_out) <= 1e-15 * (Tin + 1e-300):
                    break
            normal[d, cab] = nrm
            T[d, cab] = Tout
        # cable forces on the discs: span sp pulls disc sp distally at A and disc sp+1 proximally at B
        for sp in range(first_span, last):
            for i in range(3):
                A[i] = R[sp, i, 0] * hx + R[sp, i, 1] * hy + R[sp, i, 2] * h[sp] / 2.0
                B[i] = R[sp + 1, i, 0] * hx + R[sp + 1, i, 1] * hy - R[sp + 1, i, 2] * h[sp + 1] / 2.0
                force[i] = T[sp, cab] * span_unit[sp, cab, i]
            if sp > 0 and sp >= start:
                _cross(A, force, tmp)
                for i in range(3):
                    fb[sp, i] += force[i]
                    mb[sp, i] += tmp[i]
            _cross(B, force, tmp)
            for i in range(3):
                fb[sp + 1, i] -= force[i]
                mb[sp + 1, i] -= tmp[i]
    # backward recursion: resultant (fx, fy, fz), (mx, my, mz) of bodies >= b about P_b, then about the CC end
    # of joint b-1 (scalars: the same products and sums as _cross, without array traffic)
    fx = fy = fz = 0.0
    mx = my = mz = 0.0
    for bdy in range(n, 0, -1):
        if bdy < n:
            ax = P[bdy + 1, 0] - P[bdy, 0]
            ay = P[bdy + 1, 1] - P[bdy, 1]
            az = P[bdy + 1, 2] - P[bdy, 2]
            mx += ay * fz - az * fy
            my += az * fx - ax * fz
            mz += ax * fy - ay * fx
        mx += mb[bdy, 0]
        my += mb[bdy, 1]
        mz += mb[bdy, 2]
        fx += fb[bdy, 0]
        fy += fb[bdy, 1]
        fz += fb[bdy, 2]
        j = bdy - 1
        ax = P[bdy, 0] - E[j, 0]
        ay = P[bdy, 1] - E[j, 1]
        az = P[bdy, 2] - E[j, 2]
        tx = ay * fz - az * fy
        ty = az * fx - ax * fz
        tz = ax * fy - ay * fx
        q = 0.0
        q += dPw[j, 0] * fx + uw[j, 0] * (mx + tx) + m_rod[j] * g[0] * dCw[j, 0]
        q += dPw[j, 1] * fy + uw[j, 1] * (my + ty) + m_rod[j] * g[1] * dCw[j, 1]
        q += dPw[j, 2] * fz + uw[j, 2] * (mz + tz) + m_rod[j] * g[2] * dCw[j, 2]
        res[j] = EI[j] / L[j] * beta[j] - q


@kernel
def jacobian(beta, axis, L, EI, h, m_disc, m_rod, holes, end_disc, F_sc, mu0, mu1, fric_mask, sdir,
             rho_cable, m_lock, g, F_ext, C_ext, with_cables, res0, Jout, step,
             P, R, E, span_len, span_unit, T, normal, angle, scratch):
    """Forward-difference Jacobian of ``residual`` (friction directions held fixed).

    The work arrays must hold the state of ``residual(beta)`` (``res0``), as after that call.  Column k
    perturbs joint k only, so it re-evaluates from joint k on (``residual_from``); the columns run distal
    to proximal, so the part a column keeps was never overwritten by an earlier column.  The result is the
    same, bit for bit, as full evaluations; the work arrays are left at ``beta``'s state.
    """
    n = beta.shape[0]
    r1 = np.empty(n)
    for k in range(n - 1, -1, -1):
        bk = beta[k]
        beta[k] = bk + step
        residual_from(k, beta, axis, L, EI, h, m_disc, m_rod, holes, end_disc, F_sc, mu0, mu1, fric_mask, sdir,
                      rho_cable, m_lock, g, F_ext, C_ext, with_cables,
                      r1, P, R, E, span_len, span_unit, T, normal, angle, scratch)
        beta[k] = bk
        for i in range(n):
            Jout[i, k] = (r1[i] - res0[i]) / step
    residual(beta, axis, L, EI, h, m_disc, m_rod, holes, end_disc, F_sc, mu0, mu1, fric_mask, sdir,
             rho_cable, m_lock, g, F_ext, C_ext, with_cables,
             r1, P, R, E, span_len, span_unit, T, normal, angle, scratch)
