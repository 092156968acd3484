"""Every ``vsbench solve ROBOT``: one record shape and one frame for all five robots, ``--list-presets``
read from the robot registry, and absurd but finite input answered by exit 2 or ``converged: false``."""
from __future__ import annotations

import json

import numpy as np
import pytest

from host.cli.main import main
from models import registry

# a small, converging problem per robot (CLI name, arguments)
CASES = {
    "rod-driven": ["--displacements", "4,-2,-2,2,-4,2"],
    "twin-pivot": ["--tensions", "5,0,0,0,0,0"],
    "tendon-cosserat": ["--preset", "isbister-endoscope", "--tensions", "0,1,0,0"],
    "pam-cosserat": ["--pressures", "10,70,15,15"],
    "erem": ["--pressures", "200,50,50"],
}


def _solve(capsys, robot, *argv):
    code = main(["solve", robot, *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def records():
    return {}


@pytest.mark.parametrize("robot", list(CASES))
def test_every_robot_prints_the_same_keys_in_the_base_frame(capsys, robot):
    code, out, _ = _solve(capsys, robot, *CASES[robot], "--json")
    assert code == 0
    rec = json.loads(out)
    assert set(rec) == {"robot", "preset", "frame", "tip", "tip_rotation", "shape", "converged", "iterations",
                        "residual", "tolerance", "message", "solve_ms", "internal", "units"}
    assert rec["robot"] == registry.get(robot).name and rec["frame"] == registry.BASE_FRAME
    shape = np.asarray(rec["shape"])
    assert np.allclose(shape[0], 0.0) and np.allclose(shape[-1], rec["tip"], atol=1e-9)
    # z along the undeformed backbone: every robot here bends less than 90 degrees, so its tip is at z > 0
    # and the base tangent is +z
    assert rec["tip"][2] > 0.1 and shape[1][2] > abs(shape[1][0]) + abs(shape[1][1])
    R = np.asarray(rec["tip_rotation"])
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0


@pytest.mark.parametrize("robot", list(CASES))
def test_list_presets_prints_the_registry_presets(capsys, robot):
    with pytest.raises(SystemExit) as exit_info:
        main(["solve", robot, "--list-presets"])
    assert exit_info.value.code == 0
    listed = capsys.readouterr().out.split()
    assert listed == registry.preset_names(robot) and listed


def test_the_erem_case_a_tip_is_off_axis_in_x_and_along_the_backbone_in_z(capsys):
    code, out, _ = _solve(capsys, "erem", "--pressures", "200,50,50", "--json")
    tip_mm = np.asarray(json.loads(out)["tip"]) * 1e3
    assert code == 0
    assert abs(abs(tip_mm[0]) - 74.35) < 2.0 and abs(tip_mm[1]) < 1e-6 and abs(tip_mm[2] - 205.15) < 2.0


@pytest.mark.parametrize("robot, argv", [
    ("rod-driven", ["--tip-load", "1e9,0,0"]),
    ("rod-driven", ["--sma-current", "1e4"]),
    ("rod-driven", ["--displacements", "1e4,-5e3,-5e3,0,0,0"]),
    ("twin-pivot", ["--tensions", "1e9,1e9,1e9,1e9,1e9,1e9"]),
    ("twin-pivot", ["--tensions", "5,0,0,0,0,0", "--payload", "1e6"]),
    ("tendon-cosserat", ["--preset", "isbister-endoscope", "--tensions", "1e9,0,0,0"]),
    ("tendon-cosserat", ["--preset", "isbister-endoscope", "--tensions", "1,0,0,0", "--tip-force", "1e9,0,0"]),
    ("pam-cosserat", ["--pressures", "100,0,0,0", "--tip-load", "1e9,0,0"]),
    ("pam-cosserat", ["--pressures", "1e9,0,0,0"]),
    ("erem", ["--pressures", "10,0,0", "--tip-load", "1e9,0,0"]),
    ("erem", ["--pressures", "1e9,0,0"]),
])
def test_absurd_finite_input_is_an_error_or_not_converged_never_a_traceback(capsys, robot, argv):
    code, out, err = _solve(capsys, robot, *argv, "--json")
    if code == 2:
        assert err.startswith(f"vsbench solve {robot}: error: ") and out == ""
    else:
        rec = json.loads(out)
        assert code == (0 if rec["converged"] else 1)
        if not rec["converged"]:
            assert rec["message"]
        assert np.all(np.isfinite(rec["tip"])) or not rec["converged"]
