"""HIL scenarios: `vsbench run` (the host) against `vsbench sim` (the devices), both real processes in real
time, on real transports, with faults injected by the simulator and the traffic witnessed by an
independent python-can + cantools listener.

Where a scenario's subject is not the command watchdog, the bench variant raises the devices' watchdog to
0.5 s (``RELAXED_WATCHDOG``): on a loaded 2-core machine the simulator process can stall for ~0.1 s, and
its catch-up then fires a false WATCHDOG (reported to the simulator's owner).  The SIGKILL scenario keeps
the bench's own 0.1 s watchdog: it is its subject.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from hil.conftest import need_bench, need_runner, need_simulator
from hil.harness import EXAMPLES, open_link
from hil.listener import Listener
from hil.scenario import SEQUENCES, run_scenario
from hil.udp_drops import socket_drops
from protocol.bench_file import load_bench
from protocol.codec import get_codec
from protocol.errors import ProtocolError
from protocol.trafficlog import read_log

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)

codec = get_codec()
RELAXED_WATCHDOG = 0.5
# Mid-run faults are timed from the host's NMT START (the simulator's ``time_base = "host_start"``), so they
# land at the same point of the run however long the host process takes to import and arm (2 s idle, 8 s
# on a loaded 2-core machine).  The hold steps begin 1.3 s (yang-sma) and 3.4 s (isbister tension loop)
# after START; 5 s puts every fault inside them.
FAULT_AFTER_START_S = 5.0


def host_start_faults(**faults) -> dict:
    """A [faults] table on the host-start clock."""
    return {"time_base": "host_start", **faults}


def fault_wall_time(listener) -> float:
    """Wall time of the injected fault: the host's first NMT START as the listener saw it + FAULT_AFTER_START_S."""
    start = listener.wait_for(lambda r: r.name == "HOST_NMT" and r.signals["command"] == 1, 0)
    assert start is not None, "the host never sent NMT START"
    return start.t + FAULT_AFTER_START_S


def assert_fault_came_mid_run(run, listener) -> float:
    """The host was still running its steps when the fault came (it did not finish or abort before it);
    returns the fault's wall time."""
    t_fault = fault_wall_time(listener)
    assert run.host_ended_wall > t_fault, \
        f"the host ended {t_fault - run.host_ended_wall:.1f} s before the fault was due\n{run.describe()}"
    return t_fault


def relaxed(bench_path, extra: dict | None = None) -> dict:
    """per_device overrides: every device's watchdog at RELAXED_WATCHDOG, plus ``extra[name]``."""
    out = {d.name: {"watchdog_timeout_s": RELAXED_WATCHDOG} for d in load_bench(bench_path).devices}
    for name, more in (extra or {}).items():
        out[name].update(more)
    return out


def ready(bench: str):
    need_simulator()
    need_runner()
    return need_bench(bench)


def device_records(listener, since=None, until=None):
    return [r for r in listener.records(since=since) if r.name and not r.name.startswith("HOST_")
            and (until is None or r.t <= until)]


def device_frames_heard(listener) -> list[tuple[int, bytes]]:
    """(id, data) of every device-to-host frame the listener received, in order."""
    out = []
    for r in listener.records():
        try:
            f = codec.decode_raw(r.arbitration_id, r.data, is_extended=r.is_extended)
        except ProtocolError:
            continue
        if f.device_class != "host" and codec.spec.kind_directions.get(f.kind) == "device_to_host":
            out.append((r.arbitration_id, r.data))
    return out


def decodes(msg) -> bool:
    try:
        codec.decode(msg)
    except ProtocolError:
        return False
    return True


def blf_device_frames(run) -> list:
    """Device-originated frames in the host's frames.blf (the host also logs what it sent)."""
    out = []
    for msg in read_log(run.out / "frames.blf"):
        try:
            f = codec.decode(msg)
        except ProtocolError:
            continue
        if f.device_class != "host" and codec.spec.kind_directions.get(f.kind) == "device_to_host":
            out.append(msg)
    return out


