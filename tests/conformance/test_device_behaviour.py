"""One device-behaviour suite, two implementations: the Python simulator (``vsbench sim --interface slcan``
over a pty pair) and the C firmware (``vsbench firmware run``, its own pty), driven by hand from a plain
python-can slcan bus (tests/conformance/slcan_client.py: no vsbench code) with the same test code.

What the spec (protocol/devices.toml) requires and both must show: heartbeats at their configured periods,
the NMT state machine, the command watchdog dropping to the safe state within twice its timeout and
latching until CLEAR_FAULT, limit refusals by the named EMCY with nothing actuated, configuration round
trips with their result codes, and malformed or fuzzed frames counted (HEARTBEAT.rx_errors, the
MALFORMED_FRAME EMCY's detail) and never acted on.
"""
from __future__ import annotations

import itertools
import math
import random
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from slcan_client import SlcanClient

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]
BENCH = Path(__file__).with_name("conformance-bench.toml")
HEARTBEATS = {"SMA0": 0.1, "LOCK3": 0.05, "LOADCELL1": 0.2, "MOTOR2": 0.08}     # the bench's heartbeat periods
WATCHDOG_S = 0.2
STATES = {"BOOT": 0, "PREOP": 1, "OPERATIONAL": 2, "FAULT": 3, "STOPPED": 4}
FAULTS = {"WATCHDOG": 1, "OUT_OF_RANGE": 2, "WRONG_STATE": 3, "MALFORMED_FRAME": 9}
RESULTS = {"OK": 0, "UNKNOWN_PARAM": 1, "OUT_OF_RANGE": 2, "READ_ONLY": 3, "WRONG_STATE": 4, "UNKNOWN_OP": 5}
SMA_CLASS, LOCK_CLASS, LC_CLASS, MOTOR_CLASS = 5, 6, 3, 1


def _start_simulator():
    from protocol.pty_pair import PtyPair

    pair = PtyPair()
    proc = subprocess.Popen([sys.executable, "-m", "host.cli.main", "sim", "--bench", str(BENCH), "--interface",
                             "slcan", "--channel", pair.paths[0], "--duration", "600"], cwd=ROOT,
                            stderr=subprocess.PIPE, text=True)

    def ready() -> str:
        while "ready" not in (line := proc.stderr.readline()):
            assert proc.poll() is None, f"vsbench sim did not start: {line}"
        return pair.paths[1]

    return proc, ready, pair.close


def _start_firmware():
    proc = subprocess.Popen([sys.executable, "-m", "host.cli.main", "firmware", "run", "--bench", str(BENCH)],
                            cwd=ROOT, stdout=subprocess.PIPE, text=True)

    def ready() -> str:
        line = proc.stdout.readline().split()
        assert line[:1] == ["ready"] and line[2] == "on", f"vsbench firmware run did not start: {line}"
        return line[3]

    return proc, ready, lambda: None


@pytest.fixture(scope="module")
def lines():
    """Both implementations started at once (their start-ups overlap), each on its own serial line."""
    started = {"simulator": _start_simulator(), "firmware": _start_firmware()}
    try:
        yield {name: ready for name, (_, ready, _) in started.items()}
    finally:
        for proc, _, close in started.values():
            proc.terminate()
            proc.wait(10)
            close()


@pytest.fixture(scope="module", params=["simulator", "firmware"])
def board(request, lines):
    client = SlcanClient(lines[request.param]())
    try:
        assert client.wait_for(lambda r: r.name == "SMA0_HEARTBEAT", 5.0), f"{request.param}: no heartbeat"
        yield client
    finally:
        client.close()


def _reset(c: SlcanClient) -> float:
    """Every device rebooted to PREOP with a clean count; returns the time of the RESET."""
    c.heartbeat(False)
    t = c.nmt("RESET")
    for dev in HEARTBEATS:
        r = c.wait_for(lambda r, d=dev: r.name == f"{d}_HEARTBEAT" and r.signals["state"] == STATES["PREOP"],
                       2.0, since=t)
        assert r is not None, f"{dev}: not back in PREOP after RESET"
    return t


