"""A minimal host stub for driving an embedded simulator in tests and scripts (not the vsbench host).

    rig = EmbeddedRig(load_bench("benches/yang-sma.toml"), channel="t1", seed=0)
    rig.start()                                  # NMT START to all, host heartbeats on
    rig.command("motor", 0, mode=1, seq=1, position_setpoint=0.01)
    rig.run(0.5)                                 # advance 0.5 s of simulated time, collecting frames
    rig.last("motor", "STATUS", 0)["position"]; rig.frames (decoded), rig.raw (can.Message)

Host heartbeats are sent at the bench's period while ``heartbeat`` is True; the simulator is stepped
in 1 ms ticks (the clock is a SimClock shared with the simulator, as in embedded mode).
``firmware_sim.process.SimProcess`` starts ``vsbench sim`` in its own process (real time) for tests over a real bus.
"""
from __future__ import annotations

import uuid

import can

from firmware_sim.simulator import Simulator
from protocol.clock import SimClock
from protocol.codec import get_codec
from protocol.errors import ProtocolError


class EmbeddedRig:
    def __init__(self, bench, channel: str | None = None, seed: int = 0, faults=None, tick_s: float = 0.001,
                 stepping: str | None = None) -> None:
        self.channel = channel or f"rig-{uuid.uuid4().hex[:10]}"
        self.codec = get_codec()
        self.clock = SimClock()
        self.sim_bus = can.Bus(interface="virtual", channel=self.channel, preserve_timestamps=True)
        self.host_bus = can.Bus(interface="virtual", channel=self.channel, preserve_timestamps=True)
        try:
            self.sim = Simulator(bench, self.sim_bus, self.clock, seed=seed, faults=faults, stepping=stepping)
        except BaseException:
            self.close()
            raise
        self.bench = bench
        self.tick_s = tick_s
        self.heartbeat = False
        self.hb_counter = 0
        self.next_hb = 0.0
        self.last_hb_sent = None
        self.frames: list = []
        self.raw: list = []
        self.errors: list = []
        self._last: dict = {}

    # -- host actions ----------------------------------------------------------------------------
    def send(self, device_class: str, kind: str, node: int = 0, **signals) -> None:
        msg = self.codec.encode(device_class, kind, node, **signals)
        msg.timestamp = self.clock.now()
        self.host_bus.send(msg)

    def send_raw(self, msg: can.Message) -> None:
        self.host_bus.send(msg)

    def nmt(self, name: str, target_class: int = 0, target_node: int = 255) -> None:
        self.send("host", "NMT", 0, command=self.codec.spec.nmt_commands[name], target_class=target_class,
                  target_node=target_node)

    def command(self, device_class: str, node: int, **signals) -> None:
        self.send(device_class, "COMMAND", node, **signals)

    def config(self, device_class: str, node: int, op: str, param: str, value: float = 0.0, seq: int = 0) -> None:
        pid = self.codec.spec.classes[device_class].params[param].id if param else 0
        self.send(device_class, "CONFIG_REQ", node, op=self.codec.spec.config_ops[op], param=pid, seq=seq,
                  value=value)

    def start(self, settle_s: float = 0.1) -> None:
        self.heartbeat = True
        self.run(settle_s)
        self.nmt("START")
        self.run(0.01)

    # -- time ------------------------------------------------------------------------------------
    def run(self, seconds: float) -> None:
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-12:
            now = self.clock.now()
            if self.heartbeat and now >= self.next_hb - 1e-12:
                self.send("host", "HEARTBEAT", 0, state=2, counter=self.hb_counter & 0xFF)
                self.hb_counter += 1
                self.last_hb_sent = now
                self.next_hb = now + self.bench.host_heartbeat_period_s
            self.clock.advance(self.tick_s)
            self.sim.step_until(self.clock.now())
            self._collect()

    def _collect(self) -> None:
        while True:
            msg = self.host_bus.recv(timeout=0.0)
            if msg is None:
                return
            self.raw.append(msg)
            try:
                f = self.codec.decode(msg)
            except ProtocolError as exc:
                self.errors.append(exc)
                continue
            self.frames.append(f)
            self._last[(f.device_class, f.kind, f.node)] = f.signals

    # -- queries ---------------------------------------------------------------------------------
    def last(self, device_class: str, kind: str, node: int = 0) -> dict | None:
        return self._last.get((device_class, kind, node))

    def of(self, device_class: str, kind: str, node: int = 0, since: float = -1.0) -> list:
        return [f for f in self.frames if f.device_class == device_class and f.kind == kind and f.node == node
                and f.timestamp >= since]

    def close(self) -> None:
        self.sim_bus.shutdown()
        self.host_bus.shutdown()

    def __enter__(self) -> "EmbeddedRig":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def count_calls(devices, method: str) -> list[int]:
    """Wrap ``method`` (a ``(t, dt)`` tick or physics) of every firmware in ``devices`` so that each call is
    counted; returns the one-element list whose item is the running count over all of them."""
    calls = [0]
    for fw in devices:
        def counted(t, dt, _inner=getattr(fw, method)):
            calls[0] += 1
            _inner(t, dt)
        setattr(fw, method, counted)
    return calls
