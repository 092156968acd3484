"""firmware_sim.link against python-can's virtual interface, the pair it replaces in embedded runs: the same
frame sent on both arrives with the same fields on the other end, the sender gets no echo, timestamps follow
the sender's preserve_timestamps, a blocking recv waits for a frame from another thread or times out."""
from __future__ import annotations

import threading
import time

import can
import pytest

from firmware_sim.link import link_pair

FIELDS = ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "dlc", "is_fd", "is_rx",
          "bitrate_switch", "error_state_indicator")


def _pairs(preserve: bool):
    name = f"link-test-{time.perf_counter_ns()}"
    va = can.Bus(interface="virtual", channel=name, preserve_timestamps=preserve)
    vb = can.Bus(interface="virtual", channel=name, preserve_timestamps=preserve)
    la, lb = link_pair(name)
    la.preserve_timestamps = preserve
    return (va, vb), (la, lb)


@pytest.mark.parametrize("preserve", [True, False])
def test_a_frame_arrives_as_python_can_virtual_delivers_it(preserve):
    (va, vb), (la, lb) = _pairs(preserve)
    try:
        for data, ext in ((b"\x01\x02\x03", False), (b"", False), (bytes(range(8)), True)):
            msg = can.Message(arbitration_id=0x1A5, data=data, is_extended_id=ext, timestamp=12.5, is_rx=False)
            before = time.time()
            va.send(msg)
            la.send(msg)
            want, got = vb.recv(1.0), lb.recv(0.0)
            assert va.recv(0.0) is None and la.recv(0.0) is None      # no echo to the sender
            assert got is not msg and got.data == msg.data == want.data
            for f in FIELDS:
                assert getattr(got, f) == getattr(want, f), f
            if preserve:
                assert got.timestamp == want.timestamp == 12.5
            else:
                assert before <= got.timestamp <= time.time()
            assert msg.is_rx is False and msg.timestamp == 12.5       # the sender's frame is left as it was
    finally:
        va.shutdown()
        vb.shutdown()


def test_blocking_recv_waits_for_another_thread_or_times_out():
    a, b = link_pair("link-test-blocking")
    t0 = time.monotonic()
    assert b.recv(0.05) is None and time.monotonic() - t0 >= 0.05
    threading.Timer(0.05, lambda: a.send(can.Message(arbitration_id=7, data=b"\x09", is_extended_id=False))).start()
    got = b.recv(5.0)
    assert got is not None and got.arbitration_id == 7 and bytes(got.data) == b"\x09"


def test_a_shut_down_endpoint_refuses_to_send():
    a, b = link_pair("link-test-shutdown")
    a.shutdown()
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.send(can.Message(arbitration_id=1, data=b"", is_extended_id=False))


@pytest.mark.parametrize("preserve", [True, False])
def test_handed_over_frames_arrive_as_send_delivers_its_copies(preserve):
    a, b = link_pair(f"link-test-hand-over-{preserve}")
    a.preserve_timestamps = preserve
    payloads = ((b"\x01\x02\x03", False), (b"", False), (bytes(range(8)), True))
    sent = [can.Message(arbitration_id=0x2B4 + k, data=d, is_extended_id=e, timestamp=7.5 + k, is_rx=False)
            for k, (d, e) in enumerate(payloads)]
    given = [can.Message(arbitration_id=0x2B4 + k, data=d, is_extended_id=e, timestamp=7.5 + k, is_rx=False)
             for k, (d, e) in enumerate(payloads)]
    for msg in sent:
        a.send(msg)
    before = time.time()
    a.hand_over(given)
    copies = [b.recv(0.0) for _ in sent]
    got = [b.recv(0.0) for _ in given]
    assert a.recv(0.0) is None and b.recv(0.0) is None                 # no echo, nothing more
    assert all(g is m for g, m in zip(got, given))                      # the frames themselves, in order
    for copy, frame in zip(copies, got):
        for f in FIELDS + ("channel", "data"):
            assert getattr(frame, f) == getattr(copy, f), f
        if preserve:
            assert frame.timestamp == copy.timestamp
        else:
            assert before <= frame.timestamp <= time.time()
    a.shutdown()
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.hand_over([can.Message(arbitration_id=1, data=b"", is_extended_id=False)])


def test_the_simulator_hands_its_frames_over_and_counts_those_a_shut_down_link_refuses():
    from firmware_sim.simulator import Simulator
    from protocol.bench_file import parse_bench
    from protocol.clock import SimClock
    from protocol.tomlfile import TomlFile

    text = '[bench]\nname = "one"\nrobot = "none"\n[[devices]]\nname = "lc"\nclass = "loadcell"\nnode = 0\n' \
           'role = "tension:0"\n'
    sim_bus, host_bus = link_pair("link-test-simulator")
    clock = SimClock()
    sim = Simulator(parse_bench(TomlFile.parse(text, "one.toml")), sim_bus, clock, seed=0)
    clock.advance(0.5)
    sim.step_until(0.5)
    frames = []
    while (m := host_bus.recv(0.0)) is not None:
        frames.append(m)
    assert len(frames) == sim.frames_sent > 10 and sim.send_errors == 0
    assert all(m.channel == "link-test-simulator" and m.is_rx for m in frames)
    assert [m.timestamp for m in frames] == sorted(m.timestamp for m in frames)
    sim_bus.shutdown()
    clock.advance(0.5)
    sim.step_until(1.0)
    assert sim.send_errors > 10 and sim.frames_sent == len(frames) and host_bus.recv(0.0) is None
