"""Qualisys Track Manager's real-time protocol through qtm-rt, as a host-side tracker source.

A worker thread runs an asyncio loop: ``qtm_rt.connect(server, port)`` (QTM's little-endian port, 22223 by
default: the entry's ``command_port``), then ``stream_frames(components=["6d"])``.  Each packet's 6DOF bodies
(numbered from 1 in QTM's 6DOF body order; position in mm, rotation as a 3 x 3 matrix) become a frame stamped
with the host clock at arrival (QTM's own timestamp, microseconds, kept as ``tracker_t``).  A body QTM cannot
track comes with NaN positions: an invalid body.  A lost connection ends the stream; the proxy's stale-stream
supervision reports it.
"""
from __future__ import annotations

import numpy as np

from host.trackers.source import BodySample, Frame, ThreadedSource
from protocol.tracker_config import quaternion_of

MM = 1e-3


def frame_from_6d(bodies, number: int, timestamp_us: float | None, arrival_t: float) -> Frame:
    """A :class:`Frame` from ``packet.get_6d()[1]``: ``[(position_mm, rotation), ...]``.  QTM sends the
    rotation matrix column by column."""
    out = {}
    for i, (pos, rot) in enumerate(bodies):
        p = np.array([pos[0], pos[1], pos[2]], float) * MM
        m = np.array(list(rot[0]) if len(rot) == 1 else list(rot), float).reshape(3, 3, order="F")
        valid = bool(np.all(np.isfinite(p)) and np.all(np.isfinite(m)))
        out[i + 1] = BodySample(p if valid else np.full(3, np.nan),
                                quaternion_of(m) if valid else (0.0, 0.0, 0.0, 1.0), valid)
    return Frame(arrival_t, arrival_t, int(number), out, {}, None if timestamp_us is None else timestamp_us * 1e-6)


class QtmSource(ThreadedSource):
    driver = "qtm"
    embedded_refusal = "no QTM"

    def __init__(self, config, clock) -> None:
        super().__init__(config, clock)
        self._loop = None

    def _on_packet(self, packet) -> None:
        _, bodies = packet.get_6d()
        self._queue.append(frame_from_6d(bodies, packet.framenumber, packet.timestamp, self.clock.now()))

    def _run(self) -> None:
        import asyncio

        async def stream():
            import qtm_rt

            conn = await qtm_rt.connect(self.config.server, port=self.config.command_port)
            if conn is None:
                raise ConnectionError(f"QTM at {self.config.server}:{self.config.command_port} did not answer")
            try:
                await conn.stream_frames(components=["6d"], on_packet=self._on_packet)
                while not self._stop.is_set():
                    await asyncio.sleep(0.05)
                await conn.stream_frames_stop()
            finally:
                conn.disconnect()

        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(stream())
        except Exception as exc:  # noqa: BLE001 - refused or lost: kept; the proxy reports the silent stream
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self._loop.close()

    def describe(self) -> dict:
        return {"driver": self.driver, "server": f"{self.config.server}:{self.config.command_port}",
                "frames": self.frames, "error": self.error}
