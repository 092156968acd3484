"""Standard errors of the bench's measurements, from their own samples, by stated methods.

- A tip position averaged over a window of tracker fixes: the mean of the accepted fixes per axis, its
  standard error ``s / sqrt(n)`` with ``s`` the sample standard deviation (ddof 1) of those fixes.  Method
  assumption: fixes are independent (white tracker noise, as the trakSTAR/OptiTrack position error is
  modelled); the tip must be at rest within the window (a drift inflates ``s``, which then shows).
- A stiffness K = |F_a| / |d_a| from a loaded and an unloaded window (d_a: deflection along the axis a):
  this is the slope of the two-level force-displacement regression, whose standard error is
  ``se(K) = K * se(d_a) / |d_a|`` with ``se(d_a)^2 = sum_i a_i^2 (se_before_i^2 + se_after_i^2)``
  (first-order propagation; the applied force is taken as exact: the operator's mass or the actuator).
- A mean of several measurements of one quantity: ``sqrt(sum se_k^2) / m``.
- A ratio r = a / b of independent estimates: ``se(r) = |r| sqrt((se_a/a)^2 + (se_b/b)^2)``.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

SE_METHOD_TIP = "per-axis sample std (ddof 1) of the accepted tracker fixes / sqrt(n); fixes taken as independent"
SE_METHOD_STIFFNESS = ("two-level force-displacement slope: se(K) = K se(d)/|d|, se(d) from the two windows' "
                       "standard errors along the load axis; force exact")
SE_METHOD_RATIO = "first-order propagation of independent relative errors"


def mean_and_se(samples: Sequence[Sequence[float]]) -> tuple[list[float], list[float]]:
    """Per-axis mean and standard error of the mean of ``samples`` (n rows of equal length).  With one
    sample the standard error is NaN (unknown, not zero)."""
    n = len(samples)
    if n == 0:
        raise ValueError("mean_and_se: no samples")
    dim = len(samples[0])
    mean = [math.fsum(s[i] for s in samples) / n for i in range(dim)]
    if n < 2:
        return mean, [math.nan] * dim
    se = [math.sqrt(math.fsum((s[i] - mean[i]) ** 2 for s in samples) / (n - 1) / n) for i in range(dim)]
    return mean, se


def stiffness_with_se(force_n: Sequence[float], axis: Sequence[float], before_m: Sequence[float],
                      se_before_m: Sequence[float], after_m: Sequence[float],
                      se_after_m: Sequence[float]) -> tuple[float, float, float, float]:
    """(K, se(K), d_a, se(d_a)) for the force ``force_n`` and a unit ``axis``: K = |F.a| / |d.a| with
    d = after - before.  K is inf (and its error NaN) for a deflection below 1 nm."""
    d_along = math.fsum((a - b) * u for a, b, u in zip(after_m, before_m, axis))
    f_along = math.fsum(f * u for f, u in zip(force_n, axis))
    se_d = math.sqrt(math.fsum(u * u * (sb * sb + sa * sa) for u, sb, sa in zip(axis, se_before_m, se_after_m)))
    if abs(d_along) <= 1e-9:
        return math.inf, math.nan, d_along, se_d
    k = abs(f_along) / abs(d_along)
    return k, k * se_d / abs(d_along), d_along, se_d


def mean_se(ses: Sequence[float]) -> float:
    """Standard error of the mean of ``len(ses)`` independent estimates with standard errors ``ses``."""
    if not ses:
        raise ValueError("mean_se: no estimates")
    return math.sqrt(math.fsum(s * s for s in ses)) / len(ses)


def ratio_with_se(a: float, se_a: float, b: float, se_b: float) -> tuple[float, float]:
    """r = a / b and its standard error (independent a and b)."""
    if b == 0 or not math.isfinite(a) or not math.isfinite(b):
        return math.nan, math.nan
    r = a / b
    if a == 0:
        return r, abs(se_a / b)
    return r, abs(r) * math.sqrt((se_a / a) ** 2 + (se_b / b) ** 2)
