"""Snapshots of a running sequence: the runner calls ``RunPublisher`` once per control cycle.

    publisher = RunPublisher(box, sim=sim, speed=1.0)
    publisher.attach(runner)      # runner.view = publisher; events.jsonl records are also kept for the page
    runner.run()

Per call the publisher builds a snapshot (plain data copied from the device proxies; no frame is sent,
no lock is waited on) at most ``rate_hz`` times per second of wall time while someone reads the box (none
after IDLE_S without a reader: a run with the page closed pays nothing), and always on the safe stop.  The shape
comes from the embedded simulator's plant, or from a ``ShapeWorker`` thread (a live bus: the model is
solved there, never in the control loop).

Pacing (``speed``): an embedded run on the simulated clock runs as fast as the machine allows; with
``speed`` > 0 the publisher sleeps in the cycle so that simulated time advances at most ``speed`` times
wall time (1.0: real time, so a person can follow it).  Only wall time is spent: the simulated clock, the
simulator and every frame are those of the unpaced run, so the run's data and metrics are unchanged.
``speed`` 0 shows the run as it goes.  A run on a real clock is never paced.
"""
from __future__ import annotations

import threading
import time

from host.view.shape import plant_shape
from host.view.snapshot import EventTail, device_rows, markers, signal_values

IDLE_S = 1.0      # no reader (page, websocket, /api/state) for this long: the publisher builds no snapshot


class _EventTee:
    """events.jsonl writer that also hands each record to the page's event tail."""

    def __init__(self, inner, tail: EventTail) -> None:
        self._inner, self._tail = inner, tail

    def write(self, record: dict) -> None:
        self._inner.write(record)
        self._tail.add(record)

    def close(self) -> None:
        self._inner.close()

    @property
    def count(self) -> int:
        return self._inner.count


class RunPublisher:
    def __init__(self, box, *, sim=None, shapes=None, speed: float = 0.0, rate_hz: float = 20.0) -> None:
        if speed < 0 or rate_hz <= 0:
            raise ValueError(f"RunPublisher: speed {speed} must be >= 0 and rate_hz {rate_hz} > 0")
        self.box, self.sim, self.shapes = box, sim, shapes
        self.speed, self.period_s = float(speed), 1.0 / rate_hz
        self.tail = EventTail()
        self.published = 0
        self.errors = 0
        self.stop_requested = threading.Event()
        self._last_wall = -1e9
        self._wall0: float | None = None
        self._sim0 = 0.0
        self.runner = None

    def attach(self, runner) -> None:
        self.runner = runner
        runner.view = self
        runner.rundir.events = _EventTee(runner.rundir.events, self.tail)

    def __call__(self, runner) -> None:
        try:
            self._cycle(runner)
        except Exception as exc:  # the page must never stop a run: the error is counted and shown once
            self.errors += 1
            if self.errors == 1:
                self.tail.add({"t": round(runner.rel(), 6), "type": "view_error", "error": repr(exc)})

    def _cycle(self, runner) -> None:
        final = hasattr(runner, "stopped")          # the safe stop has recorded the devices' confirmation
        wall = time.monotonic()
        if self.speed > 0 and not runner.clock.is_real_time and not final:
            t = runner.rel()
            if self._wall0 is None:
                self._wall0, self._sim0 = wall, t
            ahead = (t - self._sim0) / self.speed - (wall - self._wall0)
            if ahead > 0:
                time.sleep(min(ahead, 1.0))
                wall = time.monotonic()
        if not final and wall - self._last_wall < self.period_s:
            return
        if not final and self.published and self.box.idle_s() > IDLE_S:
            return          # nobody has looked for IDLE_S: build nothing (the next look wakes it up)
        self._last_wall = wall
        self.box.publish(self.snapshot(runner, final))
        self.published += 1

    def snapshot(self, runner, final: bool = False) -> dict:
        now = runner.clock.now()
        proxies = list(runner.node.proxies.values())
        events, results = self.tail.copy()
        if self.sim is not None:
            shape, source = plant_shape(self.sim), "plant"
        elif self.shapes is not None:
            shape, source = self.shapes.latest, "model"
        else:
            shape, source = None, None
        step = None
        if runner.step_stack:
            s = runner.step_stack[-1]
            start = next((e for e in reversed(events) if e.get("type") == "step_start" and e.get("step") == s.label),
                         {})
            step = {"label": s.label, "name": s.name, "bindings": start.get("bindings") or {},
                    "done": runner.leaf_done, "total": runner.leaf_total,
                    "t_in_step_s": None if "t" not in start else round(runner.rel(now) - start["t"], 3)}
        end = next((e for e in reversed(events) if e.get("type") in ("safe_stop", "run_end")), None)
        return {"source": "run", "t": round(runner.rel(now), 4), "bench": runner.bench.name,
                "robot": runner.bench.robot, "sequence": runner.sequence.name,
                "devices": device_rows(proxies, now), "signals": signal_values(proxies),
                "shape_m": shape, "shape_source": source if shape is not None else None,
                "markers_m": markers(proxies), "load_n": list(getattr(runner.operator, "load_n", [0.0, 0.0, 0.0])),
                "step": step, "events": events, "results": results,
                "finished": final, "reason": None if end is None else end.get("reason")}

    def request_stop(self, why: str = "operator (view)") -> None:
        """The page's STOP: the runner's safe stop at its next cycle (actuators safe, NMT STOP to all)."""
        self.stop_requested.set()
        if self.runner is not None:
            self.runner.request_stop(why)


class ShapeWorker:
    """Solves ``ModelShape`` from the box's latest signals in its own thread, ``rate_hz`` times a second at
    most; ``latest`` is the newest shape (None before the first)."""

    def __init__(self, model, box, rate_hz: float = 5.0, load=lambda: (0.0, 0.0, 0.0)) -> None:
        self.model, self.box, self.period_s, self.load = model, box, 1.0 / rate_hz, load
        self.latest = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="vsbench-view-shape", daemon=True)

    def start(self) -> ShapeWorker:
        if self.model.available:
            self._thread.start()
        return self

    def _loop(self) -> None:
        last = -1
        while not self._stop.wait(self.period_s):
            seq, snap = self.box.latest()
            if snap is None or seq == last:
                continue
            last = seq
            shape = self.model.shape(snap["signals"], self.load())
            if shape is not None:
                self.latest = shape

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
