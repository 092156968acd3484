"""Device proxies for CANopen bench entries: the same classes, states, SI signals and commands as the
project's protocol, spoken as CiA 402 (drives) and CiA 401 (analog I/O channels).

Each proxy subclasses the vsbench proxy of its device class and replaces only the wire: ``send_command``
(the single place where a vsbench proxy sends a COMMAND) becomes RPDO content, ``on_pdo`` fills ``status``
with the vsbench STATUS/STATUS2 signal names in SI units, and ``update_state`` maps NMT + CiA 402 state to
the spec states (BOOT, PREOP, OPERATIONAL, STOPPED, FAULT).  Limits are still checked by the vsbench
proxy code before ``send_command`` is reached, so nothing is sent on a bad value.

State mapping: no heartbeat -> None; boot-up, or pre-operational before the arming SDOs are confirmed ->
BOOT; pre-operational -> PREOP; NMT stopped -> STOPPED; operational -> OPERATIONAL for an I/O module, and
for a drive OPERATIONAL only in OPERATION ENABLED (FAULT / FAULT REACTION ACTIVE -> FAULT, the other CiA 402
states -> STOPPED: the host walks the drive to enabled, one transition per control cycle, after START).
"""
from __future__ import annotations

import math
import struct
from collections import deque

from canopen.profiles.p402 import State402

from host.canopen.master import NMT_BOOTUP, NMT_OPERATIONAL, NMT_PREOP, NMT_STOPPED, _event
from host.devices.actuators import MOTOR_MODES, DaqProxy, MotorProxy, RegulatorProxy, SmaProxy
from host.devices.base import CommandError, ConfigError
from host.devices.sensors import LoadcellProxy
from protocol.bench_canopen import RAW_I16, channel_slot

_MODE_NAMES = {v: k for k, v in MOTOR_MODES.items()}
CW_NEW_SETPOINT, CW_CHANGE_IMMEDIATELY, CW_FAULT_RESET = 0x10, 0x20, 0x80
SW_TARGET_REACHED, SW_INTERNAL_LIMIT, SW_FOLLOWING_ERROR = 1 << 10, 1 << 11, 1 << 13
# Assumed for a CiA 401 regulator: "at set-point" within 1 % of the regulator's pressure limit.
AT_SETPOINT_FRACTION = 0.01


def state_402(statusword: int) -> str:
    """CiA 402 state name of a statusword (the canopen library's p402 masks)."""
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return name
    return "NOT READY TO SWITCH ON"


