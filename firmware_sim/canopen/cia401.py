"""A CiA 401 analog I/O module: one CANopen node serving several bench entries, one per channel set.

Each bench entry with ``driver = "cia401"`` keeps its class (load cell, regulator, SMA driver, DAQ) and is,
for the plant, exactly that device's firmware (same physics, same attributes: ``true_force_n``,
``pressure_pa``, ``current_a``, ``ai_true_v``); its ``[devices.canopen] channels`` table names which
analog input (0x6401 sub n) and analog output (0x6411 sub n) of the module carry its signals, ``scale``
and ``offset`` convert them (SI = raw * scale + offset):

    loadcell   input   the amplifier's force reading, N (bridge offset, drift and noise as the load cell's)
    regulator  output  pressure set-point, Pa         monitor  the regulator's pressure monitor, Pa
    sma        output  current set-point, A           monitor  the driver's current, A
    daq        ai0..ai7 inputs, V                     ao0..ao3 outputs, V

The module (:class:`Cia401Module`) owns the node (:class:`firmware_sim.canopen.node.CanopenNode`): its
analog inputs are read live from the channels when a TPDO is built or an SDO upload asks, and a write of
an analog output (RPDO or SDO) is handed to the channel at once.  A consumed heartbeat that times out
(0x1016) sends EMCY 0x8130 and puts every channel's outputs in its safe state (assumed error reaction: the
class's safe state, as the project's firmware does on a watchdog).  The module steps once per substep,
after all its channels have (they call :meth:`Cia401Module.channel_ticked` from their ``tick``); its frames
go out through the first channel's outbox.
"""
from __future__ import annotations

import math

from firmware_sim.canopen.factory import canopen_config
from firmware_sim.canopen.node import (
    EMCY_HEARTBEAT,
    ERROR_REGISTER_COMMUNICATION,
    CanopenNode,
    NodeApplication,
)
from firmware_sim.daq import DaqFirmware
from firmware_sim.loadcell import LoadCellFirmware
from firmware_sim.regulator import RegulatorFirmware
from firmware_sim.sma import SmaDriverFirmware

INT16_MIN, INT16_MAX = -(2 ** 15), 2 ** 15 - 1
EMCY_CODES = {"SENSOR": 0x5000, "OVER_TEMPERATURE": 0x4210}   # other faults: 0x1000 generic
EMCY_REPEAT_S = 0.1           # assumed: a persisting channel fault (e.g. a NaN input) repeats its EMCY at most at 10 Hz


