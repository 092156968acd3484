"""One CANopen node on the simulator's clock: object dictionary and SDO server from the canopen library,
CiA 301 NMT, boot-up, heartbeat producer (0x1017) and consumer (0x1016), SYNC, PDOs and EMCY.

How the library is wrapped so that nothing blocks or runs on its own thread:

* the node's ``canopen.Network`` is never ``connect``-ed (no ``can.Notifier``); its ``bus`` is a
  :class:`OutboxBus` whose ``send`` stamps the frame with the node's simulated time and hands it to the
  device's outbox (the simulator sends it with the device's other frames);
* received frames are fed synchronously: SDO requests through ``network.notify`` to the library's
  ``SdoServer`` (which answers inside the call through ``OutboxBus.send``), NMT, SYNC, heartbeats and
  RPDOs through this class;
* the library's ``NmtSlave`` would start a ``PeriodicMessageTask`` thread for the heartbeat when 0x1017
  is written: its write callback and its subscription are removed, and the heartbeat, the event-timer
  TPDOs and the consumer timeouts are due times checked in :meth:`CanopenNode.tick`;
* PDO communication and mapping records are read from the object dictionary (so a remapping written by
  SDO takes effect, as on a device) and packed with the library's ``ODVariable.encode_raw``.

The device behind the node (a drive, an I/O module) plugs in through :class:`NodeApplication`.
"""
from __future__ import annotations

import functools
import logging
import math
import struct
from dataclasses import dataclass
from pathlib import Path

import can
import canopen
from canopen.nmt import COMMAND_TO_STATE
from canopen.objectdictionary import ODArray, ODRecord
from canopen.sdo import SdoAbortedError

BOOT_TIME_S = 0.05          # assumed: like the project's firmware, 50 ms from power-on to the boot-up message
NMT_INITIALISING, NMT_STOPPED, NMT_OPERATIONAL, NMT_PREOPERATIONAL = 0x00, 0x04, 0x05, 0x7F
NMT_RESET_NODE, NMT_RESET_COMMUNICATION = 0x81, 0x82
SYNC_DEFAULT_COB = 0x080
PDO_DISABLED = 0x80000000

EMCY_ERROR_RESET = 0x0000
EMCY_HEARTBEAT = 0x8130               # life guard / heartbeat error
EMCY_PDO_LENGTH = 0x8210              # PDO not processed due to length error
ERROR_REGISTER_GENERIC, ERROR_REGISTER_CURRENT, ERROR_REGISTER_COMMUNICATION = 0x01, 0x02, 0x10

ABORT_CANNOT_MAP = 0x06040041         # object cannot be mapped to the PDO
ABORT_MAP_TOO_LONG = 0x06040042       # number and length of objects exceed the PDO length
ABORT_VALUE_RANGE = 0x06090030        # value range of parameter exceeded

# the library logs every SDO abort it sends at INFO/ERROR; a simulated device aborting on purpose is not an error
logging.getLogger("canopen.sdo.server").setLevel(logging.CRITICAL)


def load_object_dictionary(eds, node_id: int):
    """``canopen.objectdictionary.import_od`` of ``eds`` for ``node_id``, parsed once per file version: the
    dictionary is only read (a node's values live in its ``LocalNode.data_store``), so simulators and
    nodes of the same id share it (7 nodes of a bench took 0.7 s to parse at every simulator start)."""
    path = Path(eds).resolve()
    stat = path.stat()
    return _parsed_od(str(path), stat.st_mtime_ns, stat.st_size, int(node_id))


@functools.lru_cache(maxsize=64)
def _parsed_od(path: str, mtime_ns: int, size: int, node_id: int):
    return canopen.objectdictionary.import_od(path, node_id)


class OutboxBus:
    """The ``bus`` of a node's never-connected ``canopen.Network``: ``send`` queues the frame, stamped with
    the simulated time, where the simulator collects the device's frames.  Nothing else of a bus is used."""

    def __init__(self, node: CanopenNode) -> None:
        self._node = node
        self.channel_info = "vsbench simulator outbox"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        msg.timestamp = self._node.now
        self._node.emit(msg)


