"""Fuzzing: malformed frames at up to 5,000 frames/s into the host and into the firmware.

No crash, every bad frame counted (exactly, where nothing is lost on the way: the independent listener
counts what arrived), and no actuation caused by any of them.
"""
from __future__ import annotations

import re
import threading
import time
from collections import Counter

import numpy as np
import pytest

from hil.conftest import need_bench, need_runner, need_simulator
from hil.fuzz import MAX_RATE_HZ, BadFrameGenerator, send_paced
from hil.harness import FuzzProcess, SimProcess
from hil.spinner import NodeSpinner
from hil.test_harness import TINY_BENCH
from hil.udp_drops import process_socket_drops, socket_drops
from protocol.bench_file import parse_bench
from protocol.clock import RealClock, SimClock
from protocol.codec import get_codec
from protocol.errors import ProtocolError
from protocol.tomlfile import TomlFile
from protocol.trafficlog import FrameLog, read_log
from protocol.transport import BusConfig, open_bus

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

codec = get_codec()
FUZZ_FRAMES = 4000            # 0.8 s at 5,000 frames/s
FUZZ_BURST = 50


def test_every_generated_frame_is_undecodable_and_every_category_appears():
    gen = BadFrameGenerator(seed=11, targets=[("motor", 0), ("sma", 0), ("regulator", 3)])
    frames = gen.frames(3000)
    cats = Counter(c for c, _ in frames)
    assert set(cats) == {"unknown_id", "extended_id", "wrong_dlc", "extreme_value", "not_finite", "remote"}
    for cat, msg in frames:
        with pytest.raises(ProtocolError):
            codec.decode(msg)
    # most known-id frames aim at what would actuate: commands, config requests, NMT
    targeted = {codec.frame_id(c, k, n) for c, n in [("motor", 0), ("sma", 0), ("regulator", 3)]
                for k in ("COMMAND", "CONFIG_REQ")} | {0}
    known = [m for c, m in frames if c in ("wrong_dlc", "extreme_value", "remote")]
    assert sum(m.arbitration_id in targeted for m in known) > 0.6 * len(known)


def test_generator_is_deterministic_per_seed():
    a = [(c, m.arbitration_id, bytes(m.data)) for c, m in BadFrameGenerator(5).frames(200)]
    b = [(c, m.arbitration_id, bytes(m.data)) for c, m in BadFrameGenerator(5).frames(200)]
    c = [(c, m.arbitration_id, bytes(m.data)) for c, m in BadFrameGenerator(6).frames(200)]
    assert a == b and a != c


def test_pacing_is_bounded():
    with pytest.raises(ValueError, match="5000"):
        send_paced(None, [], rate_hz=MAX_RATE_HZ + 1)
    with pytest.raises(ValueError, match="udp_multicast drops"):
        send_paced(None, [], burst=300)

    class Sink:
        sent = 0

        def send(self, msg):
            self.sent += 1

    sink = Sink()
    frames = BadFrameGenerator(1).frames(1000)
    report = send_paced(sink, frames, rate_hz=1000, burst=10, max_duration_s=0.2)
    assert report.stopped_by_time and 150 <= report.sent <= 260 and sink.sent == report.sent
    assert report.rate_hz <= 1000 * 1.1


def tiny_bench():
    return parse_bench(TomlFile.parse(TINY_BENCH, "hil-tiny.toml"))