class Cia401Channel:
    """Mixin over a sensor / actuator firmware class: its signals on module channels instead of vsbench frames."""

    input_roles: tuple = ()
    output_roles: tuple = ()

    def _init_physics(self) -> None:
        super()._init_physics()
        self.co_cfg = canopen_config(self.entry)
        self.module: Cia401Module | None = None
        self.latched: str | None = None          # a latching fault's name until the module is reset
        self._emcy_t: dict[str, float] = {}
        self._check_channels()

    def _check_channels(self) -> None:
        known = set(self.input_roles) | set(self.output_roles)
        for role, number in self.co_cfg.channels.items():
            if role not in known:
                raise ValueError(f"device {self.name}: cia401 channel {role!r} is not one of a {self.device_class} "
                                 f"({', '.join(sorted(known))})")
            limit = 12 if role in self.input_roles else 8
            if not 1 <= int(number) <= limit:
                raise ValueError(f"device {self.name}: cia401 channel {role} = {number} outside 1..{limit}")

    # -- the project's protocol is not spoken ----------------------------------------------------
    def _send_heartbeat(self, t: float) -> None:
        """No vsbench heartbeat: the module's CiA 301 heartbeat stands for every channel."""

    def send_status(self, t: float) -> None:
        """No vsbench STATUS: the channels' values travel in the module's TPDOs."""

    def on_host_heartbeat(self, t: float, frame) -> None:
        """The project's host heartbeat: not a CANopen frame, ignored."""

    def on_nmt(self, t: float, command: int) -> None:
        """The project's NMT: ignored (the module obeys CiA 301 NMT)."""

    def on_command(self, t: float, signals: dict) -> None:
        """A vsbench COMMAND: ignored."""

    def on_config_request(self, t: float, signals: dict) -> None:
        """A vsbench CONFIG_REQ: ignored."""

    def on_malformed(self, t: float) -> None:
        """The router never hands a channel a frame it cannot read."""

    def boot(self, t: float) -> None:
        """Power-on; a later reboot (fault plan) reboots the whole module."""
        super().boot(t)
        if getattr(self, "module", None) is not None:
            self.module.node.power_on(t)

    def raise_fault(self, t: float, name: str, detail: int = 0, value: float = math.nan) -> None:
        """A channel fault is an EMCY of the module.  A latching one puts the channel in its class's safe
        state and makes it ignore its outputs until the module is reset (NMT reset node); it is reported once."""
        if self.spec.faults[name].latching:
            if self.latched is not None:
                return
            self.latched = name
            self.safe_state()
        self.emcy(t, name, detail, value)

    def emcy(self, t: float, name: str, detail: int = 0, value: float = math.nan) -> None:
        """EMCY of the module for this channel, at most once per ``EMCY_REPEAT_S`` for the same fault."""
        if self.module is None or t - self._emcy_t.get(name, -math.inf) < EMCY_REPEAT_S:
            return
        self._emcy_t[name] = t
        self.module.node.emcy(EMCY_CODES.get(name, 0x1000))

    def clear_latch(self) -> None:
        self.latched = None
        self._emcy_t.clear()

    # -- channel values --------------------------------------------------------------------------
    def input_value(self, role: str) -> float:
        """The SI value of input channel ``role`` (every channel class defines its own)."""
        raise TypeError(f"{self.name}: {type(self).__name__} has no input channel {role!r}")

    def apply_output(self, role: str, value: float) -> None:
        """Act on the SI value written to output channel ``role`` (channel classes with outputs define it;
        the module writes only roles in ``output_roles``, which the bench loader checked)."""
        raise TypeError(f"{self.name}: {type(self).__name__} has no output channel {role!r}")

    def tick(self, t: float, dt: float) -> None:
        """The channel's physics, then (once all channels have stepped) the module's node."""
        self.physics(t, dt)
        if self.module is not None:
            self.module.channel_ticked(self, t, dt)

    def describe(self) -> dict:
        out = super().describe()
        if self.module is not None:
            out.update(driver="cia401", node_id=self.module.node.node_id, nmt_state=self.module.node.nmt_state)
        return out


class Cia401LoadCell(Cia401Channel, LoadCellFirmware):
    input_roles = ("input",)

    def input_value(self, role: str) -> float:
        raw = self._mean_raw(self.averaging)
        self.force_n = (raw - self.config["offset"]) * self.config["scale"]
        return self.force_n


class Cia401Regulator(Cia401Channel, RegulatorFirmware):
    input_roles = ("monitor",)
    output_roles = ("output",)

    def input_value(self, role: str) -> float:
        reading = self.sensor.apply(self.pressure_pa + self.rng.normal(0.0, self.model.noise_pa), self.rng)
        return max(0.0, reading) if math.isfinite(reading) else reading

    def apply_output(self, role: str, value: float) -> None:
        """An analog set-point: 0 (or below) exhausts, as an ITV does at 0 V."""
        self.holding = False
        self.venting = value <= 0.0
        self.setpoint_pa = 0.0 if self.venting else self._quantize(min(value, self.model.full_scale_pa))
        self.regulating = True


class Cia401Sma(Cia401Channel, SmaDriverFirmware):
    input_roles = ("monitor",)
    output_roles = ("output",)

    def input_value(self, role: str) -> float:
        return self.current_a

    def apply_output(self, role: str, value: float) -> None:
        """An analog current set-point: above 0 enables the driver; at or below 0 switches it off."""
        self.enabled = value > 0.0
        self.setpoint_a = min(float(value), self.config["max_current"]) if self.enabled else 0.0


