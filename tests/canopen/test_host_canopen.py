"""The host's CANopen side against a scripted CANopen peer (canopen.LocalNode, independent PDO/402 code)
on a python-can virtual bus, on the simulated clock."""
from __future__ import annotations

import itertools

import can
import pytest
from benchfiles import MODULE_EDS, drive, loadcell, regulator, write
from canopen.sdo.exceptions import SdoAbortedError
from canopen_peer import Peer

from host.devices import CommandError
from host.node import HostNode
from protocol.bench_file import load_bench
from protocol.canopen_arming import writes_for_node
from protocol.clock import SimClock
from protocol.transport import BusConfig, open_bus

_names = itertools.count()


class Rig:
    def __init__(self, tmp_path, *parts, peer_hook=None):
        self.bench = load_bench(write(tmp_path, *parts))
        self.cfg = BusConfig("virtual", f"co-host-{next(_names)}-{id(self)}")
        self.clock = SimClock()
        self.pbus, self.hbus = open_bus(self.cfg), open_bus(self.cfg)
        self.peer = Peer(self.bench, self.pbus)
        if peer_hook:
            peer_hook(self.peer)
        self.node = HostNode(self.bench, self.hbus, self.clock, None, tick=self.peer.step_until)
        self.events = []

    def spin(self, t):
        self.node.spin_until(t)
        self.events += self.node.take_events()

    def arm(self):
        self.spin(0.5)
        self.node.nmt("START")
        self.spin(0.7)

    def frames(self, cob, since=0.0):
        return [m for m in self.peer.received if m.arbitration_id == cob and m.timestamp >= since]

    def close(self):
        self.pbus.shutdown()
        self.hbus.shutdown()


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path, drive(), loadcell(), regulator())
    yield r
    r.close()


def test_arming_writes_every_configuration_object_by_sdo_in_order(rig):
    rig.spin(0.5)
    assert {n: p.state for n, p in rig.node.proxies.items()} == {"rod11": "PREOP", "lc11": "PREOP", "reg": "PREOP"}
    for nid, entries in ((1, [rig.bench.device("rod11")]), (7, [rig.bench.device("lc11"), rig.bench.device("reg")])):
        writes = writes_for_node(entries, rig.bench, rig.node.spec)
        dev = rig.peer.devices[nid]
        assert [(i, s) for i, s, _ in dev.writes] == [(w.index, w.subindex) for w in writes]
        final = {(w.index, w.subindex): w.value for w in writes}
        for (index, sub), value in final.items():
            assert dev.get(index, sub) == value, f"node {nid} 0x{index:04X}:{sub}"
    drive_od = rig.peer.devices[1]
    assert drive_od.get(0x6060, 0) == 8 and drive_od.get(0x1016, 1) == 127 << 16 | 250
    assert drive_od.get(0x607D, 2) == round(0.05 * 2048000.0) and drive_od.get(0x1800, 2) == 1   # TPDO1 on SYNC
    assert rig.node.malformed == 0 and rig.node.foreign == 0


def test_start_walks_the_402_machine_one_transition_per_cycle_with_sync_every_cycle(rig):
    rig.spin(0.5)
    t_start = rig.clock.now()
    rig.node.nmt("START")
    rig.spin(1.0)
    assert rig.node.proxies["rod11"].state == "OPERATIONAL"
    cws = [(m.timestamp, int.from_bytes(m.data[:2], "little")) for m in rig.frames(0x201, t_start)]
    firsts = {}
    for t, cw in cws:
        firsts.setdefault(cw, t)
    assert [cw for cw in firsts][:3] == [0x06, 0x07, 0x0F]       # shutdown, switch on, enable operation
    assert firsts[0x07] - firsts[0x06] >= 0.0099 and firsts[0x0F] - firsts[0x07] >= 0.0099
    syncs = rig.frames(0x080, 0.6)
    assert 39 <= len(syncs) <= 41                                    # one per 10 ms control cycle
    assert all(len(m.data) == 0 for m in syncs)
    beats = rig.frames(0x77F, 0.6)
    assert 19 <= len(beats) <= 21 and {bytes(m.data) for m in beats} == {b"\x7f"}   # host IDLE: pre-operational


