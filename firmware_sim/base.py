"""The firmware every simulated device shares: state machine, heartbeat, status, watchdog, limits, config.

A device is stepped by the :class:`~firmware_sim.simulator.Simulator` with the simulated (or real) time;
it never reads a clock itself.  Frames it wants on the bus are queued in ``outbox`` as ``can.Message``
built by the protocol codec (no hand-packed bytes).

State machine (``protocol/devices.toml`` [states], [nmt_commands]):

    power-on / RESET -> BOOT --(boot_time_s)--> PREOP --START--> OPERATIONAL <--STOP/START--> STOPPED
    any --latching fault--> FAULT (safe state) --CLEAR_FAULT--> PREOP

Watchdog: armed in OPERATIONAL; when neither a host heartbeat nor a frame addressed to the device
(COMMAND, CONFIG_REQ, NMT) has arrived within ``watchdog_timeout`` the device latches FAULT WATCHDOG,
sends EMCY and enters its safe state.  In PREOP/STOPPED/FAULT the actuators are already safe.

Status and heartbeat are sent in every state but BOOT (a boot-up heartbeat with state BOOT is sent once
on boot), so a host always sees what a device in FAULT is doing (e.g. zero SMA current).
Commands in any state but OPERATIONAL are refused with a non-latching EMCY WRONG_STATE; commands
outside the configured limits are refused with EMCY OUT_OF_RANGE (detail = the limit's parameter id)
and not acted on.  A REBOOTED EMCY is sent once after every reboot but the first power-on.
"""
from __future__ import annotations

import math

import can
import numpy as np

from firmware_sim.frame_encoder import frame_encoder
from protocol.codec import Codec, Frame
from protocol.packing import MessagePacker
from protocol.spec import DeviceSpec

BOOT_TIME_S = 0.05          # assumed: firmware start-up time before PREOP (typical small MCU with CAN init)
MALFORMED_EMCY_INTERVAL_S = 0.1   # at most one MALFORMED_FRAME EMCY per interval (rx_errors counts all)
PAYLOAD_CACHE_SIZE = 512         # payloads kept per device and kind, by their values (a heartbeat has 256)


