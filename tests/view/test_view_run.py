"""``vsbench run SEQ --view``: the page beside an embedded run changes nothing in the run.

The same sequence is run twice through the CLI, without and with --view (paced to real time), the second
time with a websocket client that reads and one that connects and then never reads again (a tiny receive
buffer: the server's writes to it block at once).  The run directory's summary (metrics, cycles, late
cycles, frame counts) must be the same, and /api/state during the run lists the bench's devices."""
from __future__ import annotations

import asyncio
import base64
import contextlib
import io
import json
import os
import socket
import threading
import time
import urllib.error
import urllib.request

import pytest
from witness import HERE

pytestmark = pytest.mark.realtime   # wall clock (paced run), real sockets: run serially (see pyproject)

SEQUENCE = HERE / "short.toml"
SAME = ("completed", "cycles", "late_cycles", "frames", "frames_sent", "frames_received", "signals_rows",
        "duration_s", "devices_after_stop", "steps", "metrics")


class _Lines(io.StringIO):
    """stdout that a second thread may read while the CLI writes it."""

    def __init__(self) -> None:
        super().__init__()
        self.lock = threading.Lock()

    def write(self, s: str) -> int:
        with self.lock:
            return super().write(s)

    def text(self) -> str:
        with self.lock:
            return self.getvalue()


def stalled_websocket(host: str, port: int) -> socket.socket:
    """A websocket handshake from a client with a 4 kB receive buffer that never reads a frame."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    reply = b""
    while b"\r\n\r\n" not in reply:
        reply += s.recv(1)                      # byte by byte: nothing after the headers is taken
    assert reply.startswith(b"HTTP/1.1 101"), reply
    return s


def watch(lines: _Lines, seen: dict) -> None:
    """The browser side: wait for the banner, read /api/state, connect a stalled and a reading client."""
    import aiohttp

    end = time.monotonic() + 60
    while "view on " not in lines.text():
        if time.monotonic() > end:
            seen["error"] = "no banner"
            return
        time.sleep(0.02)
    url = lines.text().split("view on ", 1)[1].split()[0]
    base = url.split("/?")[0]
    host, port = base.split("//", 1)[1].split(":")
    seen["stalled"] = stalled_websocket(host, int(port))
    while True:
        try:
            state = json.loads(urllib.request.urlopen(base + "/api/state", timeout=10).read())
        except urllib.error.HTTPError as exc:
            assert exc.code == 503            # before the first cycle: no state yet
            state = {}
        if state.get("step"):
            break
        time.sleep(0.05)
    seen["state"] = state

    async def read_some():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(base + "/ws") as ws:
                return [json.loads((await ws.receive(timeout=10)).data)["t"] for _ in range(8)]
    seen["times"] = asyncio.run(read_some())


def test_run_with_view_has_the_metrics_of_the_run_without(tmp_path):
    from host.cli.main import main

    plain_out, view_out = tmp_path / "plain", tmp_path / "view"
    assert main(["run", str(SEQUENCE), "--out", str(plain_out), "--quiet", "--no-plots"]) == 0
    lines, seen = _Lines(), {}
    helper = threading.Thread(target=watch, args=(lines, seen), daemon=True)
    helper.start()
    t0 = time.monotonic()
    with contextlib.redirect_stdout(lines):
        code = main(["run", str(SEQUENCE), "--out", str(view_out), "--quiet", "--no-plots", "--view",
                     "--view-port", "0", "--view-speed", "1"])
    wall = time.monotonic() - t0
    helper.join(10)
    assert code == 0, lines.text()
    assert "error" not in seen and "state" in seen, seen
    state = seen["state"]
    assert [d["name"] for d in state["devices"]] == ["rod11", "rod12", "rod13", "rod21", "rod22", "rod23", "lc11",
                                                     "lc12", "lc13", "lc21", "lc22", "lc23", "sma1", "sma2", "daq",
                                                     "tracker"]
    assert {d["state"] for d in state["devices"]} == {"OPERATIONAL"}
    assert state["shape_source"] == "plant" and len(state["shape_m"]) > 10
    assert seen["times"] == sorted(seen["times"]) and seen["times"][-1] > seen["times"][0]
    plain = json.loads((plain_out / "summary.json").read_text())
    viewed = json.loads((view_out / "summary.json").read_text())
    for key in SAME:
        assert viewed[key] == plain[key], key
    assert viewed["late_cycles"] == 0
    # paced: the run took at least its simulated duration of wall time (about 2.4 s of sequence)
    assert wall >= viewed["duration_s"] * 0.95
    seen["stalled"].close()
