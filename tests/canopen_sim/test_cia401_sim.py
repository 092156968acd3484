"""The simulated CiA 401 module driven by an independent CANopen master on a virtual bus (simulated clock):
analog inputs against the plant's own forces, analog outputs driving the regulators' physics."""
from __future__ import annotations

import struct

import numpy as np
from canopen_sim_benches import (
    CELLS,
    COUNTS_PER_M,
    EDS401,
    EDS402,
    FORCE_SCALE_N,
    MODULE_NODE,
    PRESSURE_SCALE_PA,
    enable,
    pam_canopen,
    yang_canopen,
)

NMT_START = 0x01


def _inputs(msg) -> tuple[int, ...]:
    return struct.unpack("<4h", bytes(msg.data))


def test_analog_inputs_carry_the_plant_rod_forces_at_the_channel_scale(make_rig):
    rig = make_rig(yang_canopen(cells=True))
    rig.run(0.1)
    module = rig.add_node(MODULE_NODE, EDS401)
    assert module.sdo[0x1000].raw & 0xFFFF == 0x0191
    for node_id, target_m in ((1, 0.004), (4, -0.003)):        # load the rods: two sliders move
        drive = rig.add_node(node_id, EDS402)
        drive.sdo[0x6060].raw = 1
        enable(drive)
        drive.sdo[0x607A].raw = round(target_m * COUNTS_PER_M)
        drive.sdo[0x6040].raw = 0x1F
        drive.sdo[0x6040].raw = 0x0F
    rig.run(0.6)
    rig.nmt(NMT_START, MODULE_NODE)
    t = rig.t
    rig.run(0.2)
    tpdo2, tpdo3 = rig.of(0x280 + MODULE_NODE, since=t), rig.of(0x380 + MODULE_NODE, since=t)
    assert 19 <= len(tpdo2) <= 21 and 19 <= len(tpdo3) <= 21, "event timer 10 ms (EDS default)"
    raw = np.array(_inputs(tpdo2[-1]) + _inputs(tpdo3[-1])[:2], float)
    truth = np.asarray(rig.sim.plant.truth()["rod_force_n"], float)
    assert np.max(np.abs(truth)) > 1.0, "the moves load the rods"
    # the amplifier reads (bridge zero offset + F / true scale) x calibrated scale (load cell physics, untared)
    cells = [rig.sim.devices[n] for n in CELLS]
    expected = np.array([(c.model.zero_offset_counts + f / c.model.true_scale_n_per_count) * c.config["scale"]
                         for c, f in zip(cells, truth)])
    # SI = raw * scale, within the cells' noise and drift (~0.1 mN) and about one LSB of the channel (3 mN)
    assert np.allclose(raw * FORCE_SCALE_N, expected, atol=0.004), (raw * FORCE_SCALE_N, expected)
    assert _inputs(tpdo3[-1])[2:] == (0, 0), "inputs 7, 8 have no channel"
    assert abs(module.sdo[0x6401][1].raw - raw[0]) <= 3, "SDO upload reads the same live input"
    assert rig.sim.rx_malformed == 0


def test_analog_outputs_set_the_regulators_and_the_monitor_inputs_read_them_back(make_rig):
    rig = make_rig(pam_canopen())
    rig.run(0.1)
    node_id = 9
    module = rig.add_node(node_id, EDS401)
    module.sdo[0x1802][2].raw = 1                      # TPDO3 (inputs 5..8: monitors) after every SYNC
    rig.nmt(NMT_START, node_id)
    setpoints = (40000.0, 20000.0, 0.0, 65000.0)       # Pa
    rig.send(0x300 + node_id, struct.pack("<4h", *(round(p / PRESSURE_SCALE_PA) for p in setpoints)))
    rig.run(2.5)                                       # 8 time constants of the bench's regulators
    regs = [rig.sim.devices[n] for n in ("reg_e", "reg_c1", "reg_c2", "reg_c3")]
    for reg, p in zip(regs, setpoints):
        assert abs(reg.pressure_pa - p) <= reg.model.deadband_pa + 250.0, (reg.name, reg.pressure_pa, p)
    t = rig.t
    rig.sync()
    rig.run(0.005)
    monitor = rig.of(0x380 + node_id, since=t)
    assert len(monitor) == 1
    read_back = np.array(_inputs(monitor[0]), float) * PRESSURE_SCALE_PA
    assert np.allclose(read_back, [r.pressure_pa for r in regs], atol=4 * 150.0 + PRESSURE_SCALE_PA)
    assert module.sdo[0x6411][4].raw == round(65000.0 / PRESSURE_SCALE_PA)
    assert rig.sim.rx_malformed == 0


