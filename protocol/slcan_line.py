"""python-can's slcan bus, hardened for a real serial line.

A serial link loses and corrupts bytes (noise, a UART overrun, the half line already in the adapter's buffer
when the port opens).  python-can's ``slcanBus`` parses each ``\\r``-terminated line with ``int(.., 16)`` /
``bytearray.fromhex`` and lets the ``ValueError``/``IndexError`` of a garbled line escape from ``recv()``,
which would abort a run over one bad line, and passes a line with data digits missing as a frame shorter
than its DLC.  ``TolerantSlcanBus`` drops both, counts them in ``bad_lines`` (readers add it to their
malformed-frame counts) and goes on with the next line.
"""
from __future__ import annotations

from can.interfaces.slcan import slcanBus

MAX_BAD_LINES_PER_CALL = 64   # bound the work of one recv() on a line that is all noise


class TolerantSlcanBus(slcanBus):
    """``slcanBus`` whose ``recv`` skips (and counts) lines that do not parse."""

    def __init__(self, *args, **kwargs) -> None:
        self.bad_lines = 0
        self._bad_lines_taken = 0
        super().__init__(*args, **kwargs)

    def take_bad_lines(self) -> int:
        """Lines dropped since the last call."""
        new, self._bad_lines_taken = self.bad_lines - self._bad_lines_taken, self.bad_lines
        return new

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