def test_motion_in_si_units_and_limits_refused_before_sending(rig):
    rig.arm()
    rod = rig.node.proxies["rod11"]
    rod.move_to(0.01)
    rig.spin(0.75)
    assert rig.peer.devices[1].position == round(0.01 * 2048000.0)
    assert rod.position == pytest.approx(0.01, abs=1e-9) and rod.status2["enabled"] == 1
    with pytest.raises(CommandError, match="position_setpoint 0.2 m outside"):
        rod.move_to(0.2)
    with pytest.raises(CommandError, match="no current set-point"):
        rod.set_current(0.5)
    rig.spin(0.8)
    assert rig.peer.devices[1].position == round(0.01 * 2048000.0)      # nothing of the refused commands arrived
    rod.set_velocity(0.005)                                             # csp: target moves 50 um per cycle
    rig.spin(1.0)
    assert rod.position == pytest.approx(0.01 + 0.005 * 0.2, abs=2 * 0.005 * 0.01)
    rod.safe()
    rig.spin(1.05)
    assert rod.state_402 == "QUICK STOP ACTIVE" and rod.state == "STOPPED"


def test_module_channels_scale_tare_and_regulator_limits(rig):
    rig.arm()
    module = rig.peer.devices[7]
    module.set_input(1, 1000)
    module.set_input(5, 1820)
    rig.spin(0.8)
    cell, reg = rig.node.proxies["lc11"], rig.node.proxies["reg"]
    assert cell.force_n == pytest.approx(3.0) and cell.status["raw_counts"] == 1000
    assert reg.pressure_pa == pytest.approx(1820 * 27.466)
    cell.tare(4)
    rig.spin(0.85)
    assert cell.force_n == pytest.approx(0.0) and cell.status["tared"] == 1
    reg.set_pressure(50000.0)
    rig.spin(0.9)
    assert module.outputs[1] == round(50000.0 / 27.466)
    with pytest.raises(CommandError, match="outside"):
        reg.set_pressure(200000.0)                                  # over max_pressure 150 kPa
    rig.spin(0.95)
    assert module.outputs[1] == round(50000.0 / 27.466)
    reg.vent()
    rig.spin(1.0)
    assert module.outputs[1] == 0 and reg.status["venting"] == 1


def test_following_error_emcy_is_the_spec_fault_and_the_drive_state_fault(rig):
    rig.arm()
    rig.events.clear()
    rig.peer.devices[1].fault(0x8611)
    rig.spin(0.8)
    emcy = [e for e in rig.events if e.kind == "emcy"]
    assert emcy and emcy[0].device == "rod11" and emcy[0].detail["fault"] == "FOLLOWING_ERROR"
    assert emcy[0].detail["latching"] and emcy[0].detail["emcy_code"] == "0x8611"
    change = [e for e in rig.events if e.kind == "state_change" and e.device == "rod11"]
    assert change[-1].detail["to"] == "FAULT" and change[-1].detail["fault"] == "FOLLOWING_ERROR"
    rig.node.nmt("CLEAR_FAULT", "motor")
    rig.node.nmt("START")
    rig.spin(1.2)
    assert rig.node.proxies["rod11"].state == "OPERATIONAL"


def test_sdo_abort_names_the_object_and_faults_the_device(tmp_path):
    def refuse_mode(peer):
        def cb(index, subindex, od, data):
            if index == 0x6060:
                raise SdoAbortedError(0x06090030)
        peer.devices[1].node.add_write_callback(cb)

    r = Rig(tmp_path, drive(), peer_hook=refuse_mode)
    try:
        r.spin(0.5)
        p = r.node.proxies["rod11"]
        assert p.state == "FAULT" and p.fault == "CONFIG_REJECTED"
        err = next(e for e in r.events if e.kind == "sdo_error")
        assert err.detail["object"] == "0x6060:0"
        assert "0x06090030, Value range of parameter exceeded" in err.detail["error"]
        # nothing after the refused object was written
        assert (0x6065, 0) not in [(i, s) for i, s, _ in r.peer.devices[1].writes]
    finally:
        r.close()


def test_lost_sdo_frames_are_retried(tmp_path):
    def lossy(peer):
        net = peer.network
        real = net.notify
        counter = itertools.count()

        def notify(can_id, data, ts):
            if can_id == 0x601 and next(counter) % 4 == 1:
                return                                  # every 4th request lost on the way
            real(can_id, data, ts)
        net.notify = notify

    r = Rig(tmp_path, drive(), peer_hook=lossy)
    try:
        r.spin(3.5)
        done = [e for e in r.events if e.kind == "canopen_configured"]
        assert r.node.proxies["rod11"].state == "PREOP" and done and done[0].detail["sdo_retries"] >= 5
    finally:
        r.close()


