"""A CiA 402 servo drive (EPOS4-like) over the project's DC motor (or stepper) physics.

The drive is the motor firmware of its role as far as the plant is concerned (same class, same
``x``/``v``/``external_force_n``, same cascaded loops and quick stop of :mod:`firmware_sim.motor`); on the
bus it speaks only CANopen: its object dictionary comes from the bench entry's EDS through
:class:`firmware_sim.canopen.node.CanopenNode` (the canopen library's SDO server), and the project's own
frames (vsbench HEARTBEAT, STATUS, COMMAND, CONFIG) are neither sent nor heard.

Power state machine (CiA 402), driven by the controlword 0x6040 (SDO or RPDO), reported in the
statusword 0x6041 with the library's ``State402.SW_MASK`` patterns, plus bit 4 voltage enabled, bit 9
remote, bit 10 target reached, bit 11 internal limit active, bit 12 set-point acknowledge (pp) / target
followed (csp), bit 13 following error:

    NOT READY -> SWITCH ON DISABLED --shutdown--> READY --switch on--> SWITCHED ON --enable--> OPERATION ENABLED
    OPERATION ENABLED --quick stop--> QUICK STOP ACTIVE (0x605A: 1, 2 -> SWITCH ON DISABLED once stopped;
    5, 6 -> stays); any --fault--> FAULT REACTION ACTIVE (quick stop) -> FAULT --fault reset (bit 7 edge)-->
    SWITCH ON DISABLED (EMCY 0x0000).

Modes (0x6060): profile position 1 (new set-point = rising edge of controlword bit 4, bit 5 change
immediately is implied, bit 6 relative, bit 8 halt; the trapezoid of the motor physics with profile
velocity 0x6081 and profile acceleration 0x6083) and cyclic synchronous position 8 (target 0x607A taken at
every SYNC).  Targets are clipped to the software position limits 0x607D (bit 11 set).  Faults: following
error beyond 0x6065 for longer than 0x6066 -> EMCY 0x8611; current at the drive's limit for longer than
``OVER_CURRENT_TIME_S`` -> EMCY 0x2310; actual position beyond the software limits by the motor's
limit-switch margin -> EMCY 0x8612.  A consumed heartbeat (0x1016) that times out -> EMCY 0x8130 and the
abort-connection reaction 0x6007 (0 none, 1 fault, 2 disable voltage, 3 quick stop).
"""
from __future__ import annotations

import dataclasses
import math

from canopen.profiles.p402 import State402
from canopen.sdo import SdoAbortedError

from firmware_sim.canopen.factory import canopen_config
from firmware_sim.canopen.node import (
    ABORT_VALUE_RANGE,
    EMCY_ERROR_RESET,
    EMCY_HEARTBEAT,
    ERROR_REGISTER_COMMUNICATION,
    ERROR_REGISTER_CURRENT,
    NMT_INITIALISING,
    NMT_OPERATIONAL,
    NMT_PREOPERATIONAL,
    CanopenNode,
    NodeApplication,
)
from firmware_sim.motor import (
    DISABLE,
    POSITION,
    DcMotorFirmware,
    DcMotorModel,
    StepperFirmware,
)
from protocol.canopen_config import CIA402_MODES

OVER_CURRENT_TIME_S = 1.0     # assumed: I2t-like protection, current at the limit for 1 s (a stall) trips
PP, CSP = CIA402_MODES["pp"], CIA402_MODES["csp"]

NOT_READY, SOD, READY, SWITCHED_ON, ENABLED, QUICK_STOP, FAULT_REACTION, FAULT = (
    "NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED",
    "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT")
POWERED = (READY, SWITCHED_ON, ENABLED, QUICK_STOP, FAULT_REACTION)

SW_VOLTAGE_ENABLED, SW_REMOTE, SW_TARGET_REACHED, SW_INTERNAL_LIMIT = 1 << 4, 1 << 9, 1 << 10, 1 << 11
SW_SETPOINT_ACK, SW_FOLLOWING_ERROR = 1 << 12, 1 << 13
CW_NEW_SETPOINT, CW_RELATIVE, CW_FAULT_RESET, CW_HALT = 1 << 4, 1 << 6, 1 << 7, 1 << 8

