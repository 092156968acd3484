"""The view's API against a live bus (``vsbench view --bench --interface virtual``): a small bench's simulator in
real time on a virtual bus (in a thread of the test process, beside the watcher and the witness: four devices
and no robot, so that it keeps real time on a loaded machine), the view's passive watcher, and an independent
listener (plain python-can + cantools) as the witness of what the view sent and what the devices did."""
from __future__ import annotations

import asyncio
import json
import threading
import time
import urllib.error
import urllib.request
import uuid

import pytest
from witness import HERE, Witness

pytestmark = pytest.mark.realtime   # wall clock, threads and real sockets: run serially (see pyproject)

BENCH = HERE / "small-bench.toml"


@pytest.fixture(scope="module")
def bus_view():
    from firmware_sim.simulator import Simulator
    from host.view.server import ViewServer
    from host.view.watch import BusWatcher
    from protocol.bench_file import load_bench
    from protocol.clock import RealClock
    from protocol.transport import BusConfig, open_bus

    bench_path = BENCH
    bench = load_bench(bench_path)
    channel = f"view-api-{uuid.uuid4().hex[:10]}"
    cfg = BusConfig("virtual", channel)
    clock = RealClock()
    sim_bus, watch_bus = open_bus(cfg), open_bus(cfg)
    sim = Simulator(bench, sim_bus, clock, seed=0)
    halt = threading.Event()
    sim_thread = threading.Thread(target=sim.run, args=(halt,), daemon=True)
    sim_thread.start()
    witness = Witness("virtual", channel)
    watcher = BusWatcher(bench, watch_bus, clock).start()
    server = ViewServer(watcher, port=0)
    server.start()
    try:
        end = time.monotonic() + 20
        while len(witness.snapshot()) < len(bench.devices) or set(witness.snapshot().values()) != {"PREOP"}:
            assert time.monotonic() < end, f"devices not all in PREOP: {witness.snapshot()}"
            time.sleep(0.05)
        yield {"bench": bench, "server": server, "watcher": watcher, "witness": witness, "sim": sim,
               "base": server.url.split("/?")[0], "bench_path": bench_path, "channel": channel}
    finally:
        server.close()
        watcher.close()
        witness.close()
        halt.set()
        sim_thread.join(5)
        sim_bus.shutdown()
        watch_bus.shutdown()


def request(url: str, method: str = "GET", headers: dict | None = None):
    req = urllib.request.Request(url, method=method, headers=headers or {}, data=b"" if method == "POST" else None)
    try:
        with urllib.request.urlopen(req, timeout=10) as resp:
            return resp.status, json.loads(resp.read() or b"null"), resp.headers
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"null"), exc.headers


def test_state_lists_the_bench_devices_with_their_states(bus_view):
    bench = bus_view["bench"]
    end = time.monotonic() + 10
    while True:
        status, state, _ = request(bus_view["base"] + "/api/state")
        assert status == 200
        if all(d["state"] == "PREOP" for d in state["devices"]):
            break
        assert time.monotonic() < end, state["devices"]
        time.sleep(0.1)
    assert [d["name"] for d in state["devices"]] == [d.name for d in bench.devices]
    assert bus_view["witness"].host_frames == 0, "the watcher is not passive: it sent host frames"
    assert state["source"] == "bus" and state["bench"] == "view-small"
    assert all(d["heartbeat_age_s"] is not None and d["heartbeat_age_s"] < 1.0 for d in state["devices"])
    # no robot: the tracker's one marker sits at the origin, seen with the tracker's noise (default 0.5 mm)
    assert set(state["markers_m"]) == {"0"} and max(abs(v) for v in state["markers_m"]["0"]) < 0.003
    assert state["shape_m"] is None                         # and no backbone to draw
    status, meta, _ = request(bus_view["base"] + "/api/meta")
    assert status == 200 and meta["mode"] == "bus"
    titles = {g["title"]: g["columns"] for g in meta["plots"]}
    assert titles == {"tensions": ["lc11.force"], "positions": ["rod11.position"],
                      "currents": ["rod11.current", "sma1.current"], "temperatures": ["sma1.temperature"],
                      "tracker markers": [f"tracker.m{m}.{a}" for m in (0, 1) for a in "xyz"]}


def test_stop_without_the_token_is_refused_and_changes_nothing(bus_view):
    base, witness = bus_view["base"], bus_view["witness"]
    t0 = time.monotonic()
    assert request(base + "/api/stop", "POST")[0] == 403
    assert request(base + "/api/stop", "POST", {"X-Vsbench-Token": "not-the-token"})[0] == 403
    # the right token from another origin (a page elsewhere forging the request) is refused too
    assert request(base + "/api/stop", "POST", {"X-Vsbench-Token": bus_view["server"].token,
                                                "Origin": "http://evil.example"})[0] == 403
    time.sleep(0.5)
    assert witness.states_since(t0) == {"PREOP"}, "a device changed state after a refused stop"
    assert bus_view["server"].stops == 0


