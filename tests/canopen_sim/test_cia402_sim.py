"""The simulated CiA 402 drive driven by an independent CANopen master (the canopen library's RemoteNode,
SDO client, State402 masks) on a python-can virtual bus, on the simulated clock."""
from __future__ import annotations

import struct

import canopen
import pytest
from canopen_sim_benches import (
    COUNTS_PER_M,
    EDS402,
    emcy_codes,
    enable,
    state_of,
    yang_canopen,
)

NMT_START, NMT_STOP, NMT_PREOP, NMT_RESET_NODE = 0x01, 0x02, 0x80, 0x81


def test_device_type_and_the_power_state_machine_walked_by_sdo(make_rig):
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.1)
    drive = rig.add_node(1, EDS402)
    assert drive.sdo[0x1000].raw & 0xFFFF == 0x0192
    assert state_of(drive.sdo[0x6041].raw) == "SWITCH ON DISABLED"
    drive.sdo[0x6040].raw = 0x0F                       # enable operation is no transition from here
    assert state_of(drive.sdo[0x6041].raw) == "SWITCH ON DISABLED"
    for cw, state in ((0x06, "READY TO SWITCH ON"), (0x07, "SWITCHED ON"), (0x0F, "OPERATION ENABLED"),
                      (0x02, "QUICK STOP ACTIVE"), (0x00, "SWITCH ON DISABLED"), (0x06, "READY TO SWITCH ON"),
                      (0x0F, "OPERATION ENABLED"), (0x07, "SWITCHED ON"), (0x06, "READY TO SWITCH ON")):
        drive.sdo[0x6040].raw = cw
        assert state_of(drive.sdo[0x6041].raw) == state, f"controlword 0x{cw:02X}"
    with pytest.raises(canopen.SdoAbortedError) as err:
        drive.sdo[0x6060].raw = 3                      # profile velocity: not a mode of this drive
    assert err.value.code == 0x06090030
    assert rig.sim.rx_malformed == 0


def test_profile_position_reaches_the_target_on_the_trapezoid_of_0x6081_0x6083(make_rig):
    rig = make_rig(yang_canopen(cells=False, robot=False))
    rig.run(0.1)
    drive = rig.add_node(1, EDS402)
    v, a, d = 0.004, 0.05, 0.006                       # m/s, m/s^2, m
    drive.sdo[0x6060].raw = 1
    drive.sdo[0x6081].raw = round(v * COUNTS_PER_M)
    drive.sdo[0x6083].raw = round(a * COUNTS_PER_M)
    enable(drive)
    drive.sdo[0x607A].raw = round(d * COUNTS_PER_M)
    drive.sdo[0x6040].raw = 0x1F                       # new set-point
    assert drive.sdo[0x6041].raw & (1 << 12), "set-point acknowledge"
    start = rig.t
    drive.sdo[0x6040].raw = 0x0F
    assert not drive.sdo[0x6041].raw & (1 << 12)
    assert not drive.sdo[0x6041].raw & (1 << 10), "target not reached at the start"
    reached = None
    while rig.t - start < 3.0:
        rig.run(0.01)
        if drive.sdo[0x6041].raw & (1 << 10):
            reached = rig.t
            break
    assert reached is not None, "target reached (statusword bit 10) never set"
    trapezoid_s = d / v + v / a                        # closed form: cruise d/v plus one v/a for both ramps
    assert abs((reached - start) - trapezoid_s) < 0.05, (reached - start, trapezoid_s)
    assert abs(drive.sdo[0x6064].raw - d * COUNTS_PER_M) <= 3
    assert abs(rig.sim.devices["rod11"].x - d) < 5e-6      # the plant's slider is where the drive says
    drive.sdo[0x607A].raw = round(-0.002 * COUNTS_PER_M)   # relative move (bit 6): 6 mm - 2 mm
    drive.sdo[0x6040].raw = 0x5F
    drive.sdo[0x6040].raw = 0x4F
    rig.run(1.0)
    assert abs(drive.sdo[0x6064].raw - 0.004 * COUNTS_PER_M) <= 3
    drive.sdo[0x607D][2].raw = round(0.008 * COUNTS_PER_M)  # software limit 8 mm; a 20 mm target is clipped
    drive.sdo[0x607A].raw = round(0.020 * COUNTS_PER_M)
    drive.sdo[0x6040].raw = 0x1F
    assert drive.sdo[0x6041].raw & (1 << 11), "internal limit active"
    drive.sdo[0x6040].raw = 0x0F
    rig.run(1.5)
    assert abs(drive.sdo[0x6064].raw - 0.008 * COUNTS_PER_M) <= 3


