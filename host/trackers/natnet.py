"""OptiTrack Motive over NatNet, unicast: the host's client, decoding with the ``natnet`` library's parsers.

The client sends CONNECT ("Ping") to Motive's command port from one UDP socket bound to the ``local``
address; Motive answers SERVERINFO and from then on sends every frame of data unicast to that socket.
MODELDEF is requested once connected (rigid-body names and marker offsets, kept for the run's record), a
KEEPALIVE goes out every ``KEEPALIVE_S`` so Motive keeps the client, and CONNECT is repeated every
``RETRY_S`` (0.1 s) until the server answers.  Multicast is never joined (NatNet's default group 239.255.42.99
leaves the machine).  Packets are decoded with ``natnet.data_frame.DataFrame`` etc. (PyPI natnet 0.3.0),
whose own ``NatNetClient`` binds its data socket to every interface; here only ``local`` is bound.

Time: a frame's exposure on the host clock is its arrival minus the latency Motive reports in the frame
(transmit minus camera mid-exposure stamps, on the high-resolution clock whose frequency SERVERINFO gives).
In an embedded run the same bytes travel over protocol.loopback_net on the simulated clock.
"""
from __future__ import annotations

import socket
import struct

import numpy as np

from host.trackers.source import BodySample, Frame, TrackerSource

NAT_CONNECT, NAT_SERVERINFO, NAT_REQUEST_MODELDEF, NAT_MODELDEF, NAT_FRAMEOFDATA, NAT_KEEPALIVE = 0, 1, 4, 5, 7, 10
NAT_DISCONNECT = 9
KEEPALIVE_S = 1.0
RETRY_S = 0.1                    # CONNECT again until the server answers (a simulator binds at its first tick)
LOOKUP_S = 0.5                   # real time: how long an in-process simulator has to take the server's address
DEFAULT_CLOCK_HZ = 10_000_000    # assumed when SERVERINFO carries no frequency: Windows' 10 MHz performance counter


def _request(message_id: int, text: str = "") -> bytes:
    body = text.encode("utf-8") + b"\0"
    return struct.pack("<HH", message_id, len(body)) + body


class _UdpLink:
    def __init__(self, local: str, server: tuple) -> None:
        self.server = server
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((local, 0))
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()

    def send(self, payload: bytes, now: float) -> None:
        try:
            self.sock.sendto(payload, self.server)
        except OSError:
            pass     # Motive not up yet (ICMP unreachable): the next retry sends again

    def receive(self, now: float) -> list[tuple[float, bytes]]:
        out = []
        for _ in range(512):     # bounded per poll
            try:
                data, _ = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue
            out.append((now, data))
        return out

    def close(self) -> None:
        self.sock.close()


class _LoopbackLink:
    _next_port = 40000

    def __init__(self, network, local: str, server: tuple) -> None:
        self.net, self.server = network, server
        while True:
            _LoopbackLink._next_port += 1
            self.address = (local, _LoopbackLink._next_port)
            if self.address not in network.bound:
                break
        network.bind(self.address)

    def send(self, payload: bytes, now: float) -> None:
        self.net.send(self.address, self.server, payload, now)

    def receive(self, now: float) -> list[tuple[float, bytes]]:
        return [(t, payload) for t, _, payload in self.net.recv(self.address, now)]

    def close(self) -> None:
        self.net.unbind(self.address)


