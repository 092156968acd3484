"""Device firmware: boot, NMT addressing, watchdog, refusals, malformed frames, configuration (in process,
simulated clock)."""
from __future__ import annotations

from pathlib import Path

import can
import pytest

from firmware_sim.testing import EmbeddedRig
from protocol.bench_file import load_bench
from protocol.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
SPEC = load_spec()
S = SPEC.states
F = {n: f.code for n, f in SPEC.faults.items()}
R = SPEC.config_results


@pytest.fixture
def rig(virtual_channel):
    with EmbeddedRig(load_bench(ROOT / "benches" / "yang-sma.toml"), channel=virtual_channel, seed=1) as r:
        yield r


def emcys(rig, cls, node, code=None):
    return [f.signals for f in rig.of(cls, "EMCY", node) if code is None or f.signals["fault_code"] == code]


def test_boot_heartbeat_then_preop_with_counter_at_the_configured_period(rig):
    rig.run(0.55)
    hbs = rig.of("motor", "HEARTBEAT", 0)
    assert hbs[0].signals["state"] == S["BOOT"] and hbs[0].timestamp == 0.0
    assert all(h.signals["state"] == S["PREOP"] for h in hbs[1:])
    counters = [h.signals["counter"] for h in hbs]
    assert counters == list(range(len(counters)))
    period = rig.bench.device("rod11").heartbeat_period_s
    gaps = [b.timestamp - a.timestamp for a, b in zip(hbs[1:], hbs[2:])]
    assert gaps and all(g == pytest.approx(period, abs=1e-9) for g in gaps)
    status = rig.of("motor", "STATUS", 0)
    assert status and status[0].timestamp >= 0.05 - 1e-9       # nothing but the boot heartbeat in BOOT


def test_command_refused_when_not_operational_and_start_addresses_class_and_node(rig):
    rig.heartbeat = True
    rig.run(0.1)
    rig.command("motor", 1, mode=1, seq=4, position_setpoint=0.01)
    rig.run(0.05)
    assert emcys(rig, "motor", 1, F["WRONG_STATE"])
    assert rig.sim.devices["rod12"].x == 0.0
    rig.nmt("START", target_class=SPEC.classes["motor"].id, target_node=1)
    rig.run(0.05)
    states = {n: fw.state for n, fw in rig.sim.devices.items()}
    assert states["rod12"] == S["OPERATIONAL"]
    assert all(s == S["PREOP"] for n, s in states.items() if n != "rod12")


def test_out_of_range_commands_are_refused_with_the_limit_and_not_acted_on(rig):
    rig.start()
    pos_max = rig.bench.device("rod11").params["position_max"]
    rig.command("motor", 0, mode=1, seq=1, position_setpoint=pos_max + 0.01)
    rig.command("motor", 1, mode=2, seq=1, velocity_setpoint=0.2)
    rig.command("sma", 0, current_setpoint=3.0, enable=1)
    rig.run(0.2)
    e0 = emcys(rig, "motor", 0, F["OUT_OF_RANGE"])
    assert e0 and e0[0]["detail"] == SPEC.classes["motor"].params["position_max"].id
    assert e0[0]["value"] == pytest.approx(pos_max + 0.01, abs=1e-6)
    assert emcys(rig, "motor", 1, F["OUT_OF_RANGE"])[0]["detail"] == SPEC.classes["motor"].params["max_velocity"].id
    assert emcys(rig, "sma", 0, F["OUT_OF_RANGE"])[0]["detail"] == SPEC.classes["sma"].params["max_current"].id
    assert rig.sim.devices["rod11"].x == 0.0 and rig.sim.devices["rod12"].x == 0.0
    assert rig.last("sma", "STATUS", 0)["current"] == 0.0
    assert rig.sim.devices["rod11"].state == S["OPERATIONAL"]        # non-latching


def test_watchdog_latches_fault_with_safe_state_until_clear_fault(rig):
    rig.start()
    rig.command("sma", 0, current_setpoint=1.0, enable=1)
    for node, v in ((0, 0.003), (1, 0.003), (2, -0.006)):      # module 1 rods, D-sum kept at zero
        rig.command("motor", node, mode=2, seq=1, velocity_setpoint=v)
    rig.run(0.3)
    assert rig.last("sma", "STATUS", 0)["current"] == pytest.approx(1.0, abs=1e-3)
    assert rig.last("motor", "STATUS", 2)["velocity"] == pytest.approx(-0.006, rel=0.05)
    rig.heartbeat = False
    t_stop = rig.clock.now()
    rig.run(0.4)
    timeout = rig.bench.device("sma1").watchdog_timeout_s
    wd = [f for f in rig.of("sma", "EMCY", 0) if f.signals["fault_code"] == F["WATCHDOG"]]
    assert wd and timeout < wd[0].timestamp - rig.last_hb_sent <= timeout + 0.002
    assert all(f.signals["current"] == 0.0 for f in rig.of("sma", "STATUS", 0, since=t_stop + 2 * timeout))
    for node in (0, 1, 2):
        assert all(f.signals["velocity"] == 0.0 for f in rig.of("motor", "STATUS", node, since=t_stop + 2 * timeout))
    rig.heartbeat = True
    rig.command("sma", 0, current_setpoint=1.0, enable=1)
    rig.nmt("START")
    rig.run(0.3)
    assert rig.sim.devices["sma1"].state == S["FAULT"]                # latched: START does not leave FAULT
    assert rig.last("sma", "HEARTBEAT", 0)["fault_code"] == F["WATCHDOG"]
    assert rig.last("sma", "STATUS", 0)["current"] == 0.0
    rig.nmt("CLEAR_FAULT")
    rig.run(0.15)
    assert rig.last("sma", "HEARTBEAT", 0)["state"] == S["PREOP"] and rig.last("sma", "HEARTBEAT", 0)["fault_code"] == 0