def _operational(c: SlcanClient) -> float:
    _reset(c)
    c.heartbeat(True)
    t = c.nmt("START")
    for dev in HEARTBEATS:
        assert c.wait_for(lambda r, d=dev: r.name == f"{d}_HEARTBEAT" and r.signals["state"] == STATES["OPERATIONAL"],
                          1.0, since=t), f"{dev}: not OPERATIONAL after START"
    return t


def _emcy(c: SlcanClient, dev: str, code: int, since: float, timeout_s: float = 1.0):
    return c.wait_for(lambda r: r.name == f"{dev}_EMCY" and r.signals["fault_code"] == code, timeout_s, since)


def test_nmt_walk_by_hand_one_node(board):
    c = board
    _reset(c)
    c.heartbeat(True)

    def state_of(dev, since):
        return c.wait_for(lambda r: r.name == f"{dev}_HEARTBEAT", 1.0, since=since).signals["state"]

    def expect(dev, state, since):
        r = c.wait_for(lambda r: r.name == f"{dev}_HEARTBEAT" and r.signals["state"] == STATES[state], 1.0, since)
        assert r is not None, f"{dev}: never {state} (now {state_of(dev, since)})"

    t = c.nmt("START", LOCK_CLASS, 3)
    expect("LOCK3", "OPERATIONAL", t)
    assert state_of("SMA0", time.time()) == STATES["PREOP"]        # addressed to the lock only
    t = c.nmt("STOP", LOCK_CLASS, 3)
    expect("LOCK3", "STOPPED", t)
    t = c.nmt("START", LOCK_CLASS, 255)                             # every lock node
    expect("LOCK3", "OPERATIONAL", t)
    t = c.nmt("PREOP", 0, 3)                                         # node 3 of every class
    expect("LOCK3", "PREOP", t)
    assert state_of("MOTOR2", time.time()) == STATES["PREOP"]
    t = c.nmt("RESET", LOCK_CLASS, 3)
    boot = c.wait_for(lambda r: r.name == "LOCK3_HEARTBEAT" and r.signals["state"] == STATES["BOOT"], 1.0, t)
    assert boot is not None and boot.signals["counter"] == 0
    expect("LOCK3", "PREOP", t)
    assert _emcy(c, "LOCK3", 10, t) is not None                      # REBOOTED, once after a reboot
    c.heartbeat(False)


def test_heartbeats_at_their_periods_within_10_percent(board):
    c = board
    t0 = time.time()
    time.sleep(1.3)
    for dev, period in HEARTBEATS.items():
        beats = [r for r in c.records(f"{dev}_HEARTBEAT", since=t0) if r.signals]
        assert len(beats) >= 1.1 / period, f"{dev}: {len(beats)} heartbeats in 1.3 s"
        counters = [b.signals["counter"] for b in beats]
        assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(counters)), f"{dev}: counter skips {counters}"
        # least-squares slope of receive time over beat number: one late delivery does not decide it
        n = len(beats)
        k_mean, t_mean = (n - 1) / 2, sum(b.t for b in beats) / n
        slope = sum((k - k_mean) * (b.t - t_mean) for k, b in enumerate(beats)) / sum(
            (k - k_mean) ** 2 for k in range(n)
        )
        assert slope == pytest.approx(period, rel=0.10), f"{dev}: period {slope:.4f} s, configured {period} s"


