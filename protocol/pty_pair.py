"""A serial link on one machine: two pseudo-terminals joined by a relay thread.

``PtyPair().paths`` gives two ``/dev/pts/N`` paths; whatever is written to one is read from the other,
so a host-side ``slcan`` bus and a simulated serial controller (also an ``slcan`` bus) can talk exactly as
over a USB-serial cable.  Bytes relayed each way are counted.  Like a UART whose receiver is not read, a
side that stops reading overruns: the relay holds up to ``BUFFER_BYTES`` for it and drops the rest (counted
in ``bytes_dropped``), never blocking, so the other direction keeps flowing and a process can always stop.
"""
from __future__ import annotations

import os
import select
import termios
import threading
import tty

# Bytes the "adapter" holds for a side that is not reading (about 2.5 s of a busy bench's traffic); beyond
# that it overruns and drops, as a USB-serial CAN adapter does.
BUFFER_BYTES = 64 * 1024


class PtyPair:
    def __init__(self) -> None:
        self._m1, s1 = os.openpty()
        self._m2, s2 = os.openpty()
        for fd in (s1, s2, self._m1, self._m2):
            tty.setraw(fd, termios.TCSANOW)
        self.paths = (os.ttyname(s1), os.ttyname(s2))
        self._slaves = (s1, s2)  # kept open so the masters never see EOF while a peer reopens
        self.bytes_relayed = [0, 0]
        self.bytes_dropped = [0, 0]
        for fd in (self._m1, self._m2):
            os.set_blocking(fd, False)
        self._stop_r, self._stop_w = os.pipe()
        self._thread = threading.Thread(target=self._relay, name="pty-relay", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        peers = {self._m1: (self._m2, 0), self._m2: (self._m1, 1)}     # source -> (destination, direction)
        pending = {self._m1: bytearray(), self._m2: bytearray()}        # destination -> bytes not yet taken
        direction = {dst: idx for dst, idx in peers.values()}          # destination -> direction
        while True:
            writable = [fd for fd, buf in pending.items() if buf]
            try:
                ready, can_write, _ = select.select([self._m1, self._m2, self._stop_r], writable, [])
            except OSError:            # closed under us
                return
            if self._stop_r in ready:
                return
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:        # nothing after all (non-blocking), or the peer side closed
                    continue
                dst, idx = peers[fd]
                room = max(0, BUFFER_BYTES - len(pending[dst]))
                pending[dst] += data[:room]
                self.bytes_dropped[idx] += max(0, len(data) - room)
            for fd in can_write:
                try:
                    n = os.write(fd, pending[fd])
                except BlockingIOError:
                    continue
                except OSError:
                    return
                del pending[fd][:n]
                self.bytes_relayed[direction[fd]] += n

    def close(self) -> None:
        os.write(self._stop_w, b"x")
        self._thread.join(timeout=2)
        for fd in (self._m1, self._m2, *self._slaves, self._stop_r, self._stop_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> "PtyPair":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