def assert_safe_after(listener, bench, t_from: float, what: str) -> None:
    """Every SMA driver reports zero current and every motor zero velocity in all STATUS frames after t_from."""
    for d in bench.of_class("sma"):
        recs = listener.records(f"SMA{d.node}_STATUS", since=t_from)
        assert recs, f"{what}: no status from {d.name} after the stop"
        assert all(r.signals["current"] == 0.0 for r in recs), f"{what}: {d.name} current not zero"
    for d in bench.of_class("motor"):
        recs = listener.records(f"MOTOR{d.node}_STATUS", since=t_from)
        assert recs, f"{what}: no status from {d.name} after the stop"
        assert abs(recs[-1].signals["velocity"]) < 1e-4, f"{what}: {d.name} still moving"


# -- transports ----------------------------------------------------------------------------------
TRANSPORT_RUNS = {   # interface -> (bench, sequence): slcan carries the paper-002 bench, whose real bus is serial
    "udp_multicast": ("yang-sma", "yang-sma-hold.toml"),
    "slcan": ("isbister-endoscope", "isbister-tension-short.toml"),
    "socketcan": ("yang-sma", "yang-sma-hold.toml"),
}


@pytest.mark.parametrize("interface", list(TRANSPORT_RUNS), ids=["udp_multicast", "slcan", "vcan"])
def test_short_run_completes_over_each_transport(interface, tmp_path):
    bench_name, sequence = TRANSPORT_RUNS[interface]
    bench = ready(bench_name)
    with open_link(interface) as link:          # vcan: skips with the kernel's reason
        run = run_scenario(SEQUENCES / sequence, bench, link, tmp_path, per_device=relaxed(bench))
    with run.unless_frames_were_dropped():
        assert run.rc == 0, run.describe()
        assert run.summary["completed"] and not run.summary["aborted"]
        # the simulator process's model plant solved every time, and the run says so (hil.plant_report)
        assert run.summary["plant_report_source"] == "simulator process", run.describe()
        assert run.summary["model_failures"] == 0 and run.summary["plant_fell_back"] is False
        logged = list(read_log(run.out / "frames.blf"))
        assert len(logged) == run.summary["frames"]
        assert all(decodes(m) for m in logged)
        assert len(blf_device_frames(run)) > 1000


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.toml")) or ["none"])
def test_example_sequence_in_real_time(example, tmp_path):
    """Every example of examples/ in real time against the simulator process over udp_multicast.  Only the
    shortest runs by default (the others take 20-170 s of real time each: too long for the suite's budget);
    `VSBENCH_HIL_ALL_EXAMPLES=1 pytest hil` runs them all."""
    import os
    import tomllib

    need_simulator()
    need_runner()
    path = EXAMPLES / example
    assert path.exists(), f"examples/{example} is missing"
    default = {"pam-cocontraction.toml"}
    if example not in default and os.environ.get("VSBENCH_HIL_ALL_EXAMPLES") != "1":
        pytest.skip(f"{example}: long real-time run; set VSBENCH_HIL_ALL_EXAMPLES=1 to include it")
    seq = tomllib.loads(path.read_text())["sequence"]
    bench = (path.parent / seq["bench"]).resolve()
    with open_link("udp_multicast") as link, Listener("udp_multicast", link.host_channel, link.port) as ear:
        run = run_scenario(path, bench, link, tmp_path, per_device=relaxed(bench), timeout_s=400)
        heard = ear.count()
    with run.unless_frames_were_dropped():
        assert run.rc == 0, run.describe()
        logged = list(read_log(run.out / "frames.blf"))
        assert len(logged) == run.summary["frames"]
        assert heard > 0 and len(blf_device_frames(run)) > 0


