"""A host-side tracker (NatNet, NDI, QTM) behind the same proxy as the CAN tracker.

The runner, the filters and the tip controller read ``markers[i] = (t, (x, y, z))``, ``position(i)`` and
``marker_age(i, now)`` exactly as from :class:`host.devices.sensors.TrackerProxy`: marker 0 is the tip
body, marker 1 the base body's origin, both in the robot's base frame once a registration is set (the
bench's fixed ``[devices.tracker.frame]`` or a ``register_tracker`` step), in the tracker's frame before.
Stamps are exposure times on the host clock.

Supervision: the node services the proxy every poll (``HostNode.services``).  No frame for
``lost_after_periods`` frame periods is a lost stream: a ``tracker_lost`` event naming the device, its
last frame and the limit, with ``action`` = the entry's ``on_lost``; the runner aborts on ``abort``; on
``hold`` the run goes on while tracker-dependent control holds (no fresh tip: measure_pose waits, track_tip
trims on its filter's prediction for at most the filter's stale_s, then holds its set-points), and a
``tracker_lost`` with ``action = "abort"`` follows if the stream is not back within
``hold_timeout_s``.  A frame after a loss is a ``tracker_back`` event.  Every frame goes to ``tracker.csv``
beside ``frames.blf`` once the run directory is attached.
"""
from __future__ import annotations

import csv
import math
import time

import numpy as np

from host.devices.sensors import TrackerProxy
from host.events import NodeEvent

TIP, BASE = 0, 1
LOG_COLUMNS = ["t_clock_s", "t_run_s", "t_blf_s", "arrival_clock_s", "latency_s", "frame", "tracker_time_s", "body",
               "valid",
               "x_tracker_m", "y_tracker_m", "z_tracker_m", "qx", "qy", "qz", "qw", "x_m", "y_m", "z_m"]


