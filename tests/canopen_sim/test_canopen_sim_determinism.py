"""The simulated CANopen devices are deterministic: the same seed and the same master traffic give the
same frames (ids, payloads, simulated timestamps); another seed changes the noisy analog inputs only."""
from __future__ import annotations

import struct

from canopen_sim_benches import EDS402, MODULE_NODE, enable, yang_canopen


def _script(make_rig, seed: int) -> list[tuple]:
    rig = make_rig(yang_canopen(cells=True), seed=seed)
    rig.run(0.1)
    drive = rig.add_node(2, EDS402)
    drive.sdo[0x6060].raw = 8
    drive.sdo[0x1800][2].raw = 1
    enable(drive)
    rig.nmt(0x01)
    for k in range(1, 31):
        rig.send(0x202, struct.pack("<Hi", 0x0F, 30 * k))
        rig.sync()
        rig.run(0.01)
    rig.run(0.05)
    assert rig.sim.rx_malformed == 0
    return [(m.arbitration_id, bytes(m.data), round(m.timestamp, 9)) for m in rig.frames]


def test_same_seed_same_frames_and_another_seed_changes_only_the_analog_inputs(make_rig):
    a, b, c = _script(make_rig, 5), _script(make_rig, 5), _script(make_rig, 6)
    assert a == b
    assert len(a) == len(c) and a != c
    analog = {0x280 + MODULE_NODE, 0x380 + MODULE_NODE}
    canopen_ids = {code + n for n in range(1, MODULE_NODE + 1) for code in range(0x080, 0x780, 0x080)}
    differing = {x[0] for x, y in zip(a, c) if x != y} & canopen_ids
    assert differing == analog, [hex(i) for i in differing]
    assert [x for x in a if x[0] == 0x182] == [y for y in c if y[0] == 0x182], "the drive's TPDO1 is noise-free"
