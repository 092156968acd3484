"""Paper 000 Table 3 (gravity only, 0 A): the scored rows and why Conf 1.3/1.4 cannot meet the claim.

Conf 1.3 and 1.4 are exact 240 and 120 degree rotations of Conf 1.2 for Table 2's rod angles, so a model
built on the paper's equations differs between them only through the direction of gravity relative to the
bend; gravity (along -x) has no y component and moves the out-of-plane tip coordinate by well under a
millimetre.  The paper's |y| = 110-117 mm (both its experiment and its simulation) is 35-40 mm below the
kinematic 150.9 mm, which no term of the printed model can produce (docs/validation/yang-sma.md).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from models.rod_driven import RodDrivenInputs, solve
from models.rod_driven.presets import preset

MM = 1e-3
L_MM = 880.0
MIRROR_Y = np.array([1.0, -1.0, 1.0])   # the paper's y axis is mirrored (notes §5)
CONF = {"0": [0, 0, 0, 0, 0, 0], "1.1": [4, -2, -2, 2, -4, 2], "1.2": [-4, 2, 2, -2, 4, -2],
        "1.3": [2, 2, -4, 4, -2, -2], "1.4": [2, -4, 2, -2, -2, 4]}
MEASURED = {"0": (-53.6, 0.0, 876.3), "1.1": (-220.6, 2.6, 856.2), "1.2": (126.4, 3.2, 873.4),
            "1.3": (-102.3, 110.2, 879.5), "1.4": (-105.3, -116.5, 880.4)}


def _rot_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _solve(robot, conf):
    sol = solve(robot, RodDrivenInputs(displacements_m=tuple(np.array(CONF[conf]) * MM)))
    assert sol.converged and sol.residual <= sol.tolerance
    return sol


@pytest.fixture(scope="module")
def robot():
    return preset("yang-sma")


@pytest.mark.parametrize("conf", ["0", "1.1", "1.2"])
def test_planar_rows_meet_the_papers_error_claim(robot, conf):
    tip_mm = _solve(robot, conf).tip / MM * MIRROR_Y
    error_pct = 100.0 * np.linalg.norm(tip_mm - np.array(MEASURED[conf])) / L_MM
    assert error_pct <= 2.23


@pytest.mark.parametrize("conf, angle_deg", [("1.3", 240.0), ("1.4", 120.0)])
def test_conf_1_3_and_1_4_are_rotations_of_conf_1_2(robot, conf, angle_deg):
    """With gravity rotated along, the whole shape is Conf 1.2's rotated: rod layout and model are 3-fold symmetric."""
    rot = _rot_z(math.radians(angle_deg))
    turned = dataclasses.replace(robot, gravity_direction=tuple(rot @ np.array(robot.gravity_direction)))
    reference = _solve(robot, "1.2").shape
    np.testing.assert_allclose(_solve(turned, conf).shape, reference @ rot.T, atol=1e-9)


@pytest.mark.parametrize("conf", ["1.3", "1.4"])
def test_gravity_moves_conf_1_3_in_x_only(robot, conf):
    """Gravity shifts the tip by about the planar rows' -50 mm in x, and |y| by under 1 mm."""
    loaded = _solve(robot, conf).tip / MM
    weightless = _solve(dataclasses.replace(robot, gravity_m_s2=0.0), conf).tip / MM
    assert abs(weightless[1]) == pytest.approx(150.92, abs=0.05)          # closed-form arc (notes §6 case 3)
    assert abs(abs(loaded[1]) - abs(weightless[1])) < 1.0
    shift_12 = (_solve(robot, "1.2").tip - _solve(dataclasses.replace(robot, gravity_m_s2=0.0), "1.2").tip) / MM
    assert loaded[0] - weightless[0] == pytest.approx(shift_12[0], abs=2.0)   # superposition holds
    # hence the paper's 110-117 mm cannot be reached: the gap to the measurement stays > 30 mm in y
    assert abs(loaded[1]) - abs(MEASURED[conf][1]) > 30.0
