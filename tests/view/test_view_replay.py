"""Replay of a run directory (``vsbench view --run DIR``) without a server: the state at any time against the
signals.csv row read independently (csv module), the model's backbone against the tracker's measured markers,
the step and the events at that time; the CLI's refusals; the snapshot helpers."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from witness import HERE


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from host.cli.main import main

    out = tmp_path_factory.mktemp("replay") / "run"
    assert main(["run", str(HERE / "short.toml"), "--out", str(out), "--quiet", "--no-plots"]) == 0
    return out


@pytest.fixture(scope="module")
def replay(run_dir):
    from host.view.replay import RunReplay

    return RunReplay.open(run_dir)


@pytest.fixture(scope="module")
def csv_rows(run_dir):
    with open(run_dir / "signals.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    return [h.split("[")[0] for h in rows[0]], rows[1:]


def _value(text):
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def test_replay_of_a_run_directory(replay, csv_rows, run_dir):
    """One run directory, every check on it (the fixture's run costs seconds: one test, one worker)."""
    _state_is_the_signals_csv_row(replay, csv_rows)
    _model_backbone_meets_the_tracker_markers(replay, run_dir)
    _step_and_events_at_a_time(replay, run_dir)
    _meta_series_are_the_csv_columns_decimated(replay, csv_rows)


def _state_is_the_signals_csv_row(replay, csv_rows):
    header, body = csv_rows
    for k in (0, 7, len(body) // 3, len(body) // 2, len(body) - 1):
        t = float(body[k][0]) + 0.0049            # half a control period after the row: still that row
        state = replay.state(t)
        assert state["row"] == k and state["t"] == float(body[k][0])
        expect = {h: _value(v) for h, v in zip(header[1:], body[k][1:]) if v != ""}
        assert state["signals"] == expect
        for d in state["devices"]:
            assert d["state"] == expect[f"{d['name']}.state"]
    # before the first row and after the last: clamped to the run
    assert replay.state(-5.0)["row"] == 0
    assert replay.state(1e6)["row"] == len(body) - 1 and replay.state(1e6)["finished"]


def _model_backbone_meets_the_tracker_markers(replay, run_dir):
    """The backbone solved by the model at the recorded slider positions and SMA temperatures ends where the
    tracker (an independent, noisy measurement: 1.4 mm RMS) saw marker 0, and passes marker 1 (the end disk of
    module 1)."""
    summary = json.loads((run_dir / "summary.json").read_text())
    hold = next(s for s in summary["steps"] if s["name"] == "watch")
    tip_err, mid_err = [], []
    for t in np.linspace(hold["t_start_s"] + 0.5, hold["t_end_s"] - 0.1, 8):
        state = replay.state(float(t))
        assert state["shape_source"] == "model"
        shape = np.array(state["shape_m"])
        tip_err.append(math.dist(shape[-1], state["markers_m"]["0"]))
        mid_err.append(np.min(np.linalg.norm(shape - np.array(state["markers_m"]["1"]), axis=1)))
    assert np.mean(tip_err) < 0.004, tip_err
    assert np.mean(mid_err) < 0.02, mid_err       # points every 40 mm: the nearest is within half of that
    # the shape moved with the sliders: off straight (the move bends it by centimetres)
    assert math.hypot(*replay.state(hold["t_end_s"])["shape_m"][-1][:2]) > 0.01


def _step_and_events_at_a_time(replay, run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    move, _, hold = summary["steps"]
    state = replay.state((move["t_start_s"] + move["t_end_s"]) / 2)
    assert state["step"]["label"] == "1" and state["step"]["name"] == "bend" and state["step"]["done"] == 0
    t = (hold["t_start_s"] + hold["t_end_s"]) / 2
    state = replay.state(t)
    assert state["step"]["label"] == "3" and state["step"]["name"] == "watch" and state["step"]["done"] == 2
    assert state["step"]["total"] == 3
    assert state["events"] and all(e["t"] <= t for e in state["events"])
    assert state["events"][-1]["type"] == "step_start"
    end = replay.state(summary["duration_s"])
    assert end["reason"] is not None


def _meta_series_are_the_csv_columns_decimated(replay, csv_rows):
    from host.view.replay import SERIES_POINTS

    header, body = csv_rows
    meta = replay.meta()
    series = meta["series"]
    assert meta["mode"] == "replay" and meta["replay"]["rows"] == len(body)
    assert len(series["t"]) <= SERIES_POINTS + 1 and series["t"] == sorted(series["t"])
    col = header.index("rod11.position")
    times = [float(r[0]) for r in body]
    for t, v in list(zip(series["t"], series["columns"]["rod11.position"]))[::50]:
        assert v == _value(body[times.index(t)][col])


def test_cli_refuses_bad_input(tmp_path, capsys):
    from host.cli.main import main

    assert main(["view"]) == 2
    assert "give --run DIR" in capsys.readouterr().err
    assert main(["view", "--run", str(tmp_path / "nope")]) == 2
    assert "not a directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["view", "--run", str(tmp_path / "empty")]) == 2
    assert "signals.csv: missing" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "signals.csv").write_text("time,x\n0,1\n")
    assert main(["view", "--run", str(bad)]) == 2
    assert "signals.csv:1: header must start with t_s" in capsys.readouterr().err
    (bad / "signals.csv").write_text("t_s,x\n0,1\n")
    (bad / "events.jsonl").write_text('{"t": 0}\n{oops\n')
    assert main(["view", "--run", str(bad)]) == 2
    assert "events.jsonl:2: not valid JSON" in capsys.readouterr().err
    (bad / "events.jsonl").unlink()
    assert main(["view", "--run", str(bad)]) == 2
    assert "cannot find the bench" in capsys.readouterr().err
    assert main(["view", "--run", str(bad), "--interface", "virtual", "--channel", "x"]) == 2
    assert main(["view", "--run", str(bad), "--port", "70000"]) == 2
    assert main(["run", str(HERE / "short.toml"), "--view", "--view-port", "-1"]) == 2
    assert "--view-port -1" in capsys.readouterr().err


def test_snapshot_helpers():
    from host.view.snapshot import SnapshotBox, device_alarm, plain

    assert plain({"a": np.float64(1.5), "b": np.array([1, 2]), "c": float("nan"), 3: (np.int64(4),)}) == \
        {"a": 1.5, "b": [1, 2], "c": None, "3": [4]}
    assert device_alarm("FAULT", "WATCHDOG", False) and device_alarm("PREOP", "REBOOTED", False)
    assert device_alarm("OPERATIONAL", "NONE", True)
    assert not device_alarm("OPERATIONAL", "NONE", False) and not device_alarm(None, None, False)
    box = SnapshotBox()
    assert box.latest() == (0, None)
    first = {"t": 1}
    assert box.publish(first) == 1 and box.publish({"t": 2}) == 2
    seq, snap = box.latest()
    assert seq == 2 and snap["t"] == 2 and snap["seq"] == 2 and first["seq"] == 1


def test_publisher_builds_snapshots_only_while_someone_reads():
    """The run's publisher: a first snapshot, then none while nobody has read the box for IDLE_S, a fresh one
    as soon as someone reads again, and always the one after the safe stop."""
    from types import SimpleNamespace

    from host.view.publish import IDLE_S, RunPublisher
    from host.view.snapshot import SnapshotBox

    class Runner:
        clock = SimpleNamespace(is_real_time=True, now=lambda: 5.0)
        node = SimpleNamespace(proxies={})
        bench = SimpleNamespace(name="b", robot="none")
        sequence = SimpleNamespace(name="s")
        operator = None
        step_stack, leaf_done, leaf_total, progress_label = [], 0, 0, ""

        def rel(self, t=None):
            return 1.0

    box, runner = SnapshotBox(), Runner()
    publisher = RunPublisher(box, rate_hz=20.0)

    def cycle():
        publisher._last_wall = -1e9        # past the 20 Hz throttle
        publisher(runner)
        return box._seq                    # the sequence number, without reading (a read wakes it up)
    assert cycle() == 1 and publisher.errors == 0
    box._read_wall -= IDLE_S + 0.5         # nobody has looked for longer than IDLE_S
    assert cycle() == 1 and cycle() == 1
    assert box.latest()[0] == 1            # someone looks ...
    assert cycle() == 2                    # ... and the next cycle builds again
    box._read_wall -= IDLE_S + 0.5
    runner.stopped = {}                    # after the safe stop: always
    assert cycle() == 3 and box.latest()[1]["finished"] is True
