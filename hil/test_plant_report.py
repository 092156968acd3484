"""A HIL run is marked when the simulator process's model plant fell back: the plant's failure report goes
through the simulator's stderr line (firmware_sim.plant.failure_report) into the host's run directory
(hil.plant_report.mark_run) with the keys an embedded run has.  Most tests use the simulator on the
simulated clock; one runs ``vsbench sim`` itself for 0.3 s; the two-process path of a healthy run is
checked in test_scenarios.py (test_short_run_completes_over_each_transport)."""
from __future__ import annotations

import json
import uuid

import pytest

from firmware_sim.plant.failure_report import PREFIX, parse_report, report_line
from hil.harness import BENCHES
from hil.plant_report import mark_run


def _failing_plant_report(monkeypatch) -> dict:
    """The failure report of the yang-sma plant whose model solve raises (as a broken model would)."""
    import can

    import models.rod_driven as rd
    from firmware_sim.simulator import Simulator
    from protocol.bench_file import load_bench
    from protocol.clock import SimClock

    def broken(*_a, **_k):
        raise rd.InputError("injected: the model cannot solve this")

    monkeypatch.setattr(rd, "solve", broken)
    bus = can.Bus(interface="virtual", channel=f"vsbench-test-{uuid.uuid4().hex[:12]}")
    try:
        sim = Simulator(load_bench(BENCHES / "yang-sma.toml"), bus, SimClock())
        sim.step_until(0.05)
        return sim.plant.failure_report()
    finally:
        bus.shutdown()


def _run_dir(tmp_path, **summary):
    out = tmp_path / "run"
    out.mkdir(parents=True)
    s = {"completed": True, "aborted": False, "duration_s": 2.5, **summary}
    (out / "summary.json").write_text(json.dumps(s))
    (out / "events.jsonl").write_text(json.dumps({"t": 2.5, "type": "run_end"}) + "\n")
    return out, s


def _events(out):
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]


def test_a_fallback_in_the_simulator_marks_the_hil_run(tmp_path, monkeypatch):
    report = _failing_plant_report(monkeypatch)
    assert report["count"] >= 1 and report["standin_fallbacks"] >= 1
    stderr = "vsbench sim: ready yang-sma ...\nvsbench sim: stopped after 2.6 s\n" + report_line(report) + "\n"
    assert parse_report(stderr) == report
    out, summary = _run_dir(tmp_path)
    assert mark_run(out, stderr, summary) == report
    s = json.loads((out / "summary.json").read_text())
    assert s["plant_fell_back"] is True and s["model_failures"] == report["count"]
    assert s["plant_model_failures"]["standin_fallbacks"] >= 1 and "injected" in s["plant_model_failures"]["last_error"]
    assert s["plant_report_source"] == "simulator process" and s["completed"] is True
    fails = [e for e in _events(out) if e["type"] == "plant_model_failure"]
    assert len(fails) == len(report["first"]) and fails[0]["fallback"] == "standin"
    assert "injected" in fails[0]["error"] and fails[0]["source"] == "simulator process"


def test_a_healthy_simulator_reports_zero_and_a_missing_report_is_not_taken_for_a_clean_run(tmp_path):
    out, summary = _run_dir(tmp_path)
    mark_run(out, report_line({"count": 0, "standin_fallbacks": 0, "last_error": "", "first": []}), summary)
    s = json.loads((out / "summary.json").read_text())
    assert s["plant_fell_back"] is False and s["model_failures"] == 0
    assert not [e for e in _events(out) if e["type"] == "plant_model_failure"]
    out2, summary2 = _run_dir(tmp_path / "killed")
    assert mark_run(out2, "vsbench sim: ready ...\n", summary2) is None          # e.g. a SIGKILLed simulator
    s2 = json.loads((out2 / "summary.json").read_text())
    assert s2["plant_report_source"] == "missing" and "plant_fell_back" not in s2


def test_the_host_s_own_keys_are_kept_and_no_summary_is_created(tmp_path):
    out, summary = _run_dir(tmp_path, model_failures=3, plant_fell_back=True)
    mark_run(out, report_line({"count": 0, "standin_fallbacks": 0, "last_error": "", "first": []}), summary)
    s = json.loads((out / "summary.json").read_text())
    assert s["model_failures"] == 3 and s["plant_fell_back"] is True
    empty = tmp_path / "no-summary"
    empty.mkdir()
    mark_run(empty, report_line({"count": 1, "first": []}), {})
    assert not (empty / "summary.json").exists()


@pytest.mark.realtime
def test_vsbench_sim_prints_its_plant_fallbacks_when_it_stops(monkeypatch, capsys):
    """vsbench sim (in this process, on a python-can virtual bus, 0.3 s of wall clock) with the model's
    solve raising: its last stderr line is the report, with the stand-in fallback and the error."""
    import models.rod_driven as rd
    from host.cli.main import main

    def broken(*_a, **_k):
        raise rd.InputError("injected: the model cannot solve this")

    monkeypatch.setattr(rd, "solve", broken)
    code = main(["sim", "--bench", str(BENCHES / "yang-sma.toml"), "--interface", "virtual", "--channel",
                 f"vsbench-test-{uuid.uuid4().hex[:12]}", "--duration", "0.3"])
    err = capsys.readouterr().err
    assert code == 0, err
    report = parse_report(err)
    assert report is not None and err.strip().splitlines()[-1].startswith(PREFIX), err
    assert report["count"] >= 1 and report["standin_fallbacks"] >= 1 and "injected" in report["last_error"]


@pytest.mark.parametrize("line", [PREFIX + "{not json", PREFIX + '{"first": []}', PREFIX + '{"count": "2"}'])
def test_a_bad_report_line_is_named(line):
    with pytest.raises(ValueError, match="simulator plant report"):
        parse_report(line)
