"""The runner end to end against the stand-in responder on a virtual bus with a simulated clock:
measured stiffness against the responder's closed form, tension loop, BLF readable by python-can and
cantools with the reported frame count, and safe abort on a device fault."""
from __future__ import annotations

import json
import textwrap

import can
import cantools
import hostfake
import pytest

from host.node import HostNode
from host.run import Runner, SimOperator
from host.rundir import RunDir
from host.sequence import load_sequence
from protocol.clock import SimClock
from protocol.spec import DBC_PATH
from protocol.transport import BusConfig, open_bus

HEAD = '[sequence]\nname = "t"\nbench = "fake-bench.toml"\n'


def run_sequence(tmp_path, body: str, inject=None, name="r", **runner_options):
    hostfake.write_bench(tmp_path)
    p = tmp_path / "seq.toml"
    p.write_text(HEAD + textwrap.dedent(body))
    seq, bench = load_sequence(p)
    cfg = BusConfig("virtual", f"runner-{name}-{id(tmp_path)}")
    clock = SimClock()
    fake_bus, host_bus = open_bus(cfg), open_bus(cfg)
    fake = hostfake.FakeBench(bench, fake_bus, clock)

    def tick(t):
        fake.step_until(t)
        if inject is not None:
            inject(fake, t)
    rd = RunDir(tmp_path / "run")
    node = HostNode(bench, host_bus, clock, rd.frames, tick=tick)
    try:
        result = Runner(bench, seq, node, rd, SimOperator(fake), **runner_options).run()
    finally:
        fake_bus.shutdown()
        host_bus.shutdown()
    return result, fake, tmp_path / "run"


def test_stiffness_per_current_matches_closed_form_and_blf_decodes(tmp_path):
    result, fake, out = run_sequence(tmp_path, """
        [[steps]]
        type = "move"
        setpoints = { "rod:1:2" = -0.003 }
        [[steps]]
        type = "sweep"
        variable = "current"
        values = [0.0, 0.5, 2.0]
          [[steps.steps]]
          type = "stiffen"
          method = "sma"
          current_a = "$current"
          settle_s = 1.0
          [[steps.steps]]
          type = "measure_stiffness"
          force_n = [-1.0, 0.0, 0.0]
          settle_s = 0.3
        [[steps]]
        type = "release"
        method = "sma"
        until_temperature_c = 25.0
        """)
    assert result.ok and result.exit_code == 0
    s = json.loads((out / "summary.json").read_text())
    table = s["metrics"]["stiffness_n_per_m_by_current"]
    assert set(table) == {"0", "0.5", "2"}
    for current, k in table.items():
        expected = hostfake.K0_N_PER_M * (1.0 + float(current))
        assert k == pytest.approx(expected, rel=2e-3)       # tracker resolution 0.1 mm on ~30-100 mm
    assert [st["type"] for st in s["steps"]][:3] == ["move", "stiffen", "measure_stiffness"]
    assert fake.plant.load == [0.0, 0.0, 0.0]               # the load was removed after each measurement
    db = cantools.database.load_file(str(DBC_PATH))
    n = 0
    for msg in can.BLFReader(str(out / "frames.blf")):
        db.decode_message(msg.arbitration_id, msg.data)
        n += 1
    assert n == s["frames"] == s["frames_sent"] + s["frames_received"]
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and "sma1.temperature[degC]" in header and "tracker.m0.x[m]" in header
    assert len((out / "signals.csv").read_text().splitlines()) == s["signals_rows"] + 1
    events = [json.loads(ln) for ln in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1]["type"] == "run_end" and any(e["type"] == "stiffness" for e in events)
    assert s["devices_after_stop"] == {name: "STOPPED" for name in fake.devices}


def test_tension_loop_reaches_target_with_ramp(tmp_path):
    result, fake, out = run_sequence(tmp_path, """
        [[steps]]
        type = "set_tensions"
        tensions = { "rodforce:1:1" = 2.0 }
        ramp_s = 0.5
        tolerance_n = 0.05
        settle_s = 0.3
        gain_m_per_n = 1e-3
        """, name="tension")
    assert result.ok, result.reason
    s = json.loads((out / "summary.json").read_text())
    got = s["steps"][0]["result"]["tensions_n"]["rodforce:1:1"]
    assert got == pytest.approx(2.0, abs=0.05)
    # closed form of the responder: force = KT * slider position
    assert fake.devices["rod11"].pos == pytest.approx(got / hostfake.KT_N_PER_M, abs=2e-4)


def test_device_fault_aborts_safely_with_the_step(tmp_path):
    def overheat(fake, t):
        dev = fake.devices["sma1"]
        if t >= 1.0 and dev.state == "OPERATIONAL":
            dev.state, dev.fault = "FAULT", "OVER_TEMPERATURE"
            fake._safe(dev)
            fake._emcy(dev, "OVER_TEMPERATURE", t, 155.0)

    result, fake, out = run_sequence(tmp_path, """
        [[steps]]
        type = "stiffen"
        method = "sma"
        name = "heat"
        current_a = 1.5
        settle_s = 10.0
        """, inject=overheat, name="fault")
    assert not result.ok and result.exit_code == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["aborted"] and s["aborted_step"]["name"] == "heat" and s["aborted_step"]["label"] == "1"
    assert "OVER_TEMPERATURE" in s["reason"] and "sma1" in s["reason"]
    assert fake.devices["sma2"].current == 0.0 and fake.devices["sma2"].state == "STOPPED"
    assert s["duration_s"] < 2.0