class NodeApplication:
    """What the device behind a node implements (defaults: nothing live, nothing to react to)."""

    def read_object(self, index: int, subindex: int):
        """The live value of an object (raw integer) or None to serve the stored one."""

    def write_object(self, t: float, index: int, subindex: int, value) -> None:
        """An SDO or RPDO wrote ``value``; raise ``SdoAbortedError`` to refuse it (nothing is stored)."""

    def on_nmt_state(self, t: float, old: int, new: int) -> None:
        """The NMT state changed (after boot-up, an NMT command, a reset)."""

    def on_reset_application(self, t: float) -> None:
        """NMT reset node / power-on: the application to its power-on state (the OD is already reset)."""

    def on_sync(self, t: float) -> None:
        """A SYNC was received in NMT operational (after the synchronous TPDOs and RPDOs were handled)."""

    def on_heartbeat_lost(self, t: float, producer: int) -> None:
        """A consumed heartbeat (0x1016) timed out."""

    def writes_done(self, t: float) -> None:
        """Every object of one SDO request or one RPDO has been written (act on them together)."""

    def step(self, t: float, dt: float) -> None:
        """One simulator substep of the application (physics)."""


@dataclass
class _Pdo:
    cob_id: int
    trans_type: int
    event_timer_s: float
    inhibit_s: float
    entries: list            # [(index, subindex, ODVariable)]
    comm_index: int
    next_t: float = -math.inf
    last_data: bytes | None = None
    last_sent_t: float = -math.inf
    sync_count: int = 0