class CanopenProxyMixin:
    """What every CANopen proxy shares: its node link, state derivation, configuration by SDO."""

    link = None

    def _attach(self) -> None:
        self.link = self.node.canopen.attach(self)
        self._host_params: dict[str, float] = {}

    # -- state -------------------------------------------------------------------------------
    def derived_state(self) -> tuple[str | None, str]:
        link = self.link
        if link.config_error is not None:
            return "FAULT", "CONFIG_REJECTED"
        s = link.nmt_state
        if s is None:
            return None, "NONE"
        if s == NMT_BOOTUP or (s == NMT_PREOP and not link.configured):
            return "BOOT", "NONE"
        if s == NMT_PREOP:
            return "PREOP", "NONE"
        if s == NMT_STOPPED:
            return "STOPPED", "NONE"
        if s == NMT_OPERATIONAL:
            return self.operational_state()
        return "STOPPED", "NONE"

    def operational_state(self) -> tuple[str, str]:
        return "OPERATIONAL", "NONE"

    def update_state(self, t: float) -> list:
        state, fault = self.derived_state()
        if fault == "NONE" and state == "FAULT" and self.last_emcy:
            fault = self.last_emcy.get("fault", "NONE")
        events = []
        if state != self.state:
            events.append(_event(t, "state_change", self.name, {"from": self.state, "to": state, "fault": fault,
                                                                "node_id": self.link.node_id}))
        self.state, self.fault = state, fault
        return events

    def on_pdo(self, service: str, data: bytes, t: float) -> list:
        return []

    def on_frame(self, frame, t: float) -> list:      # never called: CANopen frames bypass the vsbench codec
        return []

    def clear_fault(self) -> None:
        pass

    # -- configuration -----------------------------------------------------------------------
    def param(self, name: str) -> float:
        if name in self._host_params:
            return self._host_params[name]
        return super().param(name)

    def sdo_objects(self, param: str, value: float) -> list[tuple[int, int, int, str]]:
        """(index, subindex, raw, what) written for a [devices.params] parameter (none: host-side limit)."""
        return []

    def config(self, op: str, param: str | None = None, value: float = 0.0, timeout_s: float | None = None,
               retries: int = 0) -> float:
        """WRITE: the host-side limit, plus its CANopen object(s) by SDO (the clock is pumped while waiting:
        ``node.wait_for``); READ: the value in force on the host; TARE: ``tare()``.  Others are refused."""
        if op == "TARE" and hasattr(self, "tare"):
            self.tare()
            return 0.0
        if param is None or op not in ("READ", "WRITE"):
            raise ConfigError(f"{self.name}: {op} is not supported by a {self.entry.driver} device")
        p = self.cls.params.get(param)
        if p is None:
            raise CommandError(f"{self.name}: unknown {self.entry.device_class} parameter {param!r}")
        if op == "READ":
            return self.param(param)
        if not p.writable:
            raise CommandError(f"{self.name}: parameter {param} is read-only")
        v = self.check_range(param, value, p.minimum, p.maximum, p.unit)
        transfers = [self.link.write(i, s, raw, what) for i, s, raw, what in self.sdo_objects(param, v)]
        transfers = [t for t in transfers if t is not None]
        if transfers:
            timeout = (timeout_s or 0.25) * (retries + 1)
            self.node.wait_for(lambda: all(t.finished for t in transfers), timeout)
            bad = [t for t in transfers if t.error is not None or not t.finished]
            if bad:
                raise ConfigError(f"{self.name}: {param} = {v:g}: SDO {bad[0].describe()} "
                                  f"{bad[0].error or 'unanswered'}")
        self._host_params[param] = v
        return v