def test_error_frames_are_bus_events_and_bus_off_is_named(rig):
    rig.spin(0.2)
    rogue = open_bus(rig.cfg)
    try:
        rogue.send(can.Message(arbitration_id=0x004, data=bytes([0, 0x20, 0, 0, 0, 0, 0, 0]), is_error_frame=True))
        rig.spin(0.25)
        rogue.send(can.Message(arbitration_id=0x040, data=bytes(8), is_error_frame=True))
        rig.spin(0.3)
    finally:
        rogue.shutdown()
    kinds = [(e.kind, e.detail.get("bus_state")) for e in rig.events if e.kind in ("bus_error", "bus_off")]
    assert kinds == [("bus_error", "PASSIVE"), ("bus_off", "ERROR")]
    assert rig.node.malformed == 0 and rig.node.error_frames == 2


def test_a_silent_node_is_found_by_nmt_reset_communication(tmp_path):
    def silent(peer):
        peer.devices[1].silent = True         # booted earlier, heartbeat producer off (EPOS4 factory default)

    r = Rig(tmp_path, drive(), peer_hook=silent)
    try:
        r.spin(0.45)
        assert r.node.proxies["rod11"].state is None and r.peer.devices[1].resets == 0
        r.spin(1.0)
        resets = [m for m in r.peer.received if m.arbitration_id == 0 and bytes(m.data) == bytes([0x82, 1])]
        assert len(resets) == 1 and 0.5 <= resets[0].timestamp <= 0.51
        assert r.node.proxies["rod11"].state == "PREOP" and r.peer.devices[1].get(0x1017, 0) == 100
    finally:
        r.close()


def test_profile_position_takes_a_target_on_the_new_set_point_edge(tmp_path):
    r = Rig(tmp_path, drive(mode="pp"))
    try:
        r.arm()
        dev = r.peer.devices[1]
        assert dev.get(0x6060, 0) == 1 and dev.get(0x1800, 2) == 255 and dev.get(0x1800, 5) == 10  # event, 10 ms
        rod = r.node.proxies["rod11"]
        assert rod.state == "OPERATIONAL"
        t0 = r.clock.now()
        rod.move_to(-0.02)
        r.spin(t0 + 0.1)
        assert dev.position == round(-0.02 * 2048000.0) and rod.position == pytest.approx(-0.02)
        cws = [int.from_bytes(m.data[:2], "little") for m in r.frames(0x201, t0)]
        edge = cws.index(0x3F)                                         # enable + bit 5 + bit 4 (new set-point)
        assert cws[edge + 1] == 0x2F and all(c & 0x10 == 0 for c in cws[edge + 1:])   # bit 4 raised once
        with pytest.raises(CommandError, match="needs mode"):
            rod.set_velocity(0.001)
        rod.set_velocity(0.0)                                          # hold is accepted
    finally:
        r.close()


SMA_AND_DAQ = f"""
[[devices]]
name = "sma1"
class = "sma"
role = "sma:1"
driver = "cia401"
[devices.params]
max_current = 2.5
[devices.canopen]
node_id = 8
eds = "{MODULE_EDS}"
channels = {{ output = 2, monitor = 6 }}
scale = {{ output = 0.001, monitor = 0.001 }}

[[devices]]
name = "daq"
class = "daq"
role = "daq"
driver = "cia401"
[devices.canopen]
node_id = 8
eds = "{MODULE_EDS}"
channels = {{ ai0 = 9, ao0 = 5 }}
scale = {{ ai0 = 0.00030518, ao0 = 0.00030518 }}
"""


def test_sma_driver_and_daq_channels_on_a_module(tmp_path):
    r = Rig(tmp_path, SMA_AND_DAQ)
    try:
        r.arm()
        module = r.peer.devices[8]
        sma, daq = r.node.proxies["sma1"], r.node.proxies["daq"]
        assert sma.state == daq.state == "OPERATIONAL"
        sma.set_current(1.25)
        daq.set_outputs([2.5])
        module.set_input(6, 1200)
        module.set_input(9, 16384)
        r.spin(0.8)
        assert module.outputs[2] == 1250 and module.outputs[5] == round(2.5 / 0.00030518)
        assert sma.current_a == pytest.approx(1.2) and sma.status["enabled"] == 1
        assert daq.analog_input(0) == pytest.approx(16384 * 0.00030518)
        with pytest.raises(CommandError, match="outside"):
            sma.set_current(3.0)                                  # above max_current 2.5 A
        with pytest.raises(CommandError, match="ao1 has no output channel"):
            daq.set_outputs([1.0, 1.0])
        r.spin(0.82)
        assert module.outputs[5] == round(2.5 / 0.00030518)      # nothing of the refused command was sent
        sma.off()
        r.spin(0.85)
        assert module.outputs[2] == 0
    finally:
        r.close()
