"""Numba kernels of the eREM arm: discrete extensible Kirchhoff rod, total potential energy, gradient, Newton.

Discretisation (paper 001 Eq. 12): N segments of reference length h = t_f/N, each with constant
U_k = (eps0, kappa, omega) (backbone axial strain, curvatures about body x and body z per *reference*
length; no shear, no twist).  Body frame: d2 (= e_y at the base) is the tangent, eREM i sits at
a (cos phi_i d1 + sin phi_i d3).  Kinematics per segment (midpoint rule, second order):

    R_{k+1} = R_k Exp(h u_k),  p_{k+1} = p_k + (1 + eps0_k) h R_k Exp(h u_k / 2) e_y,  u = (kappa, 0, omega)

eREM strain (parallel fibres, exact for no shear/twist): eps_i = eps0 + a (omega cos phi_i - kappa sin phi_i).

Total potential energy J(U) = h sum_k sum_i e_i(U_k) - W . p_tip, with the paper's density (Eqs. 6, 7, 15-17)

    e_i = 1/2 K1_i eps_i^2 + 1/2 K2_i (kappa^2 + omega^2) - P_i S eps_i + 1/2 Klock_i (eps_i - eps_ref_i)^2
    K1_i = c P_i l_i^2 + EA_rubber,  K2_i = c P_i l_i^2 I_mesh/A_mesh + EI_rubber + EI_rod,  l_i = l^(1 + eps_i)

(k_mesh = c P l at regulated pressure, c = 3/(2 pi n^2) times a calibration scale).  The stiffnesses are
evaluated at the current length inside the energy, so J is a true potential and the solve is its
minimisation by Newton's method (gradient analytic, Hessian by central differences of the gradient).
"""
from __future__ import annotations

import math

import numpy as np

from models.jit import kernel
from models.small_linalg import solve_small

# Scalar parameter vector layout (see arm.EremArm / arm._pack).
S_H, S_LHAT, S_AREA, S_CMESH, S_EA_RUB, S_EI_CONST, S_IM_AM, S_A, S_WX, S_WY, S_WZ = range(11)
N_SCALARS = 11
# Per-eREM parameter rows: pressure, phi, klock, eps_ref.
E_P, E_PHI, E_KLOCK, E_REF = range(4)


@kernel
def _hat(v, out):
    out[0, 0] = 0.0; out[0, 1] = -v[2]; out[0, 2] = v[1]
    out[1, 0] = v[2]; out[1, 1] = 0.0; out[1, 2] = -v[0]
    out[2, 0] = -v[1]; out[2, 1] = v[0]; out[2, 2] = 0.0


@kernel
def exp_so3(v, out):
    """Rodrigues: out = Exp(hat(v))."""
    th2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    th = math.sqrt(th2)
    if th < 1e-6:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    x, y, z = v[0], v[1], v[2]
    out[0, 0] = 1.0 - b * (y * y + z * z); out[0, 1] = -a * z + b * x * y; out[0, 2] = a * y + b * x * z
    out[1, 0] = a * z + b * x * y; out[1, 1] = 1.0 - b * (x * x + z * z); out[1, 2] = -a * x + b * y * z
    out[2, 0] = -a * y + b * x * z; out[2, 1] = a * x + b * y * z; out[2, 2] = 1.0 - b * (x * x + y * y)


@kernel
def right_jacobian(v, out):
    """J_r(v) = I - (1 - cos t)/t^2 hat(v) + (t - sin t)/t^3 hat(v)^2; d Exp(v) w = -Exp(v) hat(w) J_r dv."""
    th2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    th = math.sqrt(th2)
    if th < 1e-5:
        b = 0.5 - th2 / 24.0
        c = 1.0 / 6.0 - th2 / 120.0
    else:
        b = (1.0 - math.cos(th)) / th2
        c = (th - math.sin(th)) / (th2 * th)
    x, y, z = v[0], v[1], v[2]
    # hat^2 = v v^T - th2 I
    for i in range(3):
        for j in range(3):
            out[i, j] = c * (v[i] * v[j]) - (c * th2 - 1.0 if i == j else 0.0)
    out[0, 1] += b * z; out[0, 2] -= b * y
    out[1, 0] -= b * z; out[1, 2] += b * x
    out[2, 0] += b * y; out[2, 1] -= b * x


