"""The unchanged runner on a CANopen bench (scripted canopen.LocalNode peer, simulated clock): a move
completes; a following-error EMCY and a bus-off abort the run safely, named in events.jsonl."""
from __future__ import annotations

import itertools
import json

import can
from benchfiles import drive, loadcell, write
from canopen_peer import Peer

from host.node import HostNode
from host.run import Runner
from host.rundir import RunDir
from host.sequence import load_sequence
from protocol.clock import SimClock
from protocol.transport import BusConfig, open_bus

_names = itertools.count()
SEQUENCE = """[sequence]
name = "co"
bench = "bench.toml"
[[steps]]
type = "move"
name = "out"
setpoints = { "rod:rod11" = 0.01 }
tolerance_m = 1e-4
timeout_s = 5.0
settle_s = 1.0
"""


def run(tmp_path, inject=None):
    write(tmp_path, drive(), loadcell())
    (tmp_path / "seq.toml").write_text(SEQUENCE)
    seq, bench = load_sequence(tmp_path / "seq.toml")
    cfg = BusConfig("virtual", f"co-runner-{next(_names)}-{id(tmp_path)}")
    clock = SimClock()
    pbus, hbus, rogue = open_bus(cfg), open_bus(cfg), open_bus(cfg)
    peer = Peer(bench, pbus)

    def tick(t):
        peer.step_until(t)
        if inject is not None:
            inject(peer, rogue, t)
    rd = RunDir(tmp_path / "run")
    node = HostNode(bench, hbus, clock, rd.frames, tick=tick)
    try:
        result = Runner(bench, seq, node, rd, None).run()
    finally:
        for b in (pbus, hbus, rogue):
            b.shutdown()
    events = [json.loads(line) for line in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    return result, peer, events, node


def test_move_completes_and_ends_in_quick_stop(tmp_path):
    result, peer, events, node = run(tmp_path)
    assert result.ok and node.malformed == 0
    step = next(e for e in events if e["type"] == "step_end")
    assert abs(step["result"]["positions_m"]["rod:rod11"] - 0.01) < 1e-4
    assert peer.devices[1].position == round(0.01 * 2048000.0)
    assert peer.devices[1].state == "QUICK STOP ACTIVE" and peer.devices[1].nmt == 0x04   # safe(): quick stop, NMT stop


def test_following_error_emcy_aborts_with_the_fault_named(tmp_path):
    def fault(peer, rogue, t):
        if t >= 1.0 and peer.devices[1].state != "FAULT":
            peer.devices[1].fault(0x8611)
    result, _, events, _ = run(tmp_path, fault)
    assert result.aborted and "FOLLOWING_ERROR" in result.reason and "rod11" in result.reason
    emcy = next(e for e in events if e["type"] == "emcy")
    assert emcy["fault"] == "FOLLOWING_ERROR" and emcy["emcy_code"] == "0x8611"
    assert next(e for e in events if e["type"] == "run_end")["aborted"]


def test_bus_off_aborts_the_run_and_names_it(tmp_path):
    sent = []

    def bus_off(peer, rogue, t):
        if t >= 1.0 and not sent:
            sent.append(t)
            rogue.send(can.Message(arbitration_id=0x040, data=bytes(8), is_error_frame=True))
    result, _, events, node = run(tmp_path, bus_off)
    assert result.aborted and result.reason.startswith("CAN bus-off")
    assert [e["bus_state"] for e in events if e["type"] == "bus_off"] == ["ERROR"]
    assert node.malformed == 0