class Cia402MotorProxy(CanopenProxyMixin, MotorProxy):
    """A motor on a CiA 402 drive, in profile position (pp) or cyclic synchronous position (csp).

    ``move_to`` sets the target position (increments = m x counts_per_m); ``set_velocity`` in csp moves
    the target by v x cycle each control cycle (within the software limits), in pp only 0 (hold) is
    accepted; ``set_current`` is refused (no torque mode is configured); ``safe()`` commands quick stop.
    """

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self._attach()
        self.cfg = entry.canopen
        self.counts = self.cfg.counts_per_m
        self.statusword: int | None = None
        self.state_402: str | None = None
        self.position_counts: int | None = None
        self.target_counts: int | None = None
        self.velocity_m_s = 0.0
        self.velocity_mode = False
        self.want: str | None = None              # "enabled" after START, "quickstop" after safe()
        self.controlword = 0
        self._new_setpoint = False
        self._fault_reset = False
        self._tpdo2: dict = {}

    # -- commands (called by MotorProxy's move_to / set_velocity / set_current / disable) -------
    def send_command(self, **signals) -> None:
        mode = _MODE_NAMES[int(signals["mode"])]
        if mode == "CURRENT":
            raise CommandError(f"{self.name}: a cia402 drive in {self.cfg.mode} takes no current set-point "
                               f"(no torque mode configured)")
        if mode == "POSITION":
            self.target_counts = round(float(signals["position_setpoint"]) * self.counts)
            self.velocity_mode = False
            self._new_setpoint = True
        elif mode == "VELOCITY":
            v = float(signals["velocity_setpoint"])
            if self.cfg.mode == "pp" and v != 0.0:
                raise CommandError(f"{self.name}: a cia402 drive in pp moves to positions; velocity {v:g} m/s "
                                   f"needs mode = \"csp\"")
            if not self.velocity_mode and self.position_counts is not None and self.target_counts is None:
                self.target_counts = self.position_counts
            self.velocity_mode, self.velocity_m_s = True, v
        else:                       # DISABLE: hold where it is (leaving OPERATION ENABLED reads as a stop)
            self.velocity_mode, self.velocity_m_s = True, 0.0
        self.last_command = dict(signals)
        self.last_command_t = self.node.clock.now()

    def refresh(self, now: float, period_s: float) -> None:
        """Nothing to re-send: the control cycle sends RPDO1 (controlword and target) every cycle."""

    def safe(self) -> None:
        self.want = "quickstop"
        self.controlword = State402.CW_QUICK_STOP
        self._send_rpdo()

    def on_nmt(self, command: str) -> None:
        if command == "START":
            if self.want != "quickstop" or self.state_402 != "OPERATION ENABLED":
                self.want = "enabled"
        elif command in ("STOP", "PREOP", "RESET"):
            self.want = None

    def clear_fault(self) -> None:
        self._fault_reset = True

    # -- the CiA 402 state machine, one step per control cycle ----------------------------------
    def cycle(self, now: float, dt: float) -> None:
        if self.link.nmt_state != NMT_OPERATIONAL or self.state_402 is None:
            return
        state = self.state_402
        if state != "OPERATION ENABLED" and self.position_counts is not None and not self.velocity_mode:
            self.target_counts = self.position_counts           # enable where the axis is: no jump
        if self._fault_reset and state in ("FAULT", "FAULT REACTION ACTIVE"):
            # fault reset is the rising edge of bit 7: 0 for one cycle, then 0x80
            self.controlword = CW_FAULT_RESET if self.controlword == 0 else 0
            if self.controlword == CW_FAULT_RESET:
                self._fault_reset = False
        elif self.want == "quickstop":
            self.controlword = State402.CW_QUICK_STOP
        elif self.want == "enabled":
            if state == "OPERATION ENABLED":
                self.controlword = State402.CW_OPERATION_ENABLED
            elif state not in ("FAULT", "FAULT REACTION ACTIVE"):
                nxt = State402.next_state_indirect(state)
                self.controlword = State402.TRANSITIONTABLE.get((state, nxt), self.controlword)
        else:
            self.controlword = State402.CW_DISABLE_VOLTAGE if state == "OPERATION ENABLED" else self.controlword
        if state == "OPERATION ENABLED" and self.velocity_mode and self.target_counts is not None \
                and self.cfg.mode == "csp":
            lo, hi = (round(x * self.counts) for x in self.position_limits())
            self.target_counts = max(lo, min(hi, self.target_counts + round(self.velocity_m_s * dt * self.counts)))
        cw = self.controlword
        if self.cfg.mode == "pp" and cw == State402.CW_OPERATION_ENABLED and state == "OPERATION ENABLED":
            cw |= CW_CHANGE_IMMEDIATELY
            if self._new_setpoint:
                cw |= CW_NEW_SETPOINT        # rising edge of bit 4: the drive takes the new target
                self._new_setpoint = False
        self._send_rpdo(cw)

    def _send_rpdo(self, cw: int | None = None) -> None:
        target = self.target_counts if self.target_counts is not None else (self.position_counts or 0)
        cob = 0x200 + self.link.node_id
        self.link.master.send(cob, struct.pack("<Hi", self.controlword if cw is None else cw, int(target)))

    # -- feedback ----------------------------------------------------------------------------
    def on_pdo(self, service: str, data: bytes, t: float) -> list:
        if service == "TPDO1" and len(data) >= 6:
            sw, pos = struct.unpack_from("<Hi", data)
            self.statusword, self.position_counts = sw, pos
            self.state_402 = state_402(sw)
            target = self.target_counts if self.target_counts is not None else pos
            self.status = {"position": pos / self.counts, **self._tpdo2}
            self.status_t = t
            cmd = self.last_command or {}
            self.status2 = {"mode": int(cmd.get("mode", 0)), "enabled": int(self.state_402 == "OPERATION ENABLED"),
                            "at_target": int(bool(sw & SW_TARGET_REACHED)), "limit": int(bool(sw & SW_INTERNAL_LIMIT)),
                            "saturated": 0, "following_error": (target - pos) / self.counts,
                            "supply_voltage": math.nan, "seq": int(cmd.get("seq", 0))}
            self.on_status(self.status, t)
            return self.update_state(t)
        if service == "TPDO2" and len(data) >= 6:
            vel, cur = struct.unpack_from("<ih", data)
            self._tpdo2 = {"velocity": vel / self.cfg.velocity_scale, "current": cur / self.cfg.current_units_per_a}
            self.status.update(self._tpdo2)
        return []

    def operational_state(self) -> tuple[str, str]:
        s = self.state_402
        if s == "OPERATION ENABLED":
            return "OPERATIONAL", "NONE"
        if s in ("FAULT", "FAULT REACTION ACTIVE"):
            return "FAULT", (self.last_emcy or {}).get("fault", "NONE")
        return "STOPPED", "NONE"

    def sdo_objects(self, param: str, value: float) -> list[tuple[int, int, int, str]]:
        if param == "position_min":
            return [(0x607D, 1, round(value * self.counts), "software position limit min")]
        if param == "position_max":
            return [(0x607D, 2, round(value * self.counts), "software position limit max")]
        if param == "max_velocity":
            return [(0x6081, 0, round(value * self.cfg.velocity_scale), "profile velocity")]
        if param == "max_following_error" and self.cfg.following_error_window_m is None:
            return [(0x6065, 0, round(value * self.counts), "following error window")]
        return []


