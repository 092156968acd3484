"""An independent CANopen master (the canopen library's ``RemoteNode``) against an embedded simulator.

    rig = MasterRig(load_bench("benches/yang-sma-canopen.toml"), seed=0)
    drive = rig.add_node(1, "protocol/eds/vsbench-cia402.eds")
    drive.sdo[0x1000].raw                        # an SDO upload, answered by the simulated drive
    rig.nmt(0x01); rig.sync(); rig.run(0.5)      # NMT start all, one SYNC, 0.5 s of simulated time
    rig.frames                                   # every frame the master received (can.Message)

The simulator and the master share a python-can ``virtual`` channel and one simulated clock.  The
master's ``canopen.Network`` is never ``connect``-ed (no Notifier thread): :meth:`MasterRig.run` steps the
simulator, then feeds every frame it sent to ``network.notify``.  The library's SDO client would block
on its response queue in wall time while nobody steps the simulator, so each node's
``sdo.read_response`` is wrapped: it advances the simulated clock until a response is queued (or
``sdo_timeout_s`` of simulated time pass), then lets the library read it.  The master produces the
host's CiA 301 heartbeat (0x700 + ``host_node_id``, state operational) while ``heartbeat`` is True.
"""
from __future__ import annotations

import dataclasses
import types
import uuid
from typing import Self

import can
import canopen

from firmware_sim.simulator import Simulator
from protocol.canopen_config import DEFAULT_HOST_NODE_ID
from protocol.clock import SimClock


class MasterRig:
    def __init__(self, bench, seed: int = 0, faults=None, host_node_id: int = DEFAULT_HOST_NODE_ID,
                 heartbeat_period_s: float = 0.02, tick_s: float = 0.001, sdo_timeout_s: float = 0.5) -> None:
        self.channel = f"co-rig-{uuid.uuid4().hex[:10]}"
        self.clock = SimClock()
        self.sim_bus = can.Bus(interface="virtual", channel=self.channel, preserve_timestamps=True)
        self.master_bus = can.Bus(interface="virtual", channel=self.channel, preserve_timestamps=True)
        try:
            self.sim = Simulator(bench, self.sim_bus, self.clock, seed=seed, faults=faults)
        except BaseException:
            self.close()
            raise
        self.network = canopen.Network(self.master_bus)          # never connect()-ed: no Notifier thread
        self.host_node_id = host_node_id
        self.heartbeat = False
        self.heartbeat_period_s = heartbeat_period_s
        self.tick_s = tick_s
        self.sdo_timeout_s = sdo_timeout_s
        self.frames: list[can.Message] = []
        self._next_hb = 0.0
        self.last_heartbeat_t: float | None = None

    @property
    def t(self) -> float:
        return self.clock.now()

    def add_node(self, node_id: int, eds) -> canopen.RemoteNode:
        """A ``RemoteNode`` on the master's network whose SDO waits advance the simulated clock."""
        node = canopen.RemoteNode(node_id, str(eds))
        self.network.add_node(node)
        sdo = node.sdo
        library_read = sdo.read_response
        sdo.RESPONSE_TIMEOUT = 0.0                               # the queue is filled before the library reads

        def read_response():
            end = self.t + self.sdo_timeout_s
            while sdo.responses.empty() and self.t < end:
                self.run(self.tick_s)
            return library_read()

        sdo.read_response = read_response
        return node

    # -- master frames ---------------------------------------------------------------------------
    def send(self, can_id: int, data: bytes = b"") -> None:
        self.network.send_message(can_id, bytes(data))

    def nmt(self, command: int, node_id: int = 0) -> None:
        """CiA 301 NMT: 2 bytes (command specifier, node id; 0 = all nodes)."""
        self.send(0x000, bytes([command, node_id]))

    def sync(self) -> None:
        self.send(0x080)

    # -- time ------------------------------------------------------------------------------------
    def run(self, seconds: float) -> None:
        end = self.t + seconds
        while self.t < end - 1e-12:
            if self.heartbeat and self.t >= self._next_hb - 1e-12:
                self.send(0x700 + self.host_node_id, bytes([0x05]))
                self.last_heartbeat_t = self.t
                self._next_hb = self.t + self.heartbeat_period_s
            self.clock.advance(self.tick_s)
            self.sim.step_until(self.t)
            self._collect()

    def _collect(self) -> None:
        while True:
            msg = self.master_bus.recv(timeout=0.0)
            if msg is None:
                return
            self.frames.append(msg)
            self.network.notify(msg.arbitration_id, msg.data, msg.timestamp)

    def of(self, can_id: int, since: float = -1.0) -> list[can.Message]:
        return [m for m in self.frames if m.arbitration_id == can_id and m.timestamp >= since - 1e-12]

    def close(self) -> None:
        self.sim_bus.shutdown()
        self.master_bus.shutdown()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def with_canopen(bench, configs: dict, plant: dict | None = None):
    """``bench`` with the named entries played as CANopen devices: ``configs`` maps an entry name to
    ``(driver, CanopenConfig)``; ``plant`` replaces keys of the ``[plant]`` table (e.g. a faster solver).
    Works whether or not the bench loader already knows ``driver`` / ``canopen`` (tests build CANopen
    variants of the project's own benches with it)."""
    entries = []
    for entry in bench.devices:
        if entry.name not in configs:
            entries.append(entry)
            continue
        driver, cfg = configs[entry.name]
        if all(hasattr(entry, f) for f in ("driver", "canopen")):
            entries.append(dataclasses.replace(entry, driver=driver, canopen=cfg))
        else:
            entries.append(types.SimpleNamespace(**{**vars(entry), "driver": driver, "canopen": cfg}))
    missing = set(configs) - {e.name for e in bench.devices}
    if missing:
        raise KeyError(f"bench {bench.name} has no device {', '.join(sorted(missing))}")
    return dataclasses.replace(bench, devices=tuple(entries), plant={**bench.plant, **(plant or {})})