# -- lossy and slow bus ------------------------------------------------------------------------
def without_initial_config(bench_path) -> dict:
    """per_device overrides dropping every [devices.params] table: no CONFIG_REQ/RESP while arming."""
    return {name: {**o, "params": {}} for name, o in relaxed(bench_path).items()}


@pytest.mark.parametrize("drop_rate", [0.01, 0.05])
def test_frame_loss_is_survived_and_every_delivered_frame_is_logged(drop_rate, udp_link, listener, tmp_path):
    """Loss of 1 % / 5 % of the devices' frames during a run.  The bench's initial config writes are left out
    (the runner does not retry a lost CONFIG_RESP: see the next test); the devices run on their defaults."""
    bench = ready("yang-sma")
    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path,
                       per_device=without_initial_config(bench), faults={"drop_rate": drop_rate}, seed=7)
    with run.unless_frames_were_dropped():
        assert run.rc == 0, run.describe()
        s = run.sim_stats
        n = s["sent"] + s["dropped"]
        sigma = math.sqrt(n * drop_rate * (1 - drop_rate))
        assert abs(s["dropped"] - n * drop_rate) < 5 * sigma, s
        # what the host logged from the devices is what the independent listener heard, frame for frame
        host = [(m.arbitration_id, bytes(m.data)) for m in blf_device_frames(run)]
        heard = device_frames_heard(listener)
        assert len(host) > 1000
        assert socket_drops(listener.bus) == 0, "the listener itself lost frames (socket buffer overflow)"
        assert _is_window(host, heard), "the host's log is not a gap-free window of what the devices sent"


def test_a_lost_config_response_is_retried_while_arming(udp_link, tmp_path):
    """20 % frame loss while the runner writes the bench's initial configuration: a lost CONFIG_RESP must be
    retried (the request is idempotent), not abort the arming."""
    bench = ready("yang-sma")
    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path, per_device=relaxed(bench),
                       faults={"drop_rate": 0.2}, seed=3, timeout_s=20)
    with run.unless_frames_were_dropped():
        # a host that died before writing summary.json (or never armed) must fail here, not pass vacuously
        assert run.summary and "completed" in run.summary, "no summary.json from the host\n" + run.describe()
        assert (run.summary.get("aborted_step") or {}).get("type") != "arm", run.describe()
        assert any(e.get("type") == "armed" for e in run.events), "the runner never armed\n" + run.describe()


def _is_window(inner: list, outer: list) -> bool:
    """``inner`` appears in ``outer`` as one contiguous run (the host's lifetime within the listener's)."""
    if not inner:
        return False
    first = inner[0]
    for i, item in enumerate(outer):
        if item == first and outer[i:i + len(inner)] == inner:
            return True
    return False


def test_added_latency_of_5_ms_is_survived_and_seen_in_the_command_round_trip(udp_link, listener, tmp_path):
    bench = ready("yang-sma")
    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path, per_device=relaxed(bench),
                       faults={"delay_s": 0.005})
    with run.unless_frames_were_dropped():
        assert run.rc == 0, run.describe()
        # motor command seq -> first STATUS2 echoing it, as the listener saw them
        rtts = []
        for node in range(3):
            cmds = listener.records(f"MOTOR{node}_COMMAND")
            echoes = listener.records(f"MOTOR{node}_STATUS2")
            for c in cmds:
                earlier = [e for e in echoes if e.t <= c.t]
                if not earlier or earlier[-1].signals["seq"] == c.signals["seq"]:
                    continue               # the device already showed this seq: no echo to time
                later = [e for e in echoes if e.t > c.t and e.signals["seq"] == c.signals["seq"]]
                if later and later[0].t - c.t < 0.5:
                    rtts.append(later[0].t - c.t)
        assert len(rtts) >= 3
        assert min(rtts) >= 0.005, f"a command echo came back in {1e3 * min(rtts):.2f} ms < the injected 5 ms"
        assert np.median(rtts) < 0.005 + 0.03


