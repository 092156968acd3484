"""What ``vsbench stop`` puts on the wire, seen by an independent listener (plain python-can on the same virtual
bus, cantools on protocol/bench.dbc, CANopen frames by COB-ID), for a native bench and for its CANopen variant.

A run's host arms the bench's simulator (embedded, simulated clock), heats the SMA springs and moves the
motors, then falls silent (a hung host); ``operator_stop`` from a second host must send each actuator's safe
command exactly once -- SMA current off, native motor velocity 0, CiA 402 drive quick stop, nothing to a DAQ
it never commanded -- then NMT STOP (HOST_NMT and CiA 301) and nothing else (no heartbeat, SYNC or SDO), and
every device must answer STOPPED.  The expected frames are read from the bench TOML by the test itself.

The view watching a bus (``host.view.watch.BusWatcher``) is the same second host: on its own segment of the
virtual bus, bridged by plain python-can, it must send nothing while it watches and, on STOP, these frames.
"""
from __future__ import annotations

import dataclasses
import struct
import tomllib
import uuid
from collections import Counter
from pathlib import Path

import can
import cantools
import pytest

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "protocol" / "bench.dbc"
CANOPEN_NMT, CANOPEN_SYNC = 0x000, 0x080
MOTOR_VELOCITY_MODE = 2              # bench.dbc VAL_ ... mode 2 "VELOCITY"
CIA301_STOP, NMT_STATE_STOPPED = 0x02, 0x04


def expected_safe_frames(bench_toml: Path) -> set:
    """(what, node) of every safe command a host that commanded nothing but SMA currents and motor velocities
    must send, from the bench file alone."""
    out = set()
    for d in tomllib.loads(bench_toml.read_text())["devices"]:
        driver = d.get("driver", "vsbench")
        if driver == "cia402":
            out.add(("quick_stop", d["canopen"]["node_id"]))
        elif driver == "vsbench" and d["class"] == "sma":
            out.add(("sma_off", d["node"]))
        elif driver == "vsbench" and d["class"] == "motor":
            out.add(("motor_velocity_0", d["node"]))
    return out


def canopen_node_ids(bench_toml: Path) -> set[int]:
    return {d["canopen"]["node_id"] for d in tomllib.loads(bench_toml.read_text())["devices"] if "canopen" in d}


def classify_host_frame(db, msg, canopen_nodes: set[int]) -> tuple | None:
    """A host-sent frame as (what, node or detail); None for a device's frame.  CANopen frames by COB-ID (the
    bench's CANopen nodes, NMT, SYNC, the host's CiA 301 heartbeat 0x77F), the rest by bench.dbc."""
    cob = msg.arbitration_id
    if canopen_nodes:
        if cob == CANOPEN_NMT:
            return ("canopen_nmt", tuple(msg.data))
        if cob == CANOPEN_SYNC:
            return ("sync", None)
        if cob - 0x200 in canopen_nodes:            # RPDO1: controlword, target
            cw = struct.unpack_from("<H", msg.data)[0]
            quick_stop = cw & 0x86 == 0x02            # CiA 402: quick stop command xxxx.x01x, bit 7 clear
            return ("quick_stop" if quick_stop else f"rpdo1 cw 0x{cw:04X}", cob - 0x200)
        if cob == 0x77F or any(cob - base in canopen_nodes for base in (0x300, 0x400, 0x500, 0x600)):
            return ("other canopen host frame", hex(cob))
    try:
        message = db.get_message_by_frame_id(cob)
    except KeyError:
        return None
    if "HOST" not in (message.senders or []):
        return None
    s = db.decode_message(cob, msg.data, decode_choices=False)
    if message.name == "HOST_NMT":
        return ("host_nmt", (int(s["command"]), int(s["target_class"]), int(s["target_node"])))
    if message.name.startswith("HOST_"):
        return (message.name, None)
    node = int("".join(ch for ch in message.name.split("_")[0] if ch.isdigit()))
    command = message.name.endswith("_COMMAND")
    if command and message.name.startswith("SMA") and s["current_setpoint"] == 0 and s["enable"] == 0:
        return ("sma_off", node)
    velocity_0 = command and s.get("mode") == MOTOR_VELOCITY_MODE and s.get("velocity_setpoint") == 0
    if velocity_0 and message.name.startswith("MOTOR"):
        return ("motor_velocity_0", node)
    return (message.name, tuple(sorted(s.items())))


