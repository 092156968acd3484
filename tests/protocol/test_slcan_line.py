"""The serial link as it really behaves: garbled lines are dropped and counted, and a side that stops reading
overruns instead of blocking the other direction (both seen in CI as a host abort and a simulator that
could not be stopped)."""
from __future__ import annotations

import os
import time

from protocol.codec import get_codec
from protocol.pty_pair import BUFFER_BYTES, PtyPair
from protocol.transport import BusConfig, open_bus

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
