"""Acceptance over a real bus: ``vsbench sim`` in its own process on udp_multicast (an ff11:: group and
port unique to each test), watched by a listener that is not vsbench code: a plain python-can bus and
cantools with ``protocol/bench.dbc`` (only the process launcher comes from firmware_sim.process)."""
from __future__ import annotations

import time
import tomllib
import uuid
from pathlib import Path

import can
import cantools
import pytest

from firmware_sim.process import SimProcess

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "protocol" / "bench.dbc"
BENCH = ROOT / "benches" / "yang-sma.toml"
DEVICES = tomllib.loads((ROOT / "protocol" / "devices.toml").read_text())
CLASS_IDS = {name: c["id"] for name, c in DEVICES["classes"].items()}
HEARTBEAT_FUNCTION = DEVICES["kinds"]["HEARTBEAT"]["function"]


def unique_group_and_port() -> tuple[str, int]:
    h = uuid.uuid4().hex
    return f"ff11::7673:{h[:4]}:{h[4:8]}", 40000 + int(h[8:12], 16) % 20000


def start_sim(group: str, port: int, duration: float, bench: Path = BENCH) -> SimProcess:
    """The simulator under test; real-time scheduling where permitted (else it warns and runs normally)."""
    return SimProcess(bench, ["--interface", "udp_multicast", "--channel", group, "--port", str(port)], seed=3,
                      duration_s=duration, extra=["--rt-priority", "10"], ready_timeout_s=30.0)


def bench_devices(bench: Path = BENCH) -> list[dict]:
    return tomllib.loads(bench.read_text())["devices"]


def heartbeat_id(dev: dict) -> int:
    return HEARTBEAT_FUNCTION << 7 | CLASS_IDS[dev["class"]] << 4 | dev["node"]


