"""External loads and internal actuation of a Cosserat rod (SI units).

External loads are *dead* (fixed in the base frame) except an optional follower tip moment.
Internal actuation is anything carried inside the robot's cross-section together with the rod:
cables (tendons, muscles: a force along their own path at an offset from the centreline) and a
tabulated section preload (a body-frame force and moment added to the section wrench).  Because
they are internal, they never change the robot's total section force, only how it bends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from models.errors import InputError

from .properties import _vec3


@dataclass(frozen=True)
class PointLoad:
    """A dead force (N) and moment (N*m), base frame, applied at arc length ``s`` (m)."""

    s: float
    force: tuple = (0.0, 0.0, 0.0)
    moment: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not math.isfinite(self.s):
            raise InputError(f"PointLoad.s must be finite, got {self.s!r}")
        object.__setattr__(self, "force", _vec3(self.force, "PointLoad.force"))
        object.__setattr__(self, "moment", _vec3(self.moment, "PointLoad.moment"))


@dataclass(frozen=True)
class RodLoads:
    """External loads.  Gravity comes from :class:`RodProperties` (mass_per_length * gravity).

    distributed_force: (3,) N/m and distributed_moment: (3,) N*m/m, base frame, uniform in s, in
    addition to the weight.  tip_force: (3,) N, base frame.  tip_moment: (3,) N*m, base frame, or
    the tip's local frame when ``tip_moment_follower`` is True.  point_loads: loads at arc lengths.
    """

    tip_force: tuple = (0.0, 0.0, 0.0)
    tip_moment: tuple = (0.0, 0.0, 0.0)
    tip_moment_follower: bool = False
    distributed_force: tuple = (0.0, 0.0, 0.0)
    distributed_moment: tuple = (0.0, 0.0, 0.0)
    point_loads: tuple = ()

    def __post_init__(self) -> None:
        for name in ("tip_force", "tip_moment", "distributed_force", "distributed_moment"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        object.__setattr__(self, "point_loads", tuple(self.point_loads))
        for p in self.point_loads:
            if not isinstance(p, PointLoad):
                raise TypeError(f"point_loads must hold PointLoad, got {type(p).__name__}")

    def scaled(self, factor: float) -> "RodLoads":
        """All loads times ``factor`` (load continuation)."""
        f = float(factor)
        return replace(
            self,
            tip_force=tuple(f * x for x in self.tip_force), tip_moment=tuple(f * x for x in self.tip_moment),
            distributed_force=tuple(f * x for x in self.distributed_force),
            distributed_moment=tuple(f * x for x in self.distributed_moment),
            point_loads=tuple(PointLoad(p.s, tuple(f * x for x in p.force), tuple(f * x for x in p.moment))
                              for p in self.point_loads),
        )


@dataclass(frozen=True)
class Cable:
    """A cable-like internal actuator: a tendon, or a muscle whose force acts along its own path.

    Its path is at ``offset`` (m) from the centreline, in the local x-y plane at angle
    ``angle + twist_rate * s`` (rad, from local x about local z): ``twist_rate = 0`` is a straight
    route parallel to the backbone, ``twist_rate != 0`` a helix (rad/m).  It runs from ``s_start``
    to ``s_end`` (m; ``None`` = the tip), is fixed to the rod at ``s_end`` and free to slide
    (frictionless) before it.  ``tension`` is in N, positive pulling (a tendon, a contractile
    muscle); negative values push (a compressive element such as an extensor muscle supported by
    the rod).  The solve reports each cable's deformed path length.
    """

    offset: float
    angle: float
    tension: float = 0.0
    twist_rate: float = 0.0
    s_start: float = 0.0
    s_end: float | None = None

    def __post_init__(self) -> None:
        for name in ("offset", "angle", "tension", "twist_rate", "s_start"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise InputError(f"Cable.{name} must be finite, got {v!r}")
        if self.offset < 0.0:
            raise InputError(f"Cable.offset must be >= 0, got {self.offset!r}")
        if self.s_end is not None and not (math.isfinite(self.s_end) and self.s_end > self.s_start):
            raise InputError(f"Cable.s_end must be finite and > s_start, got {self.s_end!r}")

    def with_tension(self, tension: float) -> "Cable":
        return replace(self, tension=float(tension))


@dataclass(frozen=True)
class SectionPreload:
    """A tabulated internal actuation wrench added to the section wrench, local (body) frame.

    s: (K,) increasing arc lengths, m.  force: (K, 3) N, moment: (K, 3) N*m, interpolated linearly
    in s (constant beyond the ends).  The section wrench becomes
    ``Kse (v - v*) + cables + force`` and ``Kbt (u - u*) + cables + moment``; e.g. a straight
    muscle of tension F at body offset r adds force (0, 0, F) and moment r x (0, 0, F) in the small
    strain limit (use a :class:`Cable` for the exact large-deformation form).
    """

    s: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    def __post_init__(self) -> None:
        s = np.asarray(self.s, dtype=float).reshape(-1)
        fo = np.asarray(self.force, dtype=float).reshape(len(s), 3)
        mo = np.asarray(self.moment, dtype=float).reshape(len(s), 3)
        if len(s) < 1 or np.any(np.diff(s) <= 0) or not (np.all(np.isfinite(fo)) and np.all(np.isfinite(mo))):
            raise InputError("SectionPreload: s must be increasing and all values finite")
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "force", fo)
        object.__setattr__(self, "moment", mo)

    def sample(self, s_points: np.ndarray) -> np.ndarray:
        """(len(s_points), 6) [force, moment] interpolated at ``s_points``."""
        out = np.empty((len(s_points), 6))
        for j in range(3):
            out[:, j] = np.interp(s_points, self.s, self.force[:, j])
            out[:, 3 + j] = np.interp(s_points, self.s, self.moment[:, j])
        return out

    def scaled(self, factor: float) -> "SectionPreload":
        return SectionPreload(self.s, self.force * factor, self.moment * factor)
