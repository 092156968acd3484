"""What a ViewServer shows: a running sequence (``RunSource``); see also ``watch.BusWatcher`` (a live bus)
and ``replay.RunReplay`` (a run directory).  Each has ``meta()``, ``state(t)``, ``box`` and ``stop()``."""
from __future__ import annotations

import time

from host.safe_stop import CONFIRMING_STATES as STOPPED_STATES  # what `vsbench stop` accepts as confirmation
from host.view import layout

STALE_S = 0.2          # a run's snapshot older than this (wall) was published before anyone looked again
FRESH_WAIT_S = 0.5     # how long /api/state waits for the fresh one


def wait_stopped(box, timeout_s: float, newer_than: int = 0) -> dict:
    """Poll ``box`` until a snapshot newer than ``newer_than`` shows every device STOPPED or FAULT;
    ``{"ok", "devices": {name: state}, "missing": [names]}``."""
    end = time.monotonic() + timeout_s
    devices: dict = {}
    while True:
        seq, snap = box.latest()
        if snap is not None and seq > newer_than:
            devices = {d["name"]: d["state"] for d in snap["devices"]}
            if devices and all(s in STOPPED_STATES for s in devices.values()):
                return {"ok": True, "devices": devices, "missing": []}
        if time.monotonic() >= end:
            return {"ok": False, "devices": devices,
                    "missing": sorted(n for n, s in devices.items() if s not in STOPPED_STATES)}
        time.sleep(0.02)


class RunSource:
    """A sequence running in this process (``vsbench run --view``): the publisher's box; the stop is the
    runner's own safe stop (every actuator to its safe state, SMA off, NMT STOP to every device, the
    confirmation recorded in events.jsonl and summary.json) at its next cycle."""

    def __init__(self, bench, sequence_name: str, publisher, mode: str) -> None:
        self.bench, self.sequence_name, self.publisher, self.mode = bench, sequence_name, publisher, mode
        self.box = publisher.box

    def meta(self) -> dict:
        return layout.meta(self.bench, "run", sequence=self.sequence_name, run_mode=self.mode,
                           paced_speed=self.publisher.speed)

    def state(self, t: float | None = None) -> dict | None:
        """The latest snapshot; after a while without readers (the publisher then builds none) the next
        fresh one, waited for up to FRESH_WAIT_S."""
        seq, snap = self.box.latest()
        if snap is not None and not snap.get("finished") and self.box.age_s() > STALE_S:
            end = time.monotonic() + FRESH_WAIT_S
            while time.monotonic() < end:
                time.sleep(0.01)
                newer, fresh = self.box.latest()
                if newer != seq:
                    return fresh
        return snap

    def stop(self, timeout_s: float = 3.0) -> dict:
        seq, _ = self.box.latest()
        self.publisher.request_stop("operator (view)")
        return wait_stopped(self.box, timeout_s, seq)