class Cia401Daq(Cia401Channel, DaqFirmware):
    input_roles = tuple(f"ai{i}" for i in range(8))
    output_roles = tuple(f"ao{i}" for i in range(4))

    def input_value(self, role: str) -> float:
        return float(self.readings()[int(role[2:])])

    def apply_output(self, role: str, value: float) -> None:
        rng = self.config["input_range"]
        self.ao_v[int(role[2:])] = max(-rng, min(rng, value))


CHANNEL_CLASSES = {"loadcell": Cia401LoadCell, "regulator": Cia401Regulator, "sma": Cia401Sma, "daq": Cia401Daq}


class Cia401Module(NodeApplication):
    """One CiA 401 node and the channel firmware of its bench entries."""

    def __init__(self, channels: list, t0: float) -> None:
        self.channels = list(channels)
        first = self.channels[0].co_cfg
        for ch in self.channels[1:]:
            if ch.co_cfg.eds != first.eds:
                raise ValueError(f"devices {self.channels[0].name} and {ch.name} share CANopen node {first.node_id} "
                                 f"but name different EDS files")
        self.inputs: dict[int, tuple] = {}
        self.outputs: dict[int, tuple] = {}
        for ch in self.channels:
            for role, number in ch.co_cfg.channels.items():
                table = self.inputs if role in ch.input_roles else self.outputs
                kind = "input" if table is self.inputs else "output"
                if int(number) in table:
                    raise ValueError(f"CANopen node {first.node_id}: analog {kind} {number} used by "
                                     f"{table[int(number)][0].name} and {ch.name}")
                table[int(number)] = (ch, role)
        self.node = CanopenNode(first.node_id, first.eds, self, self._emit)
        self._pending_t: float | None = None
        self._ticked: set = set()
        for ch in self.channels:
            ch.module = self
        self.node.power_on(t0)

    def _emit(self, msg) -> None:
        self.channels[0].outbox.append(msg)

    # -- object dictionary ---------------------------------------------------------------------
    def read_object(self, index: int, subindex: int):
        if index == 0x6401 and subindex in self.inputs:
            ch, role = self.inputs[subindex]
            value = ch.input_value(role)
            if not math.isfinite(value):
                return INT16_MAX                       # CiA 401 overflow value for an unreadable input
            return int(min(max(ch.co_cfg.to_raw(role, value), INT16_MIN), INT16_MAX))
        return None

    def write_object(self, t: float, index: int, subindex: int, value) -> None:
        if index == 0x6411 and subindex in self.outputs:
            ch, role = self.outputs[subindex]
            if ch.latched is None:                       # a channel in a latched fault keeps its safe state
                ch.apply_output(role, ch.co_cfg.from_raw(role, value))

    def on_reset_application(self, t: float) -> None:
        for ch in self.channels:
            ch.clear_latch()
            ch.config = dict(ch.power_on_config)        # the channel's own settings back to power-on
            ch._reset_physics_outputs()
            ch.safe_state()
        self._update_states()

    def on_nmt_state(self, t: float, old: int, new: int) -> None:
        self._update_states()

    def on_heartbeat_lost(self, t: float, producer: int) -> None:
        self.node.emcy(EMCY_HEARTBEAT, ERROR_REGISTER_COMMUNICATION)
        for ch in self.channels:
            ch.safe_state()

    # -- time ----------------------------------------------------------------------------------
    def channel_ticked(self, ch, t: float, dt: float) -> None:
        if self._pending_t is not None and t > self._pending_t + 1e-12:
            self._run(self._pending_t, dt)              # a channel skipped that substep: step the node anyway
        if self._pending_t is None:
            self._pending_t, self._ticked = t, set()
        self._ticked.add(id(ch))
        if len(self._ticked) == len(self.channels):
            self._run(t, dt)

    def _run(self, t: float, dt: float) -> None:
        self._pending_t = None
        self.node.tick(t, dt)                            # NMT state changes reach the channels by on_nmt_state

    def _update_states(self) -> None:
        """Every channel entry reports its module's NMT state in the project's state names."""
        for ch in self.channels:
            S, nmt = ch.S, self.node.nmt_state
            ch.state = {0x00: S["BOOT"], 0x04: S["STOPPED"], 0x05: S["OPERATIONAL"]}.get(nmt, S["PREOP"])