class NatNetSource(TrackerSource):
    driver = "natnet"

    def __init__(self, config, network=None, find_network=None) -> None:
        """``network``: a protocol.loopback_net network (embedded run on the simulated clock); else
        ``find_network()`` -> the network of an in-process simulator or None, asked until that simulator
        serves the address or ``LOOKUP_S`` has passed (embedded run in real time), then UDP sockets."""
        self.config = config
        self.server = (config.server, config.command_port)
        self._find_network = find_network
        self._open_t: float | None = None
        self.link = _LoopbackLink(network, config.local, self.server) if network is not None else None
        if self.link is None and find_network is None:
            self.link = _UdpLink(config.local, self.server)
        self.version = None
        self.server_name: str | None = None
        self.clock_hz = DEFAULT_CLOCK_HZ
        self.descriptions = None
        self._last_connect = -float("inf")
        self._last_keepalive = -float("inf")
        self._modeldef_asked = False
        self.bad_packets = 0
        self.frames = 0

    def open(self, now: float) -> None:
        self._open_t = now
        if self.link is not None:
            self._connect(now)

    def _choose_link(self, now: float) -> bool:
        net = self._find_network()
        if net is not None and self.server in net.bound:
            self.link = _LoopbackLink(net, self.config.local, self.server)
        elif now - (self._open_t if self._open_t is not None else now) >= LOOKUP_S:
            self.link = _UdpLink(self.config.local, self.server)
        else:
            return False
        self._connect(now)
        return True

    def _connect(self, now: float) -> None:
        self.link.send(_request(NAT_CONNECT, "Ping"), now)
        self._last_connect = now

    def poll(self, now: float) -> list[Frame]:
        from natnet.data_descriptions import DataDescriptions
        from natnet.data_frame import DataFrame
        from natnet.packet_buffer import PacketBuffer
        from natnet.server_info import ServerInfo

        if self.link is None and not self._choose_link(now):
            return []
        out = []
        for arrival, data in self.link.receive(now):
            if len(data) < 4:
                self.bad_packets += 1
                continue
            mid, size = struct.unpack_from("<HH", data)
            if size != len(data) - 4:
                self.bad_packets += 1
                continue
            buf = PacketBuffer(data)
            buf.pointer = 4
            try:
                if mid == NAT_SERVERINFO:
                    info = ServerInfo.read_from_buffer(buf, None)
                    self.version, self.server_name = info.nat_net_protocol_version, info.application_name
                    if len(data) >= buf.pointer + 8:
                        self.clock_hz = struct.unpack_from("<Q", data, buf.pointer)[0] or DEFAULT_CLOCK_HZ
                elif self.version is None:
                    continue                              # nothing is readable before the server's version
                elif mid == NAT_MODELDEF:
                    self.descriptions = DataDescriptions.read_from_buffer(buf, self.version)
                elif mid == NAT_FRAMEOFDATA:
                    out.append(self._frame(DataFrame.read_from_buffer(buf, self.version), arrival))
            except (struct.error, UnicodeDecodeError, AssertionError, ValueError):
                self.bad_packets += 1
        if self.version is None:
            if now - self._last_connect >= RETRY_S:
                self._connect(now)
        else:
            if not self._modeldef_asked:
                self.link.send(_request(NAT_REQUEST_MODELDEF), now)
                self._modeldef_asked = True
            if now - self._last_keepalive >= KEEPALIVE_S:
                self.link.send(_request(NAT_KEEPALIVE), now)
                self._last_keepalive = now
        return out

    def _frame(self, df, arrival: float) -> Frame:
        s = df.suffix
        latency = 0.0
        if s.stamp_transmit is not None and s.stamp_camera_mid_exposure is not None \
                and s.stamp_transmit >= s.stamp_camera_mid_exposure:
            latency = (s.stamp_transmit - s.stamp_camera_mid_exposure) / self.clock_hz
        bodies = {rb.id_num: BodySample(np.array(rb.pos, float), tuple(rb.rot),
                                        bool(rb.tracking_valid) if rb.tracking_valid is not None else True)
                  for rb in df.rigid_bodies or ()}
        markers: dict[int, list] = {}
        for m in df.labeled_markers or ():
            if m.param is None or not m.occluded:
                markers.setdefault(m.model_id, []).append((m.marker_id, m.pos))
        self.frames += 1
        return Frame(arrival - latency, arrival, int(df.prefix.frame_number), bodies,
                     {k: np.array([p for _, p in sorted(v)], float) for k, v in markers.items()}, float(s.timestamp))

    def close(self) -> None:
        if self.link is None:
            return
        try:
            if self.version is not None:
                self.link.send(_request(NAT_DISCONNECT), 0.0)
        finally:
            self.link.close()

    def describe(self) -> dict:
        bodies = {rb.id_num: rb.name for rb in self.descriptions.rigid_bodies} if self.descriptions else None
        return {"driver": self.driver, "server": f"{self.config.server}:{self.config.command_port}",
                "server_name": self.server_name, "natnet_version": str(self.version) if self.version else None,
                "rigid_bodies": bodies, "frames": self.frames, "bad_packets": self.bad_packets}
