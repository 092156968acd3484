"""The host as CiA 301 master of a bench's CANopen nodes, inside ``host.node.HostNode``.

    master = CanopenMaster(host_node)        # built by HostNode when the bench has cia402/cia401 entries
    master.owns(can_id)                      # a COB-ID of one of the bench's CANopen nodes (or NMT/SYNC)
    master.on_message(msg, t) -> events      # heartbeat, EMCY, SDO answer, TPDO: never the vsbench codec
    master.service(now) -> events            # each poll: SDO progress, host heartbeat, one control cycle when due
    master.nmt("START")                      # CiA 301 NMT (0x000, 2 bytes) to the nodes addressed

Configuration is non-blocking: when a node's boot-up or pre-operational heartbeat is heard, its arming
writes (``protocol.canopen_arming``) are queued on its :class:`ClockedSdoClient`, which the poll advances; its
proxies report BOOT until the last write is confirmed, then PREOP (an SDO abort or timeout: FAULT with
CONFIG_REJECTED, the abort text in the event).  A node heard operational or stopped before it was
configured is sent to pre-operational first.  A node not heard at all for ``PROBE_AFTER_S`` (already
booted before the host started, with its heartbeat off: an EPOS4 leaves the factory with 0x1017 = 0) is
sent NMT reset communication, once a second, so that it announces itself with a boot-up message.

The control cycle runs at the bench's control rate, on the injected clock: every drive steps its CiA 402
state machine once and sends RPDO1 (controlword, target), then one SYNC goes out (csp drives answer it
with their TPDOs).  The host's CiA 301 heartbeat (0x700 + ``[host] canopen_node_id``) goes out at the host
heartbeat period, so that each drive's consumer (0x1016) stops the drive when the host dies.
"""
from __future__ import annotations

import can

from host.canopen.emcy import decode_emcy
from host.canopen.sdo import ClockedSdoClient, SdoTransfer
from protocol import canopen_ids as ids
from protocol.canopen_arming import encode, writes_for_node
from protocol.canopen_od import load_od

NMT_BOOTUP, NMT_STOPPED, NMT_OPERATIONAL, NMT_PREOP = 0x00, 0x04, 0x05, 0x7F
# CiA 301 NMT command specifiers for the project's HOST_NMT commands
NMT_CS = {"START": 0x01, "STOP": 0x02, "PREOP": 0x80, "RESET": 0x81, "CLEAR_FAULT": 0x80}
NMT_CS_RESET_COMMUNICATION = 0x82
HOST_NMT_STATE = {"IDLE": NMT_PREOP, "ARMED": NMT_OPERATIONAL, "RUNNING": NMT_OPERATIONAL, "STOPPING": NMT_STOPPED}
PREOP_RETRY_S = 0.5
PROBE_AFTER_S = 0.5          # assumed: every device boots and beats within 0.5 s; after that, a silent one is probed
PROBE_EVERY_S = 1.0
# Assumed: a real drive answers an SDO in ~1-2 ms; a simulator process on a loaded machine in up to ~0.1 s.
SDO_ALLOWANCE_S = 0.1


class CanopenLink:
    """One CANopen node of the bench: its object dictionary, SDO client, NMT state and the proxies it serves."""

    def __init__(self, master, entries) -> None:
        self.master = master
        self.entries = list(entries)
        self.cfg = self.entries[0].canopen
        self.node_id = self.cfg.node_id
        self.driver = self.entries[0].driver
        self.od = load_od(self.cfg.eds, self.node_id)
        self.proxies: list = []
        self.sdo = ClockedSdoClient(self.node_id, master.send)
        self.writes = writes_for_node(self.entries, master.node.bench, master.node.spec)
        self.written: dict[tuple[int, int], int] = {}
        self.nmt_state: int | None = None
        self.configuring = False
        self.configured = False
        self.config_error: str | None = None
        self._preop_sent_t: float | None = None
        self._probe_t: float | None = None
        self._outputs: dict[str, list[int]] = {}       # CiA 401: RPDO name -> the 4 raw output values

    @property
    def name(self) -> str:
        return "+".join(e.name for e in self.entries)

    def start_configuration(self, now: float) -> None:
        self.configuring = True
        for w in self.writes:
            self.sdo.request(SdoTransfer(w.index, w.subindex, encode(self.od, w), w.what))
            self.written[(w.index, w.subindex)] = w.value
        self.sdo.service(now)

    def write(self, index: int, subindex: int, value: int, what: str = "") -> SdoTransfer | None:
        """Queue one SDO write (None when the object already holds ``value`` from this host)."""
        if self.written.get((index, subindex)) == value:
            return None
        from protocol.canopen_arming import SdoWrite

        w = SdoWrite(index, subindex, int(value), what)
        t = self.sdo.request(SdoTransfer(index, subindex, encode(self.od, w), what))
        self.written[(index, subindex)] = int(value)
        return t

    def send_output(self, pdo: str, position: int, raw: int) -> None:
        """Set one analog output of a CiA 401 module and send its RPDO (all four channels of it)."""
        values = self._outputs.setdefault(pdo, [0, 0, 0, 0])
        values[position] = int(raw)
        cob = ids.node_cobids(self.node_id, [pdo])[pdo]
        self.master.send(cob, b"".join(v.to_bytes(2, "little", signed=True) for v in values))


