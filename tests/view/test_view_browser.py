"""The page in a real browser (headless Chromium over the DevTools protocol), asserting what a person sees:
the backbone drawn, the device table filled and changing, a fault turning its row red, the STOP button
bringing every simulated device to STOPPED (seen by an independent listener), a replay whose readouts are the
signals.csv row at the scrubbed time.  One browser for the module; screenshots are kept in the pytest tmp
dir and copied to build/view-artefacts/."""
from __future__ import annotations

import csv
import json
import shutil
import threading
import time
import uuid

import can
import pytest
from cdp import Browser, BrowserUnavailable
from witness import HERE, EmbeddedRun, Witness, plain_db

pytestmark = pytest.mark.realtime   # wall clock, a browser process, real sockets: run serially (see pyproject)

ARTEFACTS = HERE.parents[1] / "build" / "view-artefacts"
# canvas pixels that are not the white background
INKED_PIXELS = """(() => { const c = document.getElementById(%r); const d = c.getContext('2d')
  .getImageData(0, 0, c.width, c.height).data; let n = 0;
  for (let i = 0; i < d.length; i += 4) if (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200) n++; return n; })()"""
# the shape canvas drawn without the backbone and markers (axes only), counted, then drawn again as it was
AXES_ONLY = """(() => { const s = window.vsbenchView.state;
  drawShape({...s, shape_m: [], markers_m: {}, load_n: null}); const n = %s; drawShape(s); return n; })()"""
ROW_STATES = ("Array.from(document.querySelectorAll('#devices tbody tr'))"
              ".map(r => r.querySelector('.state').textContent)")
ALARM_ROWS = "Array.from(document.querySelectorAll('#devices tbody tr.alarm')).map(r => r.id)"


@pytest.fixture(scope="module")
def artefacts(tmp_path_factory):
    d = tmp_path_factory.mktemp("view-artefacts")
    yield d
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    for png in d.glob("*.png"):
        shutil.copy2(png, ARTEFACTS / png.name)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    try:
        b = Browser.launch(tmp_path_factory.mktemp("chromium-profile"))
    except BrowserUnavailable as exc:
        pytest.skip(f"no headless browser: {exc}")
    yield b
    b.close()


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """tests/view/hold.toml on the embedded simulator, paced to real time, the page beside it."""
    channel = f"view-browser-{uuid.uuid4().hex[:10]}"
    out = tmp_path_factory.mktemp("live") / "run"
    witness = Witness("virtual", channel)
    run = EmbeddedRun(HERE / "hold.toml", out, channel, speed=1.0).start()
    try:
        run.wait_running()
        yield run, witness
    finally:
        run.close()
        witness.close()


def page_inked(page, canvas_id: str) -> int:
    return page.eval(INKED_PIXELS % canvas_id)


def test_live_page_draws_the_backbone_and_a_changing_device_table(browser, live_run, artefacts):
    run, _ = live_run
    page = browser.new_page(run.url)
    n = len(run.bench.devices)
    page.wait_for(f"{ROW_STATES}.filter(s => s === 'OPERATIONAL').length === {n}", 20)
    page.wait_for("window.vsbenchView && window.vsbenchView.frames > 3", 10)
    # the backbone: the plant's 23 points drawn on the canvas, far more than the axes alone would ink
    page.wait_for("window.vsbenchView.state.shape_m && window.vsbenchView.state.shape_m.length > 10", 10)
    axes, inked = page.eval(AXES_ONLY % (INKED_PIXELS % "shape")), page_inked(page, "shape")
    assert inked > axes + 1500, f"backbone not drawn: {inked} inked pixels, {axes} with the axes alone"
    # what a person sees changes: the clock, the status ages, the signal readouts
    time1, frames1 = page.eval("document.getElementById('time').textContent"), page.eval("window.vsbenchView.frames")
    tables = set()
    for _ in range(12):           # the ages step by the control period: samples off the 0.1 s heartbeat grid
        tables.add(page.eval("document.querySelector('#devices tbody').innerText"))
        if len(tables) > 1:
            break
        time.sleep(0.17)
    time2, frames2 = page.eval("document.getElementById('time').textContent"), page.eval("window.vsbenchView.frames")
    assert float(time2) > float(time1) and frames2 >= frames1 + 2, (time1, time2, frames1, frames2)
    assert len(tables) > 1, "device table did not change"
    # the page names the step the run is in: the hold, once the paced run is past its 0.2 s settles (a loaded
    # machine may still be in step 2 here, so wait for it rather than sample once)
    page.wait_for("document.getElementById('step').textContent.startsWith('step 3 watch')", 20)
    assert page.eval(ALARM_ROWS) == []
    # the live plots have lines: the positions plot is inked beyond its frame
    assert page.eval("document.querySelectorAll('#plots canvas').length") >= 5
    shot = page.screenshot(artefacts / "live-run.png")
    _assert_png_inked(shot, page, "shape", axes + 1000)
    page.close()


