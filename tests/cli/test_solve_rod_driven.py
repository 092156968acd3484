"""``vsbench solve rod-driven``: JSON fields, units, repeat timing, usage errors (exit 2)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from host.cli.main import main


def _run(capsys, *argv):
    code = main(["solve", "rod-driven", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_zero_gravity_conf_1_1_prints_the_closed_form_tip(capsys):
    code, out, _ = _run(
        capsys, "--preset", "yang-sma", "--displacements", "4,-2,-2,2,-4,2", "--gravity", "off", "--json"
    )
    assert code == 0
    rec = json.loads(out)
    for key in ("tip", "shape", "converged", "iterations", "residual", "solve_ms"):
        assert key in rec
    assert "rod_forces_n" in rec["internal"]
    np.testing.assert_allclose(rec["tip"], [-0.17427, 0.0, 0.85925], atol=5e-5)
    assert len(rec["shape"]) == 23 and rec["shape"][0] == [0.0, 0.0, 0.0]
    assert rec["converged"] is True and rec["residual"] <= rec["tolerance"]
    assert np.asarray(rec["internal"]["rod_forces_n"]).shape == (2, 3)


def test_negative_tip_load_current_and_repeat(capsys):
    code, out, _ = _run(capsys, "--tip-load", "-3,0,0", "--sma-current", "2", "--repeat", "3", "--json")
    assert code == 0
    rec = json.loads(out)
    assert rec["repeat"] == 3 and rec["solve_ms_median"] > 0
    assert -0.16 < rec["tip"][0] < -0.11   # about 135 mm (§5.5)
    assert rec["internal"]["sma_temperature_c"][0] > 80


@pytest.mark.parametrize("argv, fragment", [
    (["--displacements", "4,-2,-2,2,-4"], "expected 6"),
    (["--displacements", "4,-2,-2,2,-4,3"], "inconsistent redundant-rod displacement"),
    (["--displacements", "4,-2,-2,nan,-4,2"], "finite"),
    (["--tip-load", "1,2"], "expected 3"),
    (["--sma-current", "-1"], ">= 0"),
    (["--preset", "nope"], "unknown rod-driven preset"),
    (["--repeat", "-2"], "--repeat"),
])
def test_bad_arguments_exit_2_with_a_clear_message(capsys, argv, fragment):
    code, out, err = _run(capsys, *argv)
    assert code == 2
    assert fragment in err
    assert out == ""