class CanopenMaster:
    def __init__(self, node) -> None:
        self.node = node
        bench = node.bench
        groups: dict[int, list] = {}
        for d in bench.canopen_devices:
            groups.setdefault(d.canopen.node_id, []).append(d)
        self.links = {nid: CanopenLink(self, entries) for nid, entries in groups.items()}
        self._link_of_entry = {e.name: link for link in self.links.values() for e in link.entries}
        self._routes: dict[int, tuple] = {}
        for nid, link in self.links.items():
            for service, cob in ids.node_cobids(nid).items():
                if service not in ("SDO_RX",) and not service.startswith("RPDO"):
                    self._routes[cob] = (link, service)
        self.host_node_id = bench.host_node_id
        self.cycle_s = 1.0 / bench.control_rate_hz
        self.csp = any(d.canopen.mode == "csp" for d in bench.canopen_devices)
        now = node.clock.now()
        self.started_t = now
        self.next_cycle_t = now
        self.next_heartbeat_t = now
        self.cycles = 0
        self.sync_sent = 0
        self.drives: list = []

    def configuration_allowance_s(self) -> float:
        """How long arming may wait for the SDO configuration: the longest node's writes (nodes are configured
        in parallel) at ``SDO_ALLOWANCE_S`` each."""
        return max(len(link.writes) for link in self.links.values()) * SDO_ALLOWANCE_S

    # -- wiring ------------------------------------------------------------------------------
    def attach(self, proxy) -> CanopenLink:
        link = self._link_of_entry[proxy.entry.name]
        link.proxies.append(proxy)
        if link.driver == "cia402":
            self.drives.append(proxy)
        return link

    def owns(self, can_id: int) -> bool:
        return can_id in self._routes or can_id in (ids.NMT, ids.SYNC)

    def send(self, can_id: int, data: bytes) -> None:
        self.node.send(can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False))

    # -- receiving ---------------------------------------------------------------------------
    def on_message(self, msg, t: float) -> list:
        route = self._routes.get(msg.arbitration_id)
        if route is None:
            return []           # another master's NMT or SYNC: not ours to act on
        link, service = route
        data = bytes(msg.data)
        for p in link.proxies:
            p.heard_t = t
        if service == "HEARTBEAT":
            return self._on_heartbeat(link, data, t)
        if service == "SDO_TX":
            link.sdo.on_response(data, t)
            return self._after_sdo(link, t)
        if service == "EMCY":
            detail = decode_emcy(data)
            events = []
            for p in link.proxies:
                p.last_emcy = dict(detail, state=p.state)
                events.append(_event(t, "emcy", p.name, {**detail, "state": p.state, "node_id": link.node_id}))
            return events
        events = []
        for p in link.proxies:
            events.extend(p.on_pdo(service, data, t))
        return events

    def _on_heartbeat(self, link: CanopenLink, data: bytes, t: float) -> list:
        if not data:
            return []
        state = data[0] & 0x7F
        events = []
        if state == NMT_BOOTUP and link.nmt_state is not None:
            for p in link.proxies:
                events.append(_event(t, "reboot", p.name, {"node_id": link.node_id, "state": "BOOT"}))
            link.configured = link.configuring = False
            link.sdo = ClockedSdoClient(link.node_id, self.send)
            link.written.clear()
            link.config_error = None
        link.nmt_state = state
        for p in link.proxies:
            p.heartbeat_t = t
            p.heartbeats += 1
            if p.lost:
                p.lost = False
                events.append(_event(t, "heartbeat_back", p.name, {"state": p.state}))
        if not link.configured and not link.configuring and link.config_error is None:
            if state in (NMT_BOOTUP, NMT_PREOP):
                link.start_configuration(t)
            elif _preop_due(link, t):
                link._preop_sent_t = t
                self.send(ids.NMT, bytes([NMT_CS["PREOP"], link.node_id]))
        return events + self._refresh_states(link, t)

    def _after_sdo(self, link: CanopenLink, t: float) -> list:
        if link.sdo.failed is not None and link.config_error is None:
            f = link.sdo.failed
            link.config_error = f"{f.describe()}: {f.error}"
            link.configuring = False
            events = [
                _event(
                    t,
                    "sdo_error",
                    p.name,
                    {
                        "node_id": link.node_id,
                        "object": f"0x{f.index:04X}:{f.subindex}",
                        "what": f.what,
                        "error": f.error,
                    },
                )
                for p in link.proxies
            ]
            return events + self._refresh_states(link, t)
        if link.configuring and link.sdo.idle:
            link.configuring = False
            link.configured = True
            events = [_event(t, "canopen_configured", p.name, {"node_id": link.node_id, "sdo_writes": len(link.writes),
                                                               "sdo_retries": link.sdo.retried})
                      for p in link.proxies]
            return events + self._refresh_states(link, t)
        return []

    def _refresh_states(self, link: CanopenLink, t: float) -> list:
        events = []
        for p in link.proxies:
            events.extend(p.update_state(t))
        return events

    # -- time --------------------------------------------------------------------------------
    def service(self, now: float) -> list:
        events = []
        for link in self.links.values():
            if link.nmt_state is None and now - self.started_t >= PROBE_AFTER_S and \
                    (link._probe_t is None or now - link._probe_t >= PROBE_EVERY_S):
                link._probe_t = now
                self.send(ids.NMT, bytes([NMT_CS_RESET_COMMUNICATION, link.node_id]))
            if link.sdo.current is not None or link.sdo.queue:
                link.sdo.service(now)
                events.extend(self._after_sdo(link, now))
        if now >= self.next_heartbeat_t:
            state = HOST_NMT_STATE.get(_host_state_name(self.node), NMT_OPERATIONAL)
            self.send(0x700 + self.host_node_id, bytes([state]))
            self.next_heartbeat_t = _next(self.next_heartbeat_t, self.node.bench.host_heartbeat_period_s, now)
        if now >= self.next_cycle_t:
            for drive in self.drives:
                drive.cycle(now, self.cycle_s)
            if self.csp and any(link.nmt_state == NMT_OPERATIONAL for link in self.links.values()):
                self.send(ids.SYNC, b"")
                self.sync_sent += 1
            self.cycles += 1
            self.next_cycle_t = _next(self.next_cycle_t, self.cycle_s, now)
        return events

    def nmt(self, command: str, device_class: str | None = None, node: int | None = None) -> None:
        """CiA 301 NMT for the project's ``command`` to the CANopen nodes it addresses (all: node id 0)."""
        cs = NMT_CS.get(command)
        if cs is None:
            return
        targets = [link for link in self.links.values()
                   if any((device_class is None or e.device_class == device_class) and (node is None or e.node == node)
                          for e in link.entries)]
        if command == "CLEAR_FAULT":
            for link in targets:
                for p in link.proxies:
                    p.clear_fault()
        for p in self.drives:
            if p.link in targets:
                p.on_nmt(command)
        if device_class is None and node is None:
            self.send(ids.NMT, bytes([cs, 0]))
        else:
            for link in targets:
                self.send(ids.NMT, bytes([cs, link.node_id]))


def _preop_due(link: CanopenLink, t: float) -> bool:
    return link._preop_sent_t is None or t - link._preop_sent_t >= PREOP_RETRY_S


def _next(due: float, period: float, now: float) -> float:
    due += period
    return due if due > now else now + period


def _host_state_name(node) -> str:
    from host.node import HOST_STATES

    return next((k for k, v in HOST_STATES.items() if v == node.host_state), "IDLE")


def _event(t: float, kind: str, device: str | None, detail: dict):
    from host.events import NodeEvent

    return NodeEvent(t, kind, device, detail)