def test_missing_device_refuses_to_arm(tmp_path):
    def silence(fake, t):
        fake.devices.pop("lock1", None)

    result, fake, out = run_sequence(tmp_path, """
        [[steps]]
        type = "hold"
        duration_s = 1.0
        """, inject=silence, name="arm")
    assert not result.ok
    s = json.loads((out / "summary.json").read_text())
    assert "arm: no heartbeat from lock1" in s["reason"] and s["aborted_step"]["type"] == "arm"


def test_a_device_powered_up_late_is_waited_for_with_device_wait(tmp_path):
    late = {}

    def power_up_at_3_s(fake, t):
        if "lock1" in fake.devices and not late:
            late["lock1"] = fake.devices.pop("lock1")
        elif t >= 3.0 and "lock1" not in fake.devices:
            fake.devices["lock1"] = late["lock1"]

    body = """
        [[steps]]
        type = "hold"
        duration_s = 0.5
        """
    for sub in ("default", "waiting"):
        (tmp_path / sub).mkdir()
    result, _, out = run_sequence(tmp_path / "default", body, inject=power_up_at_3_s, name="late0")
    s = json.loads((out / "summary.json").read_text())
    assert not result.ok and "no heartbeat from lock1 within 1 s" in s["reason"]
    late.clear()
    result, _, out = run_sequence(tmp_path / "waiting", body, inject=power_up_at_3_s, name="late1", device_wait_s=5.0)
    assert result.ok
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    started = next(e for e in events if e.get("type") == "state_change" and e.get("device") == "lock1"
                   and e.get("to") == "OPERATIONAL")
    assert started["t"] >= 3.0


def test_heartbeat_loss_mid_run_aborts_with_the_step(tmp_path):
    def tracker_dies(fake, t):
        if t >= 1.0:
            fake.devices.pop("tracker", None)

    result, fake, out = run_sequence(tmp_path, """
        [[steps]]
        type = "stiffen"
        method = "sma"
        current_a = 0.5
        settle_s = 0.1
        [[steps]]
        type = "hold"
        name = "wait"
        duration_s = 5.0
        """, inject=tracker_dies, name="hb")
    s = json.loads((out / "summary.json").read_text())
    assert not result.ok and s["aborted_step"]["name"] == "wait"
    assert s["reason"].startswith("heartbeat lost: tracker")
    events = [json.loads(ln) for ln in (out / "events.jsonl").read_text().splitlines()]
    lost = next(e for e in events if e["type"] == "heartbeat_lost")
    assert 0.98 <= lost["last_frame_t"] <= 1.0                          # the tracker's last frame before t = 1 s
    assert lost["t"] - lost["last_frame_t"] == pytest.approx(0.3, abs=0.011)   # silent for 3 heartbeat periods
    assert all(d.current == 0.0 for n, d in fake.devices.items() if d.e.device_class == "sma")


def test_stuck_tension_sensor_holds_the_motor_and_aborts_naming_it(tmp_path):
    positions = []

    def freeze(fake, t):
        positions.append((t, fake.devices["rod11"].pos))
        if t >= 1.0 and "force11" not in fake.stuck:
            fake.stuck["force11"] = None

    result, fake, out = run_sequence(tmp_path, """
        [[steps]]
        type = "set_tensions"
        name = "pull"
        tensions = { "rodforce:1:1" = 2.0 }
        ramp_s = 3.0
        gain_m_per_n = 1e-3
        """, inject=freeze, name="stuck")
    s = json.loads((out / "summary.json").read_text())
    assert not result.ok and s["aborted_step"]["name"] == "pull"
    assert s["reason"].startswith("sensor problem on force11: stuck")
    events = [json.loads(ln) for ln in (out / "events.jsonl").read_text().splitlines()]
    flagged = next(e for e in events if e["type"] == "sensor_invalid")
    assert flagged["device"] == "force11" and flagged["status"] == "stuck"
    # the filter needs 8 identical samples (80 ms) to call it stuck; from then on the motor is held
    held = [p for t, p in positions if t > flagged["t"] + 0.02]
    assert held and max(held) - min(held) < 1e-9
    assert 1.0 + 0.07 <= flagged["t"] <= 1.0 + 0.1


def test_long_lived_objects_are_frozen_only_while_the_loop_runs(tmp_path):
    """The control loop runs with the objects alive before it outside the collector's generations, and
    leaves nothing frozen when it ends, whether it completed or aborted."""
    import gc

    frozen_during = []

    def watch(fake, t):
        frozen_during.append(gc.get_freeze_count())

    assert gc.get_freeze_count() == 0
    (tmp_path / "ok").mkdir()
    (tmp_path / "abort").mkdir()
    result, _, _ = run_sequence(tmp_path / "ok", """
        [[steps]]
        type = "stiffen"
        method = "sma"
        current_a = 0.5
        settle_s = 0.2
        """, inject=watch, name="gc-ok")
    assert result.ok, result.reason
    assert frozen_during and max(frozen_during) > 1000       # the modules, bench and proxies at least
    assert gc.get_freeze_count() == 0

    def overheat(fake, t):
        watch(fake, t)
        dev = fake.devices["sma1"]
        if t >= 0.5 and dev.state == "OPERATIONAL":
            dev.state, dev.fault = "FAULT", "OVER_TEMPERATURE"
            fake._safe(dev)
            fake._emcy(dev, "OVER_TEMPERATURE", t, 155.0)

    result, _, _ = run_sequence(tmp_path / "abort", """
        [[steps]]
        type = "stiffen"
        method = "sma"
        current_a = 1.5
        settle_s = 10.0
        """, inject=overheat, name="gc-abort")
    assert result.aborted
    assert gc.get_freeze_count() == 0
