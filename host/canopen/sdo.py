"""A CANopen SDO client that never waits: expedited transfers queued per node, advanced by the host's clock.

``canopen.sdo.SdoClient`` blocks in ``queue.get(timeout=...)`` for every response, on the wall clock and in
the calling thread.  On the embedded simulator that wait would stall the very clock that lets the device
answer, and in real time it would stop the control cycle for every transfer.  This client keeps the
library's protocol constants (command specifiers, the ``<BHB`` header, abort codes and their texts from
``canopen.sdo``) and the object dictionary's encoders, but turns the transfer into a state machine:
``request`` queues, ``service(now)`` (called by the host node on every poll) sends the next request or a
retry when its response is overdue, ``on_response`` consumes the server's answer.  Nothing sleeps: on the
simulated clock a transfer costs a couple of simulator ticks, in real time it costs no cycle at all.

Every object the host writes or reads is at most 4 bytes, so only expedited transfers are needed.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from canopen.sdo import constants as C
from canopen.sdo.exceptions import SdoAbortedError

# Assumed, as the project's CONFIG_REQ at arming: a drive answers in ~1 ms, but a loaded PC or a simulator
# process that stalls can take a few hundred; 0.25 s per attempt and 8 attempts (2 s) before a node fails.
DEFAULT_TIMEOUT_S = 0.25
DEFAULT_RETRIES = 7          # a lost request or response (5 % frame loss) is sent again, 8 attempts in all


@dataclass
class SdoTransfer:
    """One expedited download (``data`` set) or upload (``data`` None) of (index, subindex)."""

    index: int
    subindex: int
    data: bytes | None
    what: str = ""
    attempts: int = 0
    done: bool = False
    error: str | None = None
    result: bytes | None = None        # upload: the value's bytes

    @property
    def finished(self) -> bool:
        return self.done or self.error is not None

    def describe(self) -> str:
        value = f" = 0x{int.from_bytes(self.data, 'little'):X} ({len(self.data)} B)" if self.data is not None else ""
        return f"0x{self.index:04X}:{self.subindex}{value} {self.what}".rstrip()


def download_frame(t: SdoTransfer) -> bytes:
    n = len(t.data)
    if not 1 <= n <= 4:
        raise ValueError(f"SDO 0x{t.index:04X}:{t.subindex}: {n} bytes does not fit an expedited transfer")
    cs = C.REQUEST_DOWNLOAD | C.EXPEDITED | C.SIZE_SPECIFIED | ((4 - n) << 2)
    return C.SDO_STRUCT.pack(cs, t.index, t.subindex) + bytes(t.data).ljust(4, b"\0")


def upload_frame(t: SdoTransfer) -> bytes:
    return C.SDO_STRUCT.pack(C.REQUEST_UPLOAD, t.index, t.subindex) + bytes(4)


def abort_text(code: int) -> str:
    return str(SdoAbortedError(code))


class ClockedSdoClient:
    """The host's SDO client of one node (requests on 0x600 + id, answers on 0x580 + id), one transfer at a time."""

    def __init__(self, node_id: int, send: Callable[[int, bytes], None], *, timeout_s: float = DEFAULT_TIMEOUT_S,
                 retries: int = DEFAULT_RETRIES) -> None:
        self.node_id = node_id
        self._send = send
        self.timeout_s = timeout_s
        self.retries = retries
        self.queue: list[SdoTransfer] = []
        self.current: SdoTransfer | None = None
        self.deadline = 0.0
        self.completed: list[SdoTransfer] = []
        self.failed: SdoTransfer | None = None
        self.retried = 0

    @property
    def idle(self) -> bool:
        return self.current is None and not self.queue

    def request(self, transfer: SdoTransfer) -> SdoTransfer:
        """Queue a transfer (returned, to poll ``finished``); nothing is sent after a failed one."""
        if self.failed is not None:
            transfer.error = f"not sent: an earlier SDO failed ({self.failed.error})"
        else:
            self.queue.append(transfer)
        return transfer

    def service(self, now: float) -> None:
        """Send the next request, or the current one again when its answer is overdue (fails after the retries)."""
        t = self.current
        if t is not None and now >= self.deadline:
            if t.attempts > self.retries:
                self._fail(t, f"no SDO response within {self.timeout_s:g} s ({t.attempts} attempts)")
                return
            self.retried += 1
            self._transmit(t, now)
            return
        if t is None and self.queue:
            self.current = self.queue.pop(0)
            self._transmit(self.current, now)

    def _transmit(self, t: SdoTransfer, now: float) -> None:
        t.attempts += 1
        self.deadline = now + self.timeout_s
        self._send(0x600 + self.node_id, download_frame(t) if t.data is not None else upload_frame(t))

    def on_response(self, data: bytes, now: float) -> None:
        """A frame from the server (0x580 + id)."""
        t = self.current
        if t is None or len(data) < 8:
            return
        cs, index, sub = C.SDO_STRUCT.unpack_from(bytes(data))
        if (index, sub) != (t.index, t.subindex):
            return                      # a late answer to an earlier transfer
        if cs == C.RESPONSE_ABORTED:
            self._fail(t, f"SDO abort: {abort_text(int.from_bytes(bytes(data[4:8]), 'little'))}")
            return
        if t.data is not None and cs == C.RESPONSE_DOWNLOAD:
            t.done = True
        elif t.data is None and cs & 0xE0 == C.RESPONSE_UPLOAD and cs & C.EXPEDITED:
            n = 4 - ((cs >> 2) & 0x3) if cs & C.SIZE_SPECIFIED else 4
            t.result = bytes(data[4:4 + n])
            t.done = True
        else:
            return
        self.completed.append(t)
        self.current = None
        self.service(now)               # the next one goes out at once

    def _fail(self, t: SdoTransfer, why: str) -> None:
        t.error = why
        self.failed = t
        self.current = None
        for rest in self.queue:
            rest.error = f"not sent: {t.describe()} failed"
        self.queue.clear()
