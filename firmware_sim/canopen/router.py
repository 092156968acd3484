"""The simulator's routing of CANopen frames: which received frames belong to the bench's CANopen nodes.

A frame goes to the CANopen nodes (never to the project's codec, so it is never counted malformed) when
its COB-ID is one of theirs: NMT 0x000, a node's SYNC COB-ID (0x1005), a service of a node id in the CiA 301
predefined connection set (EMCY, PDO 1-4, SDO, heartbeat; ``protocol.canopen_ids``, the set the bench
loader checks against the project's identifiers), an RPDO COB-ID remapped elsewhere by SDO, or the
heartbeat of a producer a node consumes (0x1016) or of the host (0x700 + the host's CiA 301 node id).
Each node then acts on what it listens to.  The canopen library is imported only when the bench has
CANopen entries.
"""
from __future__ import annotations

from protocol.canopen_config import DEFAULT_HOST_NODE_ID
from protocol.canopen_ids import NODE_SERVICES


class CanopenRouter:
    """The CANopen nodes of the simulator's devices (CiA 402 drives, CiA 401 modules grouped by node id)."""

    def __init__(self, devices, t0: float, bench=None) -> None:
        drives, channels = [], {}
        for fw in devices:
            driver = getattr(fw.entry, "driver", "vsbench")
            if driver == "cia402":
                drives.append(fw.co)
            elif driver == "cia401":
                channels.setdefault(fw.co_cfg.node_id, []).append(fw)
        self.nodes = list(drives)
        self.modules = []
        if channels:
            from firmware_sim.canopen.cia401 import Cia401Module

            for group in channels.values():
                module = Cia401Module(group, t0)
                self.modules.append(module)
                self.nodes.append(module.node)
        ids = [n.node_id for n in self.nodes]
        for n in set(ids):
            if ids.count(n) > 1:
                raise ValueError(f"CANopen node id {n} is used by more than one device of the bench")
        self.host_node_id = int(getattr(bench, "host_node_id", DEFAULT_HOST_NODE_ID))
        self._static = {0x000}
        for n in ids:
            self._static.update(base + n for base in NODE_SERVICES.values())
        self._static.add(0x700 + self.host_node_id)

    def __bool__(self) -> bool:
        return bool(self.nodes)

    def owns(self, can_id: int) -> bool:
        if not self.nodes:
            return False
        if can_id in self._static:
            return True
        return any(node.listens_to(can_id) for node in self.nodes)

    def take(self, msg, t: float) -> bool:
        """Hand ``msg`` to every node that listens to it; True when the frame is a CANopen one of this bench."""
        if not self.nodes or msg.is_extended_id or not self.owns(msg.arbitration_id):
            return False
        for node in self.nodes:
            if node.listens_to(msg.arbitration_id):
                node.dispatch(msg, t)
        return True
