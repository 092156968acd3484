"""The in-process bus between the host and the embedded simulator: two endpoints on shared queues.

    sim_bus, host_bus = link_pair("vsbench-embedded-123")
    Simulator(bench, sim_bus, clock); HostNode(bench, host_bus, clock, ...)

What python-can's ``virtual`` interface does for the same pair, without its per-frame ``deepcopy`` (about
15 us a frame here; the embedded main job moves 100,000 frames): a frame sent on one end arrives on the
other as a new ``can.Message`` with the same fields (slot by slot, the payload shared: senders never change
a frame after sending it), marked ``is_rx`` and stamped with the wall clock unless the sender's ``preserve_timestamps``
is set, as python-can does.  A sender's own frames are not echoed back.  A sender that lets go of its frames
(the simulator, whose queued frames are built for one send) may ``hand_over`` a list of them instead: the
frame objects themselves arrive, with the fields ``send`` gives its copy, and no second object is made.
"""
from __future__ import annotations

import threading
import time
from collections import deque

import can

_new_message = can.Message.__new__


class LinkEndpoint:
    """One end of a :func:`link_pair`; the python-can bus methods the host and the simulator use."""

    def __init__(self, channel: str, inbox: deque, outbox: deque, ready: threading.Condition) -> None:
        self.channel_info = self.channel = channel
        self.preserve_timestamps = False
        self._inbox, self._outbox, self._ready = inbox, outbox, ready
        self.peer: LinkEndpoint | None = None
        self._closed = False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._closed:
            raise can.CanOperationError(f"link {self.channel}: endpoint is shut down")
        c = _new_message(can.Message)
        c.timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        c.arbitration_id = msg.arbitration_id
        c.is_extended_id = msg.is_extended_id
        c.is_remote_frame = msg.is_remote_frame
        c.is_error_frame = msg.is_error_frame
        c.channel = self.channel
        c.dlc = msg.dlc
        c.data = msg.data
        c.is_fd = msg.is_fd
        c.is_rx = True
        c.bitrate_switch = msg.bitrate_switch
        c.error_state_indicator = msg.error_state_indicator
        self._outbox.append(c)
        if self.peer._waiting:
            with self._ready:
                self._ready.notify_all()

    def hand_over(self, frames: list) -> None:
        """``send`` of each of ``frames`` (in order) that its sender will not touch again: the frames
        themselves go to the peer, marked ``is_rx``, on this channel, stamped as ``send`` stamps its copy
        (every other field as it is)."""
        if self._closed:
            raise can.CanOperationError(f"link {self.channel}: endpoint is shut down")
        channel = self.channel
        now = None if self.preserve_timestamps else time.time()
        for msg in frames:
            if now is not None:
                msg.timestamp = now
            msg.channel = channel
            msg.is_rx = True
        self._outbox.extend(frames)
        if self.peer._waiting:
            with self._ready:
                self._ready.notify_all()

    _waiting = 0

    def recv(self, timeout: float | None = None) -> can.Message | None:
        inbox = self._inbox
        if inbox:
            return inbox.popleft()
        if timeout is not None and timeout <= 0:
            return None
        end = None if timeout is None else time.monotonic() + timeout
        with self._ready:
            self._waiting += 1
            try:
                while not inbox:
                    left = None if end is None else end - time.monotonic()
                    if left is not None and left <= 0:
                        return None
                    self._ready.wait(left)
            finally:
                self._waiting -= 1
        return inbox.popleft()

    def shutdown(self) -> None:
        self._closed = True

    def __enter__(self) -> "LinkEndpoint":
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()


def link_pair(channel: str = "link") -> tuple[LinkEndpoint, LinkEndpoint]:
    """Two connected endpoints (e.g. simulator's, host's)."""
    a_to_b: deque = deque()
    b_to_a: deque = deque()
    ready = threading.Condition()
    a = LinkEndpoint(channel, b_to_a, a_to_b, ready)
    b = LinkEndpoint(channel, a_to_b, b_to_a, ready)
    a.peer, b.peer = b, a
    return a, b
