"""A scripted CANopen peer for the host tests: CiA 402 drives and a CiA 401 module built on
``canopen.LocalNode`` (its SDO server and object dictionary store), on a python-can ``virtual`` bus.

Independent of the host code: the peer decodes RPDOs and encodes TPDOs from the mapping entries *the host
wrote into its object dictionary* (so a wrong mapping, count or COB-ID shows as wrong values), runs its
own CiA 402 state machine from the controlword bits (CiA 402 figure, not the canopen p402 tables the
host uses), follows targets at once on SYNC (csp, ideal drive) or on the new-set-point edge (pp), answers
NMT and produces its heartbeat at 0x1017.  It is stepped by the test's simulated clock: ``step_until(t)``.
"""
from __future__ import annotations

import struct

import canopen

SW = {"SWITCH ON DISABLED": 0x0240, "READY TO SWITCH ON": 0x0221, "SWITCHED ON": 0x0223,
      "OPERATION ENABLED": 0x0237, "QUICK STOP ACTIVE": 0x0217, "FAULT": 0x0208}


class PeerDevice:
    def __init__(self, network, node_id: int, eds: str, t0: float) -> None:
        self.node = canopen.LocalNode(node_id, eds)
        network.add_node(self.node)
        network.unsubscribe(0, self.node.nmt.on_command)        # NMT and heartbeat handled here, on sim time
        self.node._write_callbacks.remove(self.node.nmt.on_write)
        self.network, self.id = network, node_id
        self.nmt = 0x7F
        self.writes: list[tuple[int, int, bytes]] = []      # what arrived by SDO download, in order
        self._local = False
        self.node.add_write_callback(self._record)
        self.next_hb = t0
        self.booted = False
        self.next_event: dict[int, float] = {}
        self.resets = 0

    def _record(self, index, subindex, od, data):
        if not self._local:
            self.writes.append((index, subindex, data))

    def _set_local(self, index, sub, data):
        self._local = True
        try:
            self.node.set_data(index, sub, data)
        finally:
            self._local = False

    def get(self, index, sub):
        return self.node.sdo[index].raw if sub == 0 and not hasattr(self.node.object_dictionary[index], "subindices") \
            else self.node.sdo[index][sub].raw

    def set(self, index, sub, value):
        var = self.node.sdo[index] if sub == 0 and not hasattr(self.node.object_dictionary[index], "subindices") \
            else self.node.sdo[index][sub]
        self._set_local(index, sub, var.od.encode_raw(value))

    def mapping(self, map_index):
        out = []
        for i in range(1, self.get(map_index, 0) + 1):
            entry = self.get(map_index, i)
            out.append((entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF))
        return out

    silent = False            # booted before the host came: no boot-up message and heartbeat off until a reset

    def on_nmt(self, cs):
        if cs in (0x81, 0x82):                  # reset node / communication: boot-up again
            self.booted, self.silent, self.nmt = False, False, 0x7F
            self.resets += 1
            return
        self.nmt = {0x01: 0x05, 0x02: 0x04, 0x80: 0x7F}.get(cs, self.nmt)

    def rpdo(self, n, data):
        if self.nmt != 0x05:
            return
        cob = self.get(0x1400 + n - 1, 1)
        if cob & 0x8000_0000:
            return
        bit = 0
        value = int.from_bytes(bytes(data), "little")
        received = []
        for index, sub, bits in self.mapping(0x1600 + n - 1):
            raw = (value >> bit) & ((1 << bits) - 1)
            bit += bits
            var = self.node.object_dictionary[index]
            var = var[sub] if hasattr(var, "subindices") else var
            self._set_local(index, sub, raw.to_bytes(bits // 8, "little"))
            received.append((index, sub, var.decode_raw(raw.to_bytes(bits // 8, "little"))))
        for index, sub, v in received:          # a PDO is applied as a whole, then acted on
            self.on_value(index, sub, v)

    def on_value(self, index, sub, value):
        pass

    def tpdo(self, n):
        comm, mapping = 0x1800 + n - 1, 0x1A00 + n - 1
        cob = self.get(comm, 1)
        if cob & 0x8000_0000:
            return
        value, bit = 0, 0
        for index, sub, bits in self.mapping(mapping):
            raw = int.from_bytes(self.node.get_data(index, sub), "little")
            value |= (raw & ((1 << bits) - 1)) << bit
            bit += bits
        self.network.send_message(cob & 0x7FF, value.to_bytes(bit // 8, "little"))

    def tpdo_numbers(self):
        return [n for n in range(1, 5) if 0x1800 + n - 1 in self.node.object_dictionary]

    def on_sync(self, t):
        if self.nmt != 0x05:
            return
        self.sync_update(t)
        for n in self.tpdo_numbers():
            if self.get(0x1800 + n - 1, 2) == 1:
                self.tpdo(n)

    def sync_update(self, t):
        pass

    def step(self, t):
        if self.silent:
            return
        if not self.booted:
            self.booted = True
            self.network.send_message(0x700 + self.id, b"\x00")
        period = self.get(0x1017, 0) / 1000.0 or 0.1
        if t >= self.next_hb:
            self.network.send_message(0x700 + self.id, bytes([self.nmt]))
            self.next_hb = t + period
        if self.nmt == 0x05:
            for n in self.tpdo_numbers():
                if self.get(0x1800 + n - 1, 2) == 255 and self.get(0x1800 + n - 1, 5):
                    due = self.next_event.get(n, t)
                    if t >= due:
                        self.tpdo(n)
                        self.next_event[n] = t + self.get(0x1800 + n - 1, 5) / 1000.0


class PeerDrive(PeerDevice):
    """CiA 402: an ideal axis (position = target at each SYNC in csp, at the set-point edge in pp)."""

    def __init__(self, network, node_id, eds, t0):
        super().__init__(network, node_id, eds, t0)
        self.state = "SWITCH ON DISABLED"
        self.position = 0
        self.cw = 0
        self._publish()

    def _publish(self):
        self.set(0x6041, 0, SW[self.state])
        self.set(0x6064, 0, int(self.position))

    def on_value(self, index, sub, value):
        if index != 0x6040:
            return
        cw, prev = value, self.cw
        self.cw = cw
        s = self.state
        if s == "FAULT":
            if cw & 0x80 and not prev & 0x80:
                s = "SWITCH ON DISABLED"
        elif cw & 0x02 == 0:                                       # disable voltage
            s = "SWITCH ON DISABLED"
        elif cw & 0x04 == 0:                                       # quick stop (bit 2 low)
            s = "QUICK STOP ACTIVE" if s == "OPERATION ENABLED" else "SWITCH ON DISABLED" \
                if s != "QUICK STOP ACTIVE" else s
        elif cw & 0x0F == 0x06:
            s = "READY TO SWITCH ON" if s in ("SWITCH ON DISABLED", "SWITCHED ON", "OPERATION ENABLED") else s
        elif cw & 0x0F == 0x07:
            s = "SWITCHED ON" if s in ("READY TO SWITCH ON", "OPERATION ENABLED") else s
        elif cw & 0x0F == 0x0F:
            s = "OPERATION ENABLED" if s in ("SWITCHED ON", "QUICK STOP ACTIVE") else \
                "SWITCHED ON" if s == "READY TO SWITCH ON" else s
        self.state = s
        if s == "OPERATION ENABLED" and self.get(0x6060, 0) == 1 and cw & 0x10 and not prev & 0x10:
            self.position = self.get(0x607A, 0)                    # pp: new set-point taken at once
        self._publish()

    def sync_update(self, t):
        if self.state == "OPERATION ENABLED" and self.get(0x6060, 0) == 8:
            lo, hi = self.get(0x607D, 1), self.get(0x607D, 2)
            self.position = max(lo, min(hi, self.get(0x607A, 0)))
        self._publish()

    def fault(self, code=0x8611):
        self.state = "FAULT"
        self._publish()
        self.network.send_message(0x80 + self.id, struct.pack("<HB5s", code, 0x01, b"\0" * 5))


class PeerModule(PeerDevice):
    """CiA 401: analog inputs the test sets (``inputs[k] = raw``), outputs the host writes."""

    def __init__(self, network, node_id, eds, t0):
        super().__init__(network, node_id, eds, t0)
        self.outputs: dict[int, int] = {}

    def on_value(self, index, sub, value):
        if index == 0x6411:
            self.outputs[sub] = value

    def set_input(self, channel, raw):
        self.set(0x6401, channel, raw)


class Peer:
    """Every peer device of a bench, on its own end of the virtual bus; ``step_until(t)`` is the host's tick."""

    def __init__(self, bench, bus, t0: float = 0.0) -> None:
        self.bus = bus
        self.network = canopen.Network(bus)
        self.devices: dict[int, PeerDevice] = {}
        self.received = []
        for d in bench.canopen_devices:
            nid = d.canopen.node_id
            if nid not in self.devices:
                cls = PeerDrive if d.driver == "cia402" else PeerModule
                self.devices[nid] = cls(self.network, nid, str(d.canopen.eds), t0)
        for dev in self.devices.values():
            for n in range(1, 5):
                if 0x1400 + n - 1 in dev.node.object_dictionary:
                    self.network.subscribe(0x100 + 0x100 * n + dev.id,
                                           lambda cid, data, ts, dev=dev, n=n: dev.rpdo(n, data))

    def step_until(self, t: float) -> None:
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                break
            msg.timestamp = t                  # the simulated time it was read at (virtual buses stamp wall time)
            self.received.append(msg)
            if msg.is_error_frame:
                continue
            if msg.arbitration_id == 0x000 and len(msg.data) == 2:
                cs, target = msg.data
                for dev in self.devices.values():
                    if target in (0, dev.id):
                        dev.on_nmt(cs)
                continue
            if msg.arbitration_id == 0x080:
                for dev in self.devices.values():
                    dev.on_sync(t)
                continue
            self.network.notify(msg.arbitration_id, bytes(msg.data), t)
        for dev in self.devices.values():
            dev.step(t)
