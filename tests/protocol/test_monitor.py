"""vsbench monitor shows live decoded traffic from another process and counts malformed frames."""
from __future__ import annotations

import os
import random
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import pytest

from protocol.codec import get_codec
from protocol.transport import BusConfig, open_bus

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]


def test_monitor_plain_prints_decoded_frames_and_counts_malformed():
    group = "ff11:" + ":".join(uuid.uuid4().hex[i:i + 4] for i in range(0, 28, 4))
    port = random.randint(40000, 60000)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    mon = subprocess.Popen([sys.executable, "-m", "host.cli.main", "monitor", "--interface", "udp_multicast",
                            "--channel", group, "--port", str(port), "--plain", "--duration", "3"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    codec = get_codec()
    bus = open_bus(BusConfig("udp_multicast", group, port=port))
    try:
        time.sleep(1.2)  # monitor start-up (imports, DBC load)
        for i in range(5):
            bus.send(codec.encode("sma", "STATUS", 4, current=0.1 * i, duty=0.05, temperature=30.0, enabled=1,
                                  overtemp=0, limited=0))
            time.sleep(0.01)
        bus.send(can.Message(arbitration_id=0x7FF, data=b"\x00", is_extended_id=False))
    finally:
        bus.shutdown()
    out, err = mon.communicate(timeout=30)
    assert mon.returncode == 0, err
    lines = [ln for ln in out.splitlines() if "SMA4_STATUS" in ln]
    assert len(lines) == 5 and "current=0.4 A" in lines[-1]
    assert "5 frames, 1 malformed" in err