def _remap_tpdo1_position_then_statusword_on_sync(drive) -> None:
    comm, mapping = drive.sdo[0x1800], drive.sdo[0x1A00]
    cob = comm[1].raw
    comm[1].raw = cob | 0x80000000                      # disable, as CiA 301 asks before remapping
    comm[2].raw = 1                                     # transmission type 1: after every SYNC
    mapping[0].raw = 0
    mapping[1].raw = 0x60640020                         # position actual, i32
    mapping[2].raw = 0x60410010                         # statusword, u16
    mapping[0].raw = 2
    comm[1].raw = cob & 0x7FF


def test_csp_takes_the_target_at_each_sync_and_sends_the_remapped_tpdo_after_it(make_rig):
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.1)
    drive = rig.add_node(1, EDS402)
    rig.nmt(NMT_START, 1)                               # first the EDS default: statusword, position; 10 ms timer
    t = rig.t
    rig.run(0.05)
    default = rig.of(0x181, since=t)
    assert 4 <= len(default) <= 6
    assert state_of(struct.unpack("<Hi", bytes(default[-1].data))[0]) == "SWITCH ON DISABLED"
    rig.nmt(NMT_PREOP, 1)
    drive.sdo[0x6060].raw = 8
    _remap_tpdo1_position_then_statusword_on_sync(drive)
    enable(drive)
    rig.nmt(NMT_START, 1)
    rig.run(0.02)
    step = 40                                           # counts per 10 ms cycle: 1.95 mm/s
    syncs = []
    for k in range(1, 81):
        rig.send(0x201, struct.pack("<Hi", 0x0F, k * step))    # RPDO1: controlword, target position
        rig.sync()
        syncs.append(rig.t)
        rig.run(0.01)
    tpdo = rig.of(0x181, since=syncs[0])
    assert len(tpdo) == len(syncs), "one TPDO1 per SYNC, none by the event timer"
    for sent, msg in zip(syncs, tpdo):
        assert sent - 1e-9 <= msg.timestamp <= sent + 0.0011
    positions = [struct.unpack("<iH", bytes(m.data))[0] for m in tpdo]
    states = {state_of(struct.unpack("<iH", bytes(m.data))[1]) for m in tpdo}
    assert states == {"OPERATION ENABLED"}
    for k, pos in enumerate(positions[10:], start=11):      # follows the ramp within a few cycles' lag
        assert (k - 4) * step - 8 <= pos <= k * step + 8, (k, pos)
    rig.send(0x201, struct.pack("<Hi", 0x0F, 80 * step + 2000))     # a target with no SYNC is not taken
    rig.run(0.2)
    held = drive.sdo[0x6064].raw
    assert abs(held - 80 * step) <= 4
    rig.sync()
    rig.run(0.8)
    assert abs(drive.sdo[0x6064].raw - (80 * step + 2000)) <= 4
    assert rig.sim.rx_malformed == 0


