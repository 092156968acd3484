"""``vsbench sim``: usage errors exit 2 naming what and where; SIGTERM stops cleanly with the log flushed."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from can.interfaces.udp_multicast import UdpMulticastBus

from protocol.trafficlog import decode_log

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benches" / "sun-erem.toml"


def vsbench(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "host.cli.main", "sim", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_bad_channel_bench_and_faults_file_are_usage_errors(tmp_path):
    r = vsbench("--bench", str(BENCH), "--interface", "udp_multicast", "--channel", UdpMulticastBus.DEFAULT_GROUP_IPv4)
    assert r.returncode == 2 and "ff11::/16" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('[bench]\nname = "x"\nrobot = "erem"\n[[devices]]\nname = "r"\nclass = "regulator"\nnode = 44\n')
    r = vsbench("--bench", str(bad), "--interface", "virtual", "--channel", "x")
    assert r.returncode == 2 and f"{bad}:7:" in r.stderr
    faults = tmp_path / "faults.toml"
    faults.write_text("[faults]\ndrop_rate = 1.5\n")
    r = vsbench("--bench", str(BENCH), "--interface", "virtual", "--channel", "x", "--faults", str(faults))
    assert r.returncode == 2 and f"{faults}:2:" in r.stderr and "drop_rate" in r.stderr
    r = vsbench("--bench", str(BENCH), "--interface", "virtual", "--channel", "x", "--duration", "-1")
    assert r.returncode == 2 and "--duration" in r.stderr


def test_sigterm_stops_cleanly_and_the_frame_log_is_complete(tmp_path):
    log = tmp_path / "sim.blf"
    proc = subprocess.Popen([sys.executable, "-m", "host.cli.main", "sim", "--bench", str(BENCH), "--interface",
                             "virtual", "--channel", f"cli-{uuid.uuid4().hex[:8]}", "--log", str(log)], cwd=ROOT,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    line = proc.stderr.readline()
    assert "vsbench sim: ready sun-erem on virtual" in line
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    rest = proc.communicate(timeout=20)[1]
    assert proc.returncode == 0
    assert "stopped after" in rest
    frames = list(decode_log(log))
    sent = int(rest.split(" frames sent")[0].rsplit(" ", 1)[1])
    assert len(frames) == sent > 100
    assert all(err is None for _, _, err in frames)