def test_cross_origin_websocket_is_refused_same_origin_streams(bus_view):
    import aiohttp

    base = bus_view["base"]

    async def attempt():
        async with aiohttp.ClientSession() as session:
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await session.ws_connect(base + "/ws", headers={"Origin": "http://evil.example"})
            assert info.value.status == 403
            host = base.split("//", 1)[1]
            async with session.ws_connect(base + "/ws", headers={"Origin": f"http://{host}"}) as ws:
                first = json.loads((await ws.receive(timeout=5)).data)
                second = json.loads((await ws.receive(timeout=5)).data)
            return first, second
    first, second = asyncio.run(attempt())
    assert second["seq"] > first["seq"] and second["t"] > first["t"]
    assert len(first["devices"]) == len(bus_view["bench"].devices)


def test_token_on_every_request_when_bound_beyond_loopback(bus_view):
    from host.view.server import ViewServer

    # bound to 127.0.0.1 here (the network rule), with the rule of a non-loopback bind forced on
    server = ViewServer(bus_view["watcher"], port=0, token_everywhere=True)
    server.start()
    try:
        base = server.url.split("/?")[0]
        assert request(base + "/api/state")[0] == 403
        assert request(base + "/api/state", headers={"X-Vsbench-Token": "wrong"})[0] == 403
        assert request(base + "/api/state", headers={"X-Vsbench-Token": server.token})[0] == 200
        req = urllib.request.Request(base + f"/?token={server.token}")
        with urllib.request.urlopen(req, timeout=10) as resp:
            cookie = resp.headers["Set-Cookie"].split(";", 1)[0]
        assert request(base + "/static/view.css")[0] == 403
        with urllib.request.urlopen(urllib.request.Request(base + "/api/meta", headers={"Cookie": cookie}),
                                    timeout=10) as resp:
            assert resp.status == 200
    finally:
        server.close()
    # a DNS-rebinding page reaches a loopback server under a foreign Host name: refused
    assert request(bus_view["base"] + "/api/state", headers={"Host": "evil.example"})[0] == 403


def test_vsbench_view_watches_the_bus(bus_view, capsys):
    """The CLI: ``vsbench view --bench FILE --interface virtual --channel C`` on the fixture's bus prints the
    URL with its token and serves the devices it hears."""
    from host.cli.main import main

    got = {}

    def serve():
        got["code"] = main(["view", "--bench", str(bus_view["bench_path"]), "--interface", "virtual", "--channel",
                            bus_view["channel"], "--port", "0", "--duration", "2.5"])
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    end = time.monotonic() + 20
    url = None
    out = ""
    while url is None:
        out += capsys.readouterr().out
        if "view on " in out:
            url = out.split("view on ", 1)[1].split()[0]
        assert time.monotonic() < end, "no 'view on' line"
        time.sleep(0.05)
    assert url.startswith("http://127.0.0.1:") and "?token=" in url
    base = url.split("/?")[0]
    while True:
        status, state, _ = request(base + "/api/state")
        if status == 200 and all(d["state"] == "PREOP" for d in state["devices"]):
            break
        assert time.monotonic() < end, (status, state)
        time.sleep(0.1)
    assert request(base + "/api/stop", "POST")[0] == 403
    thread.join(10)
    assert got["code"] == 0


def test_stop_with_the_token_stops_every_device(bus_view):
    """The view's part (token checked, safe states, NMT STOP on the wire) within 0.5 s of the request; every
    device then confirms STOPPED, seen by the witness.  How fast the devices answer is the simulator
    thread's, which lags real time on a loaded machine: the 0.5 s of the whole chain is asserted on the
    embedded run (tests/view/test_view_browser.py), where the bus has its own clock."""
    base, witness, bench = bus_view["base"], bus_view["witness"], bus_view["bench"]
    t0 = time.monotonic()
    status, result, _ = request(base + "/api/stop", "POST", {"X-Vsbench-Token": bus_view["server"].token})
    t_all = witness.wait_all("STOPPED", len(bench.devices), t0, timeout_s=5.0)
    assert t_all is not None, f"not every device STOPPED: {witness.snapshot()}"
    nmt = witness.first_nmt("STOP", t0)
    assert nmt is not None and nmt[0] - t0 <= 0.5, f"NMT STOP on the wire {nmt and nmt[0] - t0} s after the request"
    assert bus_view["server"].stops == 1
    if status == 200:
        assert result["ok"] and set(result["devices"].values()) == {"STOPPED"}
    else:     # the watcher's own 1 s confirmation window ran out on a slow machine; the witness saw them stop
        assert status == 504 and not result["ok"], result