class HostTrackerProxy(TrackerProxy):
    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        from host.trackers import make_source
        from protocol.tracker_config import parse_tracker_config

        self.config = parse_tracker_config(node.bench, entry)
        self.frame = self.config.frame              # tracker <- base; None: positions stay in the tracker frame
        self.source = make_source(self.config, node.bench, node.clock)
        self.last_frame = None
        self.last_arrival_t: float | None = None
        self.lost_since: float | None = None
        self.hold_expired = False
        self.frames_seen = 0
        self._error_reported = False
        self.raw_tip: np.ndarray | None = None
        self._raw_markers: dict[int, tuple[float, np.ndarray]] = {}
        self.raw_base_markers: np.ndarray | None = None
        self.latency_s: float | None = None
        self._log = None
        self._log_fh = None
        self._t_run0 = 0.0
        self.source.open(node.clock.now())
        node.services.append(self.service)

    # -- the stream ----------------------------------------------------------------------------
    @property
    def lost_after_s(self) -> float:
        return self.config.lost_after_periods * self.config.period_s

    def service(self, now: float) -> list:
        events = []
        error = getattr(self.source, "error", None)
        if error and not self._error_reported:          # the source gave up (serial error, refused, embedded)
            self._error_reported = True
            events.append(NodeEvent(now, "tracker_error", self.name, {"driver": self.config.driver, "error": error}))
        for fr in self.source.poll(now):
            events.extend(self._on_frame(fr))
        if self.last_arrival_t is not None:
            self.heard_t = self.heartbeat_t = now     # the node's heartbeat rule does not apply; ours follows
            silent = now - self.last_arrival_t
            if self.lost_since is None and silent > self.lost_after_s:
                self.lost_since = now
                self.state = "LOST"
                events.append(NodeEvent(now, "tracker_lost", self.name, {
                    "driver": self.config.driver, "last_frame_clock_s": self.last_arrival_t,
                    "silent_for_s": round(silent, 6), "limit_s": round(self.lost_after_s, 6),
                    "period_s": self.config.period_s, "action": self.config.on_lost}))
            elif self.lost_since is not None and self.config.on_lost == "hold" and not self.hold_expired \
                    and now - self.lost_since > self.config.hold_timeout_s:
                self.hold_expired = True
                events.append(NodeEvent(now, "tracker_lost", self.name, {
                    "driver": self.config.driver, "last_frame_clock_s": self.last_arrival_t,
                    "silent_for_s": round(silent, 6), "limit_s": round(self.lost_after_s, 6),
                    "period_s": self.config.period_s, "action": "abort",
                    "detail": f"not back within hold_timeout_s {self.config.hold_timeout_s:g}"}))
        return events

    def _on_frame(self, fr) -> list:
        events = []
        if self.frames_seen == 0:      # the stream is up: what the tracker says it is, for the run's record
            events.append(NodeEvent(fr.arrival_t, "tracker_connected", self.name,
                                    {**self.source.describe(), "period_s": self.config.period_s}))
        if self.lost_since is not None:
            events.append(NodeEvent(fr.arrival_t, "tracker_back", self.name,
                                    {"lost_for_s": round(fr.arrival_t - self.lost_since, 6)}))
            self.lost_since, self.hold_expired = None, False
        self.last_frame, self.last_arrival_t = fr, fr.arrival_t
        self.frames_seen += 1
        self.latency_s = fr.latency_s
        self.state = "OPERATIONAL"
        cfg = self.config
        for marker, body in ((TIP, cfg.tip_body), (BASE, cfg.base_body)):
            b = fr.bodies.get(body)
            if b is None or not b.valid or not np.all(np.isfinite(b.position)):
                continue
            if marker == TIP:
                self.raw_tip = b.position
            self._raw_markers[marker] = (fr.t, b.position)
            self._express(marker)
        if cfg.base_body and cfg.base_body in fr.markers:
            self.raw_base_markers = fr.markers[cfg.base_body]
        if self._log is not None:
            self._write_log(fr)
        return events

    def to_base(self, p_tracker) -> np.ndarray:
        p = np.asarray(p_tracker, float)
        return p if self.frame is None else self.frame.to_base(p)

    def _express(self, marker: int) -> None:
        t, raw = self._raw_markers[marker]
        p = self.to_base(raw)
        self.markers[marker] = (t, (float(p[0]), float(p[1]), float(p[2])))

    def set_frame(self, frame) -> None:
        """Apply a registration (tracker <- base) to every later pose, and to the latest ones held."""
        self.frame = frame
        for marker in self._raw_markers:
            self._express(marker)

    def position(self, marker: int = 0):
        if self.lost_since is not None:
            return None                 # a lost stream offers no pose (hold: tracker-dependent steps wait)
        return super().position(marker)

    # -- CAN-tracker interface that has no meaning here ------------------------------------------
    def stream(self, on: bool = True) -> None:
        """The stream runs whenever the tracker does (Motive, QTM and the NDI source stream continuously)."""

    def on_frame(self, frame, t: float) -> list:
        return []

    # -- run directory -----------------------------------------------------------------------------
    def attach_run(self, path, t_run0: float) -> None:
        """Write every later frame to ``path/tracker.csv`` (times on the clock of frames.blf and signals.csv)."""
        self._t_run0 = t_run0
        self._log_fh = open(path / "tracker.csv", "w", encoding="utf-8", newline="")  # noqa: SIM115 (run-long)
        self._log = csv.writer(self._log_fh)
        self._log.writerow(LOG_COLUMNS)

    def _write_log(self, fr) -> None:
        clock = self.node.clock
        # the clock of frames.blf: the run clock when simulated, the wall clock (epoch s) in real time (HostNode)
        blf = fr.t + (time.time() - clock.now() if clock.is_real_time else 0.0)
        for body, b in sorted(fr.bodies.items()):
            p = self.to_base(b.position) if b.valid else np.full(3, math.nan)
            self._log.writerow([f"{fr.t:.6f}", f"{fr.t - self._t_run0:.6f}", f"{blf:.6f}", f"{fr.arrival_t:.6f}",
                                f"{fr.latency_s:.6f}", fr.number,
                                "" if fr.tracker_t is None else f"{fr.tracker_t:.6f}", body, int(b.valid),
                                *(f"{v:.7g}" for v in b.position), *(f"{v:.7g}" for v in b.quaternion),
                                *(f"{v:.7g}" for v in p)])

    def close(self) -> None:
        if self._log_fh is not None:
            self._log_fh.close()
            self._log_fh = self._log = None
        self.source.close()

    # -- signals.csv -------------------------------------------------------------------------------
    def columns(self) -> list[tuple[str, str]]:
        return super().columns() + [(f"{self.name}.latency", "s")]

    def row(self) -> dict:
        values = super().row()
        if self.lost_since is not None:
            for m in self.markers:
                for axis in "xyz":
                    values.pop(f"{self.name}.m{m}.{axis}", None)
        values[f"{self.name}.latency"] = self.latency_s
        return values
