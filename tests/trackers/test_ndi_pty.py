"""The NDI source through scikit-surgerynditracker's real serial path (ndicapi: probe, INIT, COMM, PHSR, PINIT,
PENA, VER, TSTART, TX with CRCs) against the simulated Aurora on a pty, in its own process."""
from __future__ import annotations

import itertools
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from trackerrun import ROOT

from host.trackers.ndi import NdiSource
from protocol.clock import RealClock
from protocol.tracker_config import HostTrackerConfig

pytestmark = pytest.mark.realtime
pytest.importorskip("sksurgerynditracker")


def test_ndi_source_reads_the_simulated_aurora_over_a_pty():
    half = math.radians(20.0)
    tool = (math.cos(half), 0.0, 0.0, math.sin(half), 12.5, -3.25, 240.0)     # qw qx qy qz, mm
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim.ndi_aurora", "--tool", ",".join(map(str, tool)),
                             "--missing-tool"], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("aurora: ready /dev/pts/"), line
        cfg = HostTrackerConfig("ndi", 0.025, "127.0.0.1", 1510, 1511, "127.0.0.1", 1, 2, None, "abort", 2.0, 3.0,
                                line.split()[-1], (), None)
        clock = RealClock()
        source = NdiSource(cfg, clock)
        source.open(clock.now())
        frames = []
        end = time.monotonic() + 20.0                  # connecting: probe, INIT and the 100 ms sleeps of ndicapi
        while time.monotonic() < end and len(frames) < 20 and source.error is None:
            frames += source.poll(clock.now())
            time.sleep(0.01)
        source.close()
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)
    assert source.error is None, source.error
    assert len(frames) >= 20
    tip = frames[-1].bodies[1]
    assert tip.valid and np.allclose(tip.position, [0.0125, -0.00325, 0.240], atol=1e-6)    # mm -> m
    assert np.allclose(tip.quaternion, (0.0, 0.0, math.sin(half), math.cos(half)), atol=1e-4)  # -> x y z w
    assert not frames[-1].bodies[2].valid                                                 # MISSING
    numbers = [f.number for f in frames]
    assert numbers == sorted(numbers) and numbers[-1] > numbers[0]                        # the Aurora's counter
    stamps = [f.t for f in frames]
    assert all(b > a for a, b in itertools.pairwise(stamps))                              # host clock, arrival
