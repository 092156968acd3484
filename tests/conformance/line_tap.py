"""An independent witness on a serial line: sits between a board's tty and a new pseudo-terminal for the
host, relays every byte both ways, and decodes the slcan frame lines of each direction itself (cantools on
bench.dbc, no vsbench code), so that it can testify about the board after the host is killed.

    with LineTap() as tap:
        host_tty = tap.host_path                      # give this to the host (it may start first)
        tap.attach(board_tty)                         # what the host sent meanwhile is delivered now
        tap.wait_for("board", lambda r: r.name == "SMA0_STATUS", timeout_s=2)
        tap.last("host").t                            # when the host last sent a frame
"""
from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty
from dataclasses import dataclass
from typing import Self

from slcan_client import database


@dataclass(frozen=True)
class LineRecord:
    t: float
    name: str | None
    signals: dict | None


class LineTap:
    def __init__(self) -> None:
        self.db = database()
        self._by_id = {m.frame_id: m for m in self.db.messages}
        self.board: int | None = None
        self._held = bytearray()           # host bytes before the board is attached
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave, termios.TCSANOW)
        self.host_path = os.ttyname(self._slave)
        self._records: dict[str, list[LineRecord]] = {"board": [], "host": []}
        self._partial = {"board": b"", "host": b""}
        self._cond = threading.Condition()
        self._stop_r, self._stop_w = os.pipe()
        self._thread = threading.Thread(target=self._relay, daemon=True)
        self._thread.start()

    def attach(self, board_tty: str) -> None:
        fd = os.open(board_tty, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd, termios.TCSANOW)
        with self._cond:
            os.write(fd, bytes(self._held))
            self._held.clear()
            self.board = fd

    def _relay(self) -> None:
        while True:
            fds = [self.master, self._stop_r] + ([self.board] if self.board is not None else [])
            ready, _, _ = select.select(fds, [], [], 0.05)
            if self._stop_r in ready:
                return
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:          # the host's end closed (killed): keep listening to the board
                    time.sleep(0.005)
                    continue
                direction = "host" if fd == self.master else "board"
                with self._cond:
                    if direction == "host" and self.board is None:
                        self._held += data
                    else:
                        try:
                            os.write(self.master if direction == "board" else self.board, data)
                        except OSError:
                            pass
                self._parse(direction, data, time.time())

    def _parse(self, direction: str, data: bytes, t: float) -> None:
        buf = self._partial[direction] + data
        lines = buf.replace(b"\a", b"\r").split(b"\r")
        self._partial[direction] = lines.pop()
        recs = []
        for line in lines:
            if line[:1] != b"t" or len(line) < 5:
                continue
            try:
                fid, dlc = int(line[1:4], 16), int(line[4:5])
                payload = bytes.fromhex(line[5:5 + 2 * dlc].decode())
            except ValueError:
                continue
            m = self._by_id.get(fid)
            signals = None
            if m is not None and len(payload) == m.length:
                try:
                    signals = m.decode(payload, decode_choices=False)
                except (ValueError, KeyError):
                    signals = None
            recs.append(LineRecord(t, m.name if m else None, signals))
        if recs:
            with self._cond:
                self._records[direction].extend(recs)
                self._cond.notify_all()

    def records(self, direction: str, name: str | None = None, since: float = 0.0) -> list[LineRecord]:
        with self._cond:
            recs = list(self._records[direction])
        return [r for r in recs if r.t >= since and (name is None or r.name == name)]

    def last(self, direction: str) -> LineRecord | None:
        with self._cond:
            recs = self._records[direction]
            return recs[-1] if recs else None

    def wait_for(self, direction: str, predicate, timeout_s: float, since: float = 0.0) -> LineRecord | None:
        deadline = time.monotonic() + timeout_s
        seen = 0
        with self._cond:
            while True:
                recs = self._records[direction]
                for r in recs[seen:]:
                    if r.t >= since and r.signals is not None and predicate(r):
                        return r
                seen = len(recs)
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.05))

    def close(self) -> None:
        os.write(self._stop_w, b"x")
        self._thread.join(2)
        for fd in (self.board, self.master, self._slave, self._stop_r, self._stop_w):
            if fd is None:
                continue
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
