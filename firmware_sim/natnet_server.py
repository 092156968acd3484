"""A simulated OptiTrack Motive: a NatNet server streaming the robot's tip and base rigid bodies.

    server = NatNetServer(config, rng, transport)     # transport: UdpTransport(...) or LoopbackTransport(...)
    server.service(t, tip_true_m, fault)              # every simulator substep: answer requests, stream frames

The world: the tracker's frame is the robot's base frame rotated by ``frame_rotation_deg`` (x-y-z Euler
angles, degrees, applied about the fixed axes: R = Rz Ry Rx) and offset by ``frame_offset_m``, i.e. a
point p in the base frame is seen at ``R p + o``.  That is the unknown a bench registration recovers.
Streamed per frame (at the entry's status period): the tip rigid body (position = the plant's tip, the
base frame's orientation), the base rigid body (pose R, o) and its labeled markers (``base_markers_m``,
given in the base frame), each position with white noise ``noise_m`` per axis.  A frame is exposed at
its period's tick and leaves ``latency_s`` later; its suffix carries the exposure and transmit stamps on
a ``clock_hz`` high-resolution clock, as Motive's does.

Clients: whoever sends CONNECT gets SERVERINFO and from then on every frame, unicast to the address it
connected from (no multicast exists here); MODELDEF on request; a client silent (no request, no keep-alive)
for ``CLIENT_TIMEOUT_S`` is dropped.  The UDP transport binds 127.0.0.1 only and refuses any other address.
Fault plan (the tracker's ``[[faults.sensor]]``): ``stop`` streams nothing, ``nan`` marks the tip
untracked, ``stuck`` and ``noise`` act on the tip position.
"""
from __future__ import annotations

import heapq
import itertools
import socket
from dataclasses import dataclass

import numpy as np

from firmware_sim import natnet_packets as P
from protocol.tracker_config import quaternion_of

CLIENT_TIMEOUT_S = 10.0     # assumed: Motive keeps a unicast client ~10 s without a keep-alive
LOOPBACK = "127.0.0.1"
REQUEST_POLL_S = 0.005      # requests (connect, model definitions) are answered within this time


@dataclass(frozen=True)
class NatNetWorld:
    """What the simulated Motive sees and how it streams (from the tracker's bench entry)."""

    period_s: float
    noise_m: float
    latency_s: float
    rotation: np.ndarray            # (3, 3) tracker <- base
    offset_m: np.ndarray            # (3,) base origin in the tracker frame
    tip_body: int
    base_body: int
    base_markers_m: np.ndarray      # (K, 3) in the base frame
    clock_hz: int
    command_port: int
    data_port: int


class LoopbackTransport:
    """The server's end on a protocol.loopback_net network (embedded runs, simulated clock)."""

    def __init__(self, network, command_port: int, data_port: int) -> None:
        self.net = network
        self.command_addr = (LOOPBACK, int(command_port))
        self.data_addr = (LOOPBACK, int(data_port))
        network.bind(self.command_addr)

    def receive(self, now: float) -> list[tuple[tuple, bytes]]:
        return [(src, payload) for _, src, payload in self.net.recv(self.command_addr, now)]

    def send_command(self, dst: tuple, payload: bytes, t: float) -> None:
        self.net.send(self.command_addr, dst, payload, t)

    def send_data(self, dst: tuple, payload: bytes, t: float) -> None:
        self.net.send(self.data_addr, dst, payload, t)

    def close(self) -> None:
        self.net.unbind(self.command_addr)


class UdpTransport:
    """The server's end on UDP sockets bound to 127.0.0.1 (``vsbench sim``): command and data port."""

    def __init__(self, command_port: int, data_port: int) -> None:
        self.command = _udp_socket(command_port)
        try:
            self.data = _udp_socket(data_port)
        except OSError:
            self.command.close()
            raise
        self.command_port = self.command.getsockname()[1]
        self.send_errors = 0

    def receive(self, now: float) -> list[tuple[tuple, bytes]]:
        out = []
        for _ in range(64):          # bounded: a flood of requests cannot stall the simulator
            try:
                payload, src = self.command.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:          # e.g. ICMP port unreachable of a vanished client, reported on Linux
                continue
            out.append((src, payload))
        return out

    def _send(self, sock, dst: tuple, payload: bytes) -> None:
        if dst[0] != LOOPBACK:
            raise ValueError(f"NatNet simulator: refusing to send to {dst[0]} (127.0.0.1 only)")
        try:
            sock.sendto(payload, dst)
        except OSError:
            self.send_errors += 1

    def send_command(self, dst: tuple, payload: bytes, t: float) -> None:
        self._send(self.command, dst, payload)

    def send_data(self, dst: tuple, payload: bytes, t: float) -> None:
        self._send(self.data, dst, payload)

    def close(self) -> None:
        self.command.close()
        self.data.close()


def _udp_socket(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, int(port)))
    s.setblocking(False)
    return s


