"""Transports: frames exchanged with a peer over udp_multicast (two processes) and slcan (pty pair)."""
from __future__ import annotations

import os
import random
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from protocol.codec import get_codec
from protocol.pty_pair import PtyPair
from protocol.transport import BusConfig, TransportError, open_bus, socketcan_available

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]
PEER = Path(__file__).with_name("peer_echo.py")
codec = get_codec()


def unique_group() -> str:
    """An interface-local (ff11::/16) group unique to this test run."""
    h = uuid.uuid4().hex
    return "ff11:" + ":".join(h[i:i + 4] for i in range(0, 28, 4))


def _exchange(bus, n: int, timeout_s: float = 10.0) -> list:
    """Send n CONFIG_REQs and collect the CONFIG_RESPs (paced: udp_multicast drops unpaced bursts)."""
    answers = []
    deadline = time.monotonic() + timeout_s
    for seq in range(n):
        bus.send(codec.encode("loadcell", "CONFIG_REQ", 5, op=0, param=16, seq=seq, value=float(seq)))
        while time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is None:
                continue
            f = codec.decode(msg)
            if f.kind == "CONFIG_RESP":
                answers.append(f)
                break
    return answers


def test_udp_multicast_two_processes():
    group, port = unique_group(), random.randint(40000, 60000)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    peer = subprocess.Popen([sys.executable, str(PEER), "udp_multicast", group, str(port), "20"],
                            stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        assert peer.stdout.readline().strip() == "ready"
        bus = open_bus(BusConfig("udp_multicast", group, port=port))
        try:
            time.sleep(0.1)
            answers = _exchange(bus, 20)
        finally:
            bus.shutdown()
        assert [a.signals["seq"] for a in answers] == list(range(20))
        assert [a.signals["value"] for a in answers] == [2.0 * i for i in range(20)]
        assert all(a.name == "LOADCELL5_CONFIG_RESP" for a in answers)
        assert peer.wait(10) == 0
    finally:
        peer.kill()


def test_slcan_over_pty_pair():
    with PtyPair() as pty:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        peer = subprocess.Popen([sys.executable, str(PEER), "slcan", pty.paths[1], "0", "10"],
                                stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
        try:
            assert peer.stdout.readline().strip() == "ready"
            bus = open_bus(BusConfig("slcan", pty.paths[0]))
            try:
                answers = _exchange(bus, 10)
            finally:
                bus.shutdown()
            assert [a.signals["value"] for a in answers] == [2.0 * i for i in range(10)]
            assert peer.wait(10) == 0
            assert pty.bytes_relayed[0] > 0 and pty.bytes_relayed[1] > 0
        finally:
            peer.kill()


def test_virtual_bus_round_trip(virtual_channel):
    a = open_bus(BusConfig("virtual", virtual_channel))
    b = open_bus(BusConfig("virtual", virtual_channel))
    try:
        a.send(codec.encode("tracker", "STATUS", 2, marker=3, valid=1, x=0.1, y=-0.2, z=0.88))
        f = codec.decode(b.recv(1.0))
        assert (f.node, f.signals["marker"], f.signals["z"]) == (2, 3, pytest.approx(0.88))
    finally:
        a.shutdown()
        b.shutdown()


@pytest.mark.parametrize("group", ["ff15::1", "ff02::1", "ff0e::1234", "239.1.2.3", "224.0.0.1", "::1", "can0"])
def test_udp_multicast_refuses_groups_that_leave_the_interface(group):
    with pytest.raises(TransportError, match="ff11::/16"):
        BusConfig("udp_multicast", group)


def test_python_can_default_group_is_refused():
    from can.interfaces.udp_multicast import UdpMulticastBus

    for default in (UdpMulticastBus.DEFAULT_GROUP_IPv4, UdpMulticastBus.DEFAULT_GROUP_IPv6):
        with pytest.raises(TransportError):
            BusConfig("udp_multicast", default)


def test_bad_config_fields_are_named():
    with pytest.raises(TransportError, match="interface 'pcan'"):
        BusConfig("pcan", "x")
    with pytest.raises(TransportError, match="bitrate"):
        BusConfig("virtual", "x", bitrate=5)
    with pytest.raises(TransportError, match="channel"):
        BusConfig("socketcan", "")


def test_socketcan_vcan0():
    ok, reason = socketcan_available("vcan0")
    if not ok:
        pytest.skip(reason)
    a = open_bus(BusConfig("socketcan", "vcan0"))
    b = open_bus(BusConfig("socketcan", "vcan0"))
    try:
        a.send(codec.encode("sma", "COMMAND", 0, current_setpoint=0.5, enable=1))
        f = codec.decode(b.recv(1.0))
        assert f.signals["current_setpoint"] == pytest.approx(0.5)
    finally:
        a.shutdown()
        b.shutdown()


def test_no_default_multicast_group_anywhere_in_the_code():
    """No test, example or default may name python-can's default groups (they leave the machine)."""
    from can.interfaces.udp_multicast import UdpMulticastBus

    # taken from python-can itself, so this file does not spell them out either
    banned = (UdpMulticastBus.DEFAULT_GROUP_IPv4, UdpMulticastBus.DEFAULT_GROUP_IPv6[:9])
    offenders = []
    for path in ROOT.rglob("*"):
        if path.is_dir() or ".git" in path.parts or path.suffix not in {".py", ".toml", ".md", ".cfg", ".txt", ""}:
            continue
        try:
            text = path.read_text(errors="ignore")
        except OSError:
            continue
        if any(b in text for b in banned):
            offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, f"default python-can multicast group found in {offenders}"


def test_udp_multicast_drops_its_own_echo_but_hears_others_and_has_a_large_buffer():
    group, port = unique_group(), random.randint(40000, 60000)
    a = open_bus(BusConfig("udp_multicast", group, port=port))
    b = open_bus(BusConfig("udp_multicast", group, port=port))
    try:
        frames = [codec.encode("sma", "COMMAND", 1, current_setpoint=0.1 * i, enable=1) for i in range(20)]
        for m in frames:
            a.send(m)
        got_b = [b.recv(1.0) for _ in frames]
        assert [bytes(m.data) for m in got_b] == [bytes(m.data) for m in frames]
        assert a.recv(0.2) is None, "the sender must not receive its own frames back"
        assert a.echoes_dropped == 20
        # an identical frame sent by someone else is still heard
        b.send(frames[0])
        assert bytes(a.recv(1.0).data) == bytes(frames[0].data)
        assert a.receive_buffer_bytes >= 1 << 20
    finally:
        a.shutdown()
        b.shutdown()


def test_udp_multicast_zero_timeout_poll_drains_foreign_frames_past_own_echoes():
    group, port = unique_group(), random.randint(40000, 60000)
    a = open_bus(BusConfig("udp_multicast", group, port=port))
    b = open_bus(BusConfig("udp_multicast", group, port=port))
    try:
        for i in range(50):   # interleave: our frame, then a peer's
            a.send(codec.encode("sma", "COMMAND", 1, current_setpoint=0.01 * i, enable=1))
            b.send(codec.encode("sma", "COMMAND", 2, current_setpoint=0.01 * i, enable=1))
        time.sleep(0.2)
        heard = []
        while (m := a.recv(0.0)) is not None:
            heard.append(m)
        assert len(heard) == 50 and all(codec.decode(m).node == 2 for m in heard)
    finally:
        a.shutdown()
        b.shutdown()