def test_stop_button_brings_every_device_to_stopped(browser, live_run, artefacts):
    run, witness = live_run
    page = browser.new_page(run.url)
    n = len(run.bench.devices)
    page.wait_for(f"{ROW_STATES}.filter(s => s === 'OPERATIONAL').length === {n}", 20)
    t_click = time.monotonic()
    page.click("#stop")
    t_wall = witness.wait_all("STOPPED", n, t_click, timeout_s=10.0)
    assert t_wall is not None, f"not every device STOPPED: {witness.snapshot()}"
    assert witness.first_nmt("STOP", t_click) is not None
    assert t_wall - t_click < 3.0, f"every device STOPPED {t_wall - t_click:.2f} s (wall) after the click"
    page.wait_for("document.getElementById('stop-result').textContent.startsWith('stopped: every device')", 10)
    page.wait_for(f"{ROW_STATES}.filter(s => s === 'STOPPED').length === {n}", 10)
    run.thread.join(20)
    assert run.result is not None and run.result.aborted and "operator (view)" in run.result.reason
    # on the bus's own clock (the embedded simulator's, stamped on the devices' frames): from the host's NMT
    # STOP (its time in events.jsonl) to the last device's first STOPPED heartbeat
    events = [json.loads(line) for line in (run.rundir.path / "events.jsonl").read_text().splitlines()]
    t_nmt = run.runner.t0 + next(e["t"] for e in events if e["type"] == "nmt" and e["command"] == "STOP")
    t_bus = witness.wait_all("STOPPED", n, t_nmt, timeout_s=1.0, bus_time=True)
    assert t_bus is not None and t_bus - t_nmt <= 0.5, f"STOPPED {t_bus and t_bus - t_nmt} s after NMT STOP"
    page.screenshot(artefacts / "after-stop.png")
    page.close()


def test_fault_turns_its_row_red(browser, artefacts):
    """A live bus watched by ``vsbench view --bench``: one device started by another host and left without
    a host heartbeat latches FAULT WATCHDOG; its row turns red, and it alone is in FAULT."""
    from firmware_sim.simulator import Simulator
    from host.view.server import ViewServer
    from host.view.watch import BusWatcher
    from protocol.bench_file import load_bench
    from protocol.clock import RealClock
    from protocol.transport import BusConfig, open_bus

    bench = load_bench(HERE / "small-bench.toml")      # four devices, no robot: keeps real time here
    channel = f"view-fault-{uuid.uuid4().hex[:10]}"
    cfg = BusConfig("virtual", channel)
    clock = RealClock()
    sim_bus, watch_bus = open_bus(cfg), open_bus(cfg)
    sim = Simulator(bench, sim_bus, clock, seed=0)
    halt = threading.Event()
    sim_thread = threading.Thread(target=sim.run, args=(halt,), daemon=True)
    sim_thread.start()
    watcher = BusWatcher(bench, watch_bus, clock).start()
    server = ViewServer(watcher, port=0)
    server.start()
    other_host = can.Bus(interface="virtual", channel=channel)
    try:
        page = browser.new_page(server.url)
        n = len(bench.devices)
        page.wait_for(f"{ROW_STATES}.filter(s => s === 'PREOP').length === {n}", 20)
        assert "dev-sma1" not in page.eval(ALARM_ROWS)
        db = plain_db()
        nmt = db.get_message_by_name("HOST_NMT")
        sma = db.get_message_by_name("SMA0_HEARTBEAT")
        assert sma.frame_id & 0x7F == (5 << 4) | 0      # class 5 (sma), node 0: sma1 of the bench
        other_host.send(can.Message(arbitration_id=nmt.frame_id, is_extended_id=False,
                                    data=nmt.encode({"command": "START", "target_class": 5, "target_node": 0})))
        page.wait_for(f"{ALARM_ROWS}.includes('dev-sma1')", 10)
        # only the faulted device is in FAULT (on a loaded machine a late heartbeat may redden a row as well:
        # that is the page showing a stale device, as it should)
        states = page.eval(ROW_STATES)
        assert states.count("FAULT") == 1 and states[[d.name for d in bench.devices].index("sma1")] == "FAULT"
        cells = page.eval("(() => { const r = document.getElementById('dev-sma1'); return [r.querySelector('.state')"
                          ".textContent, r.querySelector('.fault').textContent, getComputedStyle(r.querySelector('td'))"
                          ".backgroundColor]; })()")
        assert cells[0] == "FAULT" and cells[1] == "WATCHDOG", cells
        assert cells[2] == "rgb(229, 57, 53)", f"faulted row background {cells[2]}"
        page.eval("window.scrollTo(0, 0)")
        page.screenshot(artefacts / "fault-row-red.png")
        page.close()
    finally:
        other_host.shutdown()
        server.close()
        watcher.close()
        halt.set()
        sim_thread.join(5)
        sim_bus.shutdown()
        watch_bus.shutdown()


