"""The simulator's OptiTrack for a bench tracker with ``driver = "natnet"``: no CAN node, a NatNet server.

The plant writes the tip into ``markers_true`` as for the CAN tracker; every substep the NatNet server
(firmware_sim.natnet_server) answers requests and streams frames.  Its transport is the in-process
loopback network of the bench (embedded runs) until ``attach_udp`` puts it on 127.0.0.1 sockets
(``vsbench sim``).  ``[devices.model]``::

    noise_m = 0.000105                 # white position noise per axis, m (OptiTrack: 0.105 mm RMS)
    latency_s = 0.004                  # exposure to transmit, s
    frame_rotation_deg = [0, 0, 30]    # the tracker frame against the robot's base (see natnet_server)
    frame_offset_m = [0.05, -0.02, 0.01]
    clock_hz = 10000000                # Motive's high-resolution clock
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.natnet_server import (
    LoopbackTransport,
    NatNetServer,
    NatNetWorld,
    UdpTransport,
)
from firmware_sim.params import Table
from firmware_sim.tracker import TrackerFirmware
from protocol.loopback_net import network_for
from protocol.tracker_config import euler_xyz_deg, parse_tracker_config


@dataclass(frozen=True)
class NatNetModel:
    marker_count: int = 1
    noise_m: float = 0.105e-3
    latency_s: float = 0.004        # assumed: Motive's reported system latency at 100-240 Hz is 3-5 ms
    frame_rotation_deg: tuple = (0.0, 0.0, 0.0)
    frame_offset_m: tuple = (0.0, 0.0, 0.0)
    clock_hz: int = 10_000_000      # assumed: Windows' performance counter (QueryPerformanceFrequency)
    stream_on_boot: bool = True

    @classmethod
    def parse(cls, t: Table) -> NatNetModel:
        return cls(noise_m=t.number("noise_m", 0.105e-3, 0.0, 0.1), latency_s=t.number("latency_s", 0.004, 0.0, 1.0),
                   frame_rotation_deg=t.vector("frame_rotation_deg", (0.0, 0.0, 0.0), 3),
                   frame_offset_m=t.vector("frame_offset_m", (0.0, 0.0, 0.0), 3),
                   clock_hz=t.integer("clock_hz", 10_000_000, 1000, 10**12))


class NatNetTrackerFirmware(TrackerFirmware):
    """Holds the tracker's truth for the plant and serves it over NatNet; sends nothing on the CAN bus."""

    serves = "natnet"      # what vsbench sim starts for it

    def __init__(self, entry, spec, codec, rng, model, t0: float = 0.0, *, bench=None) -> None:
        self.host_config = parse_tracker_config(bench, entry)     # the same [devices.tracker] the host reads
        super().__init__(entry, spec, codec, rng, model, t0)
        cfg = self.host_config
        base_markers = cfg.base_markers_m if cfg.base_markers_m is not None else np.zeros((0, 3))
        self.world = NatNetWorld(entry.status_period_s, model.noise_m, model.latency_s,
                                 euler_xyz_deg(model.frame_rotation_deg), np.array(model.frame_offset_m),
                                 cfg.tip_body, cfg.base_body or 0xFFFF, base_markers, model.clock_hz,
                                 cfg.command_port, cfg.data_port)
        self._bench = bench
        # the transport is chosen at the first tick (a firmware built only for its plant, e.g. by the live view,
        # never ticks, so it never takes the bench's address): UDP if attach_udp came first, else loopback
        self.server = NatNetServer(self.world, rng, None, t0)

    def attach_udp(self, command_port: int | None = None, data_port: int | None = None) -> int:
        """Serve on 127.0.0.1 UDP instead of the loopback network; returns the command port bound."""
        transport = UdpTransport(command_port if command_port is not None else self.world.command_port,
                                 data_port if data_port is not None else self.world.data_port)
        if self.server.transport is not None:
            self.server.transport.close()
        self.server.transport = transport
        return transport.command_port

    def _queue(self, t: float, kind: str, **signals) -> None:
        """Not a CAN node: no heartbeat, status or EMCY frame ever leaves."""

    def tick(self, t: float, dt: float) -> None:
        if self.server.transport is None:
            cfg = self.host_config
            self.server.transport = LoopbackTransport(network_for(self._bench), cfg.command_port, cfg.data_port)
        self.server.service(t, self.markers_true[0], self.sensor.mode, self.sensor.noise_std)

    def next_wake(self, t: float) -> float:
        """The next frame to expose or send, and requests answered within ``REQUEST_POLL_S``."""
        return self.server.next_wake(t)

    def describe(self) -> dict:
        return {**super().describe(), "natnet": {"clients": [list(a) for a in self.server.clients],
                                                 "frames_streamed": self.server.frames_streamed}}
