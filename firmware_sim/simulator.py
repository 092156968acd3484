"""A bench's devices as firmware on a python-can bus, over its robot's plant.

    sim = Simulator(bench, bus, clock, seed=0, faults=None)
    sim.step_until(t)                 # simulated clock: drain frames, advance in substeps to t, send due frames
    sim.run(stop_event, duration=None)  # real time on a RealClock (vsbench sim)
    sim.plant.set_external_load((0, 0, -1.0)); sim.plant.truth(); sim.devices["rod11"].state

Each substep (default 1 ms): scheduled faults, actuator firmware (physics, watchdog, periodic frames),
the plant (reads actuators, re-solves when inputs change, writes sensors), sensor firmware; then every
queued frame goes through the bus-fault layer (silence, drop, delay + jitter) to the bus with the
simulated time as its timestamp.

Stepping (``stepping="event"``, the default): a device is ticked only on the substeps where its tick can
act (``Firmware.next_wake``: its status, heartbeat, watchdog, sample instants, or every substep while its
physics moves), and on the substep after any frame or fault event reaches it.  The skipped ticks are the
ones that would have done nothing, so the frames are the same as with ``stepping="substep"`` (every device
every substep, the stepping before this option; also selected by the environment variable
``VSBENCH_SIM_STEPPING=substep``).  A device whose class overrides ``tick`` is ticked every substep.
Deterministic: the same seed and the same host traffic give the same frames (each device and the fault
layer draw from their own numpy Generator seeded from the seed).
"""
from __future__ import annotations

import heapq
import math
import os
from collections import deque

import numpy as np

from firmware_sim.base import Firmware
from firmware_sim.canopen.router import CanopenRouter
from firmware_sim.faults import FaultPlan, plan_from
from firmware_sim.plant import make_plant
from firmware_sim.registry import make_firmware
from protocol.codec import get_codec
from protocol.errors import ProtocolError
from protocol.spec import load_spec
from protocol.transport import take_bad_lines

STEPPINGS = ("event", "substep")
WAKE_MARGIN_S = 1e-6     # a device is ticked from this long before its wake time (early ticks do nothing)