class _ChannelMixin(CanopenProxyMixin):
    """A bench entry on channels of a CiA 401 module (several entries may share the module)."""

    def _attach(self) -> None:
        super()._attach()
        self.cfg = self.entry.canopen
        self.slots = {role: channel_slot(self.cfg, role) for role in self.cfg.channels}
        self.raw: dict[str, int] = {}

    def on_pdo(self, service: str, data: bytes, t: float) -> list:
        got = False
        for role, (pdo, pos) in self.slots.items():
            if pdo == service and len(data) >= 2 * pos + 2:
                self.raw[role] = int.from_bytes(data[2 * pos:2 * pos + 2], "little", signed=True)
                got = True
        if got:
            self.on_channels(t)
        return []

    def on_channels(self, t: float) -> None:
        """Class hook: ``self.raw`` has new input values."""

    def raw_output(self, role: str, value_si: float) -> int:
        """The raw 16-bit value of an output channel; CommandError when it does not fit (nothing sent)."""
        raw = self.cfg.to_raw(role, value_si)
        if not RAW_I16[0] <= raw <= RAW_I16[1]:
            raise CommandError(f"{self.name}: {value_si:g} on channel {role} is raw {raw}, outside the 16-bit "
                               f"output range")
        return raw

    def output(self, role: str, value_si: float) -> None:
        pdo, pos = self.slots[role]
        self.link.send_output(pdo, pos, self.raw_output(role, value_si))

    def value(self, role: str) -> float | None:
        raw = self.raw.get(role)
        return None if raw is None else self.cfg.from_raw(role, raw)


