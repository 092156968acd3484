"""What every host-side tracker source delivers: timestamped frames of rigid-body poses and markers.

    src = make_source(bench, entry, clock)   # natnet | ndi | qtm (host.trackers.__init__)
    src.open(now); frames = src.poll(now); src.close()

A :class:`Frame` carries the exposure time on the host's clock (arrival minus the latency the tracker
reports), so tracker samples and the bus log (``frames.blf``, stamped with the same clock) line up.
Positions are in the tracker's own frame, m; the proxy applies the registration.
"""
from __future__ import annotations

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


class TrackerSource:
    """Base of the sources: ``poll`` returns the frames received since the last call, oldest first."""

    driver = ""

    def open(self, now: float) -> None:
        """Connect (or start connecting: a source retries until its tracker answers)."""

    def poll(self, now: float) -> list[Frame]:
        raise NotImplementedError

    def close(self) -> None:
        """Release sockets, serial ports, threads."""

    def describe(self) -> dict:
        return {"driver": self.driver}
