"""Acceptance: an independent CANopen master written with the canopen library (its Network with a Notifier
thread, RemoteNode, SDO client; not the vsbench host) drives a simulated CiA 402 drive of
``vsbench sim --bench benches/yang-sma-canopen.toml``, a real process on udp_multicast (a unique ff11::
group and port): reads 0x1000, walks the state machine to operation enabled by SDO writes to 0x6040, sets
profile position, commands a target and sees 0x6064 arrive there."""
from __future__ import annotations

import time
from pathlib import Path

import canopen
import pytest
from canopen.profiles.p402 import State402

from hil.harness import SimProcess, open_link

pytestmark = pytest.mark.realtime   # a process, real sockets, the wall clock

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benches" / "yang-sma-canopen.toml"
EDS402 = ROOT / "protocol" / "eds" / "vsbench-cia402.eds"
COUNTS_PER_M = 2048000.0            # the bench's counts_per_m of rod11 (node 1)


def state_of(statusword: int) -> str:
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return name
    return f"0x{statusword:04X}"


def test_independent_master_enables_the_simulated_drive_and_moves_it_in_profile_position():
    if not BENCH.exists():
        pytest.skip(f"{BENCH.name} not in this tree")
    link = open_link("udp_multicast")                 # a unique ff11:: group and port
    sim = SimProcess(BENCH, link, seed=1, duration_s=90.0, ready_timeout_s=60.0)   # a loaded machine starts slowly
    network = canopen.Network()
    try:
        network.connect(interface="udp_multicast", channel=link.host_channel, port=link.port, hop_limit=1)
        drive = network.add_node(1, str(EDS402))
        drive.sdo.RESPONSE_TIMEOUT = 1.0              # a loaded machine: generous, the library retries too
        drive.sdo.MAX_RETRIES = 3
        boot = time.monotonic()
        while True:                                   # the simulator is ready; its drive boots 50 ms later
            try:
                device_type = drive.sdo[0x1000].raw
                break
            except canopen.SdoCommunicationError:
                if time.monotonic() - boot > 10.0:
                    raise
        assert device_type & 0xFFFF == 0x0192
        assert state_of(drive.sdo[0x6041].raw) == "SWITCH ON DISABLED"
        for cw, state in ((0x06, "READY TO SWITCH ON"), (0x07, "SWITCHED ON"), (0x0F, "OPERATION ENABLED")):
            drive.sdo[0x6040].raw = cw
            assert state_of(drive.sdo[0x6041].raw) == state
        drive.sdo[0x6060].raw = 1                     # profile position
        assert drive.sdo[0x6061].raw == 1
        drive.sdo[0x6081].raw = round(0.01 * COUNTS_PER_M)   # 10 mm/s
        drive.sdo[0x6083].raw = round(0.5 * COUNTS_PER_M)    # 0.5 m/s^2
        start = drive.sdo[0x6064].raw
        target = start + round(0.003 * COUNTS_PER_M)         # 3 mm
        drive.sdo[0x607A].raw = target
        drive.sdo[0x6040].raw = 0x1F                  # new set-point
        drive.sdo[0x6040].raw = 0x0F
        seen = [start]
        deadline = time.monotonic() + 6.0             # the move takes 0.32 s of drive time
        while time.monotonic() < deadline:
            seen.append(drive.sdo[0x6064].raw)
            if abs(seen[-1] - target) <= 3 and drive.sdo[0x6041].raw & (1 << 10):
                break
            time.sleep(0.05)
        assert abs(seen[-1] - target) <= 3, f"0x6064 {seen[-1]} never reached {target} (seen {seen[-8:]})"
        assert any(start < p < target for p in seen), "0x6064 moved through the travel, not jumped"
        assert drive.sdo[0x6041].raw & (1 << 10), "target reached"
    finally:
        network.disconnect()
        code = sim.stop(timeout_s=20.0)             # generous: the machine may be loaded
    assert code == 0, sim.tail()