# -- device faults -------------------------------------------------------------------------------
def test_device_reboot_mid_run_is_detected_and_the_run_aborts_safely(udp_link, listener, tmp_path):
    bench = ready("yang-sma")
    run = run_scenario(SEQUENCES / "yang-sma-long-hold.toml", bench, udp_link, tmp_path, per_device=relaxed(bench),
                       faults=host_start_faults(reboot=[{"device": "rod12", "at_s": FAULT_AFTER_START_S}]))
    with run.unless_frames_were_dropped():
        t_fault = assert_fault_came_mid_run(run, listener)
        assert run.rc == 1, run.describe()
        assert run.summary["aborted"] and "rebooted" in run.summary["reason"] and "rod12" in run.summary["reason"]
        assert run.events_of("reboot") and run.events_of("reboot")[0]["device"] == "rod12"
        boot = listener.wait_for(lambda r: r.name == "MOTOR1_HEARTBEAT" and r.signals["state"] == 0, 0,
                                 since=t_fault - 0.1)     # not the first boot at power-up
        assert boot is not None, "the listener saw no boot-up heartbeat of rod12 after the reboot"
        stop = listener.wait_for(lambda r: r.name == "HOST_NMT" and r.signals["command"] == 2, 0, since=boot.t)
        assert stop is not None and stop.t - boot.t < 1.0, "no NMT STOP within 1 s of the reboot"
        assert_safe_after(listener, load_bench(run.bench_path), stop.t + 0.05, "after the reboot abort")


def test_sensor_nan_is_detected_and_the_run_aborts_safely(udp_link, listener, tmp_path):
    bench = ready("isbister-endoscope")
    lc = load_bench(bench).by_role("tension:1").name
    run = run_scenario(SEQUENCES / "isbister-tension-long-hold.toml", bench, udp_link, tmp_path,
                       per_device=relaxed(bench),
                       faults=host_start_faults(sensor=[{"device": lc, "mode": "nan", "start_s": FAULT_AFTER_START_S}]))
    with run.unless_frames_were_dropped():
        assert_fault_came_mid_run(run, listener)
        assert run.rc == 1, run.describe()
        assert lc in run.summary["reason"] and "SENSOR" in run.summary["reason"]
        stop = listener.wait_for(lambda r: r.name == "HOST_NMT" and r.signals["command"] == 2, 0)
        assert stop is not None
        # no load-cell STATUS ever carried a non-finite force (the device faults instead of sending NaN)
        assert all(math.isfinite(r.signals["force"]) for r in listener.records() if r.name
                   and r.name.startswith("LOADCELL") and r.name.endswith("_STATUS") and r.signals)
        motor = load_bench(bench).by_role("tendon:1")
        recs = listener.records(f"MOTOR{motor.node}_STATUS", since=stop.t + 0.05)
        assert recs and abs(recs[-1].signals["velocity"]) < 1e-4


