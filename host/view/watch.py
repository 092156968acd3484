"""A passive listener on a live bus (``vsbench view --bench FILE --interface I --channel C``).

The watcher decodes every frame with the codec into the bench's device proxies (a ``HostNode`` whose host
heartbeat is off: it sends nothing while watching), supervises heartbeats as the host does, and publishes a
snapshot ``rate_hz`` times a second; the model shape is solved in a ``ShapeWorker`` thread.

The stop does what ``vsbench stop`` does, from the watcher's own thread: every SMA driver's current off,
NMT STOP to every device repeated every 100 ms, until each device's heartbeat received after the first STOP
reads STOPPED or FAULT, or ``timeout_s``.  A host running a sequence on the same bus sees the foreign NMT
STOP and makes its own safe stop.
"""
from __future__ import annotations

import threading
from concurrent.futures import Future

from host.view import layout
from host.view.publish import ShapeWorker
from host.view.shape import ModelShape
from host.view.snapshot import EventTail, SnapshotBox, device_rows, markers, signal_values
from host.view.sources import STOPPED_STATES

STOP_REPEAT_S = 0.1
POLL_S = 0.002


class BusWatcher:
    def __init__(self, bench, bus, clock, *, rate_hz: float = 20.0, shapes: bool = True,
                 stop_timeout_s: float = 1.0) -> None:
        from host.node import HostNode

        self.bench, self.bus, self.clock = bench, bus, clock
        self.node = HostNode(bench, bus, clock, None)
        self.node.heartbeat_enabled = False
        self.box = SnapshotBox()
        self.tail = EventTail()
        self.period_s = 1.0 / rate_hz
        self.stop_timeout_s = stop_timeout_s
        self.t0 = clock.now()
        self.shape_worker = ShapeWorker(ModelShape(bench), self.box).start() if shapes else None
        self._stop_requests: list[Future] = []
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="vsbench-view-watch", daemon=True)

    # -- source interface ----------------------------------------------------------------------
    def meta(self) -> dict:
        return layout.meta(self.bench, "bus", interface=getattr(self.bus, "channel_info", ""))

    def state(self, t: float | None = None) -> dict | None:
        return self.box.latest()[1]

    def stop(self) -> dict:
        """Blocking: the stop is made by the watcher thread; returns its confirmation."""
        fut: Future = Future()
        with self._lock:
            self._stop_requests.append(fut)
        return fut.result(timeout=self.stop_timeout_s + 5.0)

    # -- thread --------------------------------------------------------------------------------
    def start(self) -> BusWatcher:
        self._thread.start()
        return self

    def close(self) -> None:
        self._closing.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)
        if self.shape_worker is not None:
            self.shape_worker.close()

    def _loop(self) -> None:
        next_pub = self.clock.now()
        while not self._closing.is_set():
            self._service()
            with self._lock:
                requests, self._stop_requests = self._stop_requests, []
            if requests:
                result = self._make_stop()
                for fut in requests:
                    fut.set_result(result)
            now = self.clock.now()
            if now >= next_pub:
                self.box.publish(self.snapshot(now))
                next_pub = now + self.period_s
            self._closing.wait(POLL_S)          # a plain wait: no spinning beside the bus's other users

    def _service(self) -> None:
        node = self.node
        node.poll()
        node.check(self.clock.now())
        for ev in node.take_events():
            record = ev.as_dict()
            record["t"] = round(ev.t - self.t0, 6)
            self.tail.add(record)

    def _make_stop(self) -> dict:
        node, clock = self.node, self.clock
        proxies = list(node.proxies.values())
        for p in proxies:
            if p.entry.device_class == "sma":
                p.off()
        t_stop = clock.now()
        self.tail.add({"t": round(t_stop - self.t0, 6), "type": "operator_stop", "source": "view"})
        end = t_stop + self.stop_timeout_s
        confirmed: dict = {}
        while True:
            node.nmt("STOP")
            resend = min(end, clock.now() + STOP_REPEAT_S)
            while clock.now() < resend:
                self._service()
                confirmed = {p.name: p.state for p in proxies
                             if p.heartbeat_t is not None and p.heartbeat_t >= t_stop and p.state in STOPPED_STATES}
                if len(confirmed) == len(proxies):
                    self.box.publish(self.snapshot(clock.now()))
                    return {"ok": True, "devices": confirmed, "missing": []}
                clock.sleep_until(clock.now() + POLL_S)
            if clock.now() >= end:
                self.box.publish(self.snapshot(clock.now()))
                missing = sorted(p.name for p in proxies if p.name not in confirmed)
                return {"ok": False, "devices": {p.name: p.state for p in proxies}, "missing": missing}

    def snapshot(self, now: float) -> dict:
        proxies = list(self.node.proxies.values())
        events, results = self.tail.copy()
        shape = self.shape_worker.latest if self.shape_worker is not None else None
        return {"source": "bus", "t": round(now - self.t0, 4), "bench": self.bench.name, "robot": self.bench.robot,
                "sequence": None, "devices": device_rows(proxies, now), "signals": signal_values(proxies),
                "shape_m": shape, "shape_source": "model" if shape is not None else None,
                "markers_m": markers(proxies), "load_n": None, "step": None, "events": events,
                "results": results, "finished": False, "reason": None}