# fault name (as the motor physics raises it) -> CiA 301/402 EMCY error code and error register bits
EMCY_CODES = {"FOLLOWING_ERROR": (0x8611, 0x20), "OVER_CURRENT": (0x2310, ERROR_REGISTER_CURRENT),
              "POSITION_LIMIT": (0x8612, 0x20), "HEARTBEAT": (EMCY_HEARTBEAT, ERROR_REGISTER_COMMUNICATION)}
PROCESS_OBJECTS = {0x6040, 0x607A, 0x60FF}    # written every cycle; any other write re-reads the drive's settings
INT32 = (-(2 ** 31), 2 ** 31 - 1)
INT16 = (-(2 ** 15), 2 ** 15 - 1)


def _clip_int(value: float, bounds: tuple[int, int]) -> int:
    if not math.isfinite(value):
        return 0
    return int(min(max(round(value), bounds[0]), bounds[1]))


class Cia402Drive(NodeApplication):
    """Mixin over a motor firmware class: the CiA 402 device profile in place of the project's protocol."""

    def _init_physics(self) -> None:
        super()._init_physics()
        m = self.model
        per_m = (m.encoder_counts_per_rev / m.lead_m_per_rev if isinstance(m, DcMotorModel)
                 else 1.0 / m.step_m)
        self.co_cfg = canopen_config(self.entry)
        self.counts_per_m = float(self.co_cfg.counts_per_m or per_m)
        self.velocity_scale = float(self.co_cfg.velocity_scale or self.counts_per_m)
        self.current_scale = float(self.co_cfg.current_units_per_a)
        self.physics_model = self.model
        self.co = CanopenNode(self.co_cfg.node_id, self.co_cfg.eds, self, self.outbox_append)
        self.ps = NOT_READY

    def outbox_append(self, msg) -> None:
        self.outbox.append(msg)

    # -- the project's protocol is not spoken ----------------------------------------------------
    def _send_heartbeat(self, t: float) -> None:
        """No vsbench heartbeat: the CiA 301 heartbeat is the node's."""

    def send_status(self, t: float) -> None:
        """No vsbench STATUS: the drive reports through TPDOs and SDO."""

    def on_host_heartbeat(self, t: float, frame) -> None:
        """The project's host heartbeat is not a CANopen frame: ignored."""

    def on_nmt(self, t: float, command: int) -> None:
        """The project's NMT is not CiA 301 NMT: ignored."""

    def on_command(self, t: float, signals: dict) -> None:
        """A vsbench COMMAND addressed to the drive's internal key: ignored."""

    def on_config_request(self, t: float, signals: dict) -> None:
        """A vsbench CONFIG_REQ: ignored."""

    def on_malformed(self, t: float) -> None:
        """The router never hands the drive a frame it cannot read."""

    # -- lifecycle -------------------------------------------------------------------------------
    def boot(self, t: float) -> None:
        """Power-on or reboot: the motor firmware's power-on, then the node's (OD defaults, boot-up)."""
        super().boot(t)
        if hasattr(self, "co"):
            self.co.power_on(t)

    def on_reset_application(self, t: float) -> None:
        self.config = dict(self.power_on_config)
        self.config["max_following_error"] = math.inf      # the drive's own window 0x6065 / 0x6066 applies
        self._reset_physics_outputs()
        self.safe_state()
        self.ps = SOD                                       # NOT READY -> SWITCH ON DISABLED (transition 1)
        self.controlword = 0
        self.target_raw = 0
        self.error_code = 0
        self.setpoint_ack = False
        self.clipped = False
        self.fe_since = None
        self.target_reached_since = None
        self.saturated_since = None
        self._writes = set()
        self._settings_from_od()
        self._update_state()

    def _settings_from_od(self) -> None:
        co = self.co
        lo, hi = co.value(0x607D, 1), co.value(0x607D, 2)
        self.limit_counts = (lo, hi)
        self.config["position_min"], self.config["position_max"] = lo / self.counts_per_m, hi / self.counts_per_m
        self.config["max_velocity"] = max(co.value(0x6081), 1) / self.velocity_scale
        if isinstance(self.physics_model, DcMotorModel):
            self.model = dataclasses.replace(self.physics_model,
                                             acceleration_m_s2=max(co.value(0x6083), 1) / self.velocity_scale)
        self.mode_of_operation = co.value(0x6060)
        self.following_window = co.value(0x6065)
        self.following_time_s = co.value(0x6066) / 1000.0
        self.position_window = co.value(0x6067)
        self.position_window_time_s = co.value(0x6068) / 1000.0
        self.quick_stop_option = co.value(0x605A)

    # -- object dictionary ---------------------------------------------------------------------
    def read_object(self, index: int, subindex: int):
        if index == 0x6041:
            return self.statusword()
        if index == 0x6061:
            return self.mode_of_operation
        if index == 0x6064:
            return _clip_int(self.measured_position() * self.counts_per_m, INT32)
        if index == 0x6062:
            return _clip_int(self._demand_m() * self.counts_per_m, INT32)
        if index == 0x60F4:
            return _clip_int(self.following_error * self.counts_per_m, INT32)
        if index == 0x606C:
            return _clip_int(self.v * self.velocity_scale, INT32)
        if index == 0x6078:
            return _clip_int(self.measured_current() * self.current_scale, INT16)
        if index == 0x6077:
            imax = self.config["max_current"]
            return _clip_int(1000.0 * self.measured_current() / imax if imax > 0 else 0.0, INT16)
        if index == 0x603F:
            return self.error_code
        return None

    def write_object(self, t: float, index: int, subindex: int, value) -> None:
        if index == 0x6060 and value not in (PP, CSP):
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        if index == 0x607D and subindex in (1, 2):
            other = self.co.value(0x607D, 3 - subindex)
            if (subindex == 1 and value >= other) or (subindex == 2 and value <= other):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
        if index == 0x6040:
            self._pending_cw = value
        elif index == 0x607A:
            self.target_raw = value
        self._writes.add(index)

    def writes_done(self, t: float) -> None:
        """Act on an SDO write or a whole RPDO (controlword after the target it carries)."""
        writes, self._writes = self._writes, set()
        if writes - PROCESS_OBJECTS:
            old_mode = self.mode_of_operation
            self._settings_from_od()
            if self.mode_of_operation != old_mode and self.ps == ENABLED:
                self._hold()
        if 0x6040 in writes:
            self._controlword(t, self._pending_cw)
        self._update_state()

    # -- the power state machine ---------------------------------------------------------------
    def _controlword(self, t: float, cw: int) -> None:
        prev, self.controlword = self.controlword, cw
        s = self.ps
        if s == FAULT:
            if cw & CW_FAULT_RESET and not prev & CW_FAULT_RESET:
                self.error_code = 0
                self.ps = SOD                                     # transition 15
                self.co.emcy(EMCY_ERROR_RESET)
            return
        if s == FAULT_REACTION or cw & CW_FAULT_RESET:
            return
        disable_voltage = not cw & 0x02
        quick_stop = (cw & 0x06) == 0x02
        shutdown = (cw & 0x07) == 0x06
        switch_on = (cw & 0x0F) == 0x07
        enable = (cw & 0x0F) == 0x0F
        if s == SOD:
            if shutdown:
                self.ps = READY                                   # 2
        elif s in (READY, SWITCHED_ON):
            if disable_voltage or quick_stop:
                self.ps = SOD                                     # 7, 10
            elif shutdown:
                self.ps = READY                                   # 6
            elif switch_on:
                self.ps = SWITCHED_ON                             # 3
            elif enable:
                self._enable()                                    # 3 + 4, 4
        elif s == ENABLED:
            if disable_voltage:
                self._leave_enabled(SOD)                          # 9
            elif quick_stop:
                self._quick_stop()                                # 11
            elif shutdown:
                self._leave_enabled(READY)                        # 8
            elif switch_on:
                self._leave_enabled(SWITCHED_ON)                  # 5
            else:
                self._profile_bits(t, prev, cw)
        elif s == QUICK_STOP:
            if disable_voltage:
                self.ps = SOD                                     # 12
                self.safe_state()
            elif enable and self.quick_stop_option in (5, 6, 7, 8):
                self._enable()                                    # 16

    def _enable(self) -> None:
        self.ps = ENABLED
        self._hold()

    def _hold(self) -> None:
        """Enter position control at the present position (no jump on enable or on a mode change)."""
        self.mode = POSITION
        self.stopping = False
        self.target = self.x
        self.profile, self.profile_v = self.x, self.v
        self.setpoint_ack = False
        self.fe_since = None
        self.target_reached_since = None

    def _leave_enabled(self, state: str) -> None:
        self.ps = state
        self.safe_state()

    def _quick_stop(self) -> None:
        self.ps = QUICK_STOP
        self.safe_state()                      # the motor physics' quick stop at the current limit, then hold

    def _profile_bits(self, t: float, prev: int, cw: int) -> None:
        if self.mode_of_operation != PP:
            return
        if cw & CW_HALT:
            stop = self.profile_v * abs(self.profile_v) / (2.0 * max(self.model_acceleration(), 1e-9))
            self.target = self._clip(self.profile + stop)
            return
        if cw & CW_NEW_SETPOINT and not prev & CW_NEW_SETPOINT:
            want = self.target_raw / self.counts_per_m
            if cw & CW_RELATIVE:
                want += self.target
            self.target = self._clip(want)
            self.setpoint_ack = True
        elif not cw & CW_NEW_SETPOINT:
            self.setpoint_ack = False

    def model_acceleration(self) -> float:
        return getattr(self.model, "acceleration_m_s2", math.inf)

    def _clip(self, position_m: float) -> float:
        lo, hi = self.config["position_min"], self.config["position_max"]
        self.clipped = not lo <= position_m <= hi
        return min(max(position_m, lo), hi)

    def on_sync(self, t: float) -> None:
        if self.ps == ENABLED and self.mode_of_operation == CSP:
            self.target = self._clip(self.target_raw / self.counts_per_m)

    def on_heartbeat_lost(self, t: float, producer: int) -> None:
        reaction = self.co.value(0x6007)
        if reaction == 1:
            self.raise_fault(t, "HEARTBEAT", detail=producer)
            return
        self.co.emcy(EMCY_HEARTBEAT, ERROR_REGISTER_COMMUNICATION)
        if reaction == 2 and self.ps in POWERED:
            self._leave_enabled(SOD)
        elif reaction == 3 and self.ps == ENABLED:
            self._quick_stop()
        self._update_state()

    # -- faults ----------------------------------------------------------------------------------
    def raise_fault(self, t: float, name: str, detail: int = 0, value: float = math.nan) -> None:
        """A fault of the drive: FAULT REACTION ACTIVE (quick stop) -> FAULT, error code 0x603F, EMCY."""
        if self.ps in (FAULT, FAULT_REACTION):
            return
        code, register = EMCY_CODES.get(name, (0x1000, 0))
        self.error_code = code
        self.ps = FAULT_REACTION
        self.safe_state()
        self.co.emcy(code, register)
        self._update_state()

    def emcy(self, t: float, name: str, detail: int = 0, value: float = math.nan) -> None:
        code, register = EMCY_CODES.get(name, (0x1000, 0))
        self.co.emcy(code, register)

    # -- time ----------------------------------------------------------------------------------
    def tick(self, t: float, dt: float) -> None:
        """One substep: the node (boot, NMT, heartbeats, TPDO timers) steps the drive through :meth:`step`."""
        self.co.tick(t, dt)
        self._update_state()

    def step(self, t: float, dt: float) -> None:
        self.physics(t, dt)
        if self.ps == ENABLED and self.mode == POSITION:
            self._check_following_error(t)
            self._check_target_window(t)
        else:
            self.target_reached_since = None
        self.saturated_since = (self.saturated_since if self.saturated_since is not None else t) \
            if self.saturated and self.mode != DISABLE else None
        if self.saturated_since is not None and t - self.saturated_since >= OVER_CURRENT_TIME_S:
            self.raise_fault(t, "OVER_CURRENT", value=self.measured_current())
        stopped = self.mode == DISABLE and not getattr(self, "stopping", False)
        if stopped and self.ps == FAULT_REACTION:
            self.ps = FAULT                                       # 14
        elif stopped and self.ps == QUICK_STOP and self.quick_stop_option in (0, 1, 2, 3, 4):
            self.ps = SOD                                         # quick stop done, option 1..4: switch on disabled

    def _check_target_window(self, t: float) -> None:
        """Target reached (pp): the demand is at the target and the actual position is inside the position
        window 0x6067 (for the window time 0x6068, checked when the statusword is built)."""
        demand_done = getattr(self, "profile", self.target) == self.target
        inside = abs(self.target - self.x) * self.counts_per_m <= self.position_window
        if demand_done and inside:
            if self.target_reached_since is None:
                self.target_reached_since = t
        else:
            self.target_reached_since = None

    def _check_following_error(self, t: float) -> None:
        window = self.following_window
        if window == 0xFFFFFFFF:
            return
        if abs(self.following_error) * self.counts_per_m > window:
            if self.fe_since is None:
                self.fe_since = t
            if t - self.fe_since >= self.following_time_s - 1e-9:
                self.raise_fault(t, "FOLLOWING_ERROR", value=self.following_error)
        else:
            self.fe_since = None

    def _demand_m(self) -> float:
        return getattr(self, "profile", self.target) if self.mode == POSITION else self.x

    def statusword(self) -> int:
        sw = State402.SW_MASK[self.ps][1] | SW_REMOTE
        if self.ps in POWERED:
            sw |= SW_VOLTAGE_ENABLED
        if self.ps == ENABLED:
            if self.mode_of_operation == PP:
                if self.setpoint_ack:
                    sw |= SW_SETPOINT_ACK
                if self.target_reached_since is not None and \
                        self.co.now - self.target_reached_since >= self.position_window_time_s - 1e-9:
                    sw |= SW_TARGET_REACHED
            else:
                sw |= SW_SETPOINT_ACK                          # csp: the drive follows the target
            if self.clipped:
                sw |= SW_INTERNAL_LIMIT
            if self.fe_since is not None:
                sw |= SW_FOLLOWING_ERROR
        elif self.ps == QUICK_STOP and self.v == 0.0:
            sw |= SW_TARGET_REACHED
        return sw

    def _update_state(self) -> None:
        """The project's state name of the drive (what a proxy reports; see the bench file contract)."""
        S, nmt = self.S, self.co.nmt_state
        if nmt == NMT_INITIALISING:
            self.state = S["BOOT"]
        elif self.ps in (FAULT, FAULT_REACTION):
            self.state = S["FAULT"]
        elif nmt == NMT_PREOPERATIONAL:
            self.state = S["PREOP"]
        elif nmt == NMT_OPERATIONAL and self.ps == ENABLED:
            self.state = S["OPERATIONAL"]
        else:
            self.state = S["STOPPED"]
        self.fault_code = 0

    def describe(self) -> dict:
        return {**super().describe(), "driver": "cia402", "cia402_state": self.ps, "statusword": self.statusword(),
                "nmt_state": self.co.nmt_state, "node_id": self.co.node_id, "error_code": self.error_code}


class Cia402DcDrive(Cia402Drive, DcMotorFirmware):
    """CiA 402 drive over the DC motor physics."""


class Cia402StepperDrive(Cia402Drive, StepperFirmware):
    """CiA 402 drive over the stepper physics (profile acceleration does not apply: step-rate limited)."""