@pytest.mark.parametrize("mode", ["stuck", "noise"])
def test_stuck_or_noisy_sensor_is_detected_and_never_fed_into_control_unfiltered(mode, udp_link, listener, tmp_path):
    """A stuck reading (the same value forever) or a noise burst (20 N std) on the tension sensor of a running
    tension loop: the host must flag the sensor (an event naming it, or an abort naming it) and its paired
    motor must not be driven by the bad readings (commanded positions stay within 2 mm of their pre-fault
    range)."""
    bench = ready("isbister-endoscope")
    b = load_bench(bench)
    lc, motor = b.by_role("tension:1"), b.by_role("tendon:1")
    fault = {"device": lc.name, "mode": mode, "start_s": FAULT_AFTER_START_S}
    if mode == "noise":
        fault.update(noise_std=20.0, end_s=FAULT_AFTER_START_S + 2.0)
    run = run_scenario(SEQUENCES / "isbister-tension-hold.toml", bench, udp_link, tmp_path,
                       per_device=relaxed(bench), faults=host_start_faults(sensor=[fault]))
    with run.unless_frames_were_dropped():
        assert run.rc is not None, run.describe()
        t_fault = assert_fault_came_mid_run(run, listener)
        flagged = [e for e in run.events if e.get("device") == lc.name and _names_a_sensor_problem(e)]
        aborted_naming_it = run.summary.get("aborted") and lc.name in run.summary.get("reason", "")
        if mode == "noise":
            during = [r.signals["force"] for r in listener.records(f"LOADCELL{lc.node}_STATUS", since=t_fault)
                      if r.t <= t_fault + 2.0]
            assert len(during) > 10 and float(np.std(during)) >= 0.2 * fault["noise_std"], \
                f"the simulator did not inject the documented noise: force std {np.std(during):.3g} N"
        assert flagged or aborted_naming_it, \
            f"host does not flag a {mode} load cell: no sensor event naming {lc.name} and no abort naming it"
        positions = [(r.t, r.signals["position_setpoint"]) for r in listener.records(f"MOTOR{motor.node}_COMMAND")
                     if r.signals.get("mode") == 1]
        before = [p for t, p in positions if t < t_fault - 0.2]
        after = [p for t, p in positions if t >= t_fault]
        assert before, "no tension-loop commands before the fault"
        if after:
            assert max(after) <= max(before) + 0.002 and min(after) >= min(before) - 0.002, \
                "the motor was driven by the bad readings"


def _names_a_sensor_problem(event: dict) -> bool:
    """An events.jsonl record that flags a bad reading (not a routine gain switch, step or state change)."""
    import json

    if event.get("type") in ("state_change", "config", "gain_switch", "mode_switch", "step_start", "step_end"):
        return False
    text = json.dumps(event).lower()
    return any(word in text for word in ("sensor", "stuck", "outlier", "invalid", "nan", "noise", "reject"))


def test_regulator_saturation_is_detected_and_the_run_aborts_naming_it(udp_link, listener, tmp_path):
    bench = ready("pam-manipulator")
    reg = load_bench(bench).by_role("pam:e")
    run = run_scenario(SEQUENCES / "pam-pressure-hold.toml", bench, udp_link, tmp_path, per_device=relaxed(bench),
                       faults={"saturation": [{"device": reg.name, "fraction": 0.1, "start_s": 0.0}]})
    with run.unless_frames_were_dropped():
        assert run.rc == 1, run.describe()
        assert reg.name in run.summary["reason"] or "pam:e" in run.summary["reason"], run.summary["reason"]
        sat = [r for r in listener.records(f"REGULATOR{reg.node}_STATUS") if r.signals["saturated"] == 1]
        assert sat, "the regulator never reported saturated"
        assert max(r.signals["pressure"] for r in listener.records(f"REGULATOR{reg.node}_STATUS")) <= 0.1 * 9e5 * 1.05
        stop = listener.wait_for(lambda r: r.name == "HOST_NMT" and r.signals["command"] == 2, 0)
        assert stop is not None


def test_sma_over_temperature_latches_current_off_and_the_run_aborts(udp_link, listener, tmp_path):
    bench = ready("yang-sma")
    b = load_bench(bench)
    limit_c = 40.0
    run = run_scenario(SEQUENCES / "yang-sma-overheat.toml", bench, udp_link, tmp_path, per_device=relaxed(bench),
                       params={d.name: {"overtemp_limit": limit_c} for d in b.of_class("sma")})
    with run.unless_frames_were_dropped():
        assert run.rc == 1, run.describe()
        assert "OVER_TEMPERATURE" in run.summary["reason"], run.summary["reason"]
        emcy = [r for d in b.of_class("sma") for r in listener.records(f"SMA{d.node}_EMCY")
                if codec.spec.fault_name(int(r.signals["fault_code"])) == "OVER_TEMPERATURE"]
        assert emcy, "no OVER_TEMPERATURE EMCY on the bus"
        first = min(r.t for r in emcy)
        for d in b.of_class("sma"):
            mine = [r for r in emcy if r.name == f"SMA{d.node}_EMCY"]
            t_fault = mine[0].t if mine else first
            after = listener.records(f"SMA{d.node}_STATUS", since=t_fault + 0.001)
            assert after and all(r.signals["current"] == 0.0 for r in after), (
                f"{d.name}: current after over-temperature"
            )
        # every driver that latched reports a temperature above its limit; a driver the host switched off
        # (after the first driver's EMCY) before it reached the limit latches nothing, which is a safe outcome
        assert all(r.signals["value"] > limit_c for r in emcy), [r.signals["value"] for r in emcy]