def test_a_lost_host_heartbeat_vents_the_regulators_and_sends_emcy_8130(make_rig):
    rig = make_rig(pam_canopen())
    rig.run(0.1)
    module = rig.add_node(9, EDS401)
    module.sdo[0x1016][1].raw = 127 << 16 | 150
    rig.heartbeat = True
    rig.nmt(NMT_START, 9)
    rig.send(0x309, struct.pack("<4h", 5000, 5000, 5000, 5000))
    rig.run(0.8)
    regs = [rig.sim.devices[n] for n in ("reg_e", "reg_c1", "reg_c2", "reg_c3")]
    assert all(r.pressure_pa > 40000.0 for r in regs)
    rig.heartbeat = False
    last = rig.last_heartbeat_t
    rig.run(0.5)
    emcy = rig.of(0x89)
    assert [int.from_bytes(m.data[:2], "little") for m in emcy] == [0x8130]
    assert 0.15 < emcy[0].timestamp - last <= 0.153
    assert all(r.venting and r.pressure_pa < 10000.0 for r in regs), "safe_vent = 1: the arm relaxes"


def test_an_analog_output_commands_the_sma_driver_current_and_its_monitor_reads_it(make_rig):
    from firmware_sim.canopen.testing import with_canopen
    from protocol.canopen_config import CanopenConfig

    amps_per_count = 0.001
    bench = with_canopen(yang_canopen(cells=False, robot=False), {"sma1": ("cia401", CanopenConfig(
        node_id=MODULE_NODE, eds=EDS401, channels={"output": 3, "monitor": 9},
        scale={"output": amps_per_count, "monitor": amps_per_count}))})
    rig = make_rig(bench)
    rig.run(0.1)
    module = rig.add_node(MODULE_NODE, EDS401)
    sma = rig.sim.devices["sma1"]
    t_cold = sma.temperature_c
    module.sdo[0x6411][3].raw = round(1.2 / amps_per_count)      # 1.2 A by SDO, in pre-operational
    rig.run(0.05)
    assert abs(sma.current_a - 1.2) < 1e-3 and sma.enabled       # first-order current loop, tau 1 ms
    rig.nmt(NMT_START, MODULE_NODE)
    rig.run(0.5)
    assert sma.temperature_c > t_cold + 0.1, "the coil heats"
    assert abs(module.sdo[0x6401][9].raw * amps_per_count - sma.current_a) <= amps_per_count
    rig.send(0x300 + MODULE_NODE, struct.pack("<4h", 0, 0, 0, 0))   # RPDO2: outputs 1..4 to 0
    rig.run(0.02)
    assert sma.current_a == 0.0 and not sma.enabled
    sma.config["overtemp_limit"] = sma.temperature_c + 0.5        # an over-temperature: latched, reported once
    module.sdo[0x6411][3].raw = round(2.0 / amps_per_count)
    rig.run(0.5)
    codes = [int.from_bytes(m.data[:2], "little") for m in rig.of(0x80 + MODULE_NODE)]
    assert codes == [0x4210] and sma.current_a == 0.0
    module.sdo[0x6411][3].raw = round(1.0 / amps_per_count)      # ignored while latched
    rig.run(0.05)
    assert sma.current_a == 0.0
    rig.nmt(0x81, MODULE_NODE)                                    # reset node clears the latch
    rig.run(0.1)
    module.sdo[0x6411][3].raw = round(0.5 / amps_per_count)
    rig.run(0.05)
    assert abs(sma.current_a - 0.5) < 1e-3
