"""`vsbench sim` with an ndi tracker plays an NDI Aurora on a pty (linked at the bench's serial_port); the host's
NDI source reads it through scikit-surgerynditracker's real serial path (ndicapi: probe, INIT, COMM, PHSR, PINIT,
PENA, VER, TSTART, TX with CRCs): the tip and base tools at the plant's pose in the field generator's frame."""
from __future__ import annotations

import itertools
import math
import re
import time

import numpy as np
import pytest
from trackerrun import OPTITRACK

from firmware_sim.process import SimProcess
from hil.harness import unique_group
from host.trackers.ndi import NdiSource
from protocol.bench_file import load_bench
from protocol.clock import RealClock
from protocol.tracker_config import parse_tracker_config

pytestmark = pytest.mark.realtime
pytest.importorskip("sksurgerynditracker")


def _ndi_bench(tmp_path):
    text = OPTITRACK.read_text()
    start = text.index('[[devices]]\nname = "tracker"')
    end = text.index("[plant]")
    tracker = f'''[[devices]]
name = "tracker"
class = "tracker"
node = 0
role = "tracker"
driver = "ndi"
status_period_s = 0.025
[devices.tracker]
serial_port = "{tmp_path / 'aurora'}"
tip_body = 1
base_body = 2
[devices.model]
noise_m = 0.0002
frame_rotation_deg = [0.0, 0.0, 30.0]
frame_offset_m = [0.05, -0.02, 0.01]

'''
    path = tmp_path / "bench-ndi.toml"       # the constant-curvature stand-in plant: a quick simulator start
    path.write_text((text[:start] + tracker + text[end:]).replace('solver = "model"', 'solver = "standin"', 1))
    return path


def test_vsbench_sim_serves_an_aurora_that_the_ndi_source_reads(tmp_path):
    bench_path = _ndi_bench(tmp_path)
    bench = load_bench(bench_path)
    cfg = parse_tracker_config(bench, bench.device("tracker"))
    with SimProcess(bench_path, ["--interface", "udp_multicast", "--channel", unique_group()],
                    duration_s=60.0) as sim:
        assert re.search(r"ndi \S*aurora -> /dev/pts/\d+", sim.ready_line), sim.ready_line
        clock = RealClock()
        source = NdiSource(cfg, clock)
        source.open(clock.now())
        frames = []
        end = time.monotonic() + 20.0                  # connecting: probe, INIT and the 100 ms sleeps of ndicapi
        while time.monotonic() < end and len(frames) < 20 and source.error is None:
            frames += source.poll(clock.now())
            time.sleep(0.01)
        source.close()
    assert not (tmp_path / "aurora").exists()          # the link is removed with the simulator
    assert source.error is None, source.error
    assert len(frames) >= 20
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    offset = np.array([0.05, -0.02, 0.01])
    base = np.mean([f.bodies[2].position for f in frames], axis=0)
    assert np.allclose(base, offset, atol=0.3e-3)                                       # mm -> m, noise 0.2 mm
    tip = np.mean([f.bodies[1].position for f in frames], axis=0)
    assert np.allclose(rot.T @ (tip - offset), [0.0, 0.0, 0.24], atol=3e-3)            # the rod's tip at rest
    q = np.array(frames[-1].bodies[1].quaternion)                                       # x y z w
    assert np.allclose(np.abs(q), [0.0, 0.0, math.sin(math.radians(15)), math.cos(math.radians(15))], atol=1e-4)
    numbers = [f.number for f in frames]
    assert numbers == sorted(numbers) and numbers[-1] > numbers[0]                      # the Aurora's counter
    assert all(b.t > a.t for a, b in itertools.pairwise(frames))                        # host clock, arrival
