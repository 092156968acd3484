"""The simulator hands CANopen frames to the bench's CANopen nodes and everything else to the project's codec."""
from __future__ import annotations

import threading

import can
from canopen_sim_benches import MODULE_NODE, yang_canopen

from firmware_sim.testing import EmbeddedRig


def test_canopen_ids_go_to_the_nodes_and_the_native_devices_still_get_their_frames():
    threads_before = set(threading.enumerate())
    with EmbeddedRig(yang_canopen(cells=True, robot=False), seed=0) as rig:
        router = rig.sim.canopen
        node_ids = sorted(n.node_id for n in router.nodes)
        assert node_ids == [1, 2, 3, 4, 5, 6, MODULE_NODE], "six drives and one module for six channel entries"
        for can_id in (0x000, 0x080, 0x601, 0x201, 0x307, 0x77F, 0x701, 0x581):
            assert router.owns(can_id), hex(can_id)
        for can_id in (0x001, 0x108, 0x608, 0x7FF):          # host NMT, nothing of these nodes
            assert not router.owns(can_id), hex(can_id)
        router.nodes[0].local.sdo[0x1017].raw = 50           # the library's NmtSlave would start a thread here
        rig.start()                                          # vsbench NMT START + host heartbeats
        rig.command("sma", 0, enable=1, current_setpoint=0.5)
        for data in (b"\x01", b"\x01\x00\x00", b""):           # wrong-length NMT frames: ignored, not malformed
            rig.send_raw(can.Message(arbitration_id=0x000, data=data, is_extended_id=False))
        rig.run(0.1)
        assert rig.sim.devices["sma1"].current_a > 0.45, "the native SMA driver was commanded"
        assert rig.sim.rx_malformed == 0
        assert all(n.nmt_state == 0x7F for n in router.nodes), "no CiA 301 node took the bad NMT frames"
        assert set(threading.enumerate()) == threads_before, "the canopen library started no thread in the simulator"