def test_host_node_counts_every_bad_frame_and_acts_on_none(udp_link, listener, tmp_path):
    """HostNode on udp_multicast; a fuzzer process sends 4,000 bad frames at 5,000 frames/s.  Accounting is
    exact: what the host counted plus what the kernel dropped for its socket is what was sent (same for the
    independent listener)."""
    from host.node import HostNode

    bench = tiny_bench()
    clock = RealClock()
    log = FrameLog(tmp_path / "frames.blf")
    host_bus = open_bus(udp_link.host_config())
    node = HostNode(bench, host_bus, clock, log=log)
    stop = threading.Event()
    crashed: list[BaseException] = []

    def spin():
        try:
            while not stop.is_set():
                node.spin_until(clock.now() + 0.01)
        except BaseException as exc:  # recorded: a crash fails the test below
            crashed.append(exc)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        fuzz = FuzzProcess(udp_link, count=FUZZ_FRAMES, rate_hz=MAX_RATE_HZ, burst=FUZZ_BURST, seed=2,
                           targets=[("motor", 0), ("sma", 0)])
        report = fuzz.result(30.0)
        listener.wait_quiet(0.3, 5.0)
        host_drops = socket_drops(host_bus)
        for _ in range(100):        # let the node drain what is still queued
            if node.malformed + (host_drops or 0) >= report["sent"]:
                break
            stop.wait(0.02)
    finally:
        stop.set()
        thread.join(5.0)
        log.close()
        host_drops = socket_drops(host_bus)
        node.close()
    assert not crashed, crashed
    assert report["sent"] == FUZZ_FRAMES and report["send_errors"] == 0
    assert report["rate_hz"] <= MAX_RATE_HZ * 1.05
    arrived = [r for r in listener.records() if not _decodes(r)]
    listener_drops = socket_drops(listener.bus)
    assert host_drops is not None and listener_drops is not None
    assert len(arrived) + listener_drops == report["sent"]
    # every bad frame was counted by the host or, having never reached it, by the kernel as a drop
    # (the kernel's count also holds any of the host's own echoed heartbeats it dropped)
    assert node.malformed <= report["sent"] <= node.malformed + host_drops, (node.malformed, host_drops)
    if host_drops == 0:
        assert node.malformed == report["sent"]
    assert host_drops <= 0.05 * report["sent"], f"the host's socket dropped {host_drops} frames (16 MiB buffer)"
    # nothing acted on: no proxy saw a status, heartbeat or EMCY; the host sent nothing but its heartbeat
    for proxy in node.proxies.values():
        assert proxy.state is None and proxy.status == {} and proxy.last_emcy is None
    host_frames = [r for r in listener.records() if r.name and r.name.startswith("HOST_") and _decodes(r)]
    assert host_frames and {r.name for r in host_frames} == {"HOST_HEARTBEAT"}
    logged = list(read_log(tmp_path / "frames.blf"))
    assert len(logged) == log.count >= node.malformed


def _decodes(record) -> bool:
    import can

    msg = can.Message(arbitration_id=record.arbitration_id, data=record.data, is_extended_id=record.is_extended,
                      dlc=record.dlc)
    try:
        codec.decode(msg)
    except ProtocolError:
        return False
    return True


def sim_bench_path(process: bool = True):
    need_simulator(process)
    return need_bench("yang-sma")