def test_malformed_frames_are_counted_and_never_acted_on(rig):
    rig.start()
    cmd_id = rig.codec.frame_id("motor", "COMMAND", 2)
    for data in (b"\x01\x00", b"\x07" * 8, b"\x01\x00\xff\xff\xff\x7f\x00\x00"):   # short, bad mux, out of range
        rig.send_raw(can.Message(arbitration_id=cmd_id, data=data, is_extended_id=False))
    rig.run(0.25)
    fw = rig.sim.devices["rod13"]
    assert fw.rx_errors == 3 and rig.sim.rx_malformed == 3
    assert fw.x == 0.0 and fw.mode == 0 and fw.state == S["OPERATIONAL"]
    assert rig.last("motor", "HEARTBEAT", 2)["rx_errors"] == 3
    assert emcys(rig, "motor", 2, F["MALFORMED_FRAME"])


def test_configuration_read_write_read_only_unknown_and_wrong_state(rig):
    rig.heartbeat = True
    rig.run(0.1)
    rig.config("motor", 0, "WRITE", "max_velocity", 0.015, seq=1)
    rig.config("motor", 0, "WRITE", "lead", 0.002, seq=2)
    rig.config("motor", 0, "WRITE", "max_velocity", 5.0, seq=3)
    rig.config("motor", 0, "WRITE", "position_max", -0.08, seq=4)      # below position_min
    rig.send("motor", "CONFIG_REQ", 0, op=0, param=99, seq=5, value=0.0)
    rig.run(0.05)
    rig.nmt("START")
    rig.run(0.01)
    rig.config("motor", 0, "WRITE", "max_velocity", 0.012, seq=6)
    rig.config("motor", 0, "READ", "max_velocity", seq=7)
    rig.run(0.05)
    resp = {f.signals["seq"]: f.signals for f in rig.of("motor", "CONFIG_RESP", 0)}
    assert resp[1]["result"] == R["OK"] and resp[1]["value"] == pytest.approx(0.015)
    assert resp[2]["result"] == R["READ_ONLY"] and resp[2]["value"] == pytest.approx(0.001)
    assert resp[3]["result"] == R["OUT_OF_RANGE"]
    assert resp[4]["result"] == R["OUT_OF_RANGE"]
    assert resp[5]["result"] == R["UNKNOWN_PARAM"]
    assert resp[6]["result"] == R["WRONG_STATE"]
    assert resp[7]["result"] == R["OK"] and resp[7]["value"] == pytest.approx(0.015)


def test_heartbeat_period_written_over_config_takes_effect(rig):
    rig.heartbeat = True
    rig.run(0.1)
    rig.config("sma", 1, "WRITE", "heartbeat_period", 0.05, seq=9)
    t = rig.clock.now()
    rig.run(0.5)
    hbs = rig.of("sma", "HEARTBEAT", 1, since=t + 0.06)
    gaps = [b.timestamp - a.timestamp for a, b in zip(hbs, hbs[1:])]
    assert gaps and all(g == pytest.approx(0.05, abs=1e-9) for g in gaps)


def test_reset_reboots_with_power_on_configuration_and_reports_rebooted(rig):
    rig.heartbeat = True
    rig.run(0.1)
    rig.config("motor", 0, "WRITE", "max_velocity", 0.017, seq=1)
    rig.run(0.02)
    assert rig.sim.devices["rod11"].config["max_velocity"] == pytest.approx(0.017)
    rig.nmt("RESET", target_class=SPEC.classes["motor"].id, target_node=0)
    rig.run(0.2)
    fw = rig.sim.devices["rod11"]
    assert fw.config["max_velocity"] == rig.bench.device("rod11").params["max_velocity"]
    assert emcys(rig, "motor", 0, F["REBOOTED"])
    states = [h.signals["state"] for h in rig.of("motor", "HEARTBEAT", 0)]
    assert S["BOOT"] in states[1:] and states[-1] == S["PREOP"]


def test_loadcell_tare_and_calibrate(rig):
    rig.start()
    dev = rig.sim.devices["lc11"]
    rig.run(0.3)
    scale = rig.bench.device("lc11").params["scale"]
    before = rig.last("loadcell", "STATUS", 0)["force"]
    offset_n = dev.model.zero_offset_counts * scale
    assert before == pytest.approx(dev.true_force_n + offset_n, abs=0.01)     # untared: bridge offset included
    rig.config("loadcell", 0, "TARE", "", seq=1)
    rig.run(0.3)
    lc = rig.last("loadcell", "STATUS", 0)
    assert lc["tared"] == 1 and lc["force"] == pytest.approx(0.0, abs=0.005)   # the present load reads zero
    assert rig.of("loadcell", "CONFIG_RESP", 0)[-1].signals["result"] == R["OK"]
    # calibrate: the host says the present reading is 2 N more than tare -> the scale follows
    raw_now = dev._mean_raw(dev.model.tare_samples)
    rig.config("loadcell", 0, "CALIBRATE", "", value=2.0, seq=2)
    rig.run(0.05)
    resp = rig.of("loadcell", "CONFIG_RESP", 0)[-1].signals
    delta = raw_now - dev.config["offset"]
    assert resp["seq"] == 2
    if abs(delta) * 1e-6 < 2.0 <= abs(delta) * 1.0:
        assert resp["result"] == R["OK"]
    else:
        assert resp["result"] == R["OUT_OF_RANGE"]                       # 2 N over a few counts: refused