def test_watchdog_to_safe_state_within_twice_the_timeout_and_latched(board):
    c = board
    _operational(c)
    c.send("SMA0_COMMAND", current_setpoint=1.0, enable=1)
    assert c.wait_for(lambda r: r.name == "SMA0_STATUS" and r.signals["current"] > 0.9, 1.0), "SMA never drove 1 A"
    c.send("SMA0_COMMAND", current_setpoint=1.0, enable=1)
    c.heartbeat(False)
    last = max(c.last_beat_t, c.records("SMA0_STATUS")[-1].t - 0.03)
    emcy = _emcy(c, "SMA0", FAULTS["WATCHDOG"], last, 2.0)
    assert emcy is not None and emcy.signals["state"] == STATES["FAULT"]
    off = c.wait_for(lambda r: r.name == "SMA0_STATUS" and r.signals["current"] == 0.0, 2.0, since=last)
    assert off is not None and off.t - last <= 2 * WATCHDOG_S, f"0 A after {off and off.t - last:.3f} s"
    assert emcy.t - last <= 2 * WATCHDOG_S
    # latched: START does not leave FAULT, a command is refused, CLEAR_FAULT -> PREOP
    c.heartbeat(True)
    t = c.nmt("START")
    time.sleep(0.25)
    assert c.latest("SMA0_HEARTBEAT")["state"] == STATES["FAULT"]
    assert c.latest("SMA0_HEARTBEAT")["fault_code"] == FAULTS["WATCHDOG"]
    t = c.send("SMA0_COMMAND", current_setpoint=1.0, enable=1)
    assert _emcy(c, "SMA0", FAULTS["WRONG_STATE"], t) is not None
    assert all(r.signals["current"] == 0.0 for r in c.records("SMA0_STATUS", since=t + 0.01))
    t = c.nmt("CLEAR_FAULT", SMA_CLASS, 0)
    hb = c.wait_for(lambda r: r.name == "SMA0_HEARTBEAT" and r.signals["state"] == STATES["PREOP"], 1.0, t)
    assert hb is not None and hb.signals["fault_code"] == 0
    c.heartbeat(False)


def test_limits_refused_with_the_named_emcy_and_nothing_actuated(board):
    c = board
    _operational(c)
    t = c.send("SMA0_COMMAND", current_setpoint=3.0, enable=1)           # max_current 2.0 A on this bench
    e = _emcy(c, "SMA0", FAULTS["OUT_OF_RANGE"], t)
    assert e is not None and e.signals["detail"] == 16 and e.signals["value"] == pytest.approx(3.0)
    t = c.send("MOTOR2_COMMAND", mode=1, seq=7, position_setpoint=0.03)   # position_max 0.02 m
    e = _emcy(c, "MOTOR2", FAULTS["OUT_OF_RANGE"], t)
    assert e is not None and e.signals["detail"] == 19 and e.signals["value"] == pytest.approx(0.03)
    t = c.send("MOTOR2_COMMAND", mode=2, seq=8, velocity_setpoint=-0.01)  # max_velocity 0.004 m/s
    e = _emcy(c, "MOTOR2", FAULTS["OUT_OF_RANGE"], t)
    assert e is not None and e.signals["detail"] == 17 and e.signals["value"] == pytest.approx(-0.01)
    time.sleep(0.15)
    assert all(r.signals["current"] == 0.0 and r.signals["enabled"] == 0 for r in c.records("SMA0_STATUS", since=t))
    s2 = c.latest("MOTOR2_STATUS2")
    assert s2["mode"] == 0 and s2["seq"] == 0                            # nothing accepted
    assert c.latest("MOTOR2_STATUS")["position"] == 0.0
    # an accepted one moves the axis (the refusals above were not a dead axis)
    c.send("MOTOR2_COMMAND", mode=1, seq=9, position_setpoint=0.0005)
    r = c.wait_for(lambda r: r.name == "MOTOR2_STATUS" and abs(r.signals["position"] - 0.0005) < 1e-6, 2.0)
    assert r is not None and c.latest("MOTOR2_STATUS2")["seq"] == 9
    t = c.send("LOCK3_COMMAND", lock=1)                                   # 90 degrees at 10.47 rad/s: 0.15 s
    moving = c.wait_for(lambda r: r.name == "LOCK3_STATUS" and r.signals["moving"] == 1, 1.0, t)
    locked = c.wait_for(lambda r: r.name == "LOCK3_STATUS" and r.signals["locked"] == 1, 1.0, t)
    assert moving is not None and locked is not None and 0.08 < locked.t - t < 0.6
    assert locked.signals["commanded"] == 1 and locked.signals["position"] == pytest.approx(1.5708, abs=0.02)
    c.heartbeat(False)