def device_stopped(db, msg, canopen_nodes: set[int]) -> tuple | None:
    """(device id, True when its heartbeat reads STOPPED) of a device heartbeat, native or CiA 301."""
    cob = msg.arbitration_id
    if cob - 0x700 in canopen_nodes:
        return (hex(cob), msg.data[0] & 0x7F == NMT_STATE_STOPPED)
    try:
        message = db.get_message_by_frame_id(cob)
    except KeyError:
        return None
    if not message.name.endswith("_HEARTBEAT") or message.name.startswith("HOST"):
        return None
    return (message.name, str(db.decode_message(cob, msg.data, decode_choices=True)["state"]) == "STOPPED")


def drain(bus) -> list:
    out = []
    while (msg := bus.recv(timeout=0.0)) is not None:
        out.append(msg)
    return out


BENCHES = ["yang-sma.toml", "yang-sma-canopen.toml"]
SAFE_KINDS = ("sma_off", "motor_velocity_0", "quick_stop")


def standin_bench(path: Path):
    from protocol.bench_file import load_bench

    bench = load_bench(path)
    return dataclasses.replace(bench, plant={**bench.plant, "solver": "standin"})


@pytest.fixture(scope="module", params=BENCHES)
def stopped(request):
    """The stop of a bench whose run host armed it, heated the SMA springs, moved the motors and hung."""
    from firmware_sim.simulator import Simulator
    from host.cli.cmd_stop import operator_stop
    from host.node import HostNode
    from protocol.clock import SimClock
    from protocol.transport import BusConfig, open_bus

    path = ROOT / "benches" / request.param
    bench = standin_bench(path)
    channel = f"stop-frames-{uuid.uuid4().hex[:10]}"
    cfg = BusConfig("virtual", channel)
    sim_bus, run_bus, stop_bus = open_bus(cfg), open_bus(cfg), open_bus(cfg)
    ear = can.Bus(interface="virtual", channel=channel)
    clock = SimClock()
    try:
        sim = Simulator(bench, sim_bus, clock, seed=0)
        host = HostNode(bench, run_bus, clock, tick=sim.step_until)
        actuators = [p for p in host.proxies.values() if p.actuator]
        assert host.wait_for(lambda: all(p.state == "PREOP" for p in host.proxies.values()), 5.0)
        host.nmt("START")
        assert host.wait_for(lambda: all(p.state == "OPERATIONAL" for p in host.proxies.values()), 5.0)
        for p in actuators:
            if p.device_class == "sma":
                p.set_current(1.0)
            elif p.device_class == "motor":
                p.set_velocity(0.002)
        host.spin_until(clock.now() + 0.2)
        assert any(p.status.get("current", 0) > 0.5 for p in actuators if p.device_class == "sma")
        drain(ear)             # the run host falls silent here: every host frame from now on is the stop's

        result = operator_stop(bench, stop_bus, clock, discover_s=0.05, timeout_s=1.0, tick=sim.step_until)
        heard = drain(ear)
    finally:
        for bus in (sim_bus, run_bus, stop_bus, ear):
            bus.shutdown()
    db = cantools.database.load_file(str(DBC))
    nodes = canopen_node_ids(path)
    sent = [f for f in (classify_host_frame(db, m, nodes) for m in heard) if f is not None]
    first_nmt = next(i for i, f in enumerate(sent) if f[0] in ("host_nmt", "canopen_nmt"))
    return {"name": request.param, "path": path, "bench": bench, "result": result, "heard": heard, "db": db,
            "nodes": nodes, "safe": sent[:first_nmt], "after": sent[first_nmt:]}


def test_stop_sends_each_actuators_safe_frame_then_nmt_stop(stopped):
    path, bench, result, heard, db, nodes = (stopped[k] for k in ("path", "bench", "result", "heard", "db", "nodes"))
    safe, after = stopped["safe"], stopped["after"]
    assert sorted(safe) == sorted(expected_safe_frames(path))        # each actuator's safe frame, exactly once
    nmt_stop = {("host_nmt", (2, 0, 255))}                            # STOP, every class, every node
    if nodes:
        nmt_stop.add(("canopen_nmt", (CIA301_STOP, 0)))
    assert set(after) == nmt_stop and len(after) >= len(nmt_stop)    # then NMT STOP only: no SYNC, SDO, heartbeat
    assert result.missing == {} and result.safe_errors == {}
    assert len(result.confirmed) == sum(1 for d in bench.devices if d.on_bus)
    first = next(i for i, m in enumerate(heard) if classify_host_frame(db, m, nodes) in nmt_stop)
    latest = dict(b for b in (device_stopped(db, m, nodes) for m in heard[first:]) if b is not None)
    node_ids = {(d.device_class, d.node) if d.canopen is None else d.canopen.node_id for d in bench.devices
                if d.on_bus}
    assert len(latest) == len(node_ids) and all(latest.values()), latest   # each device's last heartbeat: STOPPED