class NatNetServer:
    def __init__(self, world: NatNetWorld, rng: np.random.Generator, transport, t0: float = 0.0) -> None:
        self.world, self.rng, self.transport = world, rng, transport
        self.t0 = float(t0)
        self.clients: dict[tuple, float] = {}         # address -> last time heard
        self.frame_number = 0
        self.next_frame_t = self.t0
        self._outgoing: list = []                      # (release time, seq, payload)
        self._seq = itertools.count()
        self.frames_streamed = 0
        self.requests = 0
        self.unrecognized = 0
        self._stuck_tip: np.ndarray | None = None

    # -- requests ------------------------------------------------------------------------------
    def _answer(self, t: float, src: tuple, payload: bytes) -> None:
        self.requests += 1
        try:
            mid, _ = P.split(payload)
        except ValueError:
            self.unrecognized += 1
            return
        w = self.world
        if mid == P.NAT_CONNECT:
            self.clients[src] = t
            self.transport.send_command(src, P.server_info(w.clock_hz, w.data_port), t)
        elif mid == P.NAT_REQUEST_MODELDEF:
            self.clients[src] = t
            self.transport.send_command(src, P.model_definitions(self.descriptions()), t)
        elif mid == P.NAT_KEEPALIVE:
            if src in self.clients:
                self.clients[src] = t
        elif mid == P.NAT_DISCONNECT:
            self.clients.pop(src, None)
        elif mid == P.NAT_REQUEST:
            self.transport.send_command(src, P.packet(P.NAT_RESPONSE, (0).to_bytes(4, "little")), t)
        else:
            self.unrecognized += 1
            self.transport.send_command(src, P.packet(P.NAT_UNRECOGNIZED_REQUEST, b""), t)

    def descriptions(self) -> list[P.BodyDescription]:
        w = self.world
        return [P.BodyDescription("tip", w.tip_body, ((0.0, 0.0, 0.0),)),
                P.BodyDescription("base", w.base_body, tuple(tuple(float(c) for c in m) for m in w.base_markers_m))]

    # -- frames --------------------------------------------------------------------------------
    def _ticks(self, t: float) -> int:
        return round((t - self.t0) * self.world.clock_hz)

    def _noisy(self, p: np.ndarray) -> tuple[float, float, float]:
        q = p + self.rng.normal(0.0, self.world.noise_m, 3) if self.world.noise_m > 0 else p
        return (float(q[0]), float(q[1]), float(q[2]))

    def make_frame(self, t: float, tip_base_m: np.ndarray, mode: str | None, noise_std: float = 0.0) -> bytes:
        w = self.world
        tip = np.asarray(tip_base_m, float)
        if mode == "stuck":
            if self._stuck_tip is None:
                self._stuck_tip = tip.copy()
            tip = self._stuck_tip
        else:
            self._stuck_tip = None
        if mode == "noise" and noise_std > 0:
            tip = tip + self.rng.normal(0.0, noise_std, 3)
        tip_valid = mode != "nan" and bool(np.all(np.isfinite(tip)))
        q = quaternion_of(w.rotation)
        tip_t = w.rotation @ tip + w.offset_m if tip_valid else np.zeros(3)
        bodies = [P.BodyPose(w.tip_body, self._noisy(tip_t) if tip_valid else (0.0, 0.0, 0.0), q, tip_valid),
                  P.BodyPose(w.base_body, self._noisy(w.offset_m), q, True)]
        markers = [P.LabeledMarker(w.base_body, i + 1, self._noisy(w.rotation @ m + w.offset_m))
                   for i, m in enumerate(w.base_markers_m)]
        self.frame_number += 1
        exposure, sent = self._ticks(t), self._ticks(t + w.latency_s)
        return P.frame_of_data(self.frame_number, bodies, markers, t - self.t0,
                               (exposure, (exposure + sent) // 2, sent))

    def service(self, t: float, tip_base_m, mode: str | None = None, noise_std: float = 0.0) -> None:
        """Answer requests, expose the frames due by ``t``, send the frames whose latency has passed."""
        for src, payload in self.transport.receive(t):
            self._answer(t, src, payload)
        for addr in [a for a, heard in self.clients.items() if t - heard > CLIENT_TIMEOUT_S]:
            del self.clients[addr]
        w = self.world
        while t >= self.next_frame_t - 1e-9:
            exposed = self.next_frame_t
            self.next_frame_t += w.period_s
            if self.next_frame_t <= t - w.period_s:            # far behind (a stalled process): skip ahead
                self.next_frame_t = t + w.period_s
            if mode == "stop" or not self.clients:
                continue
            data = self.make_frame(exposed, tip_base_m, mode, noise_std)
            heapq.heappush(self._outgoing, (exposed + w.latency_s, next(self._seq), data))
        while self._outgoing and self._outgoing[0][0] <= t + 1e-9:
            release, _, data = heapq.heappop(self._outgoing)
            for addr in list(self.clients):
                self.transport.send_data(addr, data, release)
            self.frames_streamed += 1

    def next_wake(self, t: float) -> float:
        """When :meth:`service` next has something to do: a frame to expose or release, or a request poll."""
        due = min(self.next_frame_t, t + REQUEST_POLL_S)
        return min(due, self._outgoing[0][0]) if self._outgoing else due

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