def _config(c, dev, op, param, value=0.0, seq=1):
    t = c.send(f"{dev}_CONFIG_REQ", op=op, param=param, seq=seq, value=value)
    r = c.wait_for(lambda r: r.name == f"{dev}_CONFIG_RESP" and r.signals["seq"] == seq, 1.0, t)
    assert r is not None, f"{dev}: no CONFIG_RESP to op {op} param {param}"
    return r.signals["result"], r.signals["value"]


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_configuration_round_trips_and_result_codes(board):
    c = board
    _reset(c)
    READ, WRITE, TARE, CALIBRATE, RESTORE = 0, 1, 2, 3, 4
    assert _config(c, "SMA0", READ, 16, seq=1) == (RESULTS["OK"], _f32(2.0))          # the bench's power-on value
    assert _config(c, "SMA0", WRITE, 16, 1.25, seq=2) == (RESULTS["OK"], 1.25)
    assert _config(c, "SMA0", READ, 16, seq=3) == (RESULTS["OK"], 1.25)
    assert _config(c, "SMA0", WRITE, 16, 7.0, seq=4) == (RESULTS["OUT_OF_RANGE"], 1.25)   # range [0, 5] A
    assert _config(c, "SMA0", READ, 99, seq=5)[0] == RESULTS["UNKNOWN_PARAM"]
    assert _config(c, "SMA0", CALIBRATE, 16, 1.0, seq=6)[0] == RESULTS["UNKNOWN_OP"]
    assert _config(c, "MOTOR2", WRITE, 21, 0.002, seq=7) == (RESULTS["READ_ONLY"], _f32(0.008))   # lead from the model
    assert _config(c, "MOTOR2", WRITE, 18, 0.03, seq=8) == (RESULTS["OUT_OF_RANGE"], _f32(-0.005))  # min above max
    assert _config(c, "MOTOR2", WRITE, 2, 0.0005, seq=9) == (RESULTS["OUT_OF_RANGE"], _f32(0.05))    # status >= 1 ms
    result, offset = _config(c, "LOADCELL1", TARE, 17, seq=10)              # the reading now becomes zero
    assert result == RESULTS["OK"] and offset != 0.0
    assert _config(c, "LOADCELL1", READ, 17, seq=11) == (RESULTS["OK"], offset)
    status = c.latest("LOADCELL1_STATUS")
    assert status["tared"] == 1 and abs(status["force"]) < 0.002             # noise ~50 uN
    # a new heartbeat period is in force at once
    assert _config(c, "LOCK3", WRITE, 1, 0.1, seq=12) == (RESULTS["OK"], _f32(0.1))
    t = time.time()
    time.sleep(0.6)
    beats = c.records("LOCK3_HEARTBEAT", since=t + 0.15)
    assert (beats[-1].t - beats[0].t) / (len(beats) - 1) == pytest.approx(0.1, rel=0.15)
    # OPERATIONAL: a write is refused, a read answers
    c.heartbeat(True)
    t = c.nmt("START", SMA_CLASS, 0)
    assert c.wait_for(lambda r: r.name == "SMA0_HEARTBEAT" and r.signals["state"] == STATES["OPERATIONAL"], 1.0, t)
    assert _config(c, "SMA0", WRITE, 16, 1.5, seq=13) == (RESULTS["WRONG_STATE"], 1.25)
    assert _config(c, "SMA0", RESTORE, 0, seq=14)[0] == RESULTS["WRONG_STATE"]
    c.nmt("STOP", SMA_CLASS, 0)
    assert c.wait_for(lambda r: r.name == "SMA0_HEARTBEAT" and r.signals["state"] == STATES["STOPPED"], 1.0)
    assert _config(c, "SMA0", RESTORE, 0, seq=15)[0] == RESULTS["OK"]
    assert _config(c, "SMA0", READ, 16, seq=16) == (RESULTS["OK"], 2.5)     # devices.toml default, not the bench's
    c.heartbeat(False)


