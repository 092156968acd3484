"""The HIL harness itself: links, process control with bounded waits, the independent listener, bench variants."""
from __future__ import annotations

import ipaddress
import sys
import time
import tomllib

import can
import pytest

from hil.bench_variant import dumps, write_variant
from hil.harness import HarnessError, ManagedProcess, open_link, unique_group
from hil.listener import Listener, node_of
from protocol.bench_file import parse_bench
from protocol.codec import get_codec
from protocol.tomlfile import TomlFile
from protocol.transport import open_bus

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

codec = get_codec()

TINY_BENCH = """
[bench]
name = "hil-tiny"
robot = "none"

[host]
heartbeat_period_s = 0.02
control_rate_hz = 100.0

[[devices]]
name = "motor0"
class = "motor"
node = 0
role = "rod:1:1"
[devices.params]
max_velocity = 0.01

[[devices]]
name = "sma0"
class = "sma"
node = 0
role = "sma:1"
"""


def test_udp_groups_are_interface_local_and_unique():
    groups = {unique_group() for _ in range(50)}
    assert len(groups) == 50
    assert all(ipaddress.ip_address(g) in ipaddress.ip_network("ff11::/16") for g in groups)
    a, b = open_link("udp_multicast"), open_link("udp_multicast")
    assert (a.host_channel, a.port) != (b.host_channel, b.port)
    assert a.cli_args("sim") == ["--interface", "udp_multicast", "--channel", a.sim_channel, "--port", str(a.port)]


def test_process_that_ignores_sigterm_is_killed_and_reaped_within_the_bound():
    script = ("import signal, sys, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
              "print('sim ready', file=sys.stderr, flush=True); time.sleep(60)")
    p = ManagedProcess([sys.executable, "-c", script], name="stubborn")
    p.wait_for_line(lambda ln: "ready" in ln, timeout_s=10)
    t0 = time.monotonic()
    rc = p.stop(timeout_s=0.5)
    assert time.monotonic() - t0 < 3.0
    assert rc == -9 and not p.alive()


def test_process_dying_before_ready_reports_its_exit_code_and_stderr():
    p = ManagedProcess([sys.executable, "-c", "import sys; print('bad bench: x.toml:3', file=sys.stderr); sys.exit(2)"],
                       name="dies")
    with pytest.raises(HarnessError, match=r"exited with code 2(.|\n)*x\.toml:3"):
        p.wait_for_line(lambda ln: "ready" in ln, timeout_s=10)
    p.stop()


def test_waiting_for_a_ready_line_times_out():
    p = ManagedProcess([sys.executable, "-c", "import time; time.sleep(30)"], name="mute")
    t0 = time.monotonic()
    with pytest.raises(HarnessError, match="no ready line within 0.5 s"):
        p.wait_for_line(lambda ln: "ready" in ln, timeout_s=0.5)
    assert time.monotonic() - t0 < 2.0
    p.stop()


def test_listener_decodes_traffic_of_another_process_with_the_dbc(udp_link, listener):
    sender = (
        "import can, sys, time\n"
        f"bus = can.Bus(interface='udp_multicast', channel='{udp_link.host_channel}', port={udp_link.port}, "
        "hop_limit=1, fd=False)\n"
        "time.sleep(0.2)\n"
        "bus.send(can.Message(arbitration_id=0x390, data=bytes([2, 0, 7, 0]), is_extended_id=False))\n"
        "bus.send(can.Message(arbitration_id=0x7FF, data=b'\\x01', is_extended_id=False))\n"
        "bus.send(can.Message(arbitration_id=0x390, data=bytes([2, 0]), is_extended_id=False))\n"
        "time.sleep(0.2); bus.shutdown()\n")
    p = ManagedProcess([sys.executable, "-c", sender], name="sender")
    assert p.wait(15) == 0, p.tail()
    assert listener.wait_quiet(0.2, 5)
    hb = listener.records("MOTOR0_HEARTBEAT")
    assert len(hb) == 2
    assert hb[0].signals == {"state": 2, "fault_code": 0, "counter": 7, "rx_errors": 0}
    assert hb[1].signals is None and "dlc" in hb[1].error
    unknown = [r for r in listener.records() if r.name is None]
    assert len(unknown) == 1 and unknown[0].arbitration_id == 0x7FF
    assert node_of("MOTOR0_HEARTBEAT") == ("MOTOR", 0, "HEARTBEAT") and node_of("HOST_NMT") is None


def test_listener_refuses_groups_that_leave_the_machine():
    with pytest.raises(ValueError, match="ff11::/16"):
        Listener("udp_multicast", "ff15::1", 45000)
    with pytest.raises(ValueError, match="serial"):
        Listener("slcan", "/dev/ttyUSB0")


def test_slcan_link_carries_frames_between_its_two_ends():
    with open_link("slcan") as link:
        assert not link.listenable and link.sim_channel != link.host_channel
        sim = open_bus(link.sim_config())                       # the adapter's end: closed until the host opens
        hb = codec.encode("sma", "HEARTBEAT", 1, state=2, fault_code=0, counter=3, rx_errors=0)
        sim.send(hb)
        assert sim.frames_not_forwarded == 1
        host = open_bus(link.host_config())
        try:
            msg, deadline = None, time.monotonic() + 2.0
            while msg is None and time.monotonic() < deadline:  # a device's heartbeat, every 50 ms
                sim.send(hb)
                msg = host.recv(0.05)
            assert msg is not None and codec.decode(msg).signals["counter"] == 3 and sim.channel_open
        finally:
            sim.shutdown()
            host.shutdown()


def test_vcan_link_skips_with_the_kernel_reason_or_carries_frames():
    link = open_link("socketcan")   # skips with socketcan_available's reason where there is no vcan0
    a, b = open_bus(link.sim_config()), open_bus(link.host_config())
    try:
        a.send(can.Message(arbitration_id=0x380, data=b"\x00\x01", is_extended_id=False))
        assert b.recv(1.0).arbitration_id == 0x380
    finally:
        a.shutdown()
        b.shutdown()


def test_bench_variant_round_trips_and_applies_faults_and_overrides(tmp_path):
    src = tmp_path / "tiny.toml"
    src.write_text(TINY_BENCH)
    dst = write_variant(
        src,
        tmp_path / "v.toml",
        faults={"drop_rate": 0.05, "reboot": [{"device": "motor0", "at_s": 1.5}]},
        device_overrides={"status_period_s": 0.005},
        only_devices=["motor0"],
    )
    data = tomllib.loads(dst.read_text())
    assert data["faults"] == {"drop_rate": 0.05, "reboot": [{"device": "motor0", "at_s": 1.5}]}
    assert [d["name"] for d in data["devices"]] == ["motor0"]
    assert data["devices"][0]["params"] == {"max_velocity": 0.01}
    bench = parse_bench(TomlFile.load(dst))
    assert bench.faults["drop_rate"] == 0.05
    assert bench.device("motor0").status_period_s == 0.005
    assert tomllib.loads(dumps(tomllib.loads(TINY_BENCH))) == tomllib.loads(TINY_BENCH)
    with pytest.raises(KeyError, match="nope"):
        write_variant(src, tmp_path / "w.toml", only_devices=["nope"])