def test_heartbeat_consumer_timeout_quick_stops_the_drive_and_sends_emcy_8130(make_rig):
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.1)
    drive = rig.add_node(1, EDS402)
    drive.sdo[0x1016][1].raw = 127 << 16 | 100          # watch the host (node 127), 100 ms
    rig.heartbeat = True
    drive.sdo[0x6060].raw = 1
    drive.sdo[0x6081].raw = round(0.005 * COUNTS_PER_M)
    enable(drive)
    drive.sdo[0x607A].raw = round(0.02 * COUNTS_PER_M)
    drive.sdo[0x6040].raw = 0x1F
    drive.sdo[0x6040].raw = 0x0F
    rig.run(0.4)
    fw = rig.sim.devices["rod11"]
    assert fw.v > 0.004 and emcy_codes(rig, 1) == []
    rig.heartbeat = False
    last = rig.last_heartbeat_t
    rig.run(0.3)
    emcys = emcy_codes(rig, 1)
    assert [code for _, code, _ in emcys] == [0x8130]
    t_emcy, _, register = emcys[0]
    assert 0.1 < t_emcy - last <= 0.1 + 0.003
    assert register & 0x10, "error register: communication error"
    assert state_of(drive.sdo[0x6041].raw) == "QUICK STOP ACTIVE"
    assert fw.v == 0.0
    x = fw.x
    rig.run(0.2)
    assert fw.x == x, "stopped and held"


def test_following_error_beyond_0x6065_faults_with_emcy_8611_and_fault_reset_clears_it(make_rig):
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.1)
    drive = rig.add_node(2, EDS402)
    drive.sdo[0x6065].raw = 50                          # 24 um window, no time-out
    drive.sdo[0x6066].raw = 0
    drive.sdo[0x6060].raw = 1
    drive.sdo[0x6081].raw = round(0.15 * COUNTS_PER_M)     # faster than the motor can accelerate to
    drive.sdo[0x6083].raw = round(50.0 * COUNTS_PER_M)
    enable(drive)
    drive.sdo[0x607A].raw = round(0.02 * COUNTS_PER_M)
    drive.sdo[0x6040].raw = 0x1F
    drive.sdo[0x6040].raw = 0x0F
    rig.run(0.3)
    assert [code for _, code, _ in emcy_codes(rig, 2)] == [0x8611]
    assert state_of(drive.sdo[0x6041].raw) == "FAULT"
    assert drive.sdo[0x603F].raw == 0x8611
    fw = rig.sim.devices["rod12"]
    assert fw.v == 0.0 and fw.state == fw.S["FAULT"]
    drive.sdo[0x6040].raw = 0x80                        # fault reset
    assert state_of(drive.sdo[0x6041].raw) == "SWITCH ON DISABLED"
    rig.run(0.01)
    assert [code for _, code, _ in emcy_codes(rig, 2)] == [0x8611, 0x0000]
    assert drive.sdo[0x603F].raw == 0


def test_nmt_state_codes_in_the_heartbeat(make_rig):
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.3)
    beats = [(m.timestamp, bytes(m.data)) for m in rig.of(0x701)]
    assert beats[0][1] == b"\x00" and abs(beats[0][0] - 0.05) < 0.0015, "boot-up after 50 ms"
    assert [d for _, d in beats[1:]] == [b"\x7f"] * (len(beats) - 1) and len(beats) >= 3
    assert abs((beats[2][0] - beats[1][0]) - 0.1) < 1e-6, "0x1017 default 100 ms"

    def last_state(node_id: int) -> bytes:
        t = rig.t
        rig.run(0.11)
        return bytes(rig.of(0x700 + node_id, since=t)[-1].data)

    rig.nmt(NMT_START, 1)
    assert last_state(1) == b"\x05" and last_state(2) == b"\x7f"
    rig.send(0x000, bytes([NMT_STOP, 1, 0]))            # not CiA 301 (3 bytes): ignored, not malformed
    assert last_state(1) == b"\x05"
    rig.nmt(NMT_STOP, 0)
    assert last_state(1) == b"\x04" and last_state(2) == b"\x04"
    drive = rig.add_node(1, EDS402)
    with pytest.raises(canopen.SdoCommunicationError):
        _ = drive.sdo[0x1000].raw                       # no SDO in stopped
    rig.nmt(NMT_PREOP, 1)
    assert last_state(1) == b"\x7f"
    drive.sdo[0x1017].raw = 50
    t = rig.t
    rig.run(0.5)
    assert 9 <= len(rig.of(0x701, since=t)) <= 11
    rig.nmt(NMT_RESET_NODE, 1)
    t = rig.t
    rig.run(0.4)
    after = rig.of(0x701, since=t)
    assert bytes(after[0].data) == b"\x00" and drive.sdo[0x1017].raw == 100
    assert rig.sim.rx_malformed == 0