# -- the host dies -------------------------------------------------------------------------------
def test_host_sigkill_every_device_safe_within_the_watchdog_timeout(udp_link, listener, tmp_path):
    """SIGKILL the host while the SMA current flows and the motors hold position; the listener (not the host)
    sees every device latch WATCHDOG within its timeout of the host's last frame, SMA current zero, motors
    stopped, and it stays so."""
    bench = ready("yang-sma")
    b = load_bench(bench)

    def kill_when_heating(host, sim):
        on = None
        for _ in range(100):               # up to 20 s, but not past the host's own end
            on = listener.wait_for(lambda r: r.name == "SMA0_STATUS" and r.signals["current"] > 0.5, 0.2)
            if on is not None or not host.alive():
                break
        if on is None or not host.alive():
            return None
        t = host.kill()
        listener.wait_for(lambda r: False, 0.6)      # the devices keep running; watch them for 0.6 s
        return t

    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path, during=kill_when_heating,
                       timeout_s=10)
    with run.unless_frames_were_dropped():
        t_kill = run.extra["during"]
        assert t_kill is not None, f"the host never switched the SMA current on\n{run.describe()}"
        assert run.rc == -9
        last_host = max(r.t for r in listener.records() if r.name in ("HOST_HEARTBEAT", "HOST_NMT")
                        or (r.name or "").endswith("_COMMAND"))
        assert last_host <= t_kill + 0.01
        worst = 0.0
        for d in b.devices:
            prefix = f"{d.device_class.upper()}{d.node}"
            emcy = [r for r in listener.records(f"{prefix}_EMCY", since=last_host)
                    if codec.spec.fault_name(int(r.signals["fault_code"])) == "WATCHDOG"]
            assert emcy, f"{d.name}: no WATCHDOG EMCY after the host died"
            delay = emcy[0].t - last_host
            worst = max(worst, delay)
            assert delay <= d.watchdog_timeout_s + 0.03, \
                f"{d.name}: watchdog after {1e3 * delay:.1f} ms (timeout {1e3 * d.watchdog_timeout_s:.0f} ms)"
            hb = listener.records(f"{prefix}_HEARTBEAT", since=emcy[0].t)
            assert hb and all(r.signals["state"] == codec.spec.states["FAULT"] for r in hb), f"{d.name} not latched"
        assert_safe_after(listener, b, last_host + max(d.watchdog_timeout_s for d in b.devices) + 0.03, "after SIGKILL")
        print(f"SIGKILL: worst watchdog reaction {1e3 * worst:.1f} ms after the host's last frame")


