"""`vsbench sim` with a qtm tracker serves QTM's real-time protocol on 127.0.0.1; the host's QTM source (qtm-rt
in its worker thread) streams the tip and base 6DOF bodies at the plant's pose in the tracker's frame."""
from __future__ import annotations

import dataclasses
import math
import socket
import time

import numpy as np
import pytest
from trackerrun import OPTITRACK

from firmware_sim.process import SimProcess
from hil.harness import unique_group
from host.trackers.qtm import QtmSource
from protocol.bench_file import load_bench
from protocol.clock import RealClock
from protocol.tracker_config import parse_tracker_config

pytestmark = pytest.mark.realtime
pytest.importorskip("qtm_rt")


def _qtm_bench(tmp_path):
    text = OPTITRACK.read_text()
    start, end = text.index('[[devices]]\nname = "tracker"'), text.index("[plant]")
    tracker = '''[[devices]]
name = "tracker"
class = "tracker"
node = 0
role = "tracker"
driver = "qtm"
status_period_s = 0.01
[devices.tracker]
server = "127.0.0.1"
tip_body = 1
base_body = 2
[devices.model]
noise_m = 0.0001
frame_rotation_deg = [0.0, 0.0, 30.0]
frame_offset_m = [0.05, -0.02, 0.01]

'''
    path = tmp_path / "bench-qtm.toml"       # the constant-curvature stand-in plant: a quick simulator start
    path.write_text((text[:start] + tracker + text[end:]).replace('solver = "model"', 'solver = "standin"', 1))
    return path


def test_vsbench_sim_serves_qtm_6dof_that_the_qtm_source_streams(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    bench_path = _qtm_bench(tmp_path)
    bench = load_bench(bench_path)
    cfg = dataclasses.replace(parse_tracker_config(bench, bench.device("tracker")), command_port=port)
    with SimProcess(bench_path, ["--interface", "udp_multicast", "--channel", unique_group()],
                    extra=["--qtm-port", str(port)], duration_s=60.0) as sim:
        assert f"qtm {port} on 127.0.0.1" in sim.ready_line
        clock = RealClock()
        source = QtmSource(cfg, clock)
        source.open(clock.now())
        frames = []
        end = time.monotonic() + 15.0
        while time.monotonic() < end and len(frames) < 100 and source.error is None:
            frames += source.poll(clock.now())
            time.sleep(0.01)
        source.close()
    assert source.error is None, source.error
    assert len(frames) >= 100
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    offset = np.array([0.05, -0.02, 0.01])
    base = np.mean([f.bodies[2].position for f in frames], axis=0)
    assert np.allclose(base, offset, atol=0.1e-3)                                        # mm -> m
    tip = np.mean([f.bodies[1].position for f in frames], axis=0)
    assert np.allclose(rot.T @ (tip - offset), [0.0, 0.0, 0.24], atol=3e-3)             # the rod's tip at rest
    q = np.array(frames[-1].bodies[1].quaternion)
    assert np.allclose(np.abs(q), [0.0, 0.0, math.sin(math.radians(15)), math.cos(math.radians(15))], atol=1e-6)
    stamps = [f.tracker_t for f in frames]
    assert (stamps[-1] - stamps[0]) / (len(stamps) - 1) == pytest.approx(0.01, rel=0.2)   # QTM's 100 Hz clock
