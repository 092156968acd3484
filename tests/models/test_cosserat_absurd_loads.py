"""Absurd but finite loads on the Cosserat robots end in a reported non-convergence, never an exception.

A 1e9 N tendon tension or tip force drives the shooting integration into a degenerate state (the
compiled kernels keep Python's division semantics and raised ZeroDivisionError out of the solver).
"""

from models.pam.manipulator import PamInputs
from models.pam.manipulator import solve as solve_pam
from models.pam.presets import PRESETS as PAM_PRESETS
from models.tendon import preset as tendon_preset
from models.tendon import solve_tendon


def test_a_1e9_newton_tendon_tension_is_reported_not_converged():
    robot = tendon_preset("isbister-endoscope")
    sol = solve_tendon(robot, [1e9, 0.0, 0.0, 0.0])
    assert sol.converged is False
    assert "not converged" in sol.message

def test_a_1e9_newton_tip_load_on_the_pam_arm_is_reported_not_converged():
    robot = PAM_PRESETS["pam-manipulator"]()
    sol = solve_pam(robot, PamInputs(pressures_pa=(100e3, 0.0, 0.0, 0.0), tip_force_n=(1e9, 0.0, 0.0)))
    assert sol.converged is False
    assert "not converged" in sol.message
