"""``vsbench solve erem``: output fields, agreement with the model, locked mode, usage errors."""
from __future__ import annotations

import json

import numpy as np
import pytest

from host.cli.main import main


def run_cli(capsys, *argv):
    code = main(["solve", "erem", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_case_a_fields_and_values(capsys):
    code, out, _ = run_cli(capsys, "--preset", "sun-erem", "--pressures", "200,50,50", "--repeat", "3", "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("tip", "shape", "converged", "iterations", "residual", "solve_ms", "solve_ms_median"):
        assert key in d
    for key in ("erem_lengths_m", "strains", "curvatures_rad_m"):
        assert key in d["internal"]
    assert d["converged"] is True and d["repeat"] == 3 and d["internal"]["locked"] is False
    assert np.allclose(d["shape"][0], 0.0) and np.allclose(d["shape"][-1], d["tip"])
    # base frame: z along the undeformed backbone; the paper's exact-arc tip (-74.35, 205.15) mm
    assert np.allclose(np.array(d["tip"]) * 1e3, [-74.35, 0.0, 205.15], atol=2.0)
    assert np.allclose(d["internal"]["strains"][0][1:], [0.202, 0.069, 0.069], rtol=0.02)
    from models.erem.arm import EremInputs, solve
    from models.erem.presets import sun_erem
    ref = solve(sun_erem(), EremInputs((200e3, 50e3, 50e3)))  # the model's own frame: y along the arm
    px, py, pz = ref.tip_position
    assert np.allclose(d["tip"], [px, -pz, py], atol=1e-12)


def test_locked_mode_deflects_less_under_the_same_load(capsys):
    _, out_u, _ = run_cli(capsys, "--pressures", "50,50,50", "--tip-load", "2.5,0,0", "--json")
    code, out_l, _ = run_cli(capsys, "--pressures", "50,50,50", "--tip-load", "2.5,0,0", "--locked", "--json")
    assert code == 0
    u, lk = json.loads(out_u), json.loads(out_l)
    assert lk["internal"]["locked"] is True and len(lk["internal"]["lock_lengths_m"]) == 3
    assert 0 < lk["tip"][0] < u["tip"][0]


def test_negative_tip_load_parses(capsys):
    code, out, _ = run_cli(capsys, "--pressures", "50,50,50", "--tip-load", "-1,0,0", "--json")
    assert code == 0 and json.loads(out)["tip"][0] < 0


@pytest.mark.parametrize("argv,message", [
    (["--pressures", "200,50"], "--pressures: expected 3 comma-separated values, got 2"),
    (["--pressures", "200,50,400"], "--pressures: eREM 3 is 400 kPa; allowed 0..350 kPa"),
    (["--pressures", "200,x,50"], "--pressures: item 2 'x' is not a number"),
    (["--pressures", "1,1,1", "--tip-load", "1,0"], "--tip-load: expected 3"),
    (["--pressures", "1,1,1", "--preset", "nope"], "--preset: unknown preset 'nope'"),
])
def test_usage_errors_exit_2_with_a_named_message(capsys, argv, message):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert message in err
