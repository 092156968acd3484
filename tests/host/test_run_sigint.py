"""SIGINT (and SIGTERM) three seconds into a real-time run on a udp_multicast bus (ff11:: group, own
port): the runner process exits within 2 s, summary.json says aborted with the step, every file is
complete, and an independent listener (plain python-can + cantools) sees every SMA current read zero
within 200 ms.  The devices are the stand-in responder (tests/host/hostfake.py) or the firmware
simulator itself (``vsbench sim`` with benches/yang-sma.toml), each in its own process."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import cantools
import hostfake
import pytest

from protocol.spec import DBC_PATH

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]


class Listener:
    def __init__(self, group: str, port: int) -> None:
        self.bus = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1)
        self.frames: list[tuple[float, can.Message]] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is not None:
                self.frames.append((time.monotonic(), msg))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.bus.shutdown()


def wait_for_line(proc, needle: str, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if needle in line:
            return
        if proc.poll() is not None:
            raise AssertionError(f"process exited: {proc.returncode}")
    raise AssertionError(f"no {needle!r} within {timeout} s")


@pytest.mark.parametrize("devices,signum", [("fake", signal.SIGINT), ("sim", signal.SIGINT),
                                           ("fake", signal.SIGTERM)])
def test_stop_signal_stops_safely_and_keeps_every_byte(tmp_path, devices, signum):
    pid = (os.getpid() + 97 * signum + (7 if devices == "sim" else 0)) & 0xFFFF
    group = f"ff11:7079:7468:6f6e:6465:6d6f:7369:{pid:x}"
    port = 20000 + (pid % 20000)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if devices == "fake":
        bench = hostfake.write_bench(tmp_path)
        cmd = [sys.executable, str(Path(__file__).with_name("hostfake.py")), str(bench), "--channel", group,
               "--port", str(port), "--duration", "40"]
        ready = "ready"
    else:
        pytest.importorskip("firmware_sim.simulator")
        bench = ROOT / "benches" / "yang-sma.toml"
        cmd = [sys.executable, "-m", "host.cli.main", "sim", "--bench", str(bench), "--interface", "udp_multicast",
               "--channel", group, "--port", str(port), "--duration", "40"]
        ready = "vsbench sim: ready"
    seq = tmp_path / "seq.toml"
    seq.write_text(f'[sequence]\nname = "sigint"\nbench = "{bench}"\n'
                   '[[steps]]\ntype = "hold"\nname = "start"\nduration_s = 0.2\n'
                   '[[steps]]\ntype = "stiffen"\nmethod = "sma"\nname = "heat"\ncurrent_a = 1.0\nsettle_s = 30.0\n')
    fake = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    listener = Listener(group, port)
    out = tmp_path / "run"
    runner = None
    try:
        wait_for_line(fake, ready, 20)
        runner = subprocess.Popen([sys.executable, "-m", "host.cli.main", "run", str(seq), "--interface",
                                   "udp_multicast", "--channel", group, "--port", str(port), "--out", str(out),
                                   "--quiet", "--no-plots"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        t_start = time.monotonic()
        # three seconds into the run, and at least half a second into the heating step
        heat_seen = None
        while time.monotonic() - t_start < 20 and runner.poll() is None:
            events = out / "events.jsonl"
            if heat_seen is None and events.exists() and '"step": "2"' in events.read_text():
                heat_seen = time.monotonic()
            if heat_seen is not None and time.monotonic() >= max(t_start + 3.0, heat_seen + 0.5):
                break
            time.sleep(0.02)
        assert runner.poll() is None, runner.communicate()
        t_sig = time.monotonic()
        runner.send_signal(signum)
        runner.wait(timeout=10)
        t_exit = time.monotonic()
        stdout, stderr = runner.communicate()
        time.sleep(0.3)
    finally:
        if runner is not None and runner.poll() is None:
            runner.kill()
        fake.terminate()
        fake.wait(10)
        listener.close()
    assert t_exit - t_sig < 2.0, (t_exit - t_sig, stderr)
    name = "SIGINT" if signum == signal.SIGINT else "SIGTERM"
    assert runner.returncode == (130 if signum == signal.SIGINT else 143), stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["aborted"] and summary["reason"] == f"stopped by {name}"
    assert summary["aborted_step"]["label"] == "2" and summary["aborted_step"]["name"] == "heat"
    assert "aborted at step 2" in stderr
    # every SMA driver read a current before the stop and zero within 200 ms after it
    db = cantools.database.load_file(str(DBC_PATH))
    sma_ids = {db.get_message_by_name(f"SMA{n}_STATUS").frame_id: n for n in (0, 1)}
    for fid, node in sma_ids.items():
        before = [db.decode_message(fid, m.data)["current"] for t, m in listener.frames
                  if m.arbitration_id == fid and t_sig - 0.5 < t < t_sig]
        assert before and before[-1] == pytest.approx(1.0, abs=0.02), node
        zero_at = next(t for t, m in listener.frames if m.arbitration_id == fid and t > t_sig
                       and db.decode_message(fid, m.data)["current"] == 0.0)
        assert zero_at - t_sig <= 0.2, (node, zero_at - t_sig)
    # files complete up to the stop
    n = sum(1 for _ in can.BLFReader(str(out / "frames.blf")))
    assert n == summary["frames"] > 100
    events = [json.loads(ln) for ln in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1]["type"] == "run_end" and events[-1]["aborted"]
    assert any(e["type"] == "safe_stop" and name in e["reason"] for e in events)
    rows = (out / "signals.csv").read_text().splitlines()
    assert len(rows) == summary["signals_rows"] + 1 and len({len(r.split(",")) for r in rows}) == 1
    assert summary["devices_after_stop"]["sma1"] == "STOPPED"
