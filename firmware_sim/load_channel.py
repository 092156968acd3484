"""The simulator's end of the operator's load channel (``protocol.load_channel``): a Unix-socket server that
sets the tip load a host's operator asks for on the plant, and acknowledges it.

    server = LoadChannelServer(sim.plant, "/tmp/vsb-op-x/load.sock", now=lambda: sim.t)
    ...                                  # a host: {"op": "load", "id": 1, "force_n": [0, 0, 9.81]}
    server.close()                       # stops the thread, removes the socket file

``vsbench sim --load-socket PATH`` runs one beside the real-time loop.  The server's thread calls
``plant.set_external_load`` directly while the simulator loop runs on the main thread.  That is safe
because the call only replaces two attributes: ``external_load_n`` with a new array and
``_next_solve_t = -inf``.  Each is one atomic store under the GIL.  ``Plant.update`` reads
``external_load_n`` into its input vector before it solves.  A store that lands during a solve therefore
either reaches that solve or, because the recorded inputs differ from the new load, triggers the next
one.  No solve sees half a force.  The ack is sent once the load is on the plant; the plant applies it
at its next update (within one solve period, as with ``SimOperator`` in embedded mode).

Only the file path is served: the socket is ``AF_UNIX`` (no network address), mode 0600.  A path that
exists and is not a dead socket is never replaced.
"""
from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

import numpy as np

from protocol.load_channel import (
    MAX_LINE_BYTES,
    LoadChannelError,
    check_socket_path,
    decode_request,
    encode_ack,
    encode_error,
    is_socket,
    request_id_of,
)

ACCEPT_POLL_S = 0.2       # how often the accept loop looks at its stop flag
CLIENT_IDLE_S = 5.0       # a connected client that sends nothing for this long is dropped


def _claim(path: Path) -> None:
    """Make ``path`` free for a new socket: remove a dead socket left by a killed simulator; refuse a live
    one (another simulator serves it) or anything that is not a socket."""
    if not os.path.lexists(path):
        return
    if not is_socket(path):
        raise LoadChannelError(f"load socket path {path} exists and is not a socket; refusing to replace it")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    probe.settimeout(1.0)
    try:
        probe.connect(str(path))
    except (ConnectionRefusedError, FileNotFoundError):
        os.unlink(path)             # nobody listens: a stale socket file
        return
    except OSError as exc:
        raise LoadChannelError(f"load socket {path}: {exc}") from None
    finally:
        probe.close()
    raise LoadChannelError(f"load socket {path} is served by another process")


class LoadChannelServer:
    """Serves load requests on a Unix stream socket at ``path`` until :meth:`close`.  ``now()`` gives the
    simulator time reported in each ack; ``applied`` lists ``(t_s, force_n)`` of every load set; ``log`` (a
    text stream, e.g. stderr) gets one line per load set or refused."""

    def __init__(self, plant, path, now=lambda: 0.0, log=None) -> None:
        self.plant, self.now, self.log = plant, now, log
        self.path = check_socket_path(path)
        _claim(self.path)
        self.applied: list[tuple[float, list[float]]] = []
        self.errors = 0
        self._stop = threading.Event()
        self._conn: socket.socket | None = None
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._sock.bind(str(self.path))
            os.chmod(self.path, 0o600)
            self._sock.listen(4)
            self._sock.settimeout(ACCEPT_POLL_S)
        except OSError as exc:
            self._sock.close()
            raise LoadChannelError(f"load socket {self.path}: {exc}") from None
        self._inode = os.stat(self.path).st_ino
        self._thread = threading.Thread(target=self._serve, daemon=True, name="load-channel")
        self._thread.start()

    # -- serving ---------------------------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return              # closed
            with conn:
                conn.settimeout(CLIENT_IDLE_S)
                self._conn = conn
                self._client(conn)
                self._conn = None

    def _client(self, conn: socket.socket) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                chunk = conn.recv(MAX_LINE_BYTES)
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                if line.strip():
                    if not self._reply(conn, self.handle(line)):
                        return
            if len(buf) > MAX_LINE_BYTES:
                self._reply(conn, encode_error(None, f"line longer than {MAX_LINE_BYTES} bytes"))
                return

    @staticmethod
    def _reply(conn: socket.socket, data: bytes) -> bool:
        try:
            conn.sendall(data)
            return True
        except OSError:
            return False

    def handle(self, line: bytes) -> bytes:
        """The reply to one request line: the load set on the plant and acknowledged, or an error (nothing
        set)."""
        try:
            rid, force = decode_request(line)
        except LoadChannelError as exc:
            return self._refuse(request_id_of(line), str(exc))
        try:
            self.plant.set_external_load(np.asarray(force, dtype=float))
        except ValueError as exc:
            return self._refuse(rid, str(exc))
        t = float(self.now())
        self.applied.append((t, force))
        self._print(f"tip load {force} N set at t = {t:.3f} s (request {rid})")
        return encode_ack(rid, force, t)

    def _refuse(self, rid: int | None, why: str) -> bytes:
        self.errors += 1
        self._print(f"request {rid} refused: {why}")
        return encode_error(rid, why)

    def _print(self, text: str) -> None:
        if self.log is not None:
            print(f"load channel: {text}", file=self.log, flush=True)

    # -- stopping --------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop serving and remove the socket file (only if it is still this server's)."""
        self._stop.set()
        self._sock.close()
        conn = self._conn
        if conn is not None:          # wake a client read in progress
            try:
                conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self._thread.join(timeout=ACCEPT_POLL_S + CLIENT_IDLE_S + 1.0)
        try:
            if os.stat(self.path).st_ino == self._inode:
                os.unlink(self.path)
        except FileNotFoundError:
            pass

    def __enter__(self) -> "LoadChannelServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