@pytest.mark.parametrize("bench_name", ["yang-sma", "sun-erem"])
def test_independent_listener_sees_every_heartbeat_at_its_period_and_decodes_every_frame(bench_name):
    bench = ROOT / "benches" / f"{bench_name}.toml"
    group, port = unique_group_and_port()
    db = cantools.database.load_file(str(DBC))
    listener = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1)
    sim = start_sim(group, port, duration=6.0, bench=bench)
    try:
        arrivals: dict[int, list[float]] = {}
        frames = undecodable = 0
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            msg = listener.recv(0.1)
            if msg is None:
                continue
            now = time.monotonic()
            frames += 1
            try:
                db.decode_message(msg.arbitration_id, msg.data)
            except Exception:
                undecodable += 1
            arrivals.setdefault(msg.arbitration_id, []).append(now)
    finally:
        sim.stop()
        listener.shutdown()
    assert frames > 300
    assert undecodable == 0
    for dev in bench_devices(bench):
        period = dev.get("heartbeat_period_s", DEVICES["classes"][dev["class"]]["heartbeat_period_s"])
        times = arrivals.get(heartbeat_id(dev), [])
        assert len(times) >= 10, f"{dev['name']}: only {len(times)} heartbeats"
        mean = (times[-1] - times[0]) / (len(times) - 1)
        gaps = sorted(b - a for a, b in zip(times, times[1:]))
        median = gaps[len(gaps) // 2]
        assert abs(mean - period) <= 0.1 * period, f"{dev['name']}: mean heartbeat period {mean:.4f} s vs {period}"
        assert abs(median - period) <= 0.1 * period, f"{dev['name']}: median period {median:.4f} s vs {period}"


def test_watchdog_stops_every_sma_and_motor_within_twice_the_timeout_latched_until_clear_fault():
    group, port = unique_group_and_port()
    db = cantools.database.load_file(str(DBC))
    bus = can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=1)
    sim = start_sim(group, port, duration=20.0)
    devices = bench_devices()
    smas = [d for d in devices if d["class"] == "sma"]
    motors = [d for d in devices if d["class"] == "motor"]
    timeout = max(d.get("watchdog_timeout_s", 0.1) for d in smas + motors)

    def send(name: str, **signals) -> None:
        m = db.get_message_by_name(name)
        bus.send(can.Message(arbitration_id=m.frame_id, data=m.encode(signals), is_extended_id=False))

    latest: dict[str, dict] = {}
    log: list[tuple[float, str, dict]] = []

    def pump(seconds: float, heartbeat: bool, counter=[0]) -> None:
        end = time.monotonic() + seconds
        next_hb = time.monotonic()
        while time.monotonic() < end:
            if heartbeat and time.monotonic() >= next_hb:
                send("HOST_HEARTBEAT", state=2, counter=counter[0] % 256)
                counter[0] += 1
                next_hb += 0.02
            msg = bus.recv(0.002)
            if msg is None:
                continue
            try:
                m = db.get_message_by_frame_id(msg.arbitration_id)
                sig = m.decode(msg.data, decode_choices=False)
            except Exception:
                continue
            latest[m.name] = sig
            log.append((time.monotonic(), m.name, sig))

    t_start = time.monotonic()
    try:
        pump(0.3, heartbeat=True)
        send("HOST_NMT", command=1, target_class=0, target_node=255)          # START all
        pump(0.2, heartbeat=True)
        for d in smas:
            send(f"SMA{d['node']}_COMMAND", current_setpoint=1.0, enable=1)
        # rods j = 1, 2, 3 of a module at (+v, +v, -2v): the paper's D-sum constraint holds while moving
        speed = {d["name"]: (0.003 if d["role"].endswith((":1", ":2")) else -0.006) for d in motors}
        for d in motors:
            send(f"MOTOR{d['node']}_COMMAND", mode=2, seq=1, velocity_setpoint=speed[d["name"]])
        pump(0.5, heartbeat=True)
        emcy = [(round(t - t_start, 3), n, s) for t, n, s in log if n.endswith("_EMCY")]
        for d in smas:
            assert latest[f"SMA{d['node']}_STATUS"]["current"] == pytest.approx(1.0, abs=0.01), (
                f"SMA{d['node']}: heartbeat {latest.get('SMA%d_HEARTBEAT' % d['node'])}, "
                f"EMCY {emcy[:6]}")
        for d in motors:
            v = latest[f"MOTOR{d['node']}_STATUS"]["velocity"]
            assert v == pytest.approx(speed[d["name"]], rel=0.2), d["name"]       # moving
        t_stop = time.monotonic()          # host heartbeat stops here (last one was sent just before)
        pump(2.0, heartbeat=False)
        deadline = t_stop + 2 * timeout
        for d in smas + motors:
            name = f"{'SMA' if d['class'] == 'sma' else 'MOTOR'}{d['node']}_STATUS"
            key = "current" if d["class"] == "sma" else "velocity"
            after = [(t, s[key]) for t, n, s in log if n == name and t > deadline]
            assert after, f"{name}: no status after the deadline"
            timeline = [(round(t - t_stop, 3), n, s.get("state"), s.get("fault_code")) for t, n, s in log
                        if t > t_stop - 0.05 and n.startswith(name.split("_")[0]) and not n.endswith("STATUS2")
                        and (n.endswith("HEARTBEAT") or n.endswith("EMCY"))]
            assert all(v == 0.0 for _, v in after), (
                f"{name}: {key} not zero within 2 x timeout: "
                f"{[(round(t - t_stop, 3), v) for t, v in after[:3]]}; {timeline[:6]}"
            )
            hb = latest[f"{'SMA' if d['class'] == 'sma' else 'MOTOR'}{d['node']}_HEARTBEAT"]
            assert hb["state"] == 3 and hb["fault_code"] == 1          # FAULT, WATCHDOG
        # latched: the host comes back and commands again -> still FAULT, still zero
        n0 = len(log)
        pump(0.2, heartbeat=True)
        for d in smas:
            send(f"SMA{d['node']}_COMMAND", current_setpoint=1.0, enable=1)
        pump(0.5, heartbeat=True)
        for t, n, s in log[n0:]:
            if n.startswith("SMA") and n.endswith("_STATUS"):
                assert s["current"] == 0.0
            if n.endswith("_HEARTBEAT") and (n.startswith("SMA") or n.startswith("MOTOR")):
                assert s["state"] == 3
        send("HOST_NMT", command=5, target_class=0, target_node=255)          # CLEAR_FAULT
        pump(0.4, heartbeat=True)
        for d in smas:
            assert latest[f"SMA{d['node']}_HEARTBEAT"]["state"] == 1            # PREOP
            assert latest[f"SMA{d['node']}_HEARTBEAT"]["fault_code"] == 0
    finally:
        sim.stop()
        bus.shutdown()