class CanopenNode:
    """A CANopen slave of ``node_id`` with the object dictionary of ``eds``, stepped by the simulator.

    ``emit(msg)`` queues an outgoing frame (the owning firmware's outbox).  Call :meth:`power_on` once,
    :meth:`dispatch` for every received frame the router gives it, :meth:`tick` every substep."""

    def __init__(self, node_id: int, eds, app: NodeApplication, emit) -> None:
        self.node_id = int(node_id)
        self.app = app
        self.emit = emit
        self.now = 0.0
        od = load_object_dictionary(eds, self.node_id)
        self.od = od
        self.network = canopen.Network(bus=OutboxBus(self))          # never connect()-ed: no Notifier thread
        self.local = canopen.LocalNode(self.node_id, od)
        self.network.add_node(self.local)
        self.network.unsubscribe(0, self.local.nmt.on_command)       # NMT handled here, on the simulated clock
        self.local._write_callbacks.remove(self.local.nmt.on_write)  # (its heartbeat task would be a thread)
        self.local.add_read_callback(self._on_read)
        self.local.add_write_callback(self._on_write)
        self.nmt_state = NMT_INITIALISING
        self.boot_t = 0.0
        self.error_register = 0
        self.rx_errors = 0
        self._pdo_dirty = True
        self._rpdos: list[_Pdo] = []
        self._tpdos: list[_Pdo] = []
        self._sync_rpdo_data: list = []
        self._consumers: dict[int, float] = {}
        self._consumers_dirty = True
        self._sync_cob: int | None = None
        self._producer_seen: dict[int, float] = {}
        self._next_hb_t = math.inf

    # -- object dictionary access ------------------------------------------------------------------
    def _var(self, index: int, subindex: int = 0):
        obj = self.od[index]
        return obj[subindex] if isinstance(obj, (ODRecord, ODArray)) else obj

    def value(self, index: int, subindex: int = 0):
        """Raw value of an object as the SDO server would upload it."""
        return self._var(index, subindex).decode_raw(self.local.get_data(index, subindex))

    def has(self, index: int, subindex: int = 0) -> bool:
        if index not in self.od:
            return False
        obj = self.od[index]
        return subindex in obj if isinstance(obj, (ODRecord, ODArray)) else subindex == 0

    def store(self, index: int, subindex: int, value) -> None:
        """Set a stored value without the SDO write checks (the device's own objects, e.g. 0x603F)."""
        self.local.data_store.setdefault(index, {})[subindex] = self._var(index, subindex).encode_raw(value)

    def _on_read(self, index, subindex, od):
        if index == 0x1001:
            return self.error_register
        return self.app.read_object(index, subindex)

    def _on_write(self, index, subindex, od, data):
        value = od.decode_raw(bytes(data))
        if 0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF:
            self._check_mapping(index, subindex, value)
        if 0x1400 <= index <= 0x1BFF:
            self._pdo_dirty = True
        elif index == 0x1017:
            period = value / 1000.0
            self._next_hb_t = self.now + period if period > 0 and self.nmt_state != NMT_INITIALISING else math.inf
        elif index == 0x1016:
            self._consumers_dirty = True
        elif index == 0x1005:
            self._sync_cob = value & 0x7FF
        self.app.write_object(self.now, index, subindex, value)

    def _check_mapping(self, index: int, subindex: int, value: int) -> None:
        if subindex == 0:
            total = 0
            for s in range(1, value + 1):
                raw = self.value(index, s)
                total += raw & 0xFF
                self._mappable(raw, index)
            if total > 64:
                raise SdoAbortedError(ABORT_MAP_TOO_LONG)
        elif value:
            self._mappable(value, index)

    def _mappable(self, raw: int, map_index: int) -> None:
        idx, sub, bits = raw >> 16, (raw >> 8) & 0xFF, raw & 0xFF
        if not self.has(idx, sub):
            raise SdoAbortedError(ABORT_CANNOT_MAP)
        var = self._var(idx, sub)
        receive = map_index < 0x1A00
        if not var.pdo_mappable or len(var) != bits or (receive and not var.writable):
            raise SdoAbortedError(ABORT_CANNOT_MAP)

    # -- PDO configuration from the object dictionary ------------------------------------------------
    def _read_pdos(self) -> None:
        self._rpdos = self._pdo_list(0x1400, 0x1600)
        self._tpdos = self._pdo_list(0x1800, 0x1A00)
        self._pdo_dirty = False

    def _pdo_list(self, comm_base: int, map_base: int) -> list[_Pdo]:
        out = []
        old = {p.comm_index: p for p in (self._rpdos if comm_base == 0x1400 else self._tpdos)}
        for k in range(512):
            comm, mapping = comm_base + k, map_base + k
            if comm not in self.od or mapping not in self.od:
                continue
            cob = self.value(comm, 1)
            if cob & PDO_DISABLED:
                continue
            entries = []
            for s in range(1, self.value(mapping, 0) + 1):
                raw = self.value(mapping, s)
                idx, sub = raw >> 16, (raw >> 8) & 0xFF
                if self.has(idx, sub):
                    entries.append((idx, sub, self._var(idx, sub)))
            timer = self.value(comm, 5) / 1000.0 if self.has(comm, 5) else 0.0
            inhibit = self.value(comm, 3) * 1e-4 if self.has(comm, 3) else 0.0
            pdo = _Pdo(cob & 0x7FF, self.value(comm, 2), timer, inhibit, entries, comm)
            prev = old.get(comm)
            if prev is not None and prev.event_timer_s == timer and prev.cob_id == pdo.cob_id:
                pdo.next_t, pdo.last_data, pdo.last_sent_t = prev.next_t, prev.last_data, prev.last_sent_t
            else:
                pdo.next_t = self.now + timer if timer > 0 else math.inf
            out.append(pdo)
        return out

    def _read_consumers(self) -> None:
        self._consumers = {}
        if 0x1016 in self.od:
            for s in range(1, self.value(0x1016, 0) + 1):
                raw = self.value(0x1016, s)
                producer, ms = (raw >> 16) & 0x7F, raw & 0xFFFF
                if producer and ms:
                    self._consumers[producer] = ms / 1000.0
        self._consumers_dirty = False

    def rpdo_cob_ids(self) -> set[int]:
        if self._pdo_dirty:
            self._read_pdos()
        return {p.cob_id for p in self._rpdos}

    def consumed_producers(self) -> set[int]:
        if self._consumers_dirty:
            self._read_consumers()
        return set(self._consumers)

    def sync_cob_id(self) -> int:
        if self._sync_cob is None:
            self._sync_cob = self.value(0x1005) & 0x7FF if 0x1005 in self.od else SYNC_DEFAULT_COB
        return self._sync_cob

    # -- lifecycle ---------------------------------------------------------------------------------
    def power_on(self, t: float) -> None:
        """Power-on / NMT reset node: every object to its EDS default, the application reset, INITIALISING."""
        self.now = t
        self.local.data_store.clear()
        self._reset_communication(t)
        self.app.on_reset_application(t)

    def _reset_communication(self, t: float) -> None:
        for index in [i for i in self.local.data_store if 0x1000 <= i <= 0x1FFF]:
            del self.local.data_store[index]
        self.error_register = 0
        self._pdo_dirty = True
        self._consumers_dirty = True
        self._sync_cob = None
        self._producer_seen.clear()
        self._sync_rpdo_data.clear()
        self._set_nmt(t, NMT_INITIALISING)
        self.boot_t = t
        self._next_hb_t = math.inf

    def _set_nmt(self, t: float, state: int) -> None:
        old, self.nmt_state = self.nmt_state, state
        if old != state:
            self.app.on_nmt_state(t, old, state)

    def _boot_up(self, t: float) -> None:
        self.network.send_message(0x700 + self.node_id, bytes([NMT_INITIALISING]))   # boot-up message
        self._set_nmt(t, NMT_PREOPERATIONAL)
        period = self.value(0x1017) / 1000.0 if 0x1017 in self.od else 0.0
        self._next_hb_t = t + period if period > 0 else math.inf
        self._pdo_dirty = True

    # -- receive -----------------------------------------------------------------------------------
    def listens_to(self, can_id: int) -> bool:
        """True for a frame this node acts on (SDO request, an enabled RPDO, SYNC, NMT, a consumed heartbeat)."""
        return (can_id in (0x000, 0x600 + self.node_id, self.sync_cob_id()) or can_id in self.rpdo_cob_ids()
                or (0x700 < can_id <= 0x77F and (can_id - 0x700) in self.consumed_producers()))

    def dispatch(self, msg: can.Message, t: float) -> None:
        """Act on one received frame at time ``t`` (answers are queued through ``emit``)."""
        self.now = t
        can_id, data = msg.arbitration_id, bytes(msg.data)
        if msg.is_extended_id or msg.is_remote_frame:
            return
        if can_id == 0x000:
            self._on_nmt(t, data)
            return
        if self.nmt_state == NMT_INITIALISING:
            return
        if 0x700 < can_id <= 0x77F and (can_id - 0x700) in self.consumed_producers():
            if len(data) >= 1:
                self._producer_seen[can_id - 0x700] = t
            return
        if can_id == 0x600 + self.node_id:
            if self.nmt_state != NMT_STOPPED and len(data) == 8:
                self.network.notify(can_id, bytearray(data), t)        # the library's SdoServer answers
                self.app.writes_done(t)
            elif len(data) != 8:
                self.rx_errors += 1
            return
        if can_id == self.sync_cob_id():
            if self.nmt_state == NMT_OPERATIONAL:
                self._on_sync(t)
            return
        if self.nmt_state != NMT_OPERATIONAL:
            return
        if self._pdo_dirty:
            self._read_pdos()
        for pdo in self._rpdos:
            if pdo.cob_id == can_id:
                self._on_rpdo(t, pdo, data)

    def _on_nmt(self, t: float, data: bytes) -> None:
        if len(data) != 2:
            self.rx_errors += 1              # not a CiA 301 NMT frame: ignored, never acted on
            return
        command, target = data[0], data[1]
        if target not in (0, self.node_id) or self.nmt_state == NMT_INITIALISING:
            return
        if command == NMT_RESET_NODE:
            self.power_on(t)
        elif command == NMT_RESET_COMMUNICATION:
            self._reset_communication(t)
        elif command in COMMAND_TO_STATE:
            self._set_nmt(t, COMMAND_TO_STATE[command])

    def _on_rpdo(self, t: float, pdo: _Pdo, data: bytes) -> None:
        need = sum(len(v) // 8 for _, _, v in pdo.entries)
        if len(data) < need:
            self.emcy(EMCY_PDO_LENGTH, ERROR_REGISTER_COMMUNICATION)
            return
        if pdo.trans_type <= 240:
            self._sync_rpdo_data.append((pdo, data))          # synchronous: actuated at the next SYNC
        else:
            self._write_pdo(pdo, data)

    def _write_pdo(self, pdo: _Pdo, data: bytes) -> None:
        offset = 0
        for index, sub, var in pdo.entries:
            n = len(var) // 8
            try:
                self.local.set_data(index, sub, data[offset:offset + n])
            except SdoAbortedError:
                pass                                           # a refused value is not acted on
            offset += n
        self.app.writes_done(self.now)

    def _on_sync(self, t: float) -> None:
        if self._pdo_dirty:
            self._read_pdos()
        for pdo in self._tpdos:
            if pdo.trans_type == 0:
                data = self._pdo_data(pdo)
                if data != pdo.last_data:
                    self._send_pdo(t, pdo, data)
            elif pdo.trans_type <= 240:
                pdo.sync_count += 1
                if pdo.sync_count >= pdo.trans_type:
                    pdo.sync_count = 0
                    self._send_pdo(t, pdo, self._pdo_data(pdo))
        pending, self._sync_rpdo_data = self._sync_rpdo_data, []
        for pdo, data in pending:
            self._write_pdo(pdo, data)
        self.app.on_sync(t)

    # -- send --------------------------------------------------------------------------------------
    def _pdo_data(self, pdo: _Pdo) -> bytes:
        return b"".join(self.local.get_data(index, sub) for index, sub, _ in pdo.entries)

    def _send_pdo(self, t: float, pdo: _Pdo, data: bytes) -> None:
        pdo.last_data, pdo.last_sent_t = data, t
        self.network.send_message(pdo.cob_id, data)

    def emcy(self, code: int, register_bits: int = 0, data: bytes = b"\0" * 5) -> None:
        """Send EMCY ``code`` (0x0000 = error reset) with the error register updated by ``register_bits``."""
        if code == EMCY_ERROR_RESET:
            self.error_register = 0
        else:
            self.error_register |= register_bits | ERROR_REGISTER_GENERIC
        if self.nmt_state in (NMT_PREOPERATIONAL, NMT_OPERATIONAL):
            self.local.emcy.send(code, self.error_register, data)

    def tick(self, t: float, dt: float) -> None:
        """One substep: boot, application physics, heartbeat consumer timeouts, heartbeat and TPDO timers."""
        self.now = t
        if self.nmt_state == NMT_INITIALISING:
            if t - self.boot_t >= BOOT_TIME_S - 1e-12:
                self._boot_up(t)
            else:
                return
        self.app.step(t, dt)
        if self._consumers_dirty:
            self._read_consumers()
        for producer, timeout in self._consumers.items():
            seen = self._producer_seen.get(producer)
            if seen is not None and t - seen > timeout + 1e-9:
                del self._producer_seen[producer]       # monitoring restarts with the next heartbeat
                self.app.on_heartbeat_lost(t, producer)
        if t >= self._next_hb_t - 1e-9:
            period = self.value(0x1017) / 1000.0
            self._next_hb_t = _next(self._next_hb_t, period, t) if period > 0 else math.inf
            self.network.send_message(0x700 + self.node_id, bytes([self.nmt_state]))
        if self.nmt_state != NMT_OPERATIONAL:
            return
        if self._pdo_dirty:
            self._read_pdos()
        for pdo in self._tpdos:
            if pdo.trans_type < 254:
                continue
            if pdo.event_timer_s > 0:
                if t >= pdo.next_t - 1e-9:
                    pdo.next_t = _next(pdo.next_t, pdo.event_timer_s, t)
                    self._send_pdo(t, pdo, self._pdo_data(pdo))
            elif t - pdo.last_sent_t >= pdo.inhibit_s - 1e-9:
                data = self._pdo_data(pdo)
                if data != pdo.last_data:
                    self._send_pdo(t, pdo, data)

    def describe(self) -> dict:
        return {"node_id": self.node_id, "nmt_state": self.nmt_state, "error_register": self.error_register}


def _next(scheduled: float, period: float, now: float) -> float:
    """Next due time on the period grid; skips missed slots instead of bursting."""
    nxt = scheduled + period
    if nxt <= now:
        nxt = now + period
    return nxt


def pack_emcy_data(*values: int) -> bytes:
    """Five manufacturer-specific EMCY bytes (little-endian u16 values, zero-padded)."""
    raw = b"".join(struct.pack("<H", v & 0xFFFF) for v in values)[:5]
    return raw + b"\0" * (5 - len(raw))
