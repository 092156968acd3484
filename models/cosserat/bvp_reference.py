"""The same rod problem through ``scipy.integrate.solve_bvp`` (collocation), as a reference/baseline.

Uses the compiled right-hand side of :mod:`models.cosserat.kernels` column by column, so the two
solvers differ only in the method (shooting + RK4 versus 4th-order Lobatto IIIA collocation).
Supports gravity, distributed loads, tip force/moment (dead) and cables; not point loads or preloads.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp

from models.jit import kernel

from .kernels import rhs, runtime_flags
from .solver import RodProblem, RodSolverOptions


@kernel
def rhs_columns(x, Y, par, cab, out):
    """out[:, j] = f(x[j], Y[:, j]) for every mesh column (inner strains warm-started along x)."""
    m = x.shape[0]
    nc = cab.shape[0]
    y = np.empty(18)
    dy = np.empty(18)
    vu = np.zeros(6)
    vu[2] = 1.0
    Jm = np.zeros((8, 6))
    g = np.empty(6)
    act = np.empty(nc)
    q = np.empty(nc)
    tsc = np.empty((nc, 3))
    base = runtime_flags(x)[2]
    geo = np.empty((1, nc, 4))
    pre = np.zeros((1, 6))
    for j in range(m):
        for i in range(nc):
            act[i] = 1.0 if (cab[i, 3] <= x[j] < cab[i, 4]) else 0.0
            th = cab[i, 1] + cab[i, 2] * x[j]
            geo[0, i, 0] = cab[i, 0] * np.cos(th)
            geo[0, i, 1] = cab[i, 0] * np.sin(th)
            geo[0, i, 2] = -cab[i, 0] * cab[i, 2] * np.sin(th)
            geo[0, i, 3] = cab[i, 0] * cab[i, 2] * np.cos(th)
        for k in range(18):
            y[k] = Y[k, j]
        rhs(x[j], y, dy, vu, par, cab, act, pre, geo, base, Jm, g, q, tsc, False)
        for k in range(18):
            out[k, j] = dy[k]


def solve_rod_bvp(rod, loads=None, cables=(), *, tol: float = 1e-6, n_mesh: int = 11, max_nodes: int = 100000,
                  model: str = "cosserat"):
    """solve_bvp on the 18-state system; returns scipy's result (``.sol``, ``.status``, ``.y``)."""
    from .loads import RodLoads
    loads = RodLoads() if loads is None else loads
    if loads.point_loads:
        raise ValueError("solve_rod_bvp: point loads are not supported")
    prob = RodProblem(rod, loads, cables, None, RodSolverOptions(model=model))
    if loads.tip_moment_follower:
        raise ValueError("solve_rod_bvp: follower tip moment not supported")
    par, cab = prob.par.copy(), prob.cab.copy()
    p0, R0 = rod.p0, rod.R0.reshape(-1)
    tipf, tipm = prob.tipf.copy(), prob.tipm.copy()
    L = rod.length
    x = np.linspace(0.0, L, n_mesh)
    y = np.zeros((18, n_mesh))
    e = rod.R0[:, 2]
    y[0:3] = p0[:, None] + e[:, None] * x[None, :]
    y[3:12] = R0[:, None]
    f = par[6:9]
    y[12:15] = (tipf[:, None] + f[:, None] * (L - x)[None, :])
    m0 = prob.default_guess()
    y[15:18] = m0[:, None] + (tipm - m0)[:, None] * (x / L)[None, :]

    def fun(xs, ys):
        out = np.empty_like(ys)
        rhs_columns(np.ascontiguousarray(xs), np.ascontiguousarray(ys), par, cab, out)
        return out

    def bc(ya, yb):
        return np.concatenate([ya[0:3] - p0, ya[3:12] - R0, yb[12:15] - tipf, yb[15:18] - tipm])

    return solve_bvp(fun, bc, x, y, tol=tol, max_nodes=max_nodes)
