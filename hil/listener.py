"""An independent listener: plain python-can + cantools on the bench DBC, no vsbench code.

It is the witness of the HIL scenarios (a host that was SIGKILLed cannot testify about itself):

    with Listener("udp_multicast", group, port) as ear:
        ...
        ear.wait_for(lambda r: r.name == "SMA0_STATUS" and r.signals["current"] == 0, timeout_s=1)
        ear.records("HOST_HEARTBEAT")[-1].t      # kernel receive time, time.time() epoch (s)

Every frame is kept (``Record``: receive time, id, dlc, data, decoded name + signals or the decode error).
It refuses any udp_multicast group outside ``ff11::/16`` by itself (it does not trust the caller's config).
"""
from __future__ import annotations

import ipaddress
import threading
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import can
import cantools

DBC_PATH = Path(__file__).resolve().parents[1] / "protocol" / "bench.dbc"
_LOCAL = ipaddress.ip_network("ff11::/16")


@dataclass(frozen=True)
class Record:
    t: float                  # receive time (s, time.time() epoch; kernel timestamp where available)
    arbitration_id: int
    dlc: int
    data: bytes
    is_extended: bool
    name: str | None          # DBC message name, None when the id is unknown
    signals: dict | None      # decoded (scaled, raw enum ints), None when undecodable
    error: str | None         # why it did not decode


@lru_cache(maxsize=4)
def _parsed_dbc(path: str):
    """The DBC parsed by plain cantools, once per process (0.85 s each time otherwise; listeners are read-only)."""
    return cantools.database.load_file(path)


class Listener:
    """Receives everything on a bus in a thread until ``close``; ``records(name)`` filters by message name."""

    def __init__(self, interface: str, channel: str, port: int = 43113, dbc_path: Path = DBC_PATH) -> None:
        if interface == "udp_multicast":
            addr = ipaddress.ip_address(channel)
            if addr.version != 6 or addr not in _LOCAL:
                raise ValueError(f"listener: refusing udp_multicast group {channel} (only ff11::/16 stays local)")
            self.bus = can.Bus(interface="udp_multicast", channel=channel, port=port, hop_limit=1, fd=False)
            _enlarge_receive_buffer(self.bus)
        elif interface == "socketcan":
            self.bus = can.Bus(interface="socketcan", channel=channel)
        elif interface == "virtual":
            self.bus = can.Bus(interface="virtual", channel=channel)
        else:
            raise ValueError(f"listener: cannot listen on {interface!r} (a serial line has no third party)")
        self.db = _parsed_dbc(str(dbc_path))
        self._by_id = {m.frame_id: m for m in self.db.messages}
        self._records: list[Record] = []
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hil-listener", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(0.05)
            except Exception:  # bus shut down under us
                if self._stop.is_set():
                    return
                raise
            if msg is None:
                continue
            rec = self._record(msg)
            with self._cond:
                self._records.append(rec)
                self._cond.notify_all()

    def _record(self, msg: can.Message) -> Record:
        t = msg.timestamp or time.time()
        data = bytes(msg.data)
        m = None if msg.is_extended_id else self._by_id.get(msg.arbitration_id)
        if m is None:
            return Record(t, msg.arbitration_id, msg.dlc, data, msg.is_extended_id, None, None, "unknown id")
        if msg.is_remote_frame or len(data) != m.length:
            return Record(t, msg.arbitration_id, msg.dlc, data, False, m.name, None, f"dlc {len(data)} != {m.length}")
        try:
            signals = m.decode(data, decode_choices=False, scaling=True)
        except Exception as exc:  # cantools raises several types
            return Record(t, msg.arbitration_id, msg.dlc, data, False, m.name, None, str(exc))
        return Record(t, msg.arbitration_id, msg.dlc, data, False, m.name, signals, None)

    # -- queries -----------------------------------------------------------------------------
    def records(self, name: str | None = None, since: float | None = None) -> list[Record]:
        with self._cond:
            recs = list(self._records)
        return [r for r in recs if (name is None or r.name == name) and (since is None or r.t >= since)]

    def count(self) -> int:
        with self._cond:
            return len(self._records)

    def wait_for(self, predicate, timeout_s: float, since: float | None = None) -> Record | None:
        """The first record (at or after ``since``) satisfying ``predicate``, or None after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        seen = 0
        with self._cond:
            while True:
                recs = self._records
                for r in recs[seen:]:
                    if (since is None or r.t >= since) and predicate(r):
                        return r
                seen = len(recs)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(min(remaining, 0.05))

    def wait_quiet(self, quiet_s: float, timeout_s: float) -> bool:
        """Wait until nothing has arrived for ``quiet_s`` (True) or ``timeout_s`` passed (False)."""
        deadline = time.monotonic() + timeout_s
        last_n, last_change = self.count(), time.monotonic()
        while time.monotonic() < deadline:
            time.sleep(min(0.02, quiet_s / 4))
            n = self.count()
            if n != last_n:
                last_n, last_change = n, time.monotonic()
            elif time.monotonic() - last_change >= quiet_s:
                return True
        return False

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.bus.shutdown()

    def __enter__(self) -> "Listener":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


RECEIVE_BUFFER_BYTES = 16 * 1024 * 1024


def _enlarge_receive_buffer(bus) -> None:
    """A witness must not lose frames when its thread is starved: ask the kernel for a 16 MiB socket buffer
    (SO_RCVBUFFORCE where permitted, else SO_RCVBUF up to rmem_max; ~256 datagrams by default)."""
    import socket

    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return
    for opt in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
        if opt is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, RECEIVE_BUFFER_BYTES)
            return
        except OSError:
            continue


def node_of(name: str) -> tuple[str, int, str] | None:
    """("SMA", 0, "STATUS") from "SMA0_STATUS"; None for HOST_* or unknown shapes."""
    if name is None or name.startswith("HOST_"):
        return None
    head, _, kind = name.partition("_")
    i = len(head)
    while i > 0 and head[i - 1].isdigit():
        i -= 1
    if i == len(head):
        return None
    return head[:i], int(head[i:]), kind
