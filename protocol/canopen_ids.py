"""CiA 301 predefined connection set: which COB-ID carries which CANopen service of which node.

    classify(0x181)        -> ("TPDO1", 1)
    classify(0x000)        -> ("NMT", 0)
    node_cobids(5)         -> {"EMCY": 0x085, "TPDO1": 0x185, ..., "HEARTBEAT": 0x705}

The numbers are CiA 301's (function code << 7 | node id, node id 1..127).  The host, the bench loader
(collision check against the project's own identifiers), the budget and the log decoder share them.
"""
from __future__ import annotations

NMT = 0x000
SYNC = 0x080
MAX_NODE_ID = 127

# service -> base COB-ID (node id added); EMCY shares its base with SYNC (node 0 = SYNC)
NODE_SERVICES = {
    "EMCY": 0x080,
    "TPDO1": 0x180, "RPDO1": 0x200, "TPDO2": 0x280, "RPDO2": 0x300,
    "TPDO3": 0x380, "RPDO3": 0x400, "TPDO4": 0x480, "RPDO4": 0x500,
    "SDO_TX": 0x580,          # server -> client (the device's answer)
    "SDO_RX": 0x600,          # client -> server (the host's request)
    "HEARTBEAT": 0x700,
}
_BY_BASE = {base: name for name, base in NODE_SERVICES.items()}


def node_cobids(node_id: int, services=None) -> dict[str, int]:
    """COB-ID of every (or each named) service of ``node_id``."""
    names = NODE_SERVICES if services is None else services
    return {name: NODE_SERVICES[name] + int(node_id) for name in names}


def classify(can_id: int) -> tuple[str, int] | None:
    """(service, node id) of a standard 11-bit COB-ID in the predefined connection set, else None.
    NMT and SYNC return node 0."""
    if can_id == NMT:
        return "NMT", 0
    if can_id == SYNC:
        return "SYNC", 0
    base, node = can_id & 0x780, can_id & 0x7F
    name = _BY_BASE.get(base)
    if name is None or node == 0:
        return None
    return name, node
