"""HostNode and device proxies on a virtual bus against the stand-in responder (simulated clock)."""
from __future__ import annotations

import can
import hostfake
import pytest

from host.devices import CommandError, ConfigError
from host.node import HostNode
from protocol.bench_file import load_bench
from protocol.clock import SimClock
from protocol.trafficlog import FrameLog, decode_log
from protocol.transport import BusConfig, open_bus


@pytest.fixture
def rig(tmp_path, request):
    bench = load_bench(hostfake.write_bench(tmp_path))
    cfg = BusConfig("virtual", f"node-{request.node.name}")
    clock = SimClock()
    fake_bus, host_bus = open_bus(cfg), open_bus(cfg)
    fake = hostfake.FakeBench(bench, fake_bus, clock)
    log = FrameLog(tmp_path / "frames.blf")
    node = HostNode(bench, host_bus, clock, log, tick=fake.step_until)
    yield bench, fake, node, log, cfg
    log.close()
    fake_bus.shutdown()
    host_bus.shutdown()


def test_heartbeats_status_and_every_frame_logged(rig, tmp_path):
    bench, fake, node, log, _ = rig
    node.spin_until(0.5)
    for p in node.proxies.values():
        assert p.state == "PREOP" and p.heartbeats >= 4 and not p.lost
    assert node.proxies["sma1"].temperature_c == pytest.approx(20.0, abs=0.02)
    assert node.proxies["rod11"].age(node.clock.now()) <= 0.011
    # host heartbeat at its 20 ms period
    host_beats = [f for f in fake.received if f.device_class == "host" and f.kind == "HEARTBEAT"]
    assert 24 <= len(host_beats) <= 26
    log.close()
    frames = list(decode_log(tmp_path / "frames.blf"))
    assert len(frames) == log.count == node.frames_sent + node.frames_received
    assert all(err is None for _, _, err in frames)


def test_malformed_frames_counted_and_dropped(rig):
    bench, fake, node, log, cfg = rig
    node.spin_until(0.2)
    sma = node.proxies["sma1"]
    before = dict(sma.status)
    codec = node.codec
    rogue = open_bus(cfg)
    try:
        good = codec.encode(
            "sma", "STATUS", 0, current=1.0, duty=0.5, temperature=90.0, enabled=1, overtemp=0, limited=0
        )
        rogue.send(can.Message(arbitration_id=good.arbitration_id, data=bytes(good.data)[:5], is_extended_id=False))
        rogue.send(can.Message(arbitration_id=0x7F0, data=b"\x00" * 8, is_extended_id=False))
        rogue.send(can.Message(arbitration_id=good.arbitration_id, data=good.data, is_extended_id=True))
        node.poll()
    finally:
        rogue.shutdown()
    assert node.malformed == 3
    assert sma.status.get("temperature") != 90.0 and sma.status.keys() == before.keys()


def test_command_limits_refused_before_sending(rig):
    bench, fake, node, log, _ = rig
    node.spin_until(0.1)
    sent = node.frames_sent
    with pytest.raises(CommandError, match=r"sma1: current_setpoint 3 A outside \[0, 2.5\] A"):
        node.proxies["sma1"].set_current(3.0)
    with pytest.raises(CommandError, match="rod11: velocity_setpoint 0.05 m/s outside"):
        node.proxies["rod11"].set_velocity(0.05)       # bench config max_velocity 0.02
    with pytest.raises(CommandError, match="not finite"):
        node.proxies["rod11"].move_to(float("nan"))
    with pytest.raises(CommandError, match="pc1: pressure_setpoint"):
        node.proxies["pc1"].set_pressure(400000.0)   # bench config max_pressure 300 kPa
    assert node.frames_sent == sent


def test_config_request_response_and_timeout(rig):
    bench, fake, node, log, cfg = rig
    node.spin_until(0.1)
    assert node.proxies["sma1"].write_param("max_current", 1.5) == pytest.approx(1.5)
    with pytest.raises(CommandError, match="read-only"):
        node.proxies["rod11"].write_param("lead", 0.002)
    node.tick = None                      # nobody answers now
    ear = open_bus(cfg)
    t0 = node.clock.now()
    with pytest.raises(ConfigError, match=r"no CONFIG_RESP.*\(3 attempts\)"):
        node.proxies["sma1"].read_param("max_current", timeout_s=0.05, retries=2)
    assert node.clock.now() - t0 == pytest.approx(0.15, abs=0.005)
    requests = []
    while (msg := ear.recv(timeout=0.0)) is not None:
        frame = node.codec.decode(msg)
        if frame.kind == "CONFIG_REQ":
            requests.append(frame.signals["seq"])
    ear.shutdown()
    assert len(requests) == 3 and len(set(requests)) == 3      # each attempt has its own sequence number


def test_heartbeat_loss_reboot_and_emcy_events(rig):
    bench, fake, node, log, _ = rig
    node.spin_until(0.3)
    node.take_events()
    # reboot: the counter restarts
    fake.devices["sma2"].counter = 0
    node.spin_until(0.45)
    kinds = [(e.kind, e.device) for e in node.take_events()]
    assert ("reboot", "sma2") in kinds
    # two heartbeats in a row lost (random frame loss) while the status goes on: not a lost device
    t1 = node.clock.now()
    fake.devices["rod12"].next_hb = t1 + 0.25
    node.spin_until(t1 + 0.4)
    assert not any(e.kind == "heartbeat_lost" for e in node.take_events())
    # the heartbeat alone stops (status goes on): lost after twice 3 periods (0.6 s)
    t2 = node.clock.now()
    fake.devices["rod12"].next_hb = t2 + 10.0
    node.spin_until(t2 + 0.9)
    lost = [e for e in node.take_events() if e.kind == "heartbeat_lost"]
    assert [e.device for e in lost] == ["rod12"]
    assert lost[0].t - node.proxies["rod12"].heartbeat_t == pytest.approx(0.6, abs=0.011)
    # the tracker falls silent: lost after 3 heartbeat periods (0.3 s) of silence, not before
    del fake.devices["tracker"]
    t_silent = node.clock.now()
    node.spin_until(t_silent + 0.15)
    assert not any(e.kind == "heartbeat_lost" for e in node.take_events())
    node.spin_until(t_silent + 0.45)
    lost = [e for e in node.take_events() if e.kind == "heartbeat_lost"]
    assert [e.device for e in lost] == ["tracker"]
    assert lost[0].t - node.proxies["tracker"].heard_t == pytest.approx(0.3, abs=0.011)
    # a command while PREOP: the device refuses with EMCY WRONG_STATE, reported as an event
    node.proxies["sma1"].set_current(0.5)
    node.spin_until(node.clock.now() + 0.01)
    emcy = [e for e in node.take_events() if e.kind == "emcy"]
    assert emcy and emcy[0].device == "sma1" and emcy[0].detail["fault"] == "WRONG_STATE"
    assert emcy[0].detail["latching"] is False
