"""A model plant that cannot solve falls back to its stand-in (or holds its last state); the run must say
so: events.jsonl ``plant_model_failure`` with the time, fallback and error, summary.json ``model_failures``
and ``plant_fell_back``.  A healthy run reports zero."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _sequence(tmp_path: Path) -> Path:
    p = tmp_path / "hold.toml"
    p.write_text(f'[sequence]\nname = "hold"\nbench = "{(ROOT / "benches" / "yang-sma.toml").as_posix()}"\n\n'
                 '[[steps]]\ntype = "hold"\nduration_s = 0.3\n')
    return p


def _run(tmp_path: Path, name: str) -> tuple[dict, list[dict]]:
    from host.cli.main import main

    out = tmp_path / name
    assert main(["run", str(_sequence(tmp_path)), "--out", str(out), "--quiet", "--no-plots"]) == 0
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    return json.loads((out / "summary.json").read_text()), events


def test_a_failing_model_solve_is_reported_and_marks_the_run(tmp_path, monkeypatch):
    pytest.importorskip("firmware_sim.simulator")
    import models.rod_driven as rd

    def broken(*_a, **_k):
        raise rd.InputError("injected: the model cannot solve this")

    monkeypatch.setattr(rd, "solve", broken)
    s, events = _run(tmp_path, "broken")
    assert s["completed"] and s["plant_fell_back"] is True and s["model_failures"] >= 1
    assert s["plant_model_failures"]["standin_fallbacks"] >= 1
    assert "injected" in s["plant_model_failures"]["last_error"]
    fails = [e for e in events if e["type"] == "plant_model_failure"]
    assert fails and fails[0]["fallback"] == "standin" and "injected" in fails[0]["error"]


def test_a_healthy_run_reports_no_model_failure(tmp_path):
    pytest.importorskip("firmware_sim.simulator")
    s, events = _run(tmp_path, "ok")
    assert s["model_failures"] == 0 and s["plant_fell_back"] is False
    assert not [e for e in events if e["type"] == "plant_model_failure"]