@kernel
def _mm(A, B, out):
    """out = A @ B for 3x3 (no allocation)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@kernel
def forward(U, sc, R, p, Q):
    """Fill node rotations R (N+1,3,3), node positions p (N+1,3) and half-rotations Q (N,3,3)."""
    n = U.shape[0]
    h = sc[S_H]
    v = np.empty(3)
    RQ = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[0, i, j] = 1.0 if i == j else 0.0
        p[0, i] = 0.0
    for k in range(n):
        v[0] = 0.5 * h * U[k, 1]; v[1] = 0.0; v[2] = 0.5 * h * U[k, 2]
        exp_so3(v, Q[k])
        _mm(R[k], Q[k], RQ)
        _mm(RQ, Q[k], R[k + 1])
        s = (1.0 + U[k, 0]) * h
        for i in range(3):
            p[k + 1, i] = p[k, i] + s * RQ[i, 1]


@kernel
def _erem_terms(eps, kap, om, sc, ep, i):
    """Energy density e_i, dT = de/deps, K2 and dK2/deps of eREM i at strain eps."""
    pr = ep[i, E_P]
    lh = sc[S_LHAT]
    l = lh * (1.0 + eps)
    cp = sc[S_CMESH] * pr
    k1 = cp * l * l + sc[S_EA_RUB]
    dk1 = 2.0 * cp * lh * l
    k2 = cp * l * l * sc[S_IM_AM] + sc[S_EI_CONST]
    dk2 = dk1 * sc[S_IM_AM]
    b2 = kap * kap + om * om
    kl = ep[i, E_KLOCK]
    d = eps - ep[i, E_REF]
    e = 0.5 * k1 * eps * eps + 0.5 * k2 * b2 - pr * sc[S_AREA] * eps + 0.5 * kl * d * d
    t = k1 * eps + 0.5 * dk1 * eps * eps + 0.5 * dk2 * b2 - pr * sc[S_AREA] + kl * d
    return e, t, k2


@kernel
def erem_strain(U_k, sc, ep, i):
    return U_k[0] + sc[S_A] * (U_k[2] * math.cos(ep[i, E_PHI]) - U_k[1] * math.sin(ep[i, E_PHI]))


@kernel
def energy(U, sc, ep, R, p, Q):
    """Discrete total potential energy J(U), J."""
    forward(U, sc, R, p, Q)
    h = sc[S_H]
    total = 0.0
    for k in range(U.shape[0]):
        for i in range(ep.shape[0]):
            e, t, k2 = _erem_terms(erem_strain(U[k], sc, ep, i), U[k, 1], U[k, 2], sc, ep, i)
            total += h * e
    n = U.shape[0]
    return total - (sc[S_WX] * p[n, 0] + sc[S_WY] * p[n, 1] + sc[S_WZ] * p[n, 2])


@kernel
def gradient(U, sc, ep, R, p, Q, g):
    """g = dJ/dU (N, 3), J per unit of U (N*m for eps0; N*m^2 for curvatures)."""
    forward(U, sc, R, p, Q)
    n = U.shape[0]
    h = sc[S_H]
    a = sc[S_A]
    W0, W1, W2 = sc[S_WX], sc[S_WY], sc[S_WZ]
    load = W0 != 0.0 or W1 != 0.0 or W2 != 0.0
    v = np.empty(3)
    Jr = np.empty((3, 3))
    Jh = np.empty((3, 3))
    E = np.empty((3, 3))
    RQ = np.empty((3, 3))
    rho = np.empty(3)
    d = np.empty(3)
    wr = np.empty(3)
    for k in range(n):
        ge0 = 0.0; gk = 0.0; go = 0.0
        for i in range(ep.shape[0]):
            c, s = math.cos(ep[i, E_PHI]), math.sin(ep[i, E_PHI])
            e, t, k2 = _erem_terms(erem_strain(U[k], sc, ep, i), U[k, 1], U[k, 2], sc, ep, i)
            ge0 += t
            gk += -a * s * t + k2 * U[k, 1]
            go += a * c * t + k2 * U[k, 2]
        we = 0.0; wk = 0.0; wo = 0.0
        if load:
            # p_tip = p_k + R_k [(1+e0) h Exp(th/2) e_y + Exp(th) rho],  rho = R_{k+1}^T (p_tip - p_{k+1})
            _mm(R[k], Q[k], RQ)
            we = h * (W0 * RQ[0, 1] + W1 * RQ[1, 1] + W2 * RQ[2, 1])
            v[0] = h * U[k, 1]; v[1] = 0.0; v[2] = h * U[k, 2]
            right_jacobian(v, Jr)
            v[0] *= 0.5; v[2] *= 0.5
            right_jacobian(v, Jh)
            for i in range(3):
                d[i] = p[n, i] - p[k + 1, i]
            for i in range(3):
                rho[i] = R[k + 1, 0, i] * d[0] + R[k + 1, 1, i] * d[1] + R[k + 1, 2, i] * d[2]
            E[:, :] = R[k + 1]  # = R_k Exp(th)
            # W^T dp/dth = -(1+e0) h/2 (W^T RQ) hat(e_y) Jh - (W^T E) hat(rho) Jr
            for i in range(3):
                wr[i] = W0 * RQ[0, i] + W1 * RQ[1, i] + W2 * RQ[2, i]
            a0 = -wr[2]; a1 = 0.0; a2 = wr[0]          # wr^T hat(e_y)
            b = -(1.0 + U[k, 0]) * h * 0.5
            for i in range(3):
                wr[i] = W0 * E[0, i] + W1 * E[1, i] + W2 * E[2, i]
            c0 = wr[1] * rho[2] - wr[2] * rho[1]        # wE^T hat(rho) = (wE x rho)^T
            c1 = wr[2] * rho[0] - wr[0] * rho[2]
            c2 = wr[0] * rho[1] - wr[1] * rho[0]
            for col, outj in ((0, 0), (2, 2)):
                val = b * (a0 * Jh[0, col] + a1 * Jh[1, col] + a2 * Jh[2, col]) \
                    - (c0 * Jr[0, col] + c1 * Jr[1, col] + c2 * Jr[2, col])
                if outj == 0:
                    wk = val * h
                else:
                    wo = val * h
        g[k, 0] = h * ge0 - we
        g[k, 1] = h * gk - wk
        g[k, 2] = h * go - wo


@kernel
def newton(U, sc, ep, tol, max_iter):
    """Minimise J from the guess U (modified in place).  Returns (iterations, residual).

    residual = max |g_k| / h: the force (N) and moment (N*m) imbalance per segment.
    """
    n = U.shape[0]
    m = 3 * n
    h = sc[S_H]
    R = np.empty((n + 1, 3, 3)); p = np.empty((n + 1, 3)); Q = np.empty((n, 3, 3))
    g = np.empty((n, 3)); gp = np.empty((n, 3)); gm = np.empty((n, 3))
    H = np.empty((m, m))
    Ut = U.copy()
    step_fd = 1e-7
    it = 0
    gradient(U, sc, ep, R, p, Q, g)
    res = np.max(np.abs(g)) / h
    while res > tol and it < max_iter:
        it += 1
        for col in range(m):
            kk, jj = col // 3, col % 3
            old = U[kk, jj]
            U[kk, jj] = old + step_fd
            gradient(U, sc, ep, R, p, Q, gp)
            U[kk, jj] = old - step_fd
            gradient(U, sc, ep, R, p, Q, gm)
            U[kk, jj] = old
            for r in range(m):
                H[r, col] = (gp[r // 3, r % 3] - gm[r // 3, r % 3]) / (2.0 * step_fd)
        Hs = 0.5 * (H + H.T)
        rhs = -g.reshape(m)
        lam = 0.0
        j0 = energy(U, sc, ep, R, p, Q)
        accepted = False
        for attempt in range(12):
            A = Hs.copy()
            if lam > 0.0:
                for r in range(m):
                    A[r, r] += lam * (abs(Hs[r, r]) + 1e-12)
            dx = rhs.copy()
            slope = -np.dot(rhs, dx) if solve_small(A, dx, m) else 0.0
            if slope >= 0.0:                       # singular, or not a descent direction: damp more
                lam = 1e-3 if lam == 0.0 else lam * 10.0
                continue
            alpha = 1.0
            while alpha > 1e-4:
                for r in range(m):
                    Ut[r // 3, r % 3] = U[r // 3, r % 3] + alpha * dx[r]
                j1 = energy(Ut, sc, ep, R, p, Q)
                if j1 <= j0 + 1e-4 * alpha * slope or abs(j1 - j0) < 1e-15 * (1.0 + abs(j0)):
                    accepted = True
                    break
                alpha *= 0.5
            if accepted:
                break
            lam = 1e-3 if lam == 0.0 else lam * 10.0
        if not accepted:
            break
        U[:, :] = Ut
        gradient(U, sc, ep, R, p, Q, g)
        res = np.max(np.abs(g)) / h
    return it, res