def test_firmware_in_process_counts_every_bad_frame_and_acts_on_none(virtual_channel):
    """The simulator's firmware, OPERATIONAL, on a virtual bus (simulated clock, host heartbeat kept up):
    4,000 bad frames interleaved with the heartbeat; every one counted, no device changes state or output."""
    path = sim_bench_path(process=False)
    from firmware_sim.simulator import Simulator
    from protocol.bench_file import load_bench

    bench = load_bench(path)
    clock = SimClock()
    sim_bus = open_bus(BusConfig("virtual", virtual_channel))
    host_bus = open_bus(BusConfig("virtual", virtual_channel))
    hb = [0]

    def heartbeat():
        host_bus.send(codec.encode("host", "HEARTBEAT", 0, state=2, counter=hb[0] & 0xFF))
        hb[0] += 1

    def advance(to_t: float, fuzz=()):
        """Step the simulator to ``to_t`` in host-heartbeat periods, sending ``fuzz`` spread over them."""
        fuzz = list(fuzz)
        steps = max(1, int(round((to_t - clock.now()) / bench.host_heartbeat_period_s)))
        per = -(-len(fuzz) // steps) if fuzz else 0
        for k in range(steps):
            heartbeat()
            for _, msg in fuzz[k * per:(k + 1) * per]:
                host_bus.send(msg)
            clock.advance(bench.host_heartbeat_period_s)
            sim.step_until(clock.now())

    try:
        sim = Simulator(bench, sim_bus, clock, seed=0)
        advance(0.2)
        host_bus.send(codec.encode("host", "NMT", 0, command=codec.spec.nmt_commands["START"], target_class=0,
                                   target_node=255))
        advance(0.4)
        assert {fw.state for fw in sim.devices.values()} == {codec.spec.states["OPERATIONAL"]}
        while host_bus.recv(0.0) is not None:
            pass
        before = {name: _outputs(fw) for name, fw in sim.devices.items()}
        tip_before = sim.plant.truth()["tip_position"].copy()
        frames = BadFrameGenerator(seed=3, targets=[(d.device_class, d.node) for d in bench.devices]).frames(
            FUZZ_FRAMES
        )
        advance(1.2, frames)          # 4,000 frames in 0.8 s of simulated time: 5,000 frames/s
        advance(1.4)
        assert sim.rx_malformed == len(frames), "a bad frame was not counted"
        addressed = sum(1 for _, m in frames if _device_address(m, bench) is not None)
        assert sum(fw.rx_errors for fw in sim.devices.values()) >= addressed
        after = {name: _outputs(fw) for name, fw in sim.devices.items()}
        assert after == before, "a bad frame changed a device's state or output"
        assert np.allclose(sim.plant.truth()["tip_position"], tip_before, atol=1e-9)
        # what the devices said meanwhile: only MALFORMED_FRAME emergencies, no other fault
        emcy = [codec.decode(m) for m in _drain(host_bus) if codec.knows(m.arbitration_id)
                and codec.decode(m).kind == "EMCY"]
        assert emcy and {codec.spec.fault_name(int(f.signals["fault_code"])) for f in emcy} == {"MALFORMED_FRAME"}
    finally:
        sim_bus.shutdown()
        host_bus.shutdown()


def _drain(bus) -> list:
    out = []
    while (msg := bus.recv(0.0)) is not None:
        out.append(msg)
    return out


def _outputs(fw) -> dict:
    """A firmware's state and fault, and an actuator's outputs (sensor readings are noisy by design)."""
    d = fw.describe()
    if not fw.is_actuator:
        return {"state": d["state"], "fault": d["fault"]}
    return {k: v for k, v in d.items() if k != "rx_errors"}


def _device_address(msg, bench):
    """The bench device a standard-id frame is addressed to, or None."""
    if msg.is_extended_id or msg.arbitration_id in codec.spec.host_ids.values():
        return None
    _, cid, node = codec.spec.split_id(msg.arbitration_id)
    for d in bench.devices:
        if codec.spec.classes[d.device_class].id == cid and d.node == node:
            return d.name
    return None


def test_firmware_process_counts_every_bad_frame_and_nothing_actuates(udp_link, listener, tmp_path):
    """`vsbench sim` on udp_multicast, every device OPERATIONAL under a live HostNode; a fuzzer process sends
    4,000 bad frames at 5,000 frames/s.  The simulator keeps running; it counts every frame that reached
    its socket (its stop line) and the kernel counts the rest (drops); no device changes state, no motor
    moves, no SMA current flows, as the independent listener sees it."""
    from hil.scenario import make_bench
    from host.node import HostNode
    from protocol.bench_file import load_bench

    src = sim_bench_path()
    # watchdog 2 s: the subject is fuzzing, not a host heartbeat thread starved of CPU on a loaded machine (the
    # host node here decodes the fuzzer's 5,000 frames/s too; one clean-clone run on a slow day faulted a
    # device at 0.5 s)
    path = make_bench(src, tmp_path, per_device={d.name: {"watchdog_timeout_s": 2.0} for d in load_bench(src).devices})
    bench = load_bench(path)
    with SimProcess(path, udp_link, seed=4) as sim:
        clock = RealClock()
        node = HostNode(bench, open_bus(udp_link.host_config()), clock)
        spinner = NodeSpinner(node)
        try:
            assert node.wait_for(lambda: all(p.state == "PREOP" for p in node.proxies.values()), 5.0)
            node.nmt("START")
            assert node.wait_for(lambda: all(p.state == "OPERATIONAL" for p in node.proxies.values()), 2.0)
            node.take_events()
            spinner.start()
            t_start = time.time()
            fuzz = FuzzProcess(udp_link, count=FUZZ_FRAMES, rate_hz=MAX_RATE_HZ, burst=FUZZ_BURST, seed=5,
                               targets=[(d.device_class, d.node) for d in bench.devices])
            report = fuzz.result(30.0)
            time.sleep(0.5)
            sim_drops = process_socket_drops(sim.pid)
            t_end = time.time()
        finally:
            spinner.stop()
            node.close()
        assert not spinner.crashed, spinner.crashed
        assert sim.alive(), sim.tail()
        events = node.take_events()
        rc = sim.stop()
    assert rc == 0, sim.tail()
    assert report["sent"] == FUZZ_FRAMES
    line = next(ln for ln in sim.lines() if "stopped after" in ln)
    malformed = int(re.search(r"(\d+) malformed received", line).group(1))
    assert sim_drops is not None
    # counted by the simulator or dropped by the kernel (whose count also holds the simulator's own echoes)
    assert malformed <= report["sent"] <= malformed + sim_drops, (malformed, sim_drops, line)
    if sim_drops == 0:
        assert malformed == report["sent"]
    mine = [r for r in listener.records() if t_start <= r.t <= t_end and _decodes(r)]
    heartbeats = [r for r in mine if r.name.endswith("_HEARTBEAT") and not r.name.startswith("HOST")]
    assert heartbeats
    emcy = [(r.name, r.signals) for r in mine if r.name.endswith("_EMCY")
            and r.signals.get("fault_code") != codec.spec.faults["MALFORMED_FRAME"].code]
    assert {r.signals["state"] for r in heartbeats} == {codec.spec.states["OPERATIONAL"]}, \
        f"a bad frame changed a device's state; emergencies other than MALFORMED_FRAME: {emcy}"
    assert sum(r.signals["rx_errors"] for r in heartbeats[-len(bench.devices):]) > 0
    for r in mine:
        if r.name.startswith("SMA") and r.name.endswith("_STATUS"):
            assert r.signals["current"] == 0.0, "SMA current flowed during fuzzing"
    by_motor: dict[str, list[float]] = {}
    for r in mine:
        if r.name.startswith("MOTOR") and r.name.endswith("_STATUS"):
            by_motor.setdefault(r.name, []).append(r.signals["position"])
    assert len(by_motor) == len(bench.of_class("motor"))
    for name, positions in by_motor.items():
        assert max(positions) - min(positions) < 1e-5, f"{name} moved during fuzzing"
    faults = {e.detail.get("fault") for e in events if e.kind == "emcy"}
    assert faults <= {"MALFORMED_FRAME"}, faults


def test_fuzz_during_a_real_run_is_counted_by_host_and_firmware_and_the_run_completes(udp_link, listener, tmp_path):
    """`vsbench run` against `vsbench sim`, both processes, while a third process sends 4,000 bad frames at
    5,000 frames/s aimed at every device's commands during the hold: the run completes; the host's
    summary (malformed_frames) and the simulator's stop line each count every bad frame that reached their
    socket (what the kernel dropped for it is the rest); no device left OPERATIONAL."""
    from hil.scenario import SEQUENCES, run_scenario
    from protocol.bench_file import load_bench

    path = sim_bench_path()
    need_runner()
    bench = load_bench(path)
    relaxed = {d.name: {"watchdog_timeout_s": 0.5} for d in bench.devices}

    def fuzz_in_the_hold(host, sim):
        on = None
        for _ in range(100):
            on = listener.wait_for(lambda r: r.name == "SMA0_STATUS" and r.signals["current"] > 0.5, 0.2)
            if on is not None or not host.alive():
                break
        if on is None:
            return None
        fuzz = FuzzProcess(udp_link, count=FUZZ_FRAMES, rate_hz=MAX_RATE_HZ, burst=FUZZ_BURST, seed=9,
                           targets=[(d.device_class, d.node) for d in bench.devices], start_delay_s=0.0)
        return fuzz.result(30.0)

    # the hold outlasts the fuzzer's own start-up (a Python process: 1-3 s on a loaded 2-core machine) and its
    # 0.8 s of sending, so that the host is there to count every frame
    hold = (SEQUENCES / "yang-sma-hold.toml").read_text()
    assert "duration_s = 2.0" in hold
    sequence = tmp_path / "yang-sma-fuzz-hold.toml"
    sequence.write_text(hold.replace("duration_s = 2.0", "duration_s = 6.0"))
    run = run_scenario(sequence, path, udp_link, tmp_path, per_device=relaxed, during=fuzz_in_the_hold)
    with run.unless_frames_were_dropped():
        report = run.extra["during"]
        assert report is not None, f"the host never reached the hold\n{run.describe()}"
        assert report["sent"] == FUZZ_FRAMES
        assert run.rc == 0, run.describe()
        host_counted = run.summary["malformed_frames"]
        assert host_counted <= report["sent"] <= host_counted + run.host_socket_drops, \
            (host_counted, run.host_socket_drops)
        sim_counted = run.sim_stats["malformed"]
        assert sim_counted <= report["sent"] <= sim_counted + run.sim_socket_drops, (sim_counted, run.sim_socket_drops)
        left = [e for e in run.events if e.get("type") == "state_change" and e.get("from") == "OPERATIONAL"
                and e.get("to") != "STOPPED"]
        assert not left, f"a device left OPERATIONAL under fuzzing: {left}"
        faults = {e.get("fault") for e in run.events if e.get("type") == "emcy"}
        assert faults <= {"MALFORMED_FRAME"}, faults
    print(f"fuzz during a run: {report['sent']} sent at {report['rate_hz']:.0f} frames/s; host counted "
          f"{host_counted} (its socket dropped {run.host_socket_drops}), simulator counted {sim_counted} "
          f"(its socket dropped {run.sim_socket_drops})")