def test_a_mapping_of_an_object_that_cannot_be_mapped_is_refused(make_rig):
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.1)
    drive = rig.add_node(1, EDS402)
    drive.sdo[0x1A00][0].raw = 0
    with pytest.raises(canopen.SdoAbortedError) as err:
        drive.sdo[0x1A00][1].raw = 0x10000020          # device type: not PDO-mappable
    assert err.value.code == 0x06040041


def test_the_plant_sees_the_drive_move_its_slider_as_the_native_motor_firmware_does(make_rig):
    """Same move, same limits: the CiA 402 drive (pp, 0x6081 = max_velocity, 0x6083 = the motor model's
    acceleration) and the project's motor firmware (COMMAND position) put the plant's slider on the same path."""
    from canopen_sim_benches import ROOT

    from firmware_sim.canopen.testing import with_canopen
    from firmware_sim.testing import EmbeddedRig
    from protocol.bench_file import load_bench

    target, steps = 0.004, 700
    native = EmbeddedRig(with_canopen(load_bench(ROOT / "benches" / "yang-sma.toml"), {},
                                      plant={"solver": "standin"}), seed=0)
    try:
        native.start()
        native.command("motor", 0, mode=1, seq=1, position_setpoint=target)
        motor = native.sim.devices["rod11"]
        path_native = []
        for _ in range(steps):
            native.run(0.001)
            path_native.append(motor.x)
    finally:
        native.close()
    rig = make_rig(yang_canopen(cells=False))
    rig.run(0.1)
    drive = rig.add_node(1, EDS402)
    fw = rig.sim.devices["rod11"]
    drive.sdo[0x6060].raw = 1
    drive.sdo[0x6081].raw = round(fw.power_on_config["max_velocity"] * COUNTS_PER_M)
    drive.sdo[0x6083].raw = round(fw.physics_model.acceleration_m_s2 * COUNTS_PER_M)
    enable(drive)
    drive.sdo[0x607A].raw = round(target * COUNTS_PER_M)
    drive.sdo[0x6040].raw = 0x1F
    path_drive = []
    for _ in range(steps):
        rig.run(0.001)
        path_drive.append(fw.x)
    # the two commands reach their firmware one substep apart (COMMAND at the drain, SDO inside its wait)
    best = min(max(abs(a - b) for a, b in zip(path_native[shift:], path_drive)) for shift in (0, 1, 2))
    assert best < 5e-7, best                      # m; what remains is the plant's 5 ms solve grid phase
    assert abs(path_drive[-1] - target) < 5e-6


def test_a_stalled_motor_at_its_current_limit_faults_with_emcy_2310(make_rig):
    rig = make_rig(yang_canopen(cells=False, robot=False))
    rig.run(0.1)
    drive = rig.add_node(3, EDS402)
    fw = rig.sim.devices["rod13"]
    fw.external_force_n = -400.0                        # a load the RE25 cannot lift through the screw
    drive.sdo[0x6065].raw = 0xFFFFFFFF                  # following error monitoring off (it would trip first)
    drive.sdo[0x6060].raw = 1
    enable(drive)
    drive.sdo[0x607A].raw = round(0.005 * COUNTS_PER_M)
    drive.sdo[0x6040].raw = 0x1F
    drive.sdo[0x6040].raw = 0x0F
    start = rig.t
    rig.run(0.8)
    assert emcy_codes(rig, 3) == [] and fw.saturated, "at the limit, not yet tripped"
    rig.run(0.4)
    (t_emcy, code, register), = emcy_codes(rig, 3)
    assert code == 0x2310 and register & 0x02, "over-current, error register current bit"
    assert 0.95 < t_emcy - start < 1.05
    assert state_of(drive.sdo[0x6041].raw) == "FAULT" and abs(fw.measured_current()) < 1e-6
