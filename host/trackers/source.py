"""What every host-side tracker source delivers: timestamped frames of rigid-body poses and markers.

    src = make_source(bench, entry, clock)   # natnet | ndi | qtm (host.trackers.__init__)
    src.open(now); frames = src.poll(now); src.close()

A :class:`Frame` carries the exposure time on the host's clock (arrival minus the latency the tracker
reports), so tracker samples and the bus log (``frames.blf``, stamped with the same clock) line up.
Positions are in the tracker's own frame, m; the proxy applies the registration.
"""
from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BodySample:
    position: np.ndarray                  # (3,) m, tracker frame
    quaternion: tuple[float, float, float, float]   # qx, qy, qz, qw
    valid: bool


@dataclass(frozen=True)
class Frame:
    t: float                              # exposure, host clock, s
    arrival_t: float                      # when the host read it, host clock, s
    number: int                           # the tracker's frame counter
    bodies: dict[int, BodySample] = field(default_factory=dict)
    markers: dict[int, np.ndarray] = field(default_factory=dict)   # body id -> (K, 3) labeled markers, m
    tracker_t: float | None = None        # the tracker's own timestamp of the frame, s (its clock, not ours)

    @property
    def latency_s(self) -> float:
        return self.arrival_t - self.t


class TrackerSource(ABC):
    """Base of the sources: ``poll`` returns the frames received since the last call, oldest first."""

    driver = ""

    def open(self, now: float) -> None:
        """Connect (or start connecting: a source retries until its tracker answers)."""

    @abstractmethod
    def poll(self, now: float) -> list[Frame]:
        """The frames received since the last call, oldest first."""

    def close(self) -> None:
        """Release sockets, serial ports, threads."""

    def describe(self) -> dict:
        return {"driver": self.driver}


class ThreadedSource(TrackerSource):
    """A source whose vendor library blocks: a worker thread (``_run``) reads the tracker and queues frames
    stamped on the host clock; :meth:`poll` hands them over.  An error ends the thread and is kept in
    :attr:`error`; the proxy's stale-stream supervision reports the silence.  There is no worker in an
    embedded run (one process on a simulated clock): ``open`` then only records why."""

    embedded_refusal = "no tracker"       # what an embedded run lacks, for the error text
    queue_frames = 1000

    def __init__(self, config, clock) -> None:
        self.config, self.clock = config, clock
        self._queue: deque = deque(maxlen=self.queue_frames)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: str | None = None
        self.frames = 0

    def thread_name(self) -> str:
        return f"vsbench-{self.driver}"

    def open(self, now: float) -> None:
        if not self.clock.is_real_time:
            self.error = (f"{self.driver}: {self.embedded_refusal} in an embedded run (one process, simulated "
                          f"clock); run the host against vsbench sim (--interface) or use a natnet tracker")
            return
        self._thread = threading.Thread(target=self._run, name=self.thread_name(), daemon=True)
        self._thread.start()

    @abstractmethod
    def _run(self) -> None:
        """The worker: read the tracker until ``self._stop`` is set, appending frames to ``self._queue``."""

    def poll(self, now: float) -> list[Frame]:
        out = []
        while self._queue:
            out.append(self._queue.popleft())
        self.frames += len(out)
        return out

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
