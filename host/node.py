"""The host's bus endpoint: one python-can bus, the host heartbeat, decoding, logging, supervision.

    node = HostNode(bench, bus, clock, log=FrameLog("run/frames.blf"), tick=sim_step)
    node.spin_until(t)          # tick hook (embedded sim), drain + decode + dispatch, heartbeat when due
    node.nmt("START")           # HOST_NMT to every device (or one class/node)
    for event in node.take_events(): ...   # heartbeat lost, EMCY, state changes, reboots, bus silence

CANopen nodes of the bench (``driver = "cia402"/"cia401"``) are served by ``host.canopen``: their COB-IDs
go to its master, never to the vsbench codec, so they are never counted malformed; ``nmt`` also sends
CiA 301 NMT to them; the master's SDO, heartbeat and per-cycle work (CiA 402 step, RPDO, SYNC) run in
``service``.  Error frames (SocketCAN) are bus events (``bus_error``: python-can ``BusState`` PASSIVE /
ERROR for bus-off), not malformed frames; a bus-off is reported once as ``bus_off``.

Every frame sent and received goes to the FrameLog.  Its timestamps: on the simulated clock the clock's
time; in real time the wall clock (epoch s): received frames keep the interface's receive time (on
SocketCAN the kernel's), sent frames the time they were handed to the bus, so the log's header holds the
wall-clock start of the run and latencies can be read between the two directions.  Malformed frames
(any ProtocolError on decode) are
counted in ``node.malformed`` and dropped, never dispatched.  Supervision (``check``): a device whose
last frame is older than ``lost_factor`` (3) of its heartbeat periods, or whose last heartbeat is older
than twice that, is lost; a heartbeat counter that
goes backwards (other than 255 -> 0), a REBOOTED fault or a BOOT state is a reboot; EMCY frames and
heartbeat state changes are reported as events.  Times are the injected clock's seconds.
"""
from __future__ import annotations

import math
import time
from typing import Callable

from host.devices.base import DeviceProxy
from host.events import NodeEvent
from protocol.codec import DECODED_CACHE_SIZE, Codec, Frame, get_codec, new_frame
from protocol.errors import ProtocolError
from protocol.spec import DeviceSpec, load_spec
from protocol.transport import take_bad_lines

HOST_STATES = {"IDLE": 0, "ARMED": 1, "RUNNING": 2, "STOPPING": 3}


