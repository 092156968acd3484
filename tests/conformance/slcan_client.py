"""A test client on a board's serial line: a plain python-can slcan bus and cantools on bench.dbc, no vsbench
code.  It plays the host by hand (NMT, host heartbeat, commands, configuration requests, raw bad frames)
and records every frame it receives with its receive time.

    with SlcanClient(tty) as c:
        c.heartbeat(True)                                  # 50 Hz HOST_HEARTBEAT from a thread
        c.send("HOST_NMT", command=1, target_class=0, target_node=255)
        c.wait_for(lambda r: r.name == "SMA0_HEARTBEAT" and r.signals["state"] == 2, timeout_s=1.0)
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Self

import can
import cantools

DBC_PATH = Path(__file__).resolve().parents[2] / "protocol" / "bench.dbc"
_DB = None


def database():
    global _DB
    if _DB is None:
        _DB = cantools.database.load_file(str(DBC_PATH))
    return _DB


@dataclass(frozen=True)
class Rec:
    t: float
    name: str | None
    signals: dict | None


class SlcanClient:
    def __init__(self, tty: str, host_heartbeat_period_s: float = 0.02) -> None:
        self.db = database()
        self._by_id = {m.frame_id: m for m in self.db.messages}
        self.bus = can.Bus(interface="slcan", channel=tty, tty_baudrate=115200, bitrate=1_000_000,
                           sleep_after_open=0)
        self.period = host_heartbeat_period_s
        self._records: list[Rec] = []
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._beat = threading.Event()
        self._send_lock = threading.Lock()
        self.last_beat_t = 0.0
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._beater = threading.Thread(target=self._beats, daemon=True)
        self._reader.start()
        self._beater.start()

    # -- receive ------------------------------------------------------------------------------------------
    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(0.05)
            except (can.CanError, ValueError, IndexError, OSError):
                if self._stop.is_set():
                    return
                continue          # a garbled line on a noisy test: not ours to judge here
            if msg is None:
                continue
            m = self._by_id.get(msg.arbitration_id)
            name, signals = (m.name, None) if m else (None, None)
            if m is not None and len(msg.data) == m.length:
                try:
                    signals = m.decode(bytes(msg.data), decode_choices=False)
                except (ValueError, KeyError, cantools.database.DecodeError):
                    signals = None
            with self._cond:
                self._records.append(Rec(time.time(), name, signals))
                self._cond.notify_all()

    def records(self, name: str | None = None, since: float = 0.0) -> list[Rec]:
        with self._cond:
            recs = list(self._records)
        return [r for r in recs if r.t >= since and (name is None or r.name == name)]

    def wait_for(self, predicate, timeout_s: float, since: float = 0.0) -> Rec | None:
        deadline = time.monotonic() + timeout_s
        seen = 0
        with self._cond:
            while True:
                for r in self._records[seen:]:
                    if r.t >= since and r.signals is not None and predicate(r):
                        return r
                seen = len(self._records)
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.05))

    def latest(self, name: str, timeout_s: float = 1.0, since: float | None = None) -> dict:
        since = time.time() if since is None else since
        r = self.wait_for(lambda r: r.name == name, timeout_s, since)
        assert r is not None, f"no {name} within {timeout_s} s"
        return r.signals

    # -- send ---------------------------------------------------------------------------------------------
    def send(self, name: str, **signals) -> float:
        m = self.db.get_message_by_name(name)
        return self.send_raw(m.frame_id, m.encode(signals, strict=True))

    def send_raw(self, frame_id: int, data: bytes, extended: bool = False, remote: bool = False,
                 dlc: int | None = None) -> float:
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=extended, is_remote_frame=remote,
                          dlc=len(data) if dlc is None else dlc)
        with self._send_lock:
            t = time.time()          # before the write: an answer may be recorded before send() returns
            self.bus.send(msg)
        return t

    def write_line(self, text: bytes) -> None:
        """Raw bytes on the line (garbled lines)."""
        with self._send_lock:
            self.bus.serialPortOrig.write(text)

    def nmt(self, command: str, target_class: int = 0, target_node: int = 255) -> float:
        codes = {"START": 1, "STOP": 2, "PREOP": 3, "RESET": 4, "CLEAR_FAULT": 5}
        return self.send("HOST_NMT", command=codes[command], target_class=target_class, target_node=target_node)

    def heartbeat(self, on: bool) -> None:
        if on:
            self._beat.set()
        else:
            self._beat.clear()
            time.sleep(self.period)       # a beat being sent now is the last one (last_beat_t)

    def _beats(self) -> None:
        counter = 0
        while not self._stop.is_set():
            if self._beat.wait(0.05) and not self._stop.is_set():
                self.last_beat_t = self.send("HOST_HEARTBEAT", state=2, counter=counter)
                counter = (counter + 1) & 0xFF
                time.sleep(self.period)

    def close(self) -> None:
        self._stop.set()
        self._beat.set()
        self._beater.join(2)
        self._reader.join(2)
        self.bus.shutdown()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
