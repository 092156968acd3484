"""The state the page shows, as plain data, and the box the host leaves it in.

A snapshot is a dict of JSON-ready values (str, int, float or None, lists, dicts):

    {"source": "run" | "bus" | "replay", "seq": n, "t": s since the run started, "bench": name,
     "robot": name, "sequence": name or None,
     "devices": [{"name", "class", "node", "role", "state", "fault", "status_age_s", "heartbeat_age_s",
                  "lost", "alarm"}],
     "signals": {"<device>.<signal>": value},          # the latest values, as in a signals.csv row
     "shape_m": [[x, y, z], ...] or None, "shape_source": "plant" | "model" | None,
     "markers_m": {"0": [x, y, z], ...},              # the tracker's latest valid markers
     "step": {"label", "name", "done", "total", "t_in_step_s"} or None,
     "events": [last EVENT_HISTORY events], "results": [stiffness / pose / tip error events],
     "finished": bool, "reason": str or None}

``SnapshotBox`` holds the latest one: ``publish`` swaps a reference (the writer never waits for a
reader), ``latest`` returns (seq, snapshot) and notes that someone is watching (``idle_s``: wall seconds since
the last read, so that a writer may skip building snapshots nobody reads).  Readers must not modify what they
get.
"""
from __future__ import annotations

import math
import threading
import time

EVENT_HISTORY = 30            # events per snapshot (they are half of its JSON: 15 kB at 60 on yang-sma)
RESULT_EVENTS = ("stiffness", "pose", "tip_error")
ALARM_STATES = ("FAULT",)


class SnapshotBox:
    """The latest snapshot, shared between one writer thread and any number of readers."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._seq = 0
        self._snapshot: dict | None = None
        self._read_wall = time.monotonic()
        self._published_wall = -math.inf

    def publish(self, snapshot: dict) -> int:
        with self._lock:           # held for a few assignments only
            self._seq += 1
            snapshot["seq"] = self._seq
            self._snapshot = snapshot
            self._published_wall = time.monotonic()
            return self._seq

    def latest(self) -> tuple[int, dict | None]:
        with self._lock:
            self._read_wall = time.monotonic()
            return self._seq, self._snapshot

    def idle_s(self) -> float:
        """Wall seconds since the last ``latest()``."""
        return time.monotonic() - self._read_wall

    def age_s(self) -> float:
        """Wall seconds since the last ``publish`` (inf before the first)."""
        return time.monotonic() - self._published_wall


def plain(value):
    """``value`` as JSON-ready data: numpy scalars and arrays to Python, non-finite floats to None."""
    if value is None or isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "tolist"):
        return plain(value.tolist())
    try:
        return plain(float(value))
    except (TypeError, ValueError):
        return str(value)


def device_alarm(state: str | None, fault: str | None, lost: bool) -> bool:
    """Whether a device row is shown as an alarm (red): in FAULT, a fault code other than NONE, or lost."""
    return bool(lost or state in ALARM_STATES or (fault not in (None, "", "NONE")))


def device_rows(proxies, now: float) -> list[dict]:
    """One table row per device proxy: state, fault, ages (s; None before the first frame), lost, alarm."""
    rows = []
    for p in proxies:
        e = p.entry
        status_age = None if p.status_t is None else max(0.0, now - p.status_t)
        hb_age = None if p.heartbeat_t is None else max(0.0, now - p.heartbeat_t)
        rows.append({"name": p.name, "class": e.device_class, "node": e.node, "role": e.role,
                     "state": p.state, "fault": p.fault,
                     "status_age_s": None if status_age is None else round(status_age, 4),
                     "heartbeat_age_s": None if hb_age is None else round(hb_age, 4),
                     "lost": bool(p.lost), "alarm": device_alarm(p.state, p.fault, p.lost)})
    return rows


def signal_values(proxies) -> dict:
    """The latest value of every signal, named as the signals.csv columns (without the unit)."""
    values: dict = {}
    for p in proxies:
        values.update(p.row())
    return plain(values)


def markers(proxies) -> dict:
    """Latest valid marker positions of the first tracker, m, by marker number (as a string)."""
    for p in proxies:
        if p.entry.device_class == "tracker":
            return {str(m): [float(v) for v in xyz] for m, (_, xyz) in sorted(p.markers.items())}
    return {}


class EventTail:
    """The last ``EVENT_HISTORY`` events and every result event (stiffness, pose, tip error)."""

    def __init__(self) -> None:
        from collections import deque

        self.recent: deque = deque(maxlen=EVENT_HISTORY)
        self.results: list[dict] = []
        self._lock = threading.Lock()

    def add(self, record: dict) -> None:
        rec = plain(record)
        with self._lock:
            self.recent.append(rec)
            if rec.get("type") in RESULT_EVENTS:
                self.results.append(rec)

    def copy(self) -> tuple[list, list]:
        with self._lock:
            return list(self.recent), list(self.results)
