"""A passive listener on a live bus (``vsbench view --bench FILE --interface I --channel C``).

The watcher decodes every frame with the codec into the bench's device proxies, on a node that sends nothing
while watching (:func:`host.safe_stop.passive_node`: no host heartbeat, and its CANopen nodes taken as
configured, so that hearing a drive boot, wait pre-operational or run never makes it write by SDO or send
NMT PREOP), supervises heartbeats as the host does, and publishes a snapshot ``rate_hz`` times a second; the
model shape is solved in a ``ShapeWorker`` thread.

The stop is ``vsbench stop``'s (:func:`host.safe_stop.stop_devices`), from the watcher's own thread: every
actuator's safe state through its proxy's ``safe()`` (SMA current off, motor velocity 0, CiA 402 quick
stop), NMT STOP to every device repeated every 100 ms, until each device's heartbeat received after the
first STOP reads STOPPED or FAULT, or ``timeout_s``.  A host running a sequence on the same bus sees the
foreign NMT STOP and makes its own safe stop.
"""
from __future__ import annotations

import threading
from concurrent.futures import Future

from host.safe_stop import passive_node, stop_devices
from host.view import layout
from host.view.publish import ShapeWorker
from host.view.shape import ModelShape
from host.view.snapshot import EventTail, SnapshotBox, device_rows, markers, signal_values

POLL_S = 0.002              # the watcher thread's wait between two bus reads


class BusWatcher:
    """The view's source on a live bus: ``meta()``, ``state()``, ``box`` and a blocking ``stop()``; ``start()``
    runs it in its own thread.  ``tick(t)`` is called before each read of the stop (an embedded simulator's
    ``step_until``, None on a real bus)."""

    def __init__(self, bench, bus, clock, *, rate_hz: float = 20.0, shapes: bool = True,
                 stop_timeout_s: float = 1.0, tick=None) -> None:
        self.bench, self.bus, self.clock, self.tick = bench, bus, clock, tick
        self.node = passive_node(bench, bus, clock)
        self.box = SnapshotBox()
        self.tail = EventTail()
        self.period_s = 1.0 / rate_hz
        self.stop_timeout_s = stop_timeout_s
        self.t0 = clock.now()
        self._next_pub = self.t0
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
        while not self._closing.is_set():
            self.service()
            with self._lock:
                requests, self._stop_requests = self._stop_requests, []
            if requests:
                result = self.stop_now()
                for fut in requests:
                    fut.set_result(result)
            self._closing.wait(POLL_S)          # a plain wait: no spinning beside the bus's other users

    def service(self) -> None:
        """One watch step (the thread's, or a caller's on a simulated clock): read the bus, supervise, publish
        a snapshot when one is due."""
        self._read()
        now = self.clock.now()
        if now >= self._next_pub:
            self.box.publish(self.snapshot(now))
            self._next_pub = now + self.period_s

    def _read(self) -> None:
        node = self.node
        node.poll()
        node.check(self.clock.now())
        for ev in node.take_events():
            record = ev.as_dict()
            record["t"] = round(ev.t - self.t0, 6)
            self.tail.add(record)

    def stop_now(self) -> dict:
        """The operator stop, made on the calling thread: ``{"ok", "devices": {name: state}, "missing": [names]}``
        (``devices``: the confirmations when ok, else every device's last state) and ``safe_errors`` (name ->
        why its safe state could not be commanded)."""
        self.tail.add({"t": round(self.clock.now() - self.t0, 6), "type": "operator_stop", "source": "view"})
        result = stop_devices(self.node, self.clock, self.stop_timeout_s, tick=self.tick, work=self._read)
        for name, error in result.safe_errors.items():
            self.tail.add({"t": round(self.clock.now() - self.t0, 6), "type": "safe_state_not_commanded",
                           "device": name, "error": error})
        self.box.publish(self.snapshot(self.clock.now()))
        devices = dict(result.confirmed)
        if not result.ok:
            devices.update({name: self.node.proxies[name].state for name in result.missing})
        return {"ok": result.ok, "devices": devices, "missing": sorted(result.missing),
                "safe_errors": dict(result.safe_errors)}

    def snapshot(self, now: float) -> dict:
        proxies = list(self.node.proxies.values())
        events, results = self.tail.copy()
        shape = self.shape_worker.latest if self.shape_worker is not None else None
        return {"source": "bus", "t": round(now - self.t0, 4), "bench": self.bench.name, "robot": self.bench.robot,
                "sequence": None, "devices": device_rows(proxies, now), "signals": signal_values(proxies),
                "shape_m": shape, "shape_source": "model" if shape is not None else None,
                "markers_m": markers(proxies), "load_n": None, "step": None, "events": events,
                "results": results, "finished": False, "reason": None}
