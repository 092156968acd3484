"""A simulated Qualisys Track Manager: the part of QTM's real-time protocol (little-endian, TCP) that qtm-rt uses
to stream 6DOF bodies, on 127.0.0.1 only.

    server = QtmServer(poses, rate_hz=100.0)      # poses() -> [(position mm, 9 floats column-major) or None, ...]
    server.port; server.close()

Packets: ``uint32 size (header included), uint32 type`` then the payload; type 1 command / 0 error (NUL-ended
text), 3 data.  On connect the server says "QTM RT Interface connected"; ``version X`` -> "Version set to X";
``streamframes allframes 6d`` (any frames argument) -> data packets at ``rate_hz``: ``int64 timestamp (us),
uint32 frame number, uint32 component count``, one component ``uint32 size, uint32 type 5 (6D)``,
``int32 body count, int16 2D drop rate, int16 out-of-sync rate`` and per body its position (3 x float32, mm)
and rotation matrix (9 x float32, column by column); an untracked body is NaN.  ``streamframes stop`` stops;
anything else is an error packet "Parse error".  Serves one client at a time in its own thread.
"""
from __future__ import annotations

import math
import select
import socket
import struct
import threading
import time

HEADER = struct.Struct("<II")
DATA = struct.Struct("<qII")
COMPONENT = struct.Struct("<II")
SIXD = struct.Struct("<ihh")
BODY = struct.Struct("<12f")
ERROR, COMMAND, DATA_PACKET = 0, 1, 3
COMPONENT_6D = 5


def packet(kind: int, payload: bytes) -> bytes:
    return HEADER.pack(HEADER.size + len(payload), kind) + payload


def text_packet(kind: int, text: str) -> bytes:
    return packet(kind, text.encode("ascii") + b"\0")


def data_packet(timestamp_us: int, frame: int, bodies: list) -> bytes:
    body = b"".join(BODY.pack(*(b if b is not None else (math.nan,) * 12)) for b in bodies)
    sixd = SIXD.pack(len(bodies), 0, 0) + body
    component = COMPONENT.pack(COMPONENT.size + len(sixd), COMPONENT_6D) + sixd
    return packet(DATA_PACKET, DATA.pack(int(timestamp_us), frame & 0xFFFFFFFF, 1) + component)


class QtmServer:
    def __init__(self, poses, rate_hz: float = 100.0, port: int = 0) -> None:
        self.poses, self.period = poses, 1.0 / rate_hz
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", int(port)))
        self.sock.listen(1)
        self.port = self.sock.getsockname()[1]
        self.frames_sent = 0
        self.commands: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="qtm-server", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            if ready:
                conn, _ = self.sock.accept()
                try:
                    self._client(conn)
                except OSError:
                    pass
                finally:
                    conn.close()

    def _client(self, conn: socket.socket) -> None:
        conn.sendall(text_packet(COMMAND, "QTM RT Interface connected"))
        buffer, streaming, t0, frame = b"", False, time.monotonic(), 0
        next_t = t0
        while not self._stop.is_set():
            wait = max(0.0, next_t - time.monotonic()) if streaming else 0.05
            ready, _, _ = select.select([conn], [], [], wait)
            if ready:
                chunk = conn.recv(4096)
                if not chunk:
                    return
                buffer += chunk
                while len(buffer) >= HEADER.size and len(buffer) >= HEADER.unpack_from(buffer)[0]:
                    size, _ = HEADER.unpack_from(buffer)
                    text = buffer[HEADER.size:size].rstrip(b"\0").decode("ascii", "replace").strip()
                    buffer = buffer[size:]
                    self.commands.append(text)
                    words = text.lower().split()
                    if words[:1] == ["version"] and len(words) == 2:
                        conn.sendall(text_packet(COMMAND, f"Version set to {words[1]}"))
                    elif words[:2] == ["streamframes", "stop"]:
                        streaming = False
                    elif words[:1] == ["streamframes"] and "6d" in words[2:]:
                        streaming, next_t = True, time.monotonic()
                    else:
                        conn.sendall(text_packet(ERROR, "Parse error"))
            if streaming and time.monotonic() >= next_t:
                frame += 1
                now = time.monotonic()
                conn.sendall(data_packet(int((now - t0) * 1e6), frame, self.poses()))
                self.frames_sent += 1
                next_t += self.period
                if next_t < now - self.period:
                    next_t = now + self.period

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()
