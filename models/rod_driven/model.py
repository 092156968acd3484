"""Assembly of the paper-000 statics: constant arrays of a robot and per-solve load/lock arrays."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from models.errors import InputError

from . import geometry
from .params import RodDrivenRobot


@dataclass
class AssembledRobot:
    """Arrays that depend only on the robot (cached per robot) plus a solver workspace."""

    robot: RodDrivenRobot
    A_full: np.ndarray        # (3M, 2S) x -> all rod displacements
    A: np.ndarray             # (2M, 2S) rows of the independent rods j = 1, 2
    redundancy: np.ndarray    # (M, 2) (a, b) of Eq. (6) per module
    Smat: np.ndarray          # (C, 2S) own-rod sliding at clamped disks
    sites: np.ndarray         # (C, 3) [module, rod, disk]
    k_back: float             # E I_ba / l
    EIr: np.ndarray           # (S, 3M) E I_ro of rods bending in each segment (0 = absent)
    rcos: np.ndarray
    rsin: np.ndarray
    scos: np.ndarray          # (S, 3) SMA anchor angles cos/sin (0 rows where no spring)
    ssin: np.ndarray
    spring_slots: np.ndarray  # (S, 3) module index of a spring slot, -1 = none
    gravity_disk_force: np.ndarray  # (S+1, 3) disk + half segment weights, N, gravity on
    work: dict

    @property
    def n_x(self) -> int:
        return self.A.shape[1]

    @property
    def n_tau(self) -> int:
        return self.A.shape[0]


def _gravity_forces(robot: RodDrivenRobot) -> np.ndarray:
    S, N, M = robot.segments, robot.disks_per_module, robot.modules
    direction = np.asarray(robot.gravity_direction, dtype=float)
    g = robot.gravity_m_s2 * direction / np.linalg.norm(direction)
    F = np.zeros((S + 1, 3))
    seg_len = robot.segment_length_m
    for s in range(S):
        m = s // N
        rods = 3 * (M - m)  # physically consistent rod count (notes §2.4, Eq. 11)
        # rod-length changes sum to zero over each 120-degree triple, so the segment mass is constant
        mass = robot.density_kg_m3 * math.pi / 4.0 * seg_len * (
            robot.backbone_diameter_m ** 2 + rods * robot.rod_diameter_m ** 2)
        F[s] += 0.5 * mass * g      # centre of gravity at mid-segment (Eq. 10 as the notes read it)
        F[s + 1] += 0.5 * mass * g
        F[s + 1] += robot.disk_mass_kg * g
    F[0] = 0.0  # the base disk does not move
    return F


@functools.lru_cache(maxsize=64)
def assemble(robot: RodDrivenRobot) -> AssembledRobot:
    """Constant arrays of ``robot`` (cached; the robot is a frozen, hashable dataclass)."""
    if robot.modules < 1 or robot.disks_per_module < 1:
        raise InputError("modules and disks_per_module must be >= 1")
    A_full = geometry.actuation_matrix(robot)
    A = A_full[geometry.independent_rows(robot)]
    w = geometry.rod_angles(robot)
    red = np.array([geometry.redundancy_coefficients(*w[u]) for u in range(robot.modules)])
    Smat, sites = geometry.sliding_matrix(robot)
    rc, rs, mask = geometry.segment_rods(robot)
    E = robot.youngs_modulus_pa * robot.modulus_scale
    S, N = robot.segments, robot.disks_per_module
    scos, ssin = np.zeros((S, 3)), np.zeros((S, 3))
    slots = -np.ones((S, 3), dtype=np.int64)
    for m in range(robot.modules):
        for p in robot.locked_pairs:
            n = 2 * p
            if not 1 <= n <= N:
                continue
            s = m * N + n - 1
            for j in range(3):
                om = w[m, j] + robot.sma_angle_offset_rad
                scos[s, j], ssin[s, j] = math.cos(om), math.sin(om)
                slots[s, j] = m
    n_x, n_t = 2 * S, 2 * robot.modules
    work = {
        "P": np.zeros((S + 1, 3)), "Rs": np.zeros((S + 1, 3, 3)),
        "DPa": np.zeros((S, 3)), "DPb": np.zeros((S, 3)), "Wa": np.zeros((S, 3)), "Wb": np.zeros((S, 3)),
        "g_work": np.zeros(n_x), "g_pert": np.zeros(n_x),
        "res": np.zeros(n_x + n_t), "J": np.zeros((n_x + n_t, n_x + n_t)),
    }
    return AssembledRobot(
        robot=robot, A_full=A_full, A=np.ascontiguousarray(A), redundancy=red,
        Smat=np.ascontiguousarray(Smat), sites=sites,
        k_back=E * robot.backbone_inertia_m4 / robot.segment_length_m,
        EIr=np.ascontiguousarray(E * robot.rod_inertia_m4 * mask), rcos=rc, rsin=rs,
        scos=scos, ssin=ssin, spring_slots=slots, gravity_disk_force=_gravity_forces(robot), work=work,
    )