class Firmware:
    """Common base; subclasses implement the ``_on_*`` hooks and the physics."""

    device_class = ""
    is_actuator = False
    # Event stepping: whether a host heartbeat wakes the device for a tick on the next substep.  A heartbeat
    # only moves the watchdog deadline later, so a device whose ticks before its wake time do nothing at all
    # (no physics between its sample or status instants, nothing caught up) sees it at its next wake: False.
    host_heartbeat_wakes = True

    def __init__(self, entry, spec: DeviceSpec, codec: Codec, rng: np.random.Generator, model, t0: float = 0.0) -> None:
        self.entry = entry
        self.name = entry.name
        self.node = entry.node
        self.role = entry.role
        self.spec = spec
        self.codec = codec
        self.rng = rng
        self.model = model                      # validated [devices.model] values (firmware_sim.params)
        self.cls = spec.classes[self.device_class]
        self.S = spec.states
        self._boot_state = self.S["BOOT"]               # the two states tick and next_wake test every time
        self._operational_state = self.S["OPERATIONAL"]
        self.F = {name: f.code for name, f in spec.faults.items()}
        self.outbox: list = []
        self.rx_errors = 0
        self.config_defaults = {n: p.default for n, p in self.cls.params.items()}
        self.config_defaults.update({"heartbeat_period": entry.heartbeat_period_s,
                                     "status_period": entry.status_period_s,
                                     "watchdog_timeout": entry.watchdog_timeout_s})
        self.power_on_config = {**self.config_defaults, **entry.params}
        self._limits = {kind: {s: codec.limits(self.device_class, kind, s)
                               for s in codec.signal_names(self.device_class, kind)}
                        for kind in ("STATUS", "STATUS2", "HEARTBEAT", "EMCY", "CONFIG_RESP")
                        if kind != "STATUS2" or self.cls.has_status2}
        self.boots = 0
        self.saturation_limit: float | None = None   # fault injection: fraction of full output (None = off)
        self._last_malformed_emcy = -math.inf
        self._fast: dict = {}
        self._init_physics()
        self.boot(t0)

    # -- configuration -------------------------------------------------------------------------
    def cfg(self, name: str) -> float:
        return self.config[name]

    def _on_config_changed(self, name: str) -> None:
        """Hook: a parameter changed (WRITE, RESTORE_DEFAULTS)."""

    # -- lifecycle -----------------------------------------------------------------------------
    def boot(self, t: float) -> None:
        """Power-on or reboot: configuration from the power-on set (bench file), state BOOT."""
        self.config = dict(self.power_on_config)
        self.state = self.S["BOOT"]
        self.fault_code = 0
        self.hb_counter = 0
        self.rx_errors = 0
        self.boot_t = t
        self.last_host_t = t
        self.next_hb_t = math.inf
        self.next_status_t = math.inf
        self.boots += 1
        self._reset_physics_outputs()
        self.safe_state()
        self._send_heartbeat(t)

    def _finish_boot(self, t: float) -> None:
        self.state = self.S["PREOP"]
        self.next_hb_t = t
        self.next_status_t = t
        if self.boots > 1:
            self.emcy(t, "REBOOTED", detail=self.boots - 1 if self.boots - 1 < 65536 else 65535)

    def _init_physics(self) -> None:
        """Hook: create the physics state (called once, before the first boot)."""

    def _reset_physics_outputs(self) -> None:
        """Hook: outputs to their power-on values on boot."""

    def safe_state(self) -> None:
        """Hook: actuators to the class's safe state."""

    def set_state(self, t: float, state: int) -> None:
        if state == self.state:
            return
        self.state = state
        if state != self.S["OPERATIONAL"]:
            self.safe_state()
        else:
            self.last_host_t = t

    def raise_fault(self, t: float, name: str, detail: int = 0, value: float = math.nan) -> None:
        """Report a fault; latching faults enter FAULT (safe state) until CLEAR_FAULT."""
        fault = self.spec.faults[name]
        if fault.latching:
            if self.state == self.S["FAULT"]:
                return
            self.fault_code = fault.code
            self.set_state(t, self.S["FAULT"])
        self.emcy(t, name, detail, value)

    def emcy(self, t: float, name: str, detail: int = 0, value: float = math.nan) -> None:
        self._queue(t, "EMCY", fault_code=self.F[name], state=self.state, detail=int(min(max(detail, 0), 65535)),
                    value=float(value))

    # -- receive -------------------------------------------------------------------------------
    def on_malformed(self, t: float) -> None:
        self.rx_errors += 1
        if t - self._last_malformed_emcy >= MALFORMED_EMCY_INTERVAL_S and self.state != self.S["BOOT"]:
            self._last_malformed_emcy = t
            self.emcy(t, "MALFORMED_FRAME", detail=min(self.rx_errors, 65535))

    def on_host_heartbeat(self, t: float, frame: Frame) -> None:
        if self.state != self.S["BOOT"]:
            self.last_host_t = t

    def on_nmt(self, t: float, command: int) -> None:
        if self.state == self.S["BOOT"]:
            return
        c = self.spec.nmt_commands
        self.last_host_t = t
        if command == c["START"]:
            if self.state in (self.S["PREOP"], self.S["STOPPED"]):
                self.set_state(t, self.S["OPERATIONAL"])
        elif command == c["STOP"]:
            if self.state != self.S["FAULT"]:
                self.set_state(t, self.S["STOPPED"])
        elif command == c["PREOP"]:
            if self.state in (self.S["OPERATIONAL"], self.S["STOPPED"]):
                self.set_state(t, self.S["PREOP"])
        elif command == c["RESET"]:
            self.boot(t)
        elif command == c["CLEAR_FAULT"]:
            if self.state == self.S["FAULT"]:
                self.fault_code = 0
                self.set_state(t, self.S["PREOP"])

    def on_command(self, t: float, signals: dict) -> None:
        if self.state == self.S["BOOT"]:
            return
        self.last_host_t = t
        if self.state != self.S["OPERATIONAL"]:
            self.emcy(t, "WRONG_STATE", detail=self.state)
            return
        refusal = self.check_command(signals)
        if refusal is not None:
            detail, value = refusal
            self.emcy(t, "OUT_OF_RANGE", detail=detail, value=value)
            return
        self.apply_command(t, signals)

    @staticmethod
    def above(value: float, limit: float) -> bool:
        """``value > limit`` beyond float32 rounding of the configured limit (limits travel as float32)."""
        return value > limit + 1e-6 * abs(limit) + 1e-12

    @staticmethod
    def below(value: float, limit: float) -> bool:
        """``value < limit`` beyond float32 rounding of the configured limit."""
        return value < limit - 1e-6 * abs(limit) - 1e-12

    def check_command(self, signals: dict) -> tuple[int, float] | None:
        """Hook: (detail, offending value) when the command violates a configured limit, else None."""
        return None

    def apply_command(self, t: float, signals: dict) -> None:
        """Hook: act on a command that passed the checks."""

    def pid(self, name: str) -> int:
        return self.cls.params[name].id

    # -- configuration requests ----------------------------------------------------------------
    def on_config_request(self, t: float, signals: dict) -> None:
        if self.state == self.S["BOOT"]:
            return
        self.last_host_t = t
        ops, res = self.spec.config_ops, self.spec.config_results
        op, pid, seq, value = int(signals["op"]), int(signals["param"]), int(signals["seq"]), float(signals["value"])
        param = self.cls.param_by_id(pid)
        configurable = self.state in (self.S["PREOP"], self.S["STOPPED"], self.S["FAULT"])
        result, out = res["OK"], 0.0
        if op == ops["READ"]:
            if param is None:
                result = res["UNKNOWN_PARAM"]
            else:
                out = self.config[param.name]
        elif op == ops["WRITE"]:
            if param is None:
                result = res["UNKNOWN_PARAM"]
            elif not param.writable:
                result, out = res["READ_ONLY"], self.config[param.name]
            elif not configurable:
                result, out = res["WRONG_STATE"], self.config[param.name]
            elif not (param.minimum <= value <= param.maximum) or not self.accepts(param.name, value):
                result, out = res["OUT_OF_RANGE"], self.config[param.name]
            else:
                self.config[param.name] = value
                self._param_changed(t, param.name)
                out = value
        elif op == ops["RESTORE_DEFAULTS"]:
            if not configurable:
                result = res["WRONG_STATE"]
            else:
                self.config = dict(self.config_defaults)
                for name in self.config:
                    self._param_changed(t, name)
        elif op in (ops["TARE"], ops["CALIBRATE"]):
            result, out = self.special_op(t, op, value)
        else:
            result = res["UNKNOWN_OP"]
        out = out if (out is not None and math.isfinite(out)) else 0.0
        self._queue(t, "CONFIG_RESP", op=min(max(op, 0), 4), param=pid, seq=seq, result=result,
                    value=float(np.clip(out, -3.4e38, 3.4e38)))

    def accepts(self, name: str, value: float) -> bool:
        """Hook: cross-parameter checks (e.g. position_min < position_max)."""
        return True

    def special_op(self, t: float, op: int, value: float) -> tuple[int, float]:
        """Hook: TARE / CALIBRATE; only the load cell knows them."""
        return self.spec.config_results["UNKNOWN_OP"], 0.0

    def _param_changed(self, t: float, name: str) -> None:
        if name == "heartbeat_period" and self.state != self.S["BOOT"]:
            self.next_hb_t = t + self.config[name]
        elif name == "status_period" and self.state != self.S["BOOT"]:
            self.next_status_t = t + self.config[name]
        self._on_config_changed(name)

    # -- time ----------------------------------------------------------------------------------
    def tick(self, t: float, dt: float) -> None:
        """Advance to ``t`` (one simulator substep of ``dt``): physics, watchdog, periodic frames."""
        if self.state == self._boot_state:
            if t - self.boot_t >= BOOT_TIME_S - 1e-12:
                self._finish_boot(t)
            else:
                return
        self.physics(t, dt)
        if self.state == self._operational_state and t - self.last_host_t > self.config["watchdog_timeout"]:
            self.raise_fault(t, "WATCHDOG", value=t - self.last_host_t)
        if t >= self.next_status_t - 1e-9:
            self.next_status_t = _next(self.next_status_t, self.config["status_period"], t)
            self.send_status(t)
        if t >= self.next_hb_t - 1e-9:
            self.next_hb_t = _next(self.next_hb_t, self.config["heartbeat_period"], t)
            self._send_heartbeat(t)

    def physics(self, t: float, dt: float) -> None:
        """Hook: advance the device's physics by ``dt`` to ``t``; raise faults it detects."""

    def next_wake(self, t: float) -> float:
        """After a tick at ``t``: the earliest simulated time at which :meth:`tick` can act again (finish
        booting, physics, watchdog, STATUS, HEARTBEAT), provided nothing reaches the device meanwhile.  The
        simulator skips the substeps before it and asks again after every frame or fault event addressed to
        the device.  Waking early is always safe (a tick with nothing due does nothing)."""
        if self.state == self._boot_state:
            return self.boot_t + BOOT_TIME_S
        physics_due = self.physics_wake(t)
        if physics_due <= t:
            return physics_due               # moving: the next substep in any case
        # min(next_status_t, next_hb_t, physics_due), then min(due, watchdog): min keeps its first
        # argument unless a later one is smaller, as these tests do (NaNs included)
        due = self.next_status_t
        if self.next_hb_t < due:
            due = self.next_hb_t
        if physics_due < due:
            due = physics_due
        if self.state == self._operational_state:
            watchdog_due = self.last_host_t + self.config["watchdog_timeout"]
            if watchdog_due < due:
                due = watchdog_due
        return due

    def physics_wake(self, t: float) -> float:
        """Hook: the next time :meth:`physics` changes anything if nothing reaches the device (``t``: it acts
        on every substep; ``math.inf``: it stays as it is until a command, a fault or a reboot)."""
        return t

    def send_status(self, t: float) -> None:
        """Hook: queue STATUS (and STATUS2)."""

    def _send_heartbeat(self, t: float) -> None:
        self._queue(t, "HEARTBEAT", state=self.state, fault_code=self.fault_code, counter=self.hb_counter & 0xFF,
                    rx_errors=min(self.rx_errors, 255))
        self.hb_counter = (self.hb_counter + 1) & 0xFF

    # -- sending -------------------------------------------------------------------------------
    def _queue(self, t: float, kind: str, **signals) -> None:
        """Encode (values clipped to the message's range: a real sensor saturates at its wire range).  After
        the first frame of a kind, through the kind's generated encoder (:mod:`firmware_sim.frame_encoder`);
        what it leaves (a missing signal, a value that is not finite) and the kinds it does not handle go
        through :meth:`_cached_payload`."""
        fast = self._fast.get(kind)
        if fast is None:
            msg = self._first_encode(kind, signals)
            msg.timestamp = t
        else:
            encode = fast[3]
            data = None if encode is None else encode(signals)
            if data is None:
                data = self._cached_payload(kind, signals, fast)
            msg = new_frame(fast[1], data, t)
        self.outbox.append(msg)

    def _cached_payload(self, kind: str, signals: dict, fast: tuple) -> bytes:
        """The payload through :meth:`_payload`.  The payloads of a kind without float32 signals are kept by
        their values (a held drive, a heartbeat: the same values give the same bytes again, clipping
        included)."""
        payloads = fast[2]
        if payloads is None:
            return self._payload(kind, signals, fast)
        key = tuple(signals.items())        # before clipping (which edits ``signals``)
        data = payloads.get(key)
        if data is None:
            data = self._payload(kind, signals, fast)
            if len(payloads) >= PAYLOAD_CACHE_SIZE:
                payloads.clear()
            payloads[key] = data
        return data

    def _clip(self, kind: str, signals: dict) -> bool:
        """Clip float values to the message's range in place; False if one is not finite (EMCY.value may)."""
        limits = self._limits.get(kind)
        finite = True
        if limits is not None:
            for k, v in signals.items():
                if isinstance(v, float):
                    if math.isfinite(v):
                        lo, hi = limits[k]
                        if lo is not None and v < lo:
                            signals[k] = lo
                        elif hi is not None and v > hi:
                            signals[k] = hi
                    elif not (kind == "EMCY" and k == "value"):
                        finite = False
        else:
            finite = not any(isinstance(v, float) and not math.isfinite(v) for k, v in signals.items()
                             if not (kind == "EMCY" and k == "value"))
        return finite

    def _first_encode(self, kind: str, signals: dict) -> can.Message:
        """The first frame of a kind through every check of the codec; later frames of the kind go through
        the same DBC message directly (values are clipped to the message's range first)."""
        self._clip(kind, signals)
        msg = self.codec.encode(self.device_class, kind, self.node, **signals)
        packer = self.codec.packer(self.device_class, kind, self.node)
        has_float = packer is None or any(f[4] for f in packer.root + sum(packer.branches.values(), ()))
        self._fast[kind] = (packer or self.codec.dbc_message(self.device_class, kind, self.node),
                            msg.arbitration_id, None if has_float else {},
                            frame_encoder(packer, self._limits.get(kind), kind))
        return msg

    def _payload(self, kind: str, signals: dict, fast: tuple) -> bytes:
        if not self._clip(kind, signals):
            self.codec.encode(self.device_class, kind, self.node, **signals)   # raises ProtocolError
        packer = fast[0]
        if isinstance(packer, MessagePacker):
            return packer.encode(signals)
        return packer.encode(signals, scaling=True, strict=False)

    def saturate(self, value: float, full_scale: float) -> tuple[float, bool]:
        """Apply injected actuator saturation: clip |value| to ``saturation_limit * full_scale``."""
        if self.saturation_limit is None:
            return value, False
        cap = self.saturation_limit * full_scale
        if abs(value) > cap:
            return math.copysign(cap, value), True
        return value, False

    def describe(self) -> dict:
        return {"state": self.spec.state_name(self.state), "fault": self.spec.fault_name(self.fault_code),
                "rx_errors": self.rx_errors}


_new_message = can.Message.__new__


def new_frame(frame_id: int, data: bytes, t: float) -> can.Message:
    """``can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)`` stamped ``t``: the same
    fields, set slot by slot (without the constructor's argument handling)."""
    msg = _new_message(can.Message)
    msg.timestamp = t
    msg.arbitration_id = frame_id
    msg.is_extended_id = False
    msg.is_remote_frame = False
    msg.is_error_frame = False
    msg.channel = None
    msg.is_fd = False
    msg.is_rx = True
    msg.bitrate_switch = False
    msg.error_state_indicator = False
    msg.data = payload = bytearray(data)
    msg.dlc = len(payload)
    return msg


def _next(scheduled: float, period: float, now: float) -> float:
    """Next due time on the period grid; skips missed slots instead of bursting."""
    nxt = scheduled + period
    if nxt <= now:
        nxt = now + period
    return nxt