class HostNode:
    """Owns the bus.  ``tick(t)`` is called before each poll (embedded mode: ``sim.step_until``)."""

    def __init__(self, bench, bus, clock, log=None, *, tick: Callable[[float], None] | None = None,
                 spec: DeviceSpec | None = None, codec: Codec | None = None, lost_factor: float = 3.0,
                 silence_s: float | None = None) -> None:
        from host.devices import make_proxy

        self.bench, self.bus, self.clock, self.log, self.tick = bench, bus, clock, log, tick
        self.spec = spec or load_spec()
        self.codec = codec or get_codec()
        self.lost_factor = lost_factor
        self.silence_s = silence_s if silence_s is not None else lost_factor * max(
            [d.heartbeat_period_s for d in bench.devices] or [0.1])
        self.services: list[Callable[[float], list]] = []   # host-side devices (trackers): called each poll
        from host.canopen import make_master

        self.canopen = make_master(self)         # None on a bench without CANopen devices
        self.bus_state = "ACTIVE"                # python-can BusState name, from SocketCAN error frames
        self.error_frames = 0
        self.proxies = {d.name: make_proxy(d, self) for d in bench.devices}
        # time arming may take beyond the heartbeats: the CANopen nodes' SDO configuration (0 without them)
        self.arming_allowance_s = 0.0 if self.canopen is None else self.canopen.configuration_allowance_s()
        self._by_address = {(d.device_class, d.node): self.proxies[d.name] for d in bench.devices}
        self.host_state = HOST_STATES["IDLE"]
        self.hb_counter = 0
        self.next_heartbeat_t = clock.now()
        self.heartbeat_enabled = True
        self.frames_sent = 0
        self.frames_received = 0
        self.malformed = 0
        self.foreign = 0                 # valid frames of devices not in the bench
        self.send_errors = 0
        self.last_rx_t: float | None = None
        self.silent = False
        self._events: list[NodeEvent] = []
        self._routes: dict[tuple[int, bytes], tuple] = {}   # see _decode_and_dispatch
        self._quiet_until = -math.inf        # see check
        self._quiet_for: tuple = ()
        self.listeners: list[Callable[[Frame, float], None]] = []
        self.started_t = clock.now()

    # -- sending -----------------------------------------------------------------------------
    def send(self, msg) -> None:
        """Send and log one frame (timestamp: clock time, or the wall clock in real time)."""
        msg.timestamp = time.time() if self.clock.is_real_time else self.clock.now()
        try:
            self.bus.send(msg)
        except Exception as exc:  # python-can raises CanError subclasses and OSError
            self.send_errors += 1
            self._emit(NodeEvent(self.clock.now(), "send_error", None, {"error": str(exc)}))
            return
        self.frames_sent += 1
        if self.log is not None:
            self._log(msg)

    def encode_and_send(self, device_class: str, kind: str, node: int, **signals) -> None:
        self.send(self.codec.encode(device_class, kind, node, **signals))

    def nmt(self, command: str, device_class: str | None = None, node: int | None = None) -> None:
        """HOST_NMT ``command`` (START/STOP/PREOP/RESET/CLEAR_FAULT) to a class/node (default: every device)."""
        cls_id = 0 if device_class is None else self.spec.classes[device_class].id
        target = 255 if node is None else int(node)
        self.encode_and_send("host", "NMT", 0, command=self.spec.nmt_commands[command], target_class=cls_id,
                             target_node=target)
        if self.canopen is not None:
            self.canopen.nmt(command, device_class, node)
        self._emit(NodeEvent(self.clock.now(), "nmt", None,
                             {"command": command, "target_class": device_class or "all",
                              "target_node": "all" if node is None else node}))

    def set_host_state(self, name: str) -> None:
        self.host_state = HOST_STATES[name]

    def send_heartbeat(self) -> None:
        self.encode_and_send("host", "HEARTBEAT", 0, state=self.host_state, counter=self.hb_counter)
        self.hb_counter = (self.hb_counter + 1) & 0xFF

    # -- receiving ---------------------------------------------------------------------------
    def poll(self, max_frames: int = 256) -> int:
        """Read the frames waiting on the bus, at most ``max_frames`` (so that a busy bus cannot starve the
        host heartbeat: ``service`` sends it between polls); returns how many were read."""
        n = 0
        real = self.clock.is_real_time
        recv, clock_now, canopen = self.bus.recv, self.clock.now, self.canopen
        log_write = None if self.log is None else self.log.write
        routes, listeners = self._routes, self.listeners
        while n < max_frames:
            msg = recv(timeout=0.0)
            if msg is None:
                break
            n += 1
            now = clock_now()
            if not msg.timestamp:
                msg.timestamp = time.time() if real else now
            self.frames_received += 1
            self.last_rx_t = now
            if log_write is not None:
                # One bus per log: the channel is dropped (see _log)
                msg.channel = None
                log_write(msg)
            if msg.is_error_frame:
                self._bus_error(msg, now)
                continue
            if canopen is not None and canopen.owns(msg.arbitration_id):
                for event in canopen.on_message(msg, now):
                    self._emit(event)
                continue
            data = msg.data
            if type(data) is not bytes:
                data = bytes(data)
            route = routes.get((msg.arbitration_id, data))
            if route is None or msg.is_extended_id or msg.is_remote_frame or msg.dlc != len(data):
                self._decode_and_dispatch(msg, data, now)
                continue
            receive, signals, frame = route
            for event in receive(signals, now):
                self._emit(event)
            if listeners:
                self._tell_listeners(frame, signals, msg.timestamp, now)
        self.malformed += take_bad_lines(self.bus)    # lines a serial (slcan) bus could not parse
        return n

    def _decode_and_dispatch(self, msg, data: bytes, now: float) -> None:
        """Decode ``msg`` with the codec and dispatch it.  A frame for a bench device is kept in the routes,
        (identifier, payload) -> (the proxy's receiver of its kind, a private copy of its signals, a frame
        naming it for listeners), so that the same payload again skips the codec (a decode depends on
        nothing but these bytes)."""
        try:
            frame = self.codec.decode(msg)
        except ProtocolError:
            self.malformed += 1
            return
        proxy = None if frame.device_class == "host" else self._by_address.get((frame.device_class, frame.node))
        if proxy is None or type(proxy).on_frame is not DeviceProxy.on_frame or msg.is_extended_id \
                or msg.is_remote_frame or msg.dlc != len(data):
            self._dispatch(frame, now)
            return
        receive, signals = proxy.receiver(frame.kind), dict(frame.signals)
        if len(self._routes) >= DECODED_CACHE_SIZE:
            self._routes.clear()
        template = new_frame(frame.device_class, frame.kind, frame.node, frame.name, signals)   # never handed out
        self._routes[(msg.arbitration_id, data)] = (receive, signals, template)
        for event in receive(signals, now):
            self._emit(event)
        for listener in self.listeners:
            listener(frame, now)

    def _tell_listeners(self, frame: Frame, signals: dict, timestamp: float, t: float) -> None:
        """The listeners' frame of a routed payload: what ``codec.decode`` gives (fresh signals, this frame's time)."""
        fresh = new_frame(frame.device_class, frame.kind, frame.node, frame.name, dict(signals), timestamp)
        for listener in self.listeners:
            listener(fresh, t)

    def _bus_error(self, msg, t: float) -> None:
        """A SocketCAN error frame: a bus event (error passive, bus-off, ...), never a malformed frame."""
        from host.canopen.bus_errors import classify_error_frame

        self.error_frames += 1
        info = classify_error_frame(msg)
        if info["bus_state"] != self.bus_state:
            self.bus_state = info["bus_state"]
            self._emit(NodeEvent(t, "bus_off" if info["bus_off"] else "bus_error", None, info))

    def _log(self, msg) -> None:
        # One bus per log: the channel is dropped, because python-can's BLF writer turns the digits of a
        # channel name (e.g. a virtual channel "run-140213") into a 16-bit channel number and overflows.
        msg.channel = None
        self.log.write(msg)

    def _dispatch(self, frame: Frame, t: float) -> None:
        if frame.device_class == "host":
            # another host's traffic (our own frames are not echoed): only an NMT is reported, e.g. the
            # operator's `vsbench stop` from a second terminal
            if frame.kind == "NMT":
                command = next((k for k, v in self.spec.nmt_commands.items() if v == frame.signals["command"]), "?")
                self._emit(NodeEvent(t, "foreign_nmt", None, {"command": command,
                                                              "target_class": int(frame.signals["target_class"]),
                                                              "target_node": int(frame.signals["target_node"])}))
            return
        proxy = self._by_address.get((frame.device_class, frame.node))
        if proxy is None:
            self.foreign += 1
            return
        for event in proxy.on_frame(frame, t):
            self._emit(event)
        for listener in self.listeners:
            listener(frame, t)

    # -- time --------------------------------------------------------------------------------
    def service(self) -> None:
        """Tick hook, poll, host heartbeat when due, supervision.  Call once per cycle."""
        now = self.clock.now()
        if self.tick is not None:
            self.tick(now)
        self.poll()
        if self.canopen is not None:
            for event in self.canopen.service(now):
                self._emit(event)
        for serve in self.services:
            for event in serve(now):
                self._emit(event)
        if self.heartbeat_enabled and now >= self.next_heartbeat_t:
            self.send_heartbeat()
            period = self.bench.host_heartbeat_period_s
            self.next_heartbeat_t += period
            if self.next_heartbeat_t <= now:
                self.next_heartbeat_t = now + period
        self.check(now)

    def spin_until(self, t: float, step_s: float = 0.002) -> None:
        """Service the bus until clock time ``t`` (sleeping/advancing in steps of at most ``step_s``)."""
        while True:
            now = self.clock.now()
            if now >= t:
                self.service()
                return
            self.service()
            nxt = min(t, now + step_s, self.next_heartbeat_t if self.heartbeat_enabled else t)
            self.clock.sleep_until(max(nxt, now + 1e-6))

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.002) -> bool:
        """Service the bus until ``predicate()`` is true (True) or ``timeout_s`` has passed (False)."""
        end = self.clock.now() + timeout_s
        while True:
            self.service()
            if predicate():
                return True
            if self.clock.now() >= end:
                return False
            self.clock.sleep_until(min(end, self.clock.now() + step_s))

    # -- supervision -------------------------------------------------------------------------
    def check(self, now: float) -> None:
        """Supervision: heartbeat_lost and bus_silence events (rules in the module docstring).

        Every clock time a device was heard at only grows, so the earliest time at which a device not yet
        lost, or the bus, could cross its limit is known after each full pass; before it (less a margin that
        covers the rounding of the limits' sums) no event can come and the bus is not silent, so the pass is
        skipped.  A lost device (it may come back at any time) or a changed factor makes every call a full pass."""
        if now < self._quiet_until and self._quiet_for == (self.lost_factor, self.silence_s, self.started_t):
            self.silent = False
            return
        self._check_all(now)

    def _check_all(self, now: float) -> None:
        quiet_until = math.inf
        for proxy in self.proxies.values():
            lost_after = self.lost_factor * proxy.entry.heartbeat_period_s
            seen = proxy.heartbeat_t
            beat = seen if seen is not None else self.started_t
            heard = proxy.heard_t if proxy.heard_t is not None else self.started_t
            # lost: silent (no frame at all) for lost_factor heartbeat periods, or no heartbeat for twice
            # that (a device whose heartbeat stopped while its status goes on).  Random frame loss of a few
            # percent therefore never reads as a lost device; a silent one is caught in 3 periods.
            lost = now - heard > lost_after or now - beat > 2 * lost_after
            if lost and not proxy.lost:
                proxy.lost = True
                self._emit(NodeEvent(now, "heartbeat_lost", proxy.name,
                                     {"last_heartbeat_t": seen, "last_frame_t": proxy.heard_t,
                                      "limit_s": round(lost_after, 6)}))
            quiet_until = -math.inf if proxy.lost else min(quiet_until, heard + lost_after, beat + 2 * lost_after)
        rx = self.last_rx_t if self.last_rx_t is not None else self.started_t
        silent = now - rx > self.silence_s
        if silent and not self.silent:
            self._emit(NodeEvent(now, "bus_silence", None, {"silent_for_s": round(now - rx, 6)}))
        self.silent = silent
        quiet_until = min(quiet_until, rx + self.silence_s)
        self._quiet_until = quiet_until - (1e-9 + 1e-12 * abs(quiet_until)) if math.isfinite(quiet_until) \
            else quiet_until
        self._quiet_for = (self.lost_factor, self.silence_s, self.started_t)

    def _emit(self, event: NodeEvent) -> None:
        self._events.append(event)

    def take_events(self) -> list[NodeEvent]:
        events, self._events = self._events, []
        return events

    def close(self) -> None:
        for proxy in self.proxies.values():
            if hasattr(proxy, "close"):
                proxy.close()
        try:
            self.bus.shutdown()
        except Exception:
            pass
