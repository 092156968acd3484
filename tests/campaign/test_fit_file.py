"""Fit files: the [fit] table and its [[fit.parameter]] tables refused with file:line before any run is read."""
from __future__ import annotations

from pathlib import Path

import pytest

from host.campaign.fit import load_fit
from protocol.tomlfile import FileError

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benches" / "isbister-endoscope.toml"      # a tendon robot: tip_pose fits it

GOOD = f"""\
[fit]
name = "modulus"
runs = ["runs/*"]
bench = "{BENCH}"
measurement = "tip_pose"

[[fit.parameter]]
target = "preset.youngs_modulus"
initial = 2.0e11
lower = 1.0e11
upper = 3.0e11
"""


def finished_runs(tmp_path: Path, n: int = 2) -> None:
    """Run directories that look finished to the fit file's checks (a summary.json each)."""
    for i in range(n):
        d = tmp_path / "runs" / f"r{i}"
        d.mkdir(parents=True)
        (d / "summary.json").write_text("{}", encoding="utf-8")


def load(tmp_path: Path, text: str):
    path = tmp_path / "fit.toml"
    path.write_text(text, encoding="utf-8")
    return load_fit(path)


def test_good_fit_file_names_its_runs_and_parameters(tmp_path):
    finished_runs(tmp_path)
    spec = load(tmp_path, GOOD)
    assert [Path(r["dir"]).name for r in spec.runs] == ["r0", "r1"]
    assert spec.measurement == "tip_pose" and len(spec.parameters) == 1
    p = spec.parameters[0]
    assert (p.name, p.initial, p.lower, p.upper) == ("youngs_modulus", 2.0e11, 1.0e11, 3.0e11)


@pytest.mark.parametrize("old, new, needle, words", [
    ('name = "modulus"', 'name = "modulus"\nweight = 2', "weight", "fit: unknown key 'weight' (known: name,"),
    ('measurement = "tip_pose"', 'measurement = "pose"', "measurement", "'pose' is not one of tip_pose, stiffness"),
    ("initial = 2.0e11", "initial = nan", "initial", "fit.parameter[0].initial: expected a number, got nan"),
    ("initial = 2.0e11", 'initial = "2e11"', "initial", "fit.parameter[0].initial: expected a number"),
    ("initial = 2.0e11", "initial = 4.0e11", "initial", "needs lower < initial < upper"),
    ("upper = 3.0e11\n", "", "[[fit.parameter]]", "fit.parameter[0]: missing required key 'upper'"),
    ('target = "preset.youngs_modulus"', 'target = "preset.youngs_modulu"', "target",
     "nearest: preset.youngs_modulus"),
    ("lower = 1.0e11", "lower = 1.0e11\nstep = 1", "step", "fit.parameter[0]: unknown key 'step'"),
    ('runs = ["runs/*"]', 'runs = ["runs/*"]\ncampaign = "c"', "[fit]", "exactly one of campaign"),
    ('runs = ["runs/*"]', 'runs = ["nowhere/*"]', "runs =", "matches no directory"),
])
def test_bad_fit_files_are_refused_with_file_and_line(tmp_path, old, new, needle, words):
    finished_runs(tmp_path)
    text = GOOD.replace(old, new, 1)
    assert text != GOOD
    with pytest.raises(FileError) as exc:
        load(tmp_path, text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if needle in ln)
    assert exc.value.path == str(tmp_path / "fit.toml") and exc.value.line == line, str(exc.value)
    assert words in exc.value.detail, exc.value.detail
