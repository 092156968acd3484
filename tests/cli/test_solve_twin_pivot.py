"""``vsbench solve twin-pivot``: JSON fields, friction modes, usage errors (exit 2)."""
from __future__ import annotations

import json

import pytest

from host.cli.main import main


def _run(capsys, *argv):
    code = main(["solve", "twin-pivot", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_tensions_bend_toward_the_pulled_cable(capsys):
    code, out, _ = _run(capsys, "--preset", "twin-pivot", "--tensions", "10,0,0,0,0,0", "--gravity", "off",
                        "--repeat", "2", "--json")
    assert code == 0
    rec = json.loads(out)
    for key in ("tip", "shape", "converged", "iterations", "residual", "solve_ms", "solve_ms_median"):
        assert key in rec
    assert "beta_rad" in rec["internal"]
    assert rec["converged"] is True and rec["residual"] <= rec["tolerance"]
    assert len(rec["shape"]) == 21 and rec["shape"][0] == [0.0, 0.0, 0.0]
    assert rec["tip"][1] > 0.05  # the cable at phi = 0 sits on +y
    assert rec["internal"]["cable_displacement_m"][0] < 0


def test_friction_modes_order_the_bend(capsys):
    tips = {}
    for mode in ("loading", "none", "unloading"):
        code, out, _ = _run(capsys, "--tensions", "10,0,0,0,0,0", "--gravity", "off", "--friction", mode)
        assert code == 0
        tips[mode] = json.loads(out)["tip"][1]
    assert tips["loading"] < tips["none"] < tips["unloading"]


def test_negative_tip_load_parses(capsys):
    code, out, _ = _run(capsys, "--tensions", "5,0,0,0,0,0", "--tip-load", "-0.5,0,0", "--payload", "0.01")
    assert code == 0
    assert json.loads(out)["tip"][0] < 0


@pytest.mark.parametrize("argv, fragment", [
    (["--tensions", "1,2,3"], "expected 6"),
    (["--tensions", "1,-2,3,0,0,0"], "cannot push"),
    (["--tensions", "1,nan,3,0,0,0"], "finite"),
    (["--payload", "-1"], ">= 0"),
    (["--preset", "nope"], "unknown twin-pivot preset"),
])
def test_bad_arguments_exit_2(capsys, argv, fragment):
    code, out, err = _run(capsys, *argv)
    assert code == 2
    assert fragment in err and out == ""