SEQUENCE = """[sequence]
name = "heat-then-stop"
bench = "unused.toml"
[[steps]]
type = "stiffen"
name = "heat"
method = "sma"
current_a = 1.0
settle_s = 30.0
"""


def test_the_stop_sends_the_safe_frames_a_runs_safe_stop_sends(stopped, tmp_path):
    """A run on the same bench (the runner, embedded) stopped by request mid-step: the safe commands in its
    frames.blf, sent at the instant of its HOST_NMT STOP before it, are the stop's, frame for frame."""
    from host.cli.cmd_run import open_embedded
    from host.node import HostNode
    from host.run import Runner, SimOperator
    from host.rundir import RunDir
    from host.sequence import load_sequence

    seq = tmp_path / "seq.toml"
    seq.write_text(SEQUENCE)
    sequence, _ = load_sequence(seq, bench_path=stopped["path"])
    bench = stopped["bench"]
    sim, sim_bus, host_bus, clock = open_embedded(bench, f"stop-run-{uuid.uuid4().hex[:8]}")
    rundir = RunDir(tmp_path / "run")
    node = HostNode(bench, host_bus, clock, rundir.frames, tick=sim.step_until)
    runner = Runner(bench, sequence, node, rundir, SimOperator(sim))
    runner.view = lambda r: r.request_stop("test") if r.armed and r.rel() > 1.0 else None
    try:
        result = runner.run()
    finally:
        node.close()
        sim_bus.shutdown()
    assert runner.armed and not result.ok and "test" in result.reason, result.reason
    frames = list(can.BLFReader(str(tmp_path / "run" / "frames.blf")))
    db, nodes = stopped["db"], stopped["nodes"]
    kinds = [classify_host_frame(db, m, nodes) for m in frames]
    at = next(i for i, k in enumerate(kinds) if k == ("host_nmt", (2, 0, 255)))
    t_stop = frames[at].timestamp
    run_safe = [k for m, k in zip(frames[:at], kinds[:at]) if m.timestamp == t_stop and k and k[0] in SAFE_KINDS]
    assert run_safe and sorted(run_safe) == sorted(stopped["safe"])


def test_the_stop_node_never_configures_a_canopen_node_even_after_its_boot_up():
    """Heartbeats of drive 1 -- operational, then a boot-up (a reboot mid-stop), then pre-operational -- make
    a run's host configure it by SDO; the stop's node sends nothing at all."""
    from host.safe_stop import passive_node
    from protocol.clock import SimClock
    from protocol.transport import BusConfig, open_bus

    bench = standin_bench(ROOT / "benches" / "yang-sma-canopen.toml")
    cfg = BusConfig("virtual", f"stop-boot-{uuid.uuid4().hex[:10]}")
    device, stop_bus = open_bus(cfg), open_bus(cfg)
    ear = can.Bus(interface="virtual", channel=cfg.channel)
    clock = SimClock()
    try:
        node = passive_node(bench, stop_bus, clock)
        for state in (0x05, 0x00, 0x7F):
            device.send(can.Message(arbitration_id=0x701, data=bytes([state]), is_extended_id=False))
            clock.advance(0.1)
            node.poll()
        heard = drain(ear)
    finally:
        for bus in (device, stop_bus, ear):
            bus.shutdown()
    assert [m.arbitration_id for m in heard] == [0x701, 0x701, 0x701]      # the device's frames only
    assert node.proxies["rod11"].state == "BOOT"


class WatcherTap:
    """The view's own segment of the bus: a plain python-can bridge between the bench's virtual channel and the
    watcher's, forwarding every frame both ways; ``sent`` keeps each frame that came from the watcher's side,
    where only the watcher sends."""

    def __init__(self, bench_channel: str, watcher_channel: str) -> None:
        self.bench_side = can.Bus(interface="virtual", channel=bench_channel)
        self.watcher_side = can.Bus(interface="virtual", channel=watcher_channel)
        self.sent: list = []

    def pump(self) -> None:
        for msg in drain(self.bench_side):
            self.watcher_side.send(msg)
        for msg in drain(self.watcher_side):
            self.sent.append(msg)
            self.bench_side.send(msg)

    def close(self) -> None:
        self.bench_side.shutdown()
        self.watcher_side.shutdown()


