"""The serial link as it really behaves: garbled lines are dropped and counted, and a side that stops reading
overruns instead of blocking the other direction (both seen in CI as a host abort and a simulator that
could not be stopped)."""
from __future__ import annotations

import os
import time

import pytest

from protocol.codec import get_codec
from protocol.pty_pair import BUFFER_BYTES, PtyPair
from protocol.transport import BusConfig, open_bus

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

codec = get_codec()


def _raw_end(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    os.set_blocking(fd, False)
    return fd


def test_garbled_lines_are_dropped_counted_and_the_good_frames_still_arrive():
    good = codec.encode("tracker", "STATUS", 2, marker=1, valid=1, x=0.1, y=-0.2, z=0.88)
    line = f"t{good.arbitration_id:03X}{good.dlc}{bytes(good.data).hex().upper()}\r".encode()
    garbage = [b"t12", b"t1238ZZ0011223344", b"t123X", b"T1234", line[:7] + line[9:]]
    with PtyPair() as pty:
        bus = open_bus(BusConfig("slcan", pty.paths[0]))
        raw = _raw_end(pty.paths[1])
        try:
            while True:                     # drain python-can's open commands (C, S, O) on the raw side
                time.sleep(0.05)
                try:
                    if not os.read(raw, 4096):
                        break
                except BlockingIOError:
                    break
            os.write(raw, line + b"\r".join(garbage) + b"\r" + line)
            got = []
            deadline = time.monotonic() + 5.0
            while len(got) < 2 and time.monotonic() < deadline:
                msg = bus.recv(0.1)
                if msg is not None:
                    got.append(msg)
            assert [bytes(m.data) for m in got] == [bytes(good.data)] * 2
            assert codec.decode(got[1]).signals["z"] == codec.decode(good).signals["z"]
            assert bus.bad_lines == len(garbage)
        finally:
            os.close(raw)
            bus.shutdown()


def test_a_side_that_stops_reading_overruns_without_blocking_the_other_direction():
    with PtyPair() as pty:
        a, b = _raw_end(pty.paths[0]), _raw_end(pty.paths[1])
        try:
            chunk = b"t12380011223344556677\r" * 200          # 4.4 kB
            sent = 0
            deadline = time.monotonic() + 10.0
            while pty.bytes_dropped[0] == 0 and time.monotonic() < deadline:   # b never reads
                try:
                    sent += os.write(a, chunk)
                except BlockingIOError:
                    time.sleep(0.001)
            assert pty.bytes_dropped[0] > 0 and sent > BUFFER_BYTES
            os.write(b, b"t0010\r")                              # the other way still flows
            deadline = time.monotonic() + 2.0
            back = b""
            while b"t0010\r" not in back and time.monotonic() < deadline:
                try:
                    back += os.read(a, 4096)
                except BlockingIOError:
                    time.sleep(0.01)
            assert b"t0010\r" in back
        finally:
            os.close(a)
            os.close(b)
        t = time.perf_counter()
    assert time.perf_counter() - t < 1.0                          # close() did not hang on the relay


def _read_until(fd: int, want: bytes, timeout_s: float = 2.0) -> bytes:
    got, deadline = b"", time.monotonic() + timeout_s
    while want not in got and time.monotonic() < deadline:
        try:
            got += os.read(fd, 4096)
        except BlockingIOError:
            time.sleep(0.005)
    return got


def _line(msg) -> bytes:
    return f"t{msg.arbitration_id:03X}{msg.dlc}{bytes(msg.data).hex().upper()}\r".encode()


def test_the_adapter_end_forwards_frames_only_while_the_host_has_the_channel_open():
    hb = codec.encode("sma", "HEARTBEAT", 1, state=2, fault_code=0, counter=7, rx_errors=0)
    with PtyPair() as pty:
        adapter = open_bus(BusConfig("slcan", pty.paths[0], slcan_adapter=True))
        host = _raw_end(pty.paths[1])               # the host's side, byte by byte
        try:
            adapter.send(hb)                        # channel closed: nothing on the line, counted
            time.sleep(0.1)
            try:
                assert os.read(host, 4096) == b""   # not even the adapter's own commands: it sends none
            except BlockingIOError:
                pass
            assert adapter.frames_not_forwarded == 1
            os.write(host, _line(hb))               # a frame while closed is refused with a bell
            assert adapter.recv(0.3) is None
            assert _read_until(host, b"\a") == b"\a"
            os.write(host, b"S8\rO\r")              # 1 Mbit/s, open: two acks
            assert adapter.recv(0.3) is None and adapter.channel_open
            assert _read_until(host, b"\r\r") == b"\r\r"
            adapter.send(hb)
            assert _read_until(host, _line(hb)) == _line(hb)
            os.write(host, _line(hb))
            msg = adapter.recv(1.0)
            assert msg is not None and bytes(msg.data) == bytes(hb.data)
            os.write(host, b"C\r")
            assert adapter.recv(0.3) is None and not adapter.channel_open
            _read_until(host, b"\r")
            adapter.send(hb)
            assert adapter.frames_not_forwarded == 2
        finally:
            os.close(host)
            adapter.shutdown()


def test_the_host_end_discards_what_waited_before_it_opened_and_reads_split_and_bulk_lines():
    frames = [codec.encode("tracker", "STATUS", 2, marker=1, valid=1, x=0.001 * i, y=0.0, z=0.5) for i in range(2000)]
    with PtyPair() as pty:
        adapter = _raw_end(pty.paths[1])
        os.write(adapter, _line(frames[0]) * 50)    # stale: in the line before the host is there
        time.sleep(0.1)
        host = open_bus(BusConfig("slcan", pty.paths[0]))
        try:
            assert _read_until(adapter, b"O\r").endswith(b"O\r")    # the host opened the channel
            first = _line(frames[1])
            os.write(adapter, first[:6])            # one line in two pieces
            time.sleep(0.05)
            os.write(adapter, first[6:] + b"\r")    # and an ack, which is not a frame
            msg = host.recv(1.0)
            assert msg is not None and bytes(msg.data) == bytes(frames[1].data)
            blob = b"".join(_line(f) for f in frames[2:])
            sent, deadline = 0, time.monotonic() + 10.0
            while sent < len(blob) and time.monotonic() < deadline:   # ~50 kB at once, as after a stall
                try:
                    sent += os.write(adapter, blob[sent:sent + 4096])
                except BlockingIOError:
                    time.sleep(0.001)
            got, deadline = [], time.monotonic() + 10.0
            while len(got) < len(frames) - 2 and time.monotonic() < deadline:
                m = host.recv(0.2)
                if m is not None:
                    got.append(bytes(m.data))
            assert got == [bytes(f.data) for f in frames[2:]] and host.bad_lines == 0
        finally:
            os.close(adapter)
            host.shutdown()
