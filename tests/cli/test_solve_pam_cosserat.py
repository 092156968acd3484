"""``vsbench solve pam-cosserat``: output fields, agreement with the model, usage errors."""
from __future__ import annotations

import json

import numpy as np
import pytest

from host.cli.main import main


def run_cli(capsys, *argv):
    code = main(["solve", "pam-cosserat", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_fig16_state_a_fields_and_values(capsys):
    code, out, _ = run_cli(capsys, "--preset", "pam-manipulator", "--pressures", "10,70,15,15", "--repeat", "2",
                           "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("tip", "shape", "converged", "iterations", "residual", "solve_ms", "solve_ms_median"):
        assert key in d
    for key in ("muscle_lengths_m", "muscle_forces_n", "muscle_contractions", "net_axial_force_n"):
        assert key in d["internal"]
    assert d["converged"] is True and d["repeat"] == 2
    assert np.allclose(d["shape"][0], 0.0) and np.allclose(d["shape"][-1], d["tip"])
    assert np.hypot(d["tip"][0] * 1e3 - 374.2, d["tip"][2] * 1e3 - 427.5) < 30.0  # Fig. 16, 5 % of 600 mm
    from models.pam.manipulator import PamInputs, solve
    from models.pam.presets import pam_manipulator
    ref = solve(pam_manipulator(), PamInputs((10e3, 70e3, 15e3, 15e3)))
    assert np.allclose(d["tip"], ref.tip_position, atol=1e-9)


def test_tip_load_straightens_the_bent_arm(capsys):
    _, free, _ = run_cli(capsys, "--pressures", "10,70,15,15", "--json")
    code, loaded, _ = run_cli(capsys, "--pressures", "10,70,15,15", "--tip-load", "0,0,9.81", "--json")
    assert code == 0
    assert json.loads(loaded)["tip"][0] < json.loads(free)["tip"][0]
    assert json.loads(loaded)["internal"]["bending_angle_deg"] < json.loads(free)["internal"]["bending_angle_deg"]


@pytest.mark.parametrize("argv,message", [
    (["--pressures", "10,70,15"], "--pressures: expected 4 comma-separated values, got 3"),
    (["--pressures", "10,70,15,500"], "--pressures: contractile PC3 is 500 kPa; allowed 0..150 kPa"),
    (["--pressures", "-1,70,15,15"], "--pressures: extensor PE is -1 kPa"),
    (["--pressures", "10,70,15,15", "--tip-load", "a,0,0"], "--tip-load: item 1 'a' is not a number"),
])
def test_usage_errors_exit_2_with_a_named_message(capsys, argv, message):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert message in err
