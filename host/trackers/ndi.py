"""NDI Aurora / Polaris on USB serial through scikit-surgerynditracker, as a host-side tracker source.

A worker thread opens the tracker (``NDITracker``: an Aurora when the entry lists no ``tool_roms``, a Polaris
with them), starts tracking and calls ``get_frame()`` once per frame period; each frame is stamped with the
host clock when its reply arrived (NDI reports no latency; its frame counter runs at the tracker's own
rate) and queued for :meth:`poll`.  Tools are numbered in the library's port-handle order from 1: tool 1 is
``tip_body``'s default.  NDI reports millimetres and quaternions (qw, qx, qy, qz); frames carry metres and
(qx, qy, qz, qw).  A tool reported MISSING or DISABLED is an invalid body.  A serial error ends the thread
and is kept in :attr:`error`; the proxy's stale-stream supervision reports the loss.
"""
from __future__ import annotations

import numpy as np

from host.trackers.source import BodySample, Frame, ThreadedSource

MM = 1e-3


def frame_from_ndi(reply, arrival_t: float) -> Frame:
    """A :class:`Frame` from one ``NDITracker.get_frame()`` reply (``use quaternions`` on)."""
    _handles, _stamps, numbers, tracking, _quality = reply
    bodies = {}
    for i, row in enumerate(tracking):
        r = np.asarray(row, float).reshape(-1)
        if r.size != 7:
            raise ValueError(f"NDI tool {i + 1}: expected 7 values (qw qx qy qz x y z), got {r.size}")
        valid = bool(np.all(np.isfinite(r)))
        bodies[i + 1] = BodySample(r[4:7] * MM if valid else np.full(3, np.nan),
                                   (float(r[1]), float(r[2]), float(r[3]), float(r[0])), valid)
    number = int(numbers[0]) if len(numbers) and np.isfinite(numbers[0]) else 0
    return Frame(arrival_t, arrival_t, number, bodies)


class NdiSource(ThreadedSource):
    driver = "ndi"
    embedded_refusal = "no serial line"

    def __init__(self, config, clock, tracker_factory=None) -> None:
        """``tracker_factory(settings) -> tracker`` (default: sksurgerynditracker's NDITracker)."""
        super().__init__(config, clock)
        self._factory = tracker_factory

    def settings(self) -> dict:
        cfg = self.config
        kind = "polaris" if cfg.tool_roms else "aurora"
        out = {"tracker type": kind, "serial port": cfg.serial_port, "use quaternions": True}
        if cfg.tool_roms:
            out["romfiles"] = list(cfg.tool_roms)
        return out

    def thread_name(self) -> str:
        return f"vsbench-ndi-{self.config.serial_port}"

    def _run(self) -> None:
        tracker = None
        try:
            if self._factory is None:
                from sksurgerynditracker.nditracker import NDITracker

                self._factory = NDITracker
            tracker = self._factory(self.settings())
            tracker.start_tracking()
            period = self.config.period_s
            next_t = self.clock.now()
            while not self._stop.is_set():
                reply = tracker.get_frame()
                self._queue.append(frame_from_ndi(reply, self.clock.now()))
                next_t += period
                wait = next_t - self.clock.now()
                if wait > 0:
                    self._stop.wait(wait)
                else:
                    next_t = self.clock.now()
        except Exception as exc:  # noqa: BLE001 - serial unplugged, library error: kept; the proxy reports the loss
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            if tracker is not None:
                try:
                    tracker.close()
                except Exception as exc:  # noqa: BLE001 - closing a tracker already in error
                    self.error = self.error or f"close: {type(exc).__name__}: {exc}"

    def describe(self) -> dict:
        return {"driver": self.driver, "serial_port": self.config.serial_port, "frames": self.frames,
                "error": self.error}
