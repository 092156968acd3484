"""Least-squares registration of a tracker's frame to the robot's base frame (Umeyama 1991).

    fit = fit_similarity(points_base, points_tracker, with_scale=False)
    fit.frame.to_base(p_tracker); fit.residuals_m; fit.rotation_deg(); fit.axis_angle()

Finds R (proper rotation), o and s minimising sum |s R b_i + o - t_i|^2 over pairs (b_i base frame,
t_i tracker frame): with centred points, the SVD of the cross-covariance H = sum t_i' b_i'^T = U S V^T
gives R = U D V^T (D = diag(1, 1, det(U V^T)) so that R is never a reflection), s = tr(S D) / sum |b_i'|^2
(or 1), o = mean(t) - s R mean(b).  The residual of each pair is |s R b_i + o - t_i|.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.tracker_config import TrackerFrame


@dataclass(frozen=True)
class Registration:
    frame: TrackerFrame              # tracker <- base
    residuals_m: np.ndarray          # per point pair
    with_scale: bool

    @property
    def rms_m(self) -> float:
        return float(math.sqrt(np.mean(self.residuals_m ** 2)))

    def axis_angle(self) -> tuple[np.ndarray, float]:
        """Rotation axis (unit) and angle, degrees, of tracker <- base."""
        r = self.frame.rotation
        angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0)))
        axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        n = np.linalg.norm(axis)
        return (axis / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])), math.degrees(angle)

    def as_dict(self) -> dict:
        axis, angle = self.axis_angle()
        return {"tracker_from_base": self.frame.as_dict(), "axis": axis.tolist(), "angle_deg": angle,
                "residuals_m": self.residuals_m.tolist(), "rms_m": self.rms_m, "with_scale": self.with_scale,
                "convention": "a base-frame point p is seen by the tracker at scale * rotation @ p + offset_m"}


def fit_similarity(points_base, points_tracker, with_scale: bool = False) -> Registration:
    b = np.asarray(points_base, float)
    t = np.asarray(points_tracker, float)
    if b.shape != t.shape or b.ndim != 2 or b.shape[1] != 3:
        raise ValueError(f"fit_similarity: need two (N, 3) arrays of the same shape, got {b.shape} and {t.shape}")
    if b.shape[0] < 3:
        raise ValueError(f"fit_similarity: need at least 3 point pairs, got {b.shape[0]}")
    if not (np.all(np.isfinite(b)) and np.all(np.isfinite(t))):
        raise ValueError("fit_similarity: points must be finite")
    mb, mt = b.mean(axis=0), t.mean(axis=0)
    bc, tc = b - mb, t - mt
    if np.linalg.matrix_rank(bc, tol=1e-9) < 2:
        raise ValueError("fit_similarity: the base-frame points are collinear (rotation about their line is free)")
    u, s, vt = np.linalg.svd(tc.T @ bc)
    d = np.diag([1.0, 1.0, math.copysign(1.0, np.linalg.det(u @ vt))])
    r = u @ d @ vt
    scale = float(np.trace(np.diag(s) @ d) / np.sum(bc ** 2)) if with_scale else 1.0
    o = mt - scale * r @ mb
    residuals = np.linalg.norm((scale * (r @ b.T)).T + o - t, axis=1)
    return Registration(TrackerFrame(r, o, scale), residuals, with_scale)
