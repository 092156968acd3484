"""Common device proxy: heartbeat and state tracking, latest status with its age, config requests,
command validation against the device's configured limits (nothing is sent on bad input)."""
from __future__ import annotations

import math

from host.events import NodeEvent

_NO_EVENTS = ()
_RECEIVERS = {"STATUS2": "_take_status2", "HEARTBEAT": "_take_heartbeat", "EMCY": "_take_emcy",
              "CONFIG_RESP": "_take_config_response"}     # kind -> DeviceProxy method (STATUS: see receiver)


class CommandError(ValueError):
    """A command refused on the host before anything was sent; the text names device, signal and limits."""


class ConfigError(RuntimeError):
    """A configuration request that timed out or was refused by the device."""


class DeviceProxy:
    """One bench device as seen from the host, in SI units.

    ``state`` / ``fault`` are names from the spec (None before the first heartbeat); ``status`` holds the
    latest STATUS (and STATUS2) signals, ``status_t`` their clock time; ``age(now)`` the age of the status.
    """

    device_class = ""
    actuator = False

    def __init__(self, entry, node) -> None:
        self.entry, self.node = entry, node
        self.name = entry.name
        self.spec = node.spec
        self.cls = self.spec.classes[entry.device_class]
        self.state: str | None = None
        self.fault: str | None = None
        self.heartbeat_t: float | None = None
        self.heard_t: float | None = None          # any frame from this device
        self.heartbeat_counter: int | None = None
        self.heartbeats = 0
        self.rx_errors = 0
        self.lost = False
        self.status: dict = {}
        self.status_t: float | None = None
        self.status2: dict = {}
        self.last_emcy: dict | None = None
        self._config_seq = 0
        self._config_responses: dict[int, dict] = {}
        self.last_command: dict | None = None
        self.last_command_t: float | None = None
        self._columns = ColumnNames(self.name)      # signal -> signals.csv column name, for row()

    # -- limits ------------------------------------------------------------------------------
    def param(self, name: str) -> float:
        """Configured value of parameter ``name``: the bench's initial config, else the spec default."""
        if name in self.entry.params:
            return float(self.entry.params[name])
        p = self.cls.params[name]
        if p.default is None:
            raise KeyError(f"{self.name}: parameter {name} has no default")
        return float(p.default)

    def check_range(self, signal: str, value, lo: float, hi: float, unit: str) -> float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise CommandError(f"{self.name}: {signal} {value!r} is not a number") from None
        if not math.isfinite(v):
            raise CommandError(f"{self.name}: {signal} {value!r} is not finite")
        if not lo <= v <= hi:
            raise CommandError(f"{self.name}: {signal} {v:g} {unit} outside [{lo:g}, {hi:g}] {unit}")
        return v

    # -- frames ------------------------------------------------------------------------------
    def on_frame(self, frame, t: float) -> list:
        """Take one decoded frame of this device (clock time ``t``); returns the events it raises."""
        return list(self.receiver(frame.kind)(frame.signals, t))

    def receiver(self, kind: str):
        """The bound method taking the signals of a ``kind`` frame and its time, returning its events (a
        sequence): what ``on_frame`` does for that kind.  It never modifies the signals it is given, so the
        node may hand every frame with the same payload the same dict."""
        if kind == "STATUS":
            plain = getattr(self.on_status, "__func__", None) is DeviceProxy.on_status
            return self._take_plain_status if plain else self._take_status
        return getattr(self, _RECEIVERS.get(kind, "_take_other"))

    def _take_plain_status(self, s: dict, t: float) -> tuple:
        self.heard_t = t
        self.status = dict(s)
        self.status_t = t
        return _NO_EVENTS

    def _take_status(self, s: dict, t: float) -> tuple:
        self.heard_t = t
        self.status = dict(s)
        self.status_t = t
        self.on_status(s, t)
        return _NO_EVENTS

    def _take_status2(self, s: dict, t: float) -> tuple:
        self.heard_t = t
        self.status2 = dict(s)
        return _NO_EVENTS

    def _take_heartbeat(self, s: dict, t: float) -> list:
        self.heard_t = t
        return self._on_heartbeat(s, t)

    def _take_emcy(self, s: dict, t: float) -> list:
        self.heard_t = t
        fault = self.spec.fault_name(int(s["fault_code"]))
        self.last_emcy = {"fault": fault, "state": self.spec.state_name(int(s["state"])),
                          "detail": int(s["detail"]), "value": _finite_or_none(s["value"])}
        latching = self.spec.faults[fault].latching if fault in self.spec.faults else True
        return [NodeEvent(t, "emcy", self.name, {**self.last_emcy, "latching": latching})]

    def _take_config_response(self, s: dict, t: float) -> tuple:
        self.heard_t = t
        self._config_responses[int(s["seq"])] = dict(s)
        return _NO_EVENTS

    def _take_other(self, s: dict, t: float) -> tuple:
        self.heard_t = t
        return _NO_EVENTS

    def on_status(self, signals: dict, t: float) -> None:
        """Class hook after a STATUS frame."""

    def _on_heartbeat(self, s: dict, t: float) -> list:
        events = []
        state = self.spec.state_name(int(s["state"]))
        fault = self.spec.fault_name(int(s["fault_code"]))
        counter = int(s["counter"])
        if self.lost:
            self.lost = False
            events.append(NodeEvent(t, "heartbeat_back", self.name, {"state": state}))
        rebooted = False
        if self.heartbeat_counter is not None:
            expected_wrap = self.heartbeat_counter == 255 and counter == 0
            if counter < self.heartbeat_counter and not expected_wrap:
                rebooted = True
        if self.state is not None and state == "BOOT":
            rebooted = True
        if fault == "REBOOTED" and self.fault != "REBOOTED" and self.state is not None:
            rebooted = True
        if rebooted:
            events.append(NodeEvent(t, "reboot", self.name, {"counter": counter, "previous_counter":
                                                            self.heartbeat_counter, "state": state}))
        if state != self.state:
            events.append(NodeEvent(t, "state_change", self.name, {"from": self.state, "to": state,
                                                                   "fault": fault}))
        self.state, self.fault = state, fault
        self.heartbeat_counter = counter
        self.heartbeat_t = t
        self.heartbeats += 1
        self.rx_errors = int(s["rx_errors"])
        return events

    def age(self, now: float) -> float:
        """Seconds since the latest STATUS (inf before the first)."""
        return math.inf if self.status_t is None else now - self.status_t

    # -- commands ----------------------------------------------------------------------------
    def send_command(self, **signals) -> None:
        self.node.encode_and_send(self.entry.device_class, "COMMAND", self.entry.node, **signals)
        self.last_command = dict(signals)
        self.last_command_t = self.node.clock.now()

    def refresh(self, now: float, period_s: float) -> None:
        """Re-send the latest command when older than ``period_s`` (covers a dropped frame)."""
        if self.last_command is not None and self.last_command_t is not None and \
                now - self.last_command_t >= period_s and self.state == "OPERATIONAL":
            self.send_command(**self.last_command)

    def safe(self) -> None:
        """Command this device's safe state (class-specific; sensors do nothing)."""

    # -- configuration -----------------------------------------------------------------------
    def config(self, op: str, param: str | None = None, value: float = 0.0, timeout_s: float | None = None,
               retries: int = 0) -> float:
        """CONFIG_REQ ``op`` (READ/WRITE/TARE/CALIBRATE/RESTORE_DEFAULTS) and wait for the response.

        A request with no response within ``timeout_s`` is sent again (new sequence number) up to
        ``retries`` times.  Returns the value in force; raises :class:`ConfigError` on a final timeout or a
        result other than OK."""
        pid = 0
        if param is not None:
            p = self.cls.params.get(param)
            if p is None:
                raise CommandError(f"{self.name}: unknown {self.entry.device_class} parameter {param!r}")
            if op == "WRITE":
                if not p.writable:
                    raise CommandError(f"{self.name}: parameter {param} is read-only")
                value = self.check_range(param, value, p.minimum, p.maximum, p.unit)
            pid = p.id
        timeout = self.spec.config_response_timeout_s if timeout_s is None else timeout_s
        for attempt in range(retries + 1):
            seq = self._config_seq
            self._config_seq = (self._config_seq + 1) & 0xFF
            self._config_responses.pop(seq, None)
            self.node.encode_and_send(self.entry.device_class, "CONFIG_REQ", self.entry.node,
                                      op=self.spec.config_ops[op], param=pid, seq=seq, value=float(value))
            if self.node.wait_for(lambda: seq in self._config_responses, timeout):
                break
        else:
            raise ConfigError(f"{self.name}: no CONFIG_RESP to {op} {param or ''} within {timeout:g} s "
                              f"({retries + 1} attempt{'s' if retries else ''})")
        resp = self._config_responses.pop(seq)
        result = next((k for k, v in self.spec.config_results.items() if v == int(resp["result"])), "?")
        if result != "OK":
            raise ConfigError(f"{self.name}: {op} {param or ''} refused: {result}")
        return float(resp["value"])

    def read_param(self, param: str, timeout_s: float | None = None, retries: int = 0) -> float:
        return self.config("READ", param, timeout_s=timeout_s, retries=retries)

    def write_param(self, param: str, value: float, timeout_s: float | None = None, retries: int = 0) -> float:
        return self.config("WRITE", param, value, timeout_s=timeout_s, retries=retries)

    # -- signals for the run directory -------------------------------------------------------
    def columns(self) -> list[tuple[str, str]]:
        """(column name, unit) of this device in signals.csv, e.g. ("rod11.position", "m")."""
        out = [(f"{self.name}.state", "")]
        for kind in ("STATUS", "STATUS2") if self.cls.has_status2 else ("STATUS",):
            for sig in self.node.codec.signal_names(self.entry.device_class, kind):
                out.append((f"{self.name}.{sig}", _unit(self.node.codec, self.entry.device_class, kind, sig)))
        return out

    def row(self) -> dict:
        """This device's signals.csv values: its state, then its latest STATUS and STATUS2 signals."""
        column = self._columns
        if column.prefix != self.name:
            column = self._columns = ColumnNames(self.name)
        values = {column["state"]: self.state or ""}
        status, status2 = self.status, self.status2
        values.update(zip(map(column.__getitem__, status), status.values()))
        if status2:
            values.update(zip(map(column.__getitem__, status2), status2.values()))
        return values


class ColumnNames(dict):
    """signal -> signals.csv column name ``"<device>.<signal>"``, made once per signal on first use."""

    def __init__(self, prefix: str) -> None:
        super().__init__()
        self.prefix = prefix

    def __missing__(self, signal: str) -> str:
        name = self[signal] = f"{self.prefix}.{signal}"
        return name


def _finite_or_none(v) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _unit(codec, device_class: str, kind: str, sig: str) -> str:
    msg = codec.db.get_message_by_frame_id(codec.frame_id(device_class, kind, 0))
    return msg.get_signal_by_name(sig).unit or ""
