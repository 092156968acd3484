"""In real time frames.blf carries wall-clock timestamps (the interface's receive time for received frames,
the send time for the host's), so its header holds the run's wall-clock start."""
from __future__ import annotations

import time

import can
import pytest
from benchfiles import drive, write

from host.node import HostNode
from protocol.bench_file import load_bench
from protocol.clock import RealClock
from protocol.trafficlog import FrameLog
from protocol.transport import BusConfig, open_bus

pytestmark = pytest.mark.realtime   # wall clock


def test_real_time_log_is_on_the_wall_clock(tmp_path):
    bench = load_bench(write(tmp_path, drive()))
    cfg = BusConfig("virtual", f"co-wall-{id(tmp_path)}")
    dev, host_bus = open_bus(cfg), open_bus(cfg)
    log = FrameLog(tmp_path / "frames.blf")
    t_start = time.time()
    node = HostNode(bench, host_bus, RealClock(), log)
    try:
        dev.send(can.Message(arbitration_id=0x701, data=b"\x00", is_extended_id=False))   # boot-up
        node.wait_for(lambda: node.frames_sent >= 3 and node.frames_received >= 1, 2.0)
    finally:
        log.close()
        node.close()
        dev.shutdown()
    t_end = time.time()
    msgs = list(can.BLFReader(str(tmp_path / "frames.blf")))
    sent = [m for m in msgs if m.arbitration_id == 0x77F]              # the host's CiA 301 heartbeat
    got = [m for m in msgs if m.arbitration_id == 0x701]
    assert sent and got
    assert all(t_start - 0.01 <= m.timestamp <= t_end + 0.01 for m in msgs)
    assert t_start - 1.0 <= can.BLFReader(str(tmp_path / "frames.blf")).start_timestamp <= t_end
