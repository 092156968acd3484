"""The paper-002 bench as it is in reality, a serial controller: `vsbench sim` on one end of a pty pair
(slcan), `vsbench run` on the other, both real processes; the same runner code, real time."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import can
import pytest

from protocol.bench_file import load_bench

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]


def test_tension_step_over_slcan(tmp_path):
    pytest.importorskip("firmware_sim.simulator")
    from protocol.pty_pair import PtyPair

    # the bench with a 0.5 s device watchdog: this test is about the transport, and on a loaded 2-core
    # machine the pty relay thread can stall longer than the bench's 100 ms
    text = (ROOT / "benches" / "isbister-endoscope.toml").read_text()
    bench = tmp_path / "isbister-endoscope-slow-watchdog.toml"
    bench.write_text(re.sub(r"(?m)^(role = .*)$", r"\1\nwatchdog_timeout_s = 0.5", text))
    assert all(d.watchdog_timeout_s == 0.5 for d in load_bench(bench).devices)
    seq = tmp_path / "seq.toml"
    seq.write_text(f'[sequence]\nname = "slcan"\nbench = "{bench}"\n[[steps]]\ntype = "tare"\n'
                   '[[steps]]\ntype = "set_tensions"\ntensions = { "tension:2" = 1.5 }\nramp_s = 1.0\n'
                   'tolerance_n = 0.05\n[[steps]]\ntype = "measure_pose"\nname = "tip"\n')
    pair = PtyPair()
    sim_end, host_end = pair.paths
    sim = subprocess.Popen([sys.executable, "-m", "host.cli.main", "sim", "--bench", str(bench), "--interface",
                            "slcan", "--channel", sim_end, "--duration", "60"], cwd=ROOT, stderr=subprocess.PIPE,
                           text=True)
    out = tmp_path / "run"
    try:
        while "ready" not in (line := sim.stderr.readline()):
            assert sim.poll() is None, line
        r = subprocess.run([sys.executable, "-m", "host.cli.main", "run", str(seq), "--interface", "slcan",
                            "--channel", host_end, "--out", str(out), "--quiet", "--no-plots"], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
    finally:
        sim.terminate()
        sim.wait(10)
        pair.close()
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["mode"] == f"bus:slcan:{host_end}" and s["malformed_frames"] == 0
    assert s["steps"][1]["result"]["tensions_n"]["tension:2"] == pytest.approx(1.5, abs=0.05)
    assert s["metrics"]["tip_m_by_step"]["tip"][0] > 0.001          # tendon 2 bends the tip toward +x (model frame)
    assert sum(1 for _ in can.BLFReader(str(out / "frames.blf"))) == s["frames"] > 1000
