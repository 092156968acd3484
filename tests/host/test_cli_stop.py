"""``vsbench stop`` from a second process on a udp_multicast bus: every device to STOPPED, confirmed by
its heartbeats; a device that never confirms is named and the exit status is 1."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
import hostfake
import pytest
from can.interfaces.udp_multicast import UdpMulticastBus

from protocol.spec import DBC_PATH

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def fake_bus(tmp_path):
    pid = os.getpid() & 0xFFFF
    group = f"ff11:7079:7468:6f6e:6465:6d6f:7374:{pid:x}"
    port = 40000 + (pid % 20000)
    bench = hostfake.write_bench(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name("hostfake.py")), str(bench), "--channel",
                             group, "--port", str(port), "--duration", "30"], stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env=env)
    end = time.monotonic() + 20
    while "ready" not in proc.stderr.readline():
        assert proc.poll() is None and time.monotonic() < end
    yield group, port, env
    proc.terminate()
    proc.wait(10)


def vsbench_stop(group, port, env, *extra):
    return subprocess.run([sys.executable, "-m", "host.cli.main", "stop", "--interface", "udp_multicast",
                           "--channel", group, "--port", str(port), *extra], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=30)


def test_stop_confirms_every_device(fake_bus, tmp_path):
    group, port, env = fake_bus
    listener = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1)
    try:
        r = vsbench_stop(group, port, env, "--log", str(tmp_path / "stop.blf"))
        db = cantools.database.load_file(str(DBC_PATH))
        states = {}
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            msg = listener.recv(timeout=0.05)
            if msg is not None and (msg.arbitration_id >> 7) == 7 and (msg.arbitration_id >> 4) & 7:
                states[msg.arbitration_id] = db.decode_message(msg.arbitration_id, msg.data, decode_choices=True)[
                    "state"
                ]
    finally:
        listener.shutdown()
    assert r.returncode == 0, r.stderr
    assert "all 8 devices confirmed" in r.stdout
    assert len(states) == 8 and set(str(v) for v in states.values()) == {"STOPPED"}   # independent listener
    assert sum(1 for _ in can.BLFReader(str(tmp_path / "stop.blf"))) > 8


def test_stop_names_a_device_that_does_not_confirm(fake_bus, tmp_path):
    group, port, env = fake_bus
    extra = hostfake.BENCH_TOML + '[[devices]]\nname = "ghost"\nclass = "sma"\nnode = 7\nrole = "sma:7"\n'
    bench = tmp_path / "more.toml"
    bench.write_text(extra)
    r = vsbench_stop(group, port, env, "--bench", str(bench), "--timeout", "0.5")
    assert r.returncode == 1
    assert "NOT confirmed: ghost (never heard)" in r.stderr


def test_stop_refuses_a_non_local_group():
    r = subprocess.run([sys.executable, "-m", "host.cli.main", "stop", "--interface", "udp_multicast", "--channel",
                        UdpMulticastBus.DEFAULT_GROUP_IPv4], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "ff11::/16" in r.stderr


def test_operator_stop_from_a_second_terminal_aborts_a_run(fake_bus, tmp_path):
    group, port, env = fake_bus
    hostfake.write_bench(tmp_path)
    seq = tmp_path / "seq.toml"
    seq.write_text('[sequence]\nname = "long"\nbench = "fake-bench.toml"\n'
                   '[[steps]]\ntype = "stiffen"\nmethod = "sma"\nname = "heat"\ncurrent_a = 1.0\nsettle_s = 30.0\n')
    out = tmp_path / "run"
    runner = subprocess.Popen([sys.executable, "-m", "host.cli.main", "run", str(seq), "--interface", "udp_multicast",
                               "--channel", group, "--port", str(port), "--out", str(out), "--quiet", "--no-plots"],
                              cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 20
        while not ((out / "events.jsonl").exists() and '"step": "1"' in (out / "events.jsonl").read_text()):
            assert runner.poll() is None and time.monotonic() < end
            time.sleep(0.05)
        r = vsbench_stop(group, port, env)
        runner.wait(timeout=10)
    finally:
        if runner.poll() is None:
            runner.kill()
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert runner.returncode == 1 and summary["aborted"] and summary["aborted_step"]["name"] == "heat"
    assert summary["reason"] == "operator stop: NMT STOP from another host"
    events = [json.loads(ln) for ln in (out / "events.jsonl").read_text().splitlines()]
    assert any(e["type"] == "foreign_nmt" and e["command"] == "STOP" for e in events)
    assert summary["devices_after_stop"]["sma1"] == "STOPPED"
