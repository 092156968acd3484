"""``vsbench solve tendon-cosserat``: output fields, agreement with the model, robot files, errors."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from host.cli.main import main

ROBOT = """\
name = "bench-rod"
length = 0.3
diameter = 1.2e-3
youngs_modulus = 200e9
shear_modulus = 77e9
density = 7850
gravity = [0.0, 0.0, 0.0]
tendon_model = "distributed"

[[tendons]]
offset = 0.006
angle = 0.0

[[tendons]]
offset = 0.006
angle = 3.141592653589793
"""


def run_cli(capsys, *argv):
    code = main(["solve", "tendon-cosserat", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_preset_output_fields_and_physics(capsys):
    code, out, _ = run_cli(capsys, "--preset", "isbister-endoscope", "--tensions", "0,3,0,0", "--repeat", "3",
                           "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("tip", "shape", "converged", "iterations", "residual", "solve_ms", "solve_ms_median"):
        assert key in d
    assert "tendon_displacements_m" in d["internal"]
    assert d["converged"] is True and d["repeat"] == 3
    assert np.allclose(d["shape"][0], [0.0, 0.0, 0.0])
    assert np.allclose(d["shape"][-1], d["tip"])
    assert d["tip"][0] > 0.05  # T2 lifts the tip (+x is up)
    from models.tendon import preset, solve_tendon
    ref = solve_tendon(preset("isbister-endoscope"), [0, 3, 0, 0])
    assert np.allclose(d["tip"], ref.tip_position, atol=1e-12)


def test_robot_file_arc_and_tip_force(tmp_path, capsys):
    path = tmp_path / "rod.toml"
    path.write_text(ROBOT)
    code, out, _ = run_cli(capsys, "--robot", str(path), "--tensions", "2,0", "--json")
    assert code == 0
    d = json.loads(out)
    EI = 200e9 * math.pi * 1.2e-3 ** 4 / 64
    EA = 200e9 * math.pi * 1.2e-3 ** 2 / 4
    eps = 2.0 / EA
    kappa = 2.0 * 0.006 / EI / (1 - eps)
    Ls = 0.3 * (1 - eps)
    expected = [(1 - math.cos(kappa * Ls)) / kappa, 0.0, math.sin(kappa * Ls) / kappa]
    assert np.linalg.norm(np.array(d["tip"]) - expected) < 1e-6
    assert d["internal"]["tendon_displacements_m"][0] > 0 > d["internal"]["tendon_displacements_m"][1]
    code, out, _ = run_cli(capsys, "--robot", str(path), "--tensions", "2,0", "--tip-force", "0,0.05,0", "--json")
    assert code == 0 and json.loads(out)["tip"][1] > 1e-3


@pytest.mark.parametrize("edit, line, words", [
    (lambda t: t.replace("diameter = 1.2e-3", "diameter = -1"), 3, "diameter: -1 m must be > 0 m"),
    (lambda t: t.replace('tendon_model = "distributed"', 'tendon_model = "magic"'), 8, "tendon_model"),
    (lambda t: t.replace("angle = 3.141592653589793", "angle = \"pi\""), 16,
     "tendons[1].angle: expected a number (rad), got 'pi'"),
    (lambda t: t.replace("gravity = [0.0, 0.0, 0.0]", "gravity = [0.0, 0.0]"), 7, "gravity"),
    (lambda t: t.replace("density = 7850", "density = 7850\ncolour = \"red\""), 7, "unknown key 'colour'"),
    (lambda t: t.replace("offset = 0.006\nangle = 0.0", "offset = 0.006\nangle = 0.0\nspeed = 1"), 13,
     "unknown key 'speed'"),
    (lambda t: t.replace("length = 0.3\n", "length = = 0.3\n"), 2, "TOML syntax error"),
    (lambda t: t.replace("angle = 0.0\n", ""), 10, "tendons[0]: missing required key 'angle'"),
    (lambda t: t.replace("density = 7850", "density = nan"), 6, "density: expected a number (kg/m^3), got nan"),
    (lambda t: t.replace("angle = 0.0\n", "angle = 0.0\ns_end = 0.5\n"), 13, "s_end: 0.5 m is beyond the rod length"),
])
def test_bad_robot_files_name_file_and_line(tmp_path, capsys, edit, line, words):
    path = tmp_path / "bad.toml"
    path.write_text(edit(ROBOT))
    code, out, err = run_cli(capsys, "--robot", str(path), "--tensions", "1,0", "--json")
    assert code == 2 and out == ""
    assert f"{path}:{line}:" in err
    assert words in err


def test_missing_key_is_named(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(ROBOT.replace("shear_modulus = 77e9\n", ""))
    code, _, err = run_cli(capsys, "--robot", str(path), "--tensions", "1,0")
    assert code == 2 and "missing required key 'shear_modulus'" in err and f"{path}:1:" in err


@pytest.mark.parametrize("argv, words", [
    (["--preset", "isbister-endoscope", "--tensions", "1,2,3"], "expected 4 comma-separated values"),
    (["--preset", "isbister-endoscope", "--tensions", "1,-2,0,0"], "tendons only pull"),
    (["--preset", "isbister-endoscope", "--tensions", "1,nan,0,0"], "must be finite"),
    (["--preset", "isbister-endoscope", "--tensions", "1,0,0,0", "--tip-force", "1,2"], "--tip-force"),
    (["--preset", "no-such-robot", "--tensions", "1"], "unknown tendon preset"),
    (["--robot", "/nonexistent/rod.toml", "--tensions", "1"], "cannot read"),
])
def test_bad_arguments_exit_2(capsys, argv, words):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == ""
    assert words in err


def test_robot_file_optional_keys(tmp_path, capsys):
    text = (ROBOT.replace('tendon_model = "distributed"\n',
                          'tendon_model = "distributed"\nrod_model = "kirchhoff"\nn_steps = 80\n')
            .replace("angle = 0.0\n", "angle = 0.0\ntwist_rate = 3.0\ns_end = 0.2\n"))
    path = tmp_path / "rod.toml"
    path.write_text(text)
    code, out, _ = run_cli(capsys, "--robot", str(path), "--tensions", "2,0", "--json")
    assert code == 0
    d = json.loads(out)
    assert abs(d["tip"][1]) > 1e-4  # the helical route bends out of the x-z plane
    assert len(d["shape"]) >= 81
    # the tip-moment model cannot end a tendon before the tip; the error names the s_end line
    path.write_text(text.replace('tendon_model = "distributed"', 'tendon_model = "tip-moment"'))
    code, _, err = run_cli(capsys, "--robot", str(path), "--tensions", "2,0")
    line = text.splitlines().index("s_end = 0.2") + 1
    assert code == 2 and "tip-moment model needs tendons terminated at the tip" in err
    assert f"{path}:{line}:" in err
