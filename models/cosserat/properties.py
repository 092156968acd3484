"""Rod properties: stiffness, mass and base pose of a straight (or uniformly precurved) Cosserat rod."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.errors import InputError


def _vec3(value, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class RodProperties:
    """A rod of uniform cross-section, SI units.

    length: m.  EA: axial stiffness, N.  GA_x, GA_y: shear stiffnesses, N.  EI_x, EI_y: bending
    stiffnesses about the local x and y axes, N*m^2.  GJ: torsional stiffness, N*m^2.
    mass_per_length: kg/m (its weight, ``mass_per_length * gravity``, is a distributed load).
    gravity: (3,) m/s^2 in the base frame.  base_position: (3,) m.  base_rotation: (3, 3), local
    frame at s = 0 in the base frame (default identity: the undeformed rod lies along +z).
    u_star: (3,) reference (pre-)curvature in the local frame, rad/m (default straight).
    """

    length: float
    EA: float
    GA_x: float
    GA_y: float
    EI_x: float
    EI_y: float
    GJ: float
    mass_per_length: float = 0.0
    gravity: tuple = (0.0, 0.0, 0.0)
    base_position: tuple = (0.0, 0.0, 0.0)
    base_rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    u_star: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("length", "EA", "GA_x", "GA_y", "EI_x", "EI_y", "GJ"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InputError(f"RodProperties.{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.mass_per_length) and self.mass_per_length >= 0.0):
            raise InputError(f"RodProperties.mass_per_length must be >= 0, got {self.mass_per_length!r}")
        object.__setattr__(self, "gravity", _vec3(self.gravity, "gravity"))
        object.__setattr__(self, "base_position", _vec3(self.base_position, "base_position"))
        object.__setattr__(self, "u_star", _vec3(self.u_star, "u_star"))
        R = np.asarray(self.base_rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise InputError("base_rotation must be a proper 3x3 rotation matrix")
        object.__setattr__(self, "base_rotation", tuple(tuple(float(x) for x in row) for row in R))

    @classmethod
    def circular(cls, length: float, diameter: float, youngs_modulus: float, shear_modulus: float,
                 density: float = 0.0, gravity=(0.0, 0.0, 0.0), shear_factor: float = 1.0,
                 **kwargs) -> "RodProperties":
        """Solid circular section of ``diameter`` (m); E, G in Pa, density in kg/m^3.

        ``shear_factor`` multiplies G*A in the shear stiffness (1 = none, as in paper 002; 0.9 is
        Timoshenko's value for a circle).  Extra keyword arguments go to the constructor.
        """
        if not (diameter > 0.0):
            raise InputError(f"diameter must be > 0, got {diameter!r}")
        area = math.pi * diameter ** 2 / 4.0
        second_moment = math.pi * diameter ** 4 / 64.0
        polar = 2.0 * second_moment
        return cls(length=length, EA=youngs_modulus * area, GA_x=shear_factor * shear_modulus * area,
                   GA_y=shear_factor * shear_modulus * area, EI_x=youngs_modulus * second_moment,
                   EI_y=youngs_modulus * second_moment, GJ=shear_modulus * polar,
                   mass_per_length=density * area, gravity=gravity, **kwargs)

    @property
    def Kse(self) -> np.ndarray:
        """Diagonal of the shear/extension stiffness, (GA_x, GA_y, EA), N."""
        return np.array([self.GA_x, self.GA_y, self.EA])

    @property
    def Kbt(self) -> np.ndarray:
        """Diagonal of the bending/torsion stiffness, (EI_x, EI_y, GJ), N*m^2."""
        return np.array([self.EI_x, self.EI_y, self.GJ])

    @property
    def weight_per_length(self) -> np.ndarray:
        """Distributed weight, N/m, base frame."""
        return self.mass_per_length * np.asarray(self.gravity)

    @property
    def R0(self) -> np.ndarray:
        return np.asarray(self.base_rotation, dtype=float)

    @property
    def p0(self) -> np.ndarray:
        return np.asarray(self.base_position, dtype=float)