def _bad_frames(rng: random.Random) -> list[tuple]:
    """(frame_id, data, extended, remote) frames addressed to SMA0 that no decoder may accept."""
    frames = [
        (0x0D0, bytes(3), False, False),                        # COMMAND, 3 bytes (DLC 4)
        (0x0D0, struct.pack("<HBB", 60000, 1, 0), False, False),  # current_setpoint 6.0 A: outside the DBC's [0, 5]
        (0x250, struct.pack("<BBBBf", 1, 16, 1, 0, math.inf), False, False),   # CONFIG_REQ value +inf
        (0x350, bytes(8), False, False),                        # function 6: no such kind
        (0x0D0, b"", False, True),                              # remote frame
        (0x0D0, struct.pack("<HBB", 1000, 1, 0), True, False),    # extended identifier
        (0x250, struct.pack("<BBBBf", 0, 16, 1, 0, math.nan), False, False),   # CONFIG_REQ value NaN
        (0x250, struct.pack("<BBBBf", 7, 16, 1, 0, 1.0), False, False),        # CONFIG_REQ op 7
        (0x150, bytes(5), False, False),                        # STATUS with the wrong length
    ]
    for _ in range(300):
        kind = rng.randrange(4)
        if kind == 0:   # COMMAND of a wrong length, random bytes
            n = rng.choice([0, 1, 2, 3, 5, 6, 7, 8])
            frames.append((0x0D0, rng.randbytes(n), False, False))
        elif kind == 1:   # CONFIG_REQ of a wrong length
            frames.append((0x250, rng.randbytes(rng.randrange(8)), False, False))
        elif kind == 2:   # an unused function code at the SMA's address
            frames.append((rng.choice([6, 8, 9, 10, 11, 12, 13, 14, 15]) << 7 | 0x50, rng.randbytes(rng.randrange(9)),
                           False, False))
        else:             # remote frame at one of its ids
            frames.append((rng.choice([0x0D0, 0x250, 0x150]), b"", False, True))
    return frames


def test_malformed_and_fuzzed_frames_counted_never_acted_on(board):
    c = board
    _operational(c)
    rng = random.Random(14)
    frames = _bad_frames(rng)
    t0 = time.time()
    deadline = t0 + 3.0                      # bounded: the whole burst at the line's rate, or 3 s
    sent = 0
    for i, (fid, data, ext, rtr) in enumerate(frames):
        c.send_raw(fid, data, extended=ext, remote=rtr, dlc=4 if rtr else None)
        sent += 1
        if i % 40 == 0:
            c.write_line(b"tZZZ4\r" + bytes(rng.randrange(32, 127) for _ in range(rng.randrange(70))) + b"\r")
        if time.time() > deadline:
            break
    time.sleep(0.25)
    c.send_raw(0x0D0, bytes(2))              # one more after the EMCY rate limit: its detail is the total
    sent += 1
    e = c.wait_for(lambda r: r.name == "SMA0_EMCY" and r.signals["fault_code"] == FAULTS["MALFORMED_FRAME"]
                   and r.signals["detail"] == sent, 1.5, since=t0)
    details = [r.signals["detail"] for r in c.records("SMA0_EMCY", since=t0) if r.signals]
    assert e is not None, f"sent {sent} malformed frames; MALFORMED_FRAME details seen {details[-5:]}"
    hb = c.latest("SMA0_HEARTBEAT")
    assert hb["rx_errors"] == min(sent, 255) and hb["state"] == STATES["OPERATIONAL"]
    assert all(r.signals["current"] == 0.0 and r.signals["enabled"] == 0 for r in c.records("SMA0_STATUS", since=t0))
    # the other devices saw none of it, and the line still works
    assert c.latest("LOCK3_HEARTBEAT")["rx_errors"] == 0
    c.send("SMA0_COMMAND", current_setpoint=0.5, enable=1)
    assert c.wait_for(lambda r: r.name == "SMA0_STATUS" and r.signals["current"] > 0.45, 1.0) is not None
    c.send("SMA0_COMMAND", current_setpoint=0.0, enable=0)
    c.heartbeat(False)