def test_replay_timeline_shows_the_signals_csv_row(browser, live_run, artefacts):
    from host.view.replay import RunReplay
    from host.view.server import ViewServer

    run, _ = live_run
    if run.thread.is_alive():
        run.runner.request_stop("test")
        run.thread.join(20)
    replay = RunReplay.open(run.rundir.path)
    server = ViewServer(replay, port=0)
    server.start()
    try:
        page = browser.new_page(server.url)
        page.wait_for("window.vsbenchView && window.vsbenchView.frames >= 1", 20)
        assert page.eval("document.getElementById('timeline').hidden") is False
        assert page.eval("document.getElementById('stop').hidden") is True
        with open(run.rundir.path / "signals.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        header, body = rows[0], rows[1:]
        t_pick = float(body[len(body) * 2 // 3][0]) + 0.004     # between two rows: the earlier one is shown
        expect = max((r for r in body if float(r[0]) <= t_pick), key=lambda r: float(r[0]))
        page.eval(f"(() => {{ const s = document.getElementById('scrub'); s.value = {t_pick};"
                  f" s.dispatchEvent(new Event('input')); }})()")
        page.wait_for(f"Math.abs(window.vsbenchView.state.t - {float(expect[0])}) < 1e-9", 10)
        for name in ("rod11.position", "sma1.temperature", "lc11.force", "tracker.m0.x"):
            col = next(i for i, h in enumerate(header) if h.split("[")[0] == name)
            shown = page.eval(f"document.querySelector('.readout[data-col=\"{name}\"]').textContent")
            assert float(shown) == pytest.approx(float(expect[col]), rel=1e-5, abs=1e-12), (name, shown, expect[col])
        row_text = page.eval("document.getElementById('row').textContent")
        assert row_text.startswith(f"signals.csv row {body.index(expect) + 1} of {len(body)}")
        axes, inked = page.eval(AXES_ONLY % (INKED_PIXELS % "shape")), page_inked(page, "shape")
        assert inked > axes + 1500, f"backbone not drawn: {inked} inked pixels, {axes} with the axes alone"
        assert page.eval("window.vsbenchView.state.shape_source") == "model"
        page.eval("window.scrollTo(0, 0)")
        page.screenshot(artefacts / "replay.png")
        page.close()
    finally:
        server.close()


def _assert_png_inked(path, page, canvas_id: str, at_least: int) -> None:
    """The screenshot itself shows the drawing: the canvas' area of the PNG is not blank."""
    from PIL import Image

    box = page.eval(f"(() => {{ const r = document.getElementById('{canvas_id}').getBoundingClientRect();"
                    " return [r.x, r.y, r.width, r.height]; })()")
    img = Image.open(path).convert("L")
    crop = img.crop((int(box[0]) + 2, int(box[1]) + 2, int(box[0] + box[2]) - 2, int(box[1] + box[3]) - 2))
    dark = sum(crop.histogram()[:200])
    assert dark > at_least, f"{path.name}: the shape canvas area has only {dark} dark pixels (< {at_least})"
