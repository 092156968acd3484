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
def test_a_handed_over_frame_arrives_as_send_delivers_its_copy(preserve):
    a, b = link_pair(f"link-test-hand-over-{preserve}")
    a.preserve_timestamps = preserve
    for data, ext in ((b"\x01\x02\x03", False), (b"", False), (bytes(range(8)), True)):
        sent = can.Message(arbitration_id=0x2B4, data=data, is_extended_id=ext, timestamp=7.5, is_rx=False)
        given = can.Message(arbitration_id=0x2B4, data=data, is_extended_id=ext, timestamp=7.5, is_rx=False)
        a.send(sent)
        before = time.time()
        a.hand_over(given)
        copy, got = b.recv(0.0), b.recv(0.0)
        assert got is given and a.recv(0.0) is None and b.recv(0.0) is None     # the frame itself, no echo
        for f in FIELDS + ("channel", "data"):
            assert getattr(got, f) == getattr(copy, f), f
        if preserve:
            assert got.timestamp == copy.timestamp == 7.5
        else:
            assert before <= got.timestamp <= time.time()
    a.shutdown()
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.hand_over(can.Message(arbitration_id=1, data=b"", is_extended_id=False))
