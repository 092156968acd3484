"""The README's main job: the paper-000 example on the embedded simulator (simulated clock), end to end
through the CLI; frames.blf decodes with python-can + cantools and matches the reported count; the
summary holds stiffness per SMA current level; ``vsbench report`` regenerates plots and the page."""
from __future__ import annotations

import json
import math
from pathlib import Path

import can
import cantools
import pytest

from protocol.spec import DBC_PATH

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "yang-sma-stiffening.toml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    pytest.importorskip("firmware_sim.simulator")
    from host.cli.main import main

    out = tmp_path_factory.mktemp("yang") / "run"
    code = main(["run", str(EXAMPLE), "--out", str(out), "--quiet"])
    assert code == 0, (out / "summary.json").read_text() if (out / "summary.json").exists() else code
    return out


def test_summary_holds_stiffness_per_current_level(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["completed"] and not s["aborted"] and s["mode"] == "embedded"
    table = s["metrics"]["stiffness_n_per_m_by_current"]
    assert list(table) == ["0", "0.5", "1", "2"]
    assert all(math.isfinite(k) and k > 0 for k in table.values())
    se = s["metrics"]["stiffness_se_n_per_m_by_current"]
    assert set(se) == set(table) and all(0 < v < 0.05 * table[k] for k, v in se.items())
    # every current level stiffens the robot further, by more than 3 combined standard errors
    levels = list(table)
    for lo, hi in zip(levels, levels[1:]):
        assert table[hi] - table[lo] > 3 * math.hypot(se[hi], se[lo]), (lo, hi, table, se)
    # and each level agrees with the statics model it runs (models.rod_driven at the steady SMA temperature,
    # same Conf 1.1 and 1 N load): within 8 % (the simulated springs are still warming at 0.5 and 1 A)
    from models.rod_driven import RodDrivenInputs, solve
    from models.rod_driven.presets import yang_sma

    robot, d = yang_sma(), (0.004, -0.002, -0.002, 0.002, -0.004, 0.002)
    for key, k_sim in table.items():
        free, loaded = (solve(robot, RodDrivenInputs(displacements_m=d, tip_force_n=(f, 0.0, 0.0),
                                                     sma_current_a=float(key))).tip_position[0] for f in (0.0, -1.0))
        assert k_sim == pytest.approx(1.0 / abs(loaded - free), rel=0.08), key
    ratio, ratio_se = s["metrics"]["stiffness_ratio_by_current"], s["metrics"]["stiffness_ratio_se_by_current"]
    assert ratio["2"] == pytest.approx(table["2"] / table["0"]) and 0 < ratio_se["2"] < 0.1 * ratio["2"]
    assert s["model_failures"] == 0 and s["plant_fell_back"] is False
    recs = s["metrics"]["stiffness"]
    assert [r["bindings"]["current"] for r in recs] == [0.0, 0.5, 1.0, 2.0]
    for r in recs:   # stiffness = |F| / deflection along F, from the tracker samples the run recorded
        assert r["stiffness_n_per_m"] == pytest.approx(1.0 / abs(r["deflection_along_m"]), rel=1e-9)
        assert r["deflection_m"][0] < 0                  # the -x load pushes the tip toward -x
        assert all(abs(i - r["bindings"]["current"]) < 0.02 for i in r["inputs"]["sma_current_a"].values())


def test_frames_blf_decodes_and_matches_reported_count(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    db = cantools.database.load_file(str(DBC_PATH))
    n = 0
    names = set()
    for msg in can.BLFReader(str(run_dir / "frames.blf")):
        names.add(
            db.decode_message(msg.arbitration_id, msg.data) and db.get_message_by_frame_id(msg.arbitration_id).name
        )
        n += 1
    assert n == s["frames"] and s["malformed_frames"] == 0
    assert {"HOST_HEARTBEAT", "HOST_NMT", "SMA0_COMMAND", "SMA0_STATUS", "MOTOR5_COMMAND", "TRACKER0_STATUS"} <= names


def test_run_directory_files_and_report(run_dir, capsys):
    from host.cli.main import main

    for name in ("tip_trajectory.png", "sma_temperatures.png", "stiffness.png"):
        (run_dir / "plots" / name).unlink()
    assert main(["report", str(run_dir)]) == 0
    page = capsys.readouterr().out
    assert "| $current | stiffness (N/m) | standard error (N/m) |" in page and "status: completed" in page
    for name in ("tip_trajectory.png", "sma_temperatures.png", "stiffness.png"):
        assert (run_dir / "plots" / name).stat().st_size > 1000
    header = (run_dir / "signals.csv").read_text().splitlines()[0].split(",")
    assert "sma1.temperature[degC]" in header and "rod11.position[m]" in header and "tracker.m0.x[m]" in header
    events = [json.loads(ln) for ln in (run_dir / "events.jsonl").read_text().splitlines()]
    kinds = {e["type"] for e in events}
    assert {"run_start", "armed", "step_start", "step_end", "mode_switch", "stiffness", "run_end"} <= kinds


def test_report_refuses_a_directory_that_is_not_a_run(tmp_path, capsys):
    from host.cli.main import main

    assert main(["report", str(tmp_path)]) == 2
    assert "summary.json: missing" in capsys.readouterr().err
