"""python-can's slcan bus, hardened for a real serial line, and the adapter end of that line.

A serial link loses and corrupts bytes (noise, a UART overrun, the half line already in the adapter's buffer
when the port opens).  python-can's ``slcanBus`` parses each ``\\r``-terminated line with ``int(.., 16)`` /
``bytearray.fromhex`` and lets the ``ValueError``/``IndexError`` of a garbled line escape from ``recv()``,
which would abort a run over one bad line, and passes a line with data digits missing as a frame shorter
than its DLC.  ``TolerantSlcanBus`` drops both, counts them in ``bad_lines`` (readers add it to their
malformed-frame counts) and goes on with the next line.

It also reads the line in bulk (python-can reads one byte per system call, which on a busy bench, about
1,000 frames/s and 25 kB/s, leaves the host barely faster than the traffic, so a backlog never drains) and
writes without ``tcdrain`` after every frame.  On opening the channel the host discards what is already
waiting in its input: stale bytes from before it was there.

``adapter=True`` makes this end the USB-CAN adapter instead of the host, as the simulator is: it sends no
commands of its own, answers the host's (``\\r`` ok, ``\\a`` refused) and, like a Lawicel/CANable adapter,
forwards CAN frames to the line only while the host has the channel open (``O`` or ``L`` .. ``C``).  Frames
the devices send while it is closed are counted in ``frames_not_forwarded``; frames the host sends while
it is closed are refused.
"""
from __future__ import annotations

import re
import select
from collections import deque

from can.exceptions import error_check
from can.interfaces.slcan import slcanBus

MAX_BAD_LINES_PER_CALL = 64     # bound the work of one recv() on a line that is all noise
MAX_LINE_BYTES = 64             # longest valid classic-CAN line is 27 bytes (T + 8 + 1 + 16 + \r)
FRAME_LINE_STARTS = "tTrR"
OK, REFUSED = b"\r", b"\a"
_LINE = re.compile(rb"[^\r\a]*[\r\a]")          # one line, with its terminator


class TolerantSlcanBus(slcanBus):
    """``slcanBus`` that reads in bulk and skips (and counts) lines that do not parse; optionally the adapter."""

    def __init__(self, *args, adapter: bool = False, **kwargs) -> None:
        self.bad_lines = 0
        self._bad_lines_taken = 0
        self.adapter = adapter
        self.channel_open = not adapter
        self.frames_not_forwarded = 0
        self._lines: deque[str] = deque()
        self._partial = bytearray()
        super().__init__(*args, **kwargs)

    def take_bad_lines(self) -> int:
        """Lines dropped since the last call."""
        new, self._bad_lines_taken = self.bad_lines - self._bad_lines_taken, self.bad_lines
        return new

    # -- commands: the host sends them, the adapter obeys them ------------------------------------------------
    def open(self) -> None:
        if self.adapter:
            return
        with error_check("Could not flush"):
            self.serialPortOrig.reset_input_buffer()   # what is waiting predates us
        self._lines.clear()
        self._partial.clear()
        super().open()

    def close(self) -> None:
        if not self.adapter:
            super().close()

    def set_bitrate(self, bitrate: int, data_bitrate: int | None = None) -> None:
        if self.adapter:
            if bitrate not in self._BITRATES:
                raise ValueError(f"bitrate {bitrate}: not one of {', '.join(map(str, self._BITRATES))}")
            return
        super().set_bitrate(bitrate, data_bitrate)

    def _command(self, line: str) -> None:
        """The adapter's answer to one command line from the host."""
        cmd = line[:1]
        if cmd == "\r":                           # an empty command (python-can sends one): no answer
            return
        if cmd in ("O", "L", "C"):
            self.channel_open = cmd != "C"
        elif cmd not in ("S", "s"):
            self._raw_write(REFUSED)
            return
        self._raw_write(OK)

    # -- the line --------------------------------------------------------------------------------------------
    def _raw_write(self, data: bytes) -> None:
        with error_check("Could not write to serial device"):
            self.serialPortOrig.write(data)

    def _write(self, string: str) -> None:
        self._raw_write(string.encode() + self.LINE_TERMINATOR)   # no tcdrain per frame: the kernel queues it

    def send(self, msg, timeout=None) -> None:
        if self.adapter and not self.channel_open:
            self._pump(0.0)                        # an adapter reads its input on its own: an O may be there
            if not self.channel_open:
                self.frames_not_forwarded += 1
                return
        super().send(msg, timeout)

    def _pump(self, timeout: float | None) -> None:
        """Read what the line has (waiting up to ``timeout`` s, ``None`` for ever, for the first byte) into lines."""
        port = self.serialPortOrig
        with error_check("Could not read from serial device"):
            if timeout is None or timeout > 0.0:
                select.select([port.fileno()], [], [], timeout)
            waiting = port.in_waiting
            chunk = port.read(waiting) if waiting else b""
        if not chunk:
            return
        self._partial += chunk
        end = 0
        for match in _LINE.finditer(self._partial):
            self._take_line(match.group())
            end = match.end()
        del self._partial[:end]
        if len(self._partial) > MAX_LINE_BYTES:    # noise with no terminator: drop it, count one bad line
            self._partial.clear()
            self.bad_lines += 1

    def _take_line(self, raw: bytes) -> None:
        line = raw.decode("ascii", errors="replace")
        first = line[0]
        if first in FRAME_LINE_STARTS:
            if self.adapter and not self.channel_open:
                self._raw_write(REFUSED)           # a closed adapter does not transmit
                return
            self._lines.append(line)
        elif self.adapter:
            self._command(line)
        elif first not in ("\r", "\a"):          # the host ignores acks; anything else is not a frame
            self._lines.append(line)               # (parsed, and counted as bad if it is garbage)

    def _read(self, timeout: float | None) -> str | None:
        if not self._lines:
            self._pump(timeout)
        return self._lines.popleft() if self._lines else None

    def _recv_internal(self, timeout):
        for _ in range(MAX_BAD_LINES_PER_CALL):
            try:
                msg, filtered = super()._recv_internal(timeout)
            except (ValueError, IndexError):
                msg, filtered = _BAD, False
            if msg is _BAD or (msg is not None and not msg.is_remote_frame and len(msg.data) != msg.dlc):
                self.bad_lines += 1            # unparsable, or fewer data digits than its DLC says
                timeout = 0.0                  # the next line, if one is already waiting
                continue
            return msg, filtered
        return None, False


_BAD = object()