def test_the_views_watcher_sends_nothing_then_its_stop_sends_the_stops_frames(stopped):
    """The view watching a bus (``BusWatcher``) sends not one frame: one watcher hears the bench boot and be
    armed by a run's host (CANopen: boot-up and pre-operational heartbeats, the host's SDO configuration), a
    second one joins it running (operational drives it never saw configured).  The second one's STOP then
    sends the frames ``vsbench stop`` sends (each actuator's safe frame once, then NMT STOP only) and every
    device confirms."""
    from firmware_sim.simulator import Simulator
    from host.node import HostNode
    from host.view.watch import BusWatcher
    from protocol.clock import SimClock
    from protocol.transport import BusConfig, open_bus

    path, bench, db, nodes = (stopped[k] for k in ("path", "bench", "db", "nodes"))
    bench_channel = f"watch-bench-{uuid.uuid4().hex[:10]}"
    sim_bus, run_bus = open_bus(BusConfig("virtual", bench_channel)), open_bus(BusConfig("virtual", bench_channel))
    clock = SimClock()
    taps: list[WatcherTap] = []
    watchers: list = []
    buses = [sim_bus, run_bus]

    def bench_tick(t: float) -> None:
        sim.step_until(t)
        for tap in taps:
            tap.pump()

    def run_tick(t: float) -> None:             # the run's host cycle: the bench, then the watchers, both ways
        bench_tick(t)
        for watcher in watchers:
            watcher.service()
        for tap in taps:
            tap.pump()

    def watch() -> tuple:
        channel = f"watch-view-{uuid.uuid4().hex[:10]}"
        taps.append(WatcherTap(bench_channel, channel))
        buses.append(open_bus(BusConfig("virtual", channel)))
        watchers.append(BusWatcher(bench, buses[-1], clock, shapes=False, tick=bench_tick))
        return watchers[-1], taps[-1]

    def heard_from(tap) -> Counter:
        return Counter(classify_host_frame(db, m, nodes) or hex(m.arbitration_id) for m in tap.sent)

    try:
        sim = Simulator(bench, sim_bus, clock, seed=0)
        early, early_tap = watch()
        host = HostNode(bench, run_bus, clock, tick=run_tick)
        assert host.wait_for(lambda: all(p.state == "PREOP" for p in host.proxies.values()), 5.0)
        host.nmt("START")
        assert host.wait_for(lambda: all(p.state == "OPERATIONAL" for p in host.proxies.values()), 5.0)
        late, late_tap = watch()
        for p in host.proxies.values():
            if p.device_class == "sma":
                p.set_current(1.0)
            elif p.device_class == "motor" and p.actuator:
                p.set_velocity(0.002)
        host.spin_until(clock.now() + 0.5)
        for watcher, tap in ((early, early_tap), (late, late_tap)):
            assert tap.sent == [], heard_from(tap)
            watched = {p.name: p.state for p in watcher.node.proxies.values()}
            assert set(watched.values()) == {"OPERATIONAL"}, watched      # it did watch: every device as it is

        result = late.stop_now()                # the run's host falls silent: the bus is the view's
        bench_tick(clock.now())
    finally:
        for bus in buses:
            bus.shutdown()
        for tap in taps:
            tap.close()
    assert early_tap.sent == [], heard_from(early_tap)
    sent = [classify_host_frame(db, m, nodes) for m in late_tap.sent]
    assert None not in sent, sent
    first_nmt = next(i for i, f in enumerate(sent) if f[0] in ("host_nmt", "canopen_nmt"))
    safe, after = sent[:first_nmt], sent[first_nmt:]
    assert sorted(safe) == sorted(expected_safe_frames(path)) == sorted(stopped["safe"])
    assert set(after) == set(stopped["after"])                     # NMT STOP only: no SYNC, SDO, heartbeat
    assert result["ok"] and result["missing"] == [], result
    assert set(result["devices"]) == {d.name for d in bench.devices if d.on_bus}
    assert set(result["devices"].values()) == {"STOPPED"}, result