class Simulator:
    def __init__(self, bench, bus, clock, seed: int = 0, faults=None, substep_s: float = 0.001, log=None,
                 stepping: str | None = None) -> None:
        if not 1e-5 <= substep_s <= 0.01:
            raise ValueError(f"Simulator: substep_s {substep_s} outside [1e-5, 0.01] s")
        stepping = stepping or os.environ.get("VSBENCH_SIM_STEPPING") or "event"
        if stepping not in STEPPINGS:
            raise ValueError(f"Simulator: stepping {stepping!r} is not one of {', '.join(STEPPINGS)} "
                             f"(argument or VSBENCH_SIM_STEPPING)")
        self.stepping = stepping
        self.bench = bench
        self.bus = bus
        self.clock = clock
        self.seed = int(seed)
        self.dt = float(substep_s)
        self.log = log
        self.spec = load_spec()
        self.codec = get_codec()
        self.t0 = clock.now()
        self.devices = {e.name: make_firmware(bench, e, self.spec, self.codec, self.seed, self.t0)
                        for e in bench.devices}
        self._order = list(self.devices.values())
        self.canopen = CanopenRouter(self._order, self.t0, bench)     # CANopen frames -> the bench's CiA 402/401 nodes
        self._actuators = [fw for fw in self._order if fw.is_actuator]
        self._sensors = [fw for fw in self._order if not fw.is_actuator]
        self._by_address = {(fw.cls.id, fw.node): fw for fw in self._order}
        # wake time of each device (-inf: tick on the next substep); devices with their own tick are
        # ticked on every substep
        self._scheduled = {fw for fw in self._order
                           if stepping == "event" and type(fw).tick is Firmware.tick and hasattr(fw, "next_wake")}
        for fw in self._order:
            fw.wake_t = -math.inf
        # sleeping actuators whose physics covers the substeps it slept through when next ticked (an SMA
        # driver's settled current): woken before every plant update that reads them
        self._read_by_plant = [fw for fw in self._actuators
                               if fw in self._scheduled and getattr(fw, "catches_up", False)]
        # what _tick_all walks: each device with whether the simulator schedules it
        self._actuator_plan = [(fw, fw in self._scheduled) for fw in self._actuators]
        self._sensor_plan = [(fw, fw in self._scheduled) for fw in self._sensors]
        # what a host heartbeat does to each device: whether it wakes it (see _heartbeat_wakes)
        self._heartbeat_plan = [(fw, self._heartbeat_wakes(fw)) for fw in self._order]
        self.plant = make_plant(bench, self.devices)
        self.faults: FaultPlan = plan_from(faults, bench, {n: fw.device_class for n, fw in self.devices.items()})
        self._events = list(self.faults.events)
        # fault clock origin: the simulator's start, or (time_base = "host_start") the first NMT START heard
        self.fault_origin: float | None = self.t0 if self.faults.time_base == "simulator" else None
        self._bus_rng = np.random.default_rng(np.random.SeedSequence([self.seed, 1_000_003]))
        self._delayed: list = []
        self._pending: deque = deque()       # real time: (arrival on the sim clock, message)
        self._wall_offset = 0.0
        self._seq = 0
        self.t = self.t0
        self.frames_sent = 0
        self.frames_dropped = 0
        self.frames_received = 0
        self.rx_malformed = 0
        self.send_errors = 0
        self.lagging_substeps = 0
        if not clock.is_real_time and hasattr(bus, "preserve_timestamps"):
            bus.preserve_timestamps = True      # python-can virtual: keep the simulated timestamps
        self.plant.update(self.t)
        self._flush(self.t)

    # -- receive -------------------------------------------------------------------------------
    def _drain(self) -> None:
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                break
            self.frames_received += 1
            self._dispatch(msg, self.t)
        self.rx_malformed += take_bad_lines(self.bus)     # lines a serial (slcan) bus could not parse

    def _drain_timed(self, now: float) -> None:
        """Real time: queue received frames at their arrival time on the simulation clock (python-can
        stamps them with wall time; the offset is learnt as the running max of ts - now), so a late wake-up
        that catches up many substeps still hands each frame to the firmware at the substep it arrived in (the
        watchdog never sees a false gap)."""
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                break
            self.frames_received += 1
            if msg.timestamp:
                # wall - sim offset, learnt from the frames themselves (no second clock is read):
                # each frame arrived no later than now, so ts - now bounds the offset from below
                self._wall_offset = max(self._wall_offset, msg.timestamp - now)
                arrival = msg.timestamp - self._wall_offset
            else:
                arrival = now
            if not self.t - 1.0 <= arrival <= now + 0.01:
                arrival = now                     # a timestamp from another clock: take it as now
            self._pending.append((max(arrival, self.t), msg))
        self.rx_malformed += take_bad_lines(self.bus)     # lines a serial (slcan) bus could not parse

    def _dispatch(self, msg, t: float) -> None:
        if msg.is_error_frame:
            return
        if self.canopen and self.canopen.take(msg, t):
            return                      # a CANopen frame of the bench: its nodes answer, never the codec
        try:
            frame = self.codec.decode(msg)
        except ProtocolError:
            self.rx_malformed += 1
            self._malformed(msg.arbitration_id, t)
            return
        if frame.device_class == "host":
            if frame.kind == "HEARTBEAT":
                for fw, wakes in self._heartbeat_plan:
                    fw.on_host_heartbeat(t, frame)
                    if wakes:
                        fw.wake_t = -math.inf
            elif frame.kind == "NMT":
                s = frame.signals
                cls, node = int(s["target_class"]), int(s["target_node"])
                if self.fault_origin is None and int(s["command"]) == self.spec.nmt_commands["START"]:
                    self.fault_origin = t
                for fw in self._order:
                    if (cls == 0 or cls == fw.cls.id) and (node == 255 or node == fw.node):
                        fw.on_nmt(t, int(s["command"]))
                        fw.wake_t = -math.inf
            return
        if self.spec.kind_directions.get(frame.kind) != "host_to_device":
            return
        fw = self._by_address.get((self.spec.classes[frame.device_class].id, frame.node))
        if fw is None:
            return
        fw.wake_t = -math.inf
        if frame.kind == "COMMAND":
            fw.on_command(t, frame.signals)
        elif frame.kind == "CONFIG_REQ":
            fw.on_config_request(t, frame.signals)

    def _malformed(self, frame_id: int, t: float) -> None:
        if frame_id in self.spec.host_ids.values():
            for fw in self._order:
                fw.on_malformed(t)
                fw.wake_t = -math.inf
            return
        func, cid, node = self.spec.split_id(frame_id & 0x7FF)
        fw = self._by_address.get((cid, node))
        if fw is not None:
            fw.on_malformed(t)
            fw.wake_t = -math.inf

    def _heartbeat_wakes(self, fw: Firmware) -> bool:
        """Whether a host heartbeat wakes ``fw`` for a tick on the next substep.  Not a scheduled device with
        the shared heartbeat handling, schedule and tick that says it need not be
        (``Firmware.host_heartbeat_wakes``): the heartbeat only moves its watchdog deadline later, so the
        wake time it had stays a time at or before its next action, and the tick it skips did nothing."""
        cls = type(fw)
        return not (fw in self._scheduled and not fw.host_heartbeat_wakes
                    and cls.on_host_heartbeat is Firmware.on_host_heartbeat and cls.next_wake is Firmware.next_wake)

    # -- time ----------------------------------------------------------------------------------
    def step_until(self, t: float) -> None:
        """Simulated-clock mode: process received frames, then advance in substeps to ``t``."""
        self._drain()
        self._flush(self.t)
        while self.t + self.dt <= t + 1e-9:
            self._substep(self.t + self.dt)

    def _substep(self, t: float, plant: bool = True) -> None:
        self.t = t
        if self._events:
            rel = self._fault_time(t)
            while self._events and self._events[0].t <= rel + 1e-12:
                self._apply_event(self._events.pop(0), t)
        pending = self._pending
        while pending and pending[0][0] <= t + 1e-12:
            self._dispatch(pending.popleft()[1], t)
        if plant and self._read_by_plant and self.plant.due(t):
            for fw in self._read_by_plant:
                fw.wake_t = -math.inf
        self._tick_all(self._actuator_plan, t)
        if plant:
            self.plant.update(t)
        self._tick_all(self._sensor_plan, t)
        self._flush(t)

    def _tick_all(self, plan: list, t: float) -> None:
        """Tick every device of ``plan`` ((device, scheduled) pairs) that is due at ``t`` (all of them with
        ``stepping="substep"``); a scheduled device then says when it is due next."""
        dt, soon = self.dt, t + WAKE_MARGIN_S
        for fw, scheduled in plan:
            if fw.wake_t <= soon:
                fw.tick(t, dt)
                if scheduled:
                    fw.wake_t = fw.next_wake(t)

    def _fault_time(self, t: float) -> float:
        """Time on the fault plan's clock, s (-inf before its origin: nothing is due yet)."""
        return -math.inf if self.fault_origin is None else t - self.fault_origin

    def _apply_event(self, ev, t: float) -> None:
        fw = self.devices[ev.device]
        fw.wake_t = -math.inf
        if ev.kind == "reboot":
            fw.boot(t)
        elif ev.kind == "sensor":
            fw.sensor.set(ev.mode, ev.value)
        elif ev.kind == "saturation":
            fw.saturation_limit = None if ev.value < 0 else ev.value

    # -- send ----------------------------------------------------------------------------------
    def _flush(self, t: float) -> None:
        plan = self.faults
        if not (plan.silence or plan.drop_rate or plan.jitter_s or plan.delay_s > 0):
            out: list = []
            for fw in self._order:                 # no bus fault: every frame goes out now, in order
                if fw.outbox:
                    out += fw.outbox
                    fw.outbox = []
            if out:
                self._send_now(out, t)
        else:
            self._flush_through_faults(plan, t)
        while self._delayed and self._delayed[0][0] <= t + 1e-12:
            release, _, msg = heapq.heappop(self._delayed)
            self._send(msg, t if self.clock.is_real_time else release)

    def _flush_through_faults(self, plan: FaultPlan, t: float) -> None:
        """Every queued frame through the bus-fault layer: silence, drop, delay + jitter."""
        rel = self._fault_time(t)
        for fw in self._order:
            if not fw.outbox:
                continue
            out, fw.outbox = fw.outbox, []
            for msg in out:
                if plan.silence and plan.silent(rel):
                    self.frames_dropped += 1
                    continue
                if plan.drop_rate and self._bus_rng.random() < plan.drop_rate:
                    self.frames_dropped += 1
                    continue
                delay = plan.delay_s + (plan.jitter_s * self._bus_rng.random() if plan.jitter_s else 0.0)
                if delay > 0:
                    self._seq += 1
                    heapq.heappush(self._delayed, (t + delay, self._seq, msg))
                else:
                    self._send(msg, t)

    def _send_now(self, out: list, t: float) -> None:
        """:meth:`_send` of each frame of ``out`` (every device's frames of a flush, in order) at ``t``.  A bus
        that can take the frames themselves (``firmware_sim.link``'s ``hand_over``) gets the list at once,
        when no log needs them after (its only refusal, a shut-down endpoint, refuses every frame)."""
        for msg in out:
            msg.timestamp = t
        hand_over = getattr(self.bus, "hand_over", None) if self.log is None else None
        if hand_over is not None:
            try:
                hand_over(out)
            except Exception:     # a closed bus: count, keep simulating
                self.send_errors += len(out)
                return
            self.frames_sent += len(out)
            return
        for msg in out:
            self._send(msg, t)

    def _send(self, msg, t: float) -> None:
        msg.timestamp = t
        try:
            self.bus.send(msg)
        except Exception:     # a full socket buffer / closed bus: count, keep simulating
            self.send_errors += 1
            return
        self.frames_sent += 1
        if self.log is not None:
            self.log.write(msg)

    # -- real time -----------------------------------------------------------------------------
    def run(self, stop_event, duration: float | None = None) -> None:
        """Real-time loop on a real clock until ``stop_event.is_set()`` or ``duration`` s elapse.

        Each tick (one substep): drain the bus, catch the physics up to now in substeps, sleep to the
        next tick.  A late tick is caught up, never skipped (frames stay on their period grid)."""
        if not self.clock.is_real_time:
            raise ValueError("Simulator.run needs a real-time clock; use step_until with a SimClock")
        end = math.inf if duration is None else self.clock.now() + duration
        self.t = max(self.t, self.clock.now())
        self._wall_offset = -math.inf
        while not stop_event.is_set():
            now = self.clock.now()
            if now >= end:
                break
            self._drain_timed(now)
            behind = int((now - self.t) / self.dt + 1e-9)
            for k in range(behind):
                # catching up after a late wake-up: firmware runs every substep (its frames stay on their
                # grid), the plant only at the last one, so a slow solve cannot make the run fall behind
                self._substep(self.t + self.dt, plant=k == behind - 1 or behind <= 2)
                if behind > 2 and k < behind - 1 and self.clock.now() - now > 0.5 * self.dt * behind:
                    self.lagging_substeps += 1
            self.clock.sleep_until(self.t + self.dt)
        while self._pending:
            self._dispatch(self._pending.popleft()[1], self.t)

    def describe(self) -> dict:
        return {"t": self.t, "frames_sent": self.frames_sent, "frames_dropped": self.frames_dropped,
                "frames_received": self.frames_received, "rx_malformed": self.rx_malformed,
                "devices": {n: fw.describe() for n, fw in self.devices.items()}}
