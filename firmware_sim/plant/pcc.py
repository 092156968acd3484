"""Constant-curvature geometry used by the stand-in plants (pure numpy, SI).

A segment of length ``l`` bent by angle ``theta`` in the plane at angle ``phi`` from the local x-axis;
its z-axis is the backbone tangent at the base.  ``u = (theta cos phi, theta sin phi)`` is the
"bend vector" every stand-in solves for (linear in rod/tendon length changes).
"""
from __future__ import annotations

import math

import numpy as np


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# noqa reason (E741): ``l`` is the public keyword parameter of segment() and the papers' symbol
def segment(l: float, ux: float, uy: float, n: int = 10) -> tuple[np.ndarray, np.ndarray]:  # noqa: E741
    """Points (n+1, 3) along one segment in its base frame, and the rotation of its end frame."""
    theta = math.hypot(ux, uy)
    phi = math.atan2(uy, ux) if theta > 0 else 0.0
    s = np.linspace(0.0, l, n + 1)
    if theta < 1e-9:
        pts = np.zeros((n + 1, 3))
        pts[:, 2] = s
        return pts, np.eye(3)
    k = theta / l
    r_ = (1.0 - np.cos(k * s)) / k
    pts = np.stack([r_ * math.cos(phi), r_ * math.sin(phi), np.sin(k * s) / k], axis=1)
    R = _rot_z(phi) @ _rot_y(theta) @ _rot_z(-phi)
    return pts, R


def chain(lengths, bends, n: int = 10, base=None) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Segments end to end: all points (K, 3), tip rotation, and the end point of every segment."""
    p = np.zeros(3) if base is None else np.asarray(base, float)
    R = np.eye(3)
    pts, ends = [p[None, :]], []
    for length, (ux, uy) in zip(lengths, bends):
        local, Rl = segment(length, ux, uy, n)
        world = p + local @ R.T
        pts.append(world[1:])
        p = world[-1]
        R = R @ Rl
        ends.append(p.copy())
    return np.concatenate(pts), R, ends


def tip_load_profile(shape: np.ndarray, tip_shift: np.ndarray) -> np.ndarray:
    """Add a tip deflection to a shape with the cantilever profile (s/L)^2 (3 - s/L) / 2."""
    seg = np.linalg.norm(np.diff(shape, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    x = s / s[-1] if s[-1] > 0 else s
    w = x * x * (3.0 - x) / 2.0
    return shape + w[:, None] * tip_shift[None, :]