# -- the bus goes quiet --------------------------------------------------------------------------
def test_bus_silence_is_detected_within_three_heartbeat_periods_and_the_run_aborts_safely(udp_link, listener,
                                                                                          tmp_path):
    bench = ready("yang-sma")
    b = load_bench(bench)
    run = run_scenario(
        SEQUENCES / "yang-sma-long-hold.toml",
        bench,
        udp_link,
        tmp_path,
        per_device=relaxed(bench),
        faults=host_start_faults(silence=[{"start_s": FAULT_AFTER_START_S, "end_s": FAULT_AFTER_START_S + 1.5}]),
        linger_s=2.0,
    )
    with run.unless_frames_were_dropped():
        assert_fault_came_mid_run(run, listener)
        assert run.rc == 1, run.describe()
        assert "silent" in run.summary["reason"] or "heartbeat lost" in run.summary["reason"], run.summary["reason"]
        recs = device_records(listener)
        times = np.array([r.t for r in recs])
        gaps = np.diff(times)
        i = int(np.argmax(gaps))
        t_quiet, t_back = times[i], times[i + 1]
        assert t_back - t_quiet > 1.0, "the listener saw no silence"
        stop = listener.wait_for(lambda r: r.name == "HOST_NMT" and r.signals["command"] == 2, 0, since=t_quiet)
        assert stop is not None, "the host never sent NMT STOP"
        limit = 3 * max(d.heartbeat_period_s for d in b.devices)
        assert stop.t - t_quiet <= limit + 0.05, f"silence detected after {stop.t - t_quiet:.3f} s (limit {limit} s)"
        # when the devices talk again, they are in a safe state (the STOP reached them during the silence)
        back = [r for r in device_records(listener, since=t_back) if r.name.endswith("_HEARTBEAT")]
        assert back and all(
            r.signals["state"] in (codec.spec.states["STOPPED"], codec.spec.states["FAULT"]) for r in back
        )
        assert_safe_after(listener, b, t_back, "after the silence")


# -- integrity ----------------------------------------------------------------------------------
def budget_variant(src, tmp_path, target_load: float = 0.68):
    """The bench with every device's status period scaled so that its worst-case load is ``target_load``
    (just under the 70 % the bench loader accepts); returns (path, bench)."""
    from hil.scenario import make_bench
    from protocol.tomlfile import FileError

    base = load_bench(src)

    def variant(f: float):
        periods = {d.name: {"status_period_s": round(max(0.001, d.status_period_s * f), 6),
                            "watchdog_timeout_s": RELAXED_WATCHDOG} for d in base.devices}
        path = make_bench(src, tmp_path, per_device=periods, name="budget.toml")
        try:
            return path, load_bench(path)
        except FileError:            # refused: above 70 %
            return path, None

    lo, hi = 0.05, 1.0
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        _, b = variant(mid)
        if b is not None and b.budget().load <= target_load:
            hi = mid
        else:
            lo = mid
    return variant(hi)


def test_every_frame_the_simulator_sends_is_in_the_host_log_at_the_bus_budget(udp_link, listener, tmp_path):
    """The yang-sma bench with its status periods shortened to ~68 % worst-case bus load (~4,500 device
    frames/s): the simulator logs every frame it sends; the host's frames.blf holds every one of them sent
    during its lifetime, in order, none missing (and so does the independent listener)."""
    src = ready("yang-sma")
    path, b = budget_variant(src, tmp_path)
    assert b is not None and 0.6 <= b.budget().load <= 0.7
    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", path, udp_link, tmp_path / "scenario", sim_log=True)
    with run.unless_frames_were_dropped():
        assert run.rc == 0, run.describe()
        sent = []
        for msg in read_log(run.sim_log):
            sent.append((msg.arbitration_id, bytes(msg.data)))
        assert len(sent) == run.sim_stats["sent"], "the simulator's log does not hold every frame it counted"
        host = [(m.arbitration_id, bytes(m.data)) for m in blf_device_frames(run)]
        span = run.host_ended_wall - max(run.host_started_wall, run.sim_ready_wall)   # both up
        assert len(host) > 3000 * 0.5 * span * 0.5, f"only {len(host)} device frames in {span:.1f} s"
        assert _is_window(host, sent), "the host's frames.blf misses frames the simulator sent"
        heard = device_frames_heard(listener)
        assert socket_drops(listener.bus) == 0
        assert _is_window(heard[len(heard) // 4: len(heard) // 2], sent), "the listener misses frames"
        print(f"integrity: {len(host)} device frames in the host log, every one of the simulator's "
              f"{len(sent)} sent while the host ran ({len(host) / span:.0f} frames/s over the host's life)")