class Cia401LoadcellProxy(_ChannelMixin, LoadcellProxy):
    """A load cell (force sensor amplifier) on an analog input: force = raw x scale + offset - tare."""

    TARE_HISTORY = 64

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self._attach()
        self.tare_n = 0.0
        self.tared = False
        self._recent: deque = deque(maxlen=self.TARE_HISTORY)

    def on_channels(self, t: float) -> None:
        raw = self.raw.get("input")
        if raw is None:
            return
        f = self.cfg.from_raw("input", raw)
        self._recent.append(f)
        self.status = {"force": f - self.tare_n, "raw_counts": raw, "saturated": int(raw in RAW_I16),
                       "tared": int(self.tared), "stale": 0}
        self.status_t = t

    def tare(self, averaging: int = 1) -> None:
        """Host-side tare: the mean of the last ``averaging`` readings becomes zero."""
        n = max(1, min(int(averaging), len(self._recent)))
        if not self._recent:
            raise CommandError(f"{self.name}: no reading to tare yet")
        recent = list(self._recent)[-n:]
        self.tare_n = sum(recent) / n
        self.tared = True
        self.last_command, self.last_command_t = {"action": 1, "averaging": n}, self.node.clock.now()


class Cia401RegulatorProxy(_ChannelMixin, RegulatorProxy):
    """A pressure regulator commanded on an analog output, read back on a monitor input (a composite)."""

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self._attach()

    def send_command(self, **signals) -> None:
        vent = bool(signals.get("vent", 0))
        sp = 0.0 if vent else float(signals["pressure_setpoint"])
        self.output("output", sp)
        self.last_command = {"pressure_setpoint": sp, "vent": int(vent)}
        self.last_command_t = self.node.clock.now()

    def on_channels(self, t: float) -> None:
        p = self.value("monitor")
        if p is None:
            return
        cmd = self.last_command or {}
        sp = float(cmd.get("pressure_setpoint", 0.0))
        self.status = {"pressure": p, "pressure_setpoint": sp, "venting": int(cmd.get("vent", 0)),
                       "saturated": int(self.raw.get("monitor") in RAW_I16),
                       "at_setpoint": int(abs(p - sp) <= AT_SETPOINT_FRACTION * self.param("max_pressure")),
                       "holding": 0}
        self.status_t = t


class Cia401SmaProxy(_ChannelMixin, SmaProxy):
    """An analog-commanded SMA current driver: set-point on an output, measured current on ``monitor`` if any."""

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self._attach()

    def send_command(self, **signals) -> None:
        i = float(signals["current_setpoint"]) if signals.get("enable") else 0.0
        self.output("output", i)
        self.last_command = {"current_setpoint": i, "enable": int(i > 0)}
        self.last_command_t = self.node.clock.now()
        if "monitor" not in self.slots:
            self._status(i, self.node.clock.now())

    def on_channels(self, t: float) -> None:
        if "monitor" in self.slots and self.value("monitor") is not None:
            self._status(self.value("monitor"), t)

    def _status(self, current: float, t: float) -> None:
        cmd = self.last_command or {}
        self.status = {"current": current, "duty": math.nan, "temperature": math.nan,
                       "enabled": int(cmd.get("enable", 0)), "overtemp": 0, "limited": 0}
        self.status_t = t


class Cia401DaqProxy(_ChannelMixin, DaqProxy):
    """DAQ channels ai0..ai7 / ao0..ao3 on a module's analog inputs and outputs (volts by scale/offset)."""

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self._attach()

    def send_command(self, **signals) -> None:
        for key, v in signals.items():            # every value checked before the first is sent
            if key not in self.slots and float(v) != 0.0:
                raise CommandError(f"{self.name}: {key} has no output channel in [devices.canopen] channels")
        raws = {key: self.raw_output(key, float(v)) for key, v in signals.items() if key in self.slots}
        for key, raw in raws.items():
            self.link.send_output(*self.slots[key], raw)
        self.last_command, self.last_command_t = dict(signals), self.node.clock.now()

    def on_channels(self, t: float) -> None:
        self.status = {role: self.value(role) for role in self.slots if role.startswith("ai") and role in self.raw}
        self.status_t = t


PROXIES = {("cia402", "motor"): Cia402MotorProxy, ("cia401", "loadcell"): Cia401LoadcellProxy,
           ("cia401", "regulator"): Cia401RegulatorProxy, ("cia401", "sma"): Cia401SmaProxy,
           ("cia401", "daq"): Cia401DaqProxy}
