"""Name the CANopen frames of a traffic log: NMT, SYNC, EMCY, SDO (index/subindex, value, abort text),
heartbeats and, with the bench, PDO signals by object name.

    dec = CanopenDecoder(bench)         # bench: the nodes, their EDS and PDO layout; None: services only
    frame = dec.decode(msg)             # protocol.codec.Frame(device_class="canopen", ...) or None

Without a bench any node id of the predefined connection set is named, PDO payloads stay raw; with it,
only the bench's nodes are (another id is left to the caller as undecodable).  Names and state texts come
from the ``canopen`` library (NMT states and commands, EMCY descriptions, SDO abort texts, EDS names).
"""
from __future__ import annotations

from protocol import canopen_ids as ids
from protocol.codec import Frame

_NMT_COMMAND_NAMES = {1: "START", 2: "STOP", 0x80: "ENTER PRE-OPERATIONAL", 0x81: "RESET NODE",
                      0x82: "RESET COMMUNICATION"}
_HEARTBEAT_STATES = {0x00: "BOOT-UP", 0x04: "STOPPED", 0x05: "OPERATIONAL", 0x7F: "PRE-OPERATIONAL"}
_SDO_DLC = 8


class CanopenDecoder:
    def __init__(self, bench=None) -> None:
        self.bench = bench
        self.layouts: dict[tuple[int, str], list] = {}     # (node, PDO) -> [(name, struct fmt)]
        self.ods: dict[int, object] = {}
        self.names: dict[int, str] = {}
        self.host_heartbeat = None
        if bench is not None:
            self._from_bench(bench)

    def _from_bench(self, bench) -> None:
        from protocol.canopen_od import DRIVE_PDOS, load_od, module_pdos, od_variable

        self.host_heartbeat = 0x700 + bench.host_node_id
        for d in bench.canopen_devices:
            nid = d.canopen.node_id
            od = self.ods.setdefault(nid, load_od(d.canopen.eds, nid))
            self.names[nid] = "+".join(filter(None, [self.names.get(nid), d.name]))
            pdos = DRIVE_PDOS if d.driver == "cia402" else module_pdos(d.canopen.channels)
            for pdo, entries in pdos.items():
                layout = []
                for index, sub in entries:
                    var = od_variable(od, index, sub)
                    layout.append((var.name.replace(" ", "_"), var))
                self.layouts[(nid, pdo)] = layout

    def known_node(self, node: int) -> bool:
        return self.bench is None or node in self.ods

    def decode(self, msg) -> Frame | None:
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return None
        data = bytes(msg.data)
        cid = msg.arbitration_id
        if cid == ids.NMT and len(data) == 2:
            return Frame("canopen", "NMT", data[1], "NMT", {"command": _NMT_COMMAND_NAMES.get(data[0], hex(data[0])),
                                                             "node_id": data[1] or "all"})
        if cid == ids.SYNC and len(data) <= 1:
            return Frame("canopen", "SYNC", 0, "SYNC", {"counter": data[0]} if data else {})
        if self.host_heartbeat is not None and cid == self.host_heartbeat and len(data) == 1:
            return Frame("canopen", "HEARTBEAT", cid - 0x700, "HOST_CIA301_HEARTBEAT",
                         {"state": _HEARTBEAT_STATES.get(data[0] & 0x7F, hex(data[0]))})
        got = ids.classify(cid)
        if got is None or not self.known_node(got[1]):
            return None
        service, node = got
        name = f"CANOPEN{node}_{service}"
        if service == "HEARTBEAT" and len(data) == 1:
            return Frame("canopen", service, node, name, {"state": _HEARTBEAT_STATES.get(data[0] & 0x7F, hex(data[0]))})
        if service == "EMCY" and len(data) == _SDO_DLC:
            from canopen.emcy import EmcyError

            code = int.from_bytes(data[0:2], "little")
            return Frame(
                "canopen",
                service,
                node,
                name,
                {
                    "code": f"0x{code:04X}",
                    "register": data[2],
                    "description": EmcyError(code, data[2], data[3:], 0).get_desc(),
                },
            )
        if service in ("SDO_RX", "SDO_TX") and len(data) == _SDO_DLC:
            return Frame("canopen", service, node, name, self._sdo(node, service, data))
        if service.endswith(tuple("1234")) and "PDO" in service:
            return Frame("canopen", service, node, name, self._pdo(node, service, data))
        return None

    def _sdo(self, node: int, service: str, data: bytes) -> dict:
        from canopen.sdo import constants as C
        from canopen.sdo.exceptions import SdoAbortedError

        cs, index, sub = C.SDO_STRUCT.unpack_from(data)
        out = {"object": f"0x{index:04X}:{sub}"}
        od = self.ods.get(node)
        if od is not None:
            from protocol.canopen_od import od_variable

            var = od_variable(od, index, sub)
            if var is not None:
                out["name"] = var.name
        ccs = cs & 0xE0
        if ccs == C.REQUEST_ABORTED:
            out["command"] = "abort"
            out["abort"] = str(SdoAbortedError(int.from_bytes(data[4:8], "little")))
        elif service == "SDO_RX" and ccs == C.REQUEST_DOWNLOAD:
            out["command"] = "download"
            if cs & C.EXPEDITED:
                n = 4 - ((cs >> 2) & 3) if cs & C.SIZE_SPECIFIED else 4
                out["value"] = int.from_bytes(data[4:4 + n], "little")
        elif service == "SDO_RX" and ccs == C.REQUEST_UPLOAD:
            out["command"] = "upload request"
        elif service == "SDO_TX" and ccs == C.RESPONSE_DOWNLOAD:
            out["command"] = "download confirmed"
        elif service == "SDO_TX" and ccs == C.RESPONSE_UPLOAD:
            out["command"] = "upload response"
            if cs & C.EXPEDITED:
                n = 4 - ((cs >> 2) & 3) if cs & C.SIZE_SPECIFIED else 4
                out["value"] = int.from_bytes(data[4:4 + n], "little")
        else:
            out["command"] = f"cs 0x{cs:02X}"
        return out

    def _pdo(self, node: int, service: str, data: bytes) -> dict:
        layout = self.layouts.get((node, service))
        if layout is None:
            return {"raw": data.hex()}
        out, offset = {}, 0
        for name, var in layout:
            size = len(var) // 8
            if offset + size > len(data):
                return {"raw": data.hex(), "error": "shorter than its mapping"}
            out[name] = var.decode_raw(data[offset:offset + size])
            offset += size
        return out


def format_canopen(frame: Frame) -> str:
    parts = []
    for k, v in frame.signals.items():
        parts.append(f"{k}={v!r}" if isinstance(v, str) and " " in v else f"{k}={v}")
    return f"{frame.name} " + " ".join(parts)
