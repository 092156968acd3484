"""A discrete process model's transition and noise matrices (F, Q) per sampling interval, built once per
distinct interval.

A fixed-rate loop meets one interval, and the last one is reused while the next is equal to it within 1e-9
of itself; a clock in whole microseconds makes a 10 ms loop alternate between a few intervals (0.009999 and
0.010001 s), so up to ``kept`` distinct intervals are kept as well (all dropped at once when full).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

Matrices = tuple[np.ndarray, np.ndarray]


class IntervalMatrices:
    """``build(dt) -> (F, Q)`` called once per distinct interval; ``self(dt)`` returns the kept pair."""

    def __init__(self, build: Callable[[float], Matrices], kept: int = 64) -> None:
        self.build = build
        self.kept = kept
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._built: dict[float, Matrices] = {}

    def __call__(self, dt: float) -> Matrices:
        last = self._last
        if last is not None and abs(last[0] - dt) <= 1e-9 * dt:   # fixed rate: the same pair again
            return last[1], last[2]
        F, Q = self.interval(dt)
        self._last = (dt, F, Q)
        return F, Q

    def interval(self, dt: float) -> Matrices:
        """F and Q of an interval of exactly ``dt`` s."""
        kept = self._built.get(dt)
        if kept is None:
            if len(self._built) >= self.kept:
                self._built.clear()
            kept = self._built[dt] = self.build(dt)
        return kept
