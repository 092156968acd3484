"""NatNet packets as OptiTrack Motive sends them (protocol 4.1), packed with ``struct``.

Every packet is ``uint16 message id, uint16 payload bytes, payload``, little-endian.  The payloads here
are the subset a bench needs, laid out as the NatNet SDK documents them and as the ``natnet`` client
library (PyPI 0.3.0) reads them:

* SERVERINFO (1): application name (256 bytes, NUL padded), server version (4 x uint8), NatNet version
  (4 x uint8), then the SDK's connection fields: high-resolution clock frequency (uint64, ticks/s), data
  port (uint16), multicast flag (uint8, always 0 here: unicast only), multicast address (4 bytes, 0.0.0.0).
* MODELDEF (5): dataset count, then per rigid body: type 1, dataset size (4.1), name, id, parent id,
  offset (3 x float32), marker count, marker offsets (3 x float32 each), active labels (uint32), marker
  names (NatNet >= 4.0).
* FRAMEOFDATA (7): frame number; marker sets, unlabeled markers, rigid bodies (id, position, quaternion
  qx qy qz qw, mean marker error, uint16 params with bit 0 = tracking valid), skeletons, assets, labeled
  markers (id = body id << 16 | marker id, position, size, params, residual), force plates, devices -
  each list as ``uint32 count, uint32 byte size`` (4.1) then its items; then the suffix: timecode, sub
  timecode, timestamp (float64 s), camera mid-exposure / data received / transmit stamps (uint64 ticks of
  the high-resolution clock) and uint16 params.  (Motive 3.1 adds a precision timestamp before the params;
  the client library does not read it, so it is not sent.)
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_UNRECOGNIZED_REQUEST = 100

NATNET_VERSION = (4, 1, 0, 0)
SERVER_VERSION = (3, 1, 0, 0)      # the Motive release whose stream this imitates (assumed; any 3.x streams 4.1)
APP_NAME = "vsbench NatNet simulator"
MAX_PACKET = 65503                 # one UDP datagram on loopback


@dataclass(frozen=True)
class BodyPose:
    """One rigid body in a frame: position m, quaternion (qx, qy, qz, qw), tracking valid."""

    body_id: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    valid: bool = True
    mean_error_m: float = 0.0


@dataclass(frozen=True)
class LabeledMarker:
    body_id: int
    marker_id: int
    position: tuple[float, float, float]
    occluded: bool = False


@dataclass(frozen=True)
class BodyDescription:
    name: str
    body_id: int
    markers: tuple[tuple[float, float, float], ...]     # offsets in the body's frame, m


def packet(message_id: int, payload: bytes) -> bytes:
    if len(payload) > MAX_PACKET:
        raise ValueError(f"NatNet packet {message_id}: {len(payload)} bytes exceed one datagram")
    return struct.pack("<HH", message_id, len(payload)) + payload


def split(data: bytes) -> tuple[int, bytes]:
    """``(message id, payload)`` of one datagram; ValueError if the header's size does not match."""
    if len(data) < 4:
        raise ValueError(f"NatNet packet of {len(data)} bytes: shorter than its 4-byte header")
    mid, size = struct.unpack_from("<HH", data)
    if size != len(data) - 4:
        raise ValueError(f"NatNet packet {mid}: header says {size} payload bytes, datagram has {len(data) - 4}")
    return mid, bytes(data[4:])


def _cstr(text: str) -> bytes:
    return text.encode("utf-8") + b"\0"


def server_info(clock_hz: int, data_port: int) -> bytes:
    name = APP_NAME.encode("utf-8")[:255].ljust(256, b"\0")
    payload = (name + bytes(SERVER_VERSION) + bytes(NATNET_VERSION)
               + struct.pack("<QHB", int(clock_hz), int(data_port), 0) + bytes(4))
    return packet(NAT_SERVERINFO, payload)


def model_definitions(bodies: list[BodyDescription]) -> bytes:
    out = [struct.pack("<I", len(bodies))]
    for b in bodies:
        n = len(b.markers)
        body = (_cstr(b.name) + struct.pack("<Ii3f", b.body_id, -1, 0.0, 0.0, 0.0) + struct.pack("<I", n)
                + b"".join(struct.pack("<3f", *m) for m in b.markers)
                + b"".join(struct.pack("<I", 0) for _ in b.markers)
                + b"".join(_cstr(f"{b.name}_{i + 1}") for i in range(n)))
        out.append(struct.pack("<II", 1, len(body)) + body)
    return packet(NAT_MODELDEF, b"".join(out))


def _list(items: list[bytes]) -> bytes:
    body = b"".join(items)
    return struct.pack("<II", len(items), len(body)) + body


def frame_of_data(frame_number: int, bodies: list[BodyPose], markers: list[LabeledMarker], timestamp_s: float,
                  stamps: tuple[int, int, int]) -> bytes:
    """One FRAMEOFDATA; ``stamps``: camera mid-exposure, data received, transmit (clock ticks)."""
    rbs = [struct.pack("<I3f4ffH", b.body_id, *b.position, *b.quaternion, b.mean_error_m, 1 if b.valid else 0)
           for b in bodies]
    lms = [struct.pack("<I3ffHf", (m.body_id << 16) | m.marker_id, *m.position, 0.014,
                       (0x01 if m.occluded else 0) | 0x04 | 0x08, 0.0) for m in markers]
    payload = (struct.pack("<I", frame_number & 0xFFFFFFFF)
               + _list([]) + _list([]) + _list(rbs) + _list([]) + _list([]) + _list(lms) + _list([]) + _list([])
               + struct.pack("<IIdQQQH", 0, 0, float(timestamp_s), *(int(s) for s in stamps), 0))
    return packet(NAT_FRAMEOFDATA, payload)


def request(message_id: int, text: str = "") -> bytes:
    """A client request as the SDK sends it: the command string NUL-terminated (CONNECT carries "Ping")."""
    return packet(message_id, _cstr(text))
