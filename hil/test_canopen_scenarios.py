"""HIL scenarios on the CANopen bench (six CiA 402 drives in csp, one CiA 401 module): `vsbench run` against
`vsbench sim`, real processes in real time over udp_multicast, witnessed by the independent listener.

SIGKILL of the host -> every drive's heartbeat consumer (0x1016, the host's 0x77F heartbeat) fires within
twice its consumer time: EMCY 0x8130 from each drive, seen by the listener; 5 % frame loss (SDOs retried,
the run completes or aborts safely); a following-error fault aborting the run with the fault named in
events.jsonl (about 18 s for the three on an idle machine).  The same behaviours are shown on the simulated
clock by tests/canopen (scripted peer and embedded runs).
"""
from __future__ import annotations

import struct

import pytest

from hil.conftest import need_bench, need_runner, need_simulator
from hil.scenario import SEQUENCES, run_scenario
from protocol.bench_file import load_bench

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)
HOST_CIA301_HEARTBEAT = 0x77F
EMCY_HEARTBEAT = 0x8130
SW_QUICK_STOP_MASK, SW_OPERATION_ENABLED = 0x6F, 0x27
RELAXED_WATCHDOG = 0.5


def ready():
    need_simulator()
    need_runner()
    return need_bench("yang-sma-canopen")


def drives(bench_path):
    return [d for d in load_bench(bench_path).devices if d.driver == "cia402"]


def relaxed(bench_path, extra: dict | None = None) -> dict:
    """per_device overrides: the project-protocol devices' watchdog at 0.5 s (a loaded 2-core machine stalls
    the simulator process for ~0.1 s: not these scenarios' subject), plus ``extra[name]``."""
    out = {d.name: {"watchdog_timeout_s": RELAXED_WATCHDOG} for d in load_bench(bench_path).devices
           if d.driver == "vsbench"}
    for name, more in (extra or {}).items():
        out.setdefault(name, {}).update(more)
    return out


def test_host_sigkill_every_drive_reacts_within_twice_its_heartbeat_consumer_time(udp_link, listener, tmp_path):
    bench = ready()
    ds = drives(bench)

    def kill_when_enabled(host, sim):
        tpdo1 = 0x180 + ds[-1].canopen.node_id
        on = None
        for _ in range(100):               # up to 20 s, but not past the host's own end
            on = listener.wait_for(lambda r: r.arbitration_id == tpdo1 and len(r.data) >= 2 and
                                   struct.unpack_from("<H", r.data)[0] & SW_QUICK_STOP_MASK == SW_OPERATION_ENABLED,
                                   0.2)
            if on is not None or not host.alive():
                break
        if on is None or not host.alive():
            return None
        listener.wait_for(lambda r: False, 0.3)        # into the run
        t = host.kill()
        listener.wait_for(lambda r: False, 1.0)        # the drives keep running; watch them
        return t

    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path, during=kill_when_enabled,
                       per_device=relaxed(bench), timeout_s=20)
    with run.unless_frames_were_dropped():
        t_kill = run.extra["during"]
        assert t_kill is not None, f"the drives never reached OPERATION ENABLED\n{run.describe()}"
        assert run.rc == -9
        beats = [r.t for r in listener.records() if r.arbitration_id == HOST_CIA301_HEARTBEAT]
        assert beats, "no host CiA 301 heartbeat on the bus"
        last = max(beats)
        assert last <= t_kill + 0.01
        for d in ds:
            emcy = [r for r in listener.records(since=last) if r.arbitration_id == 0x80 + d.canopen.node_id
                    and len(r.data) == 8 and struct.unpack_from("<H", r.data)[0] == EMCY_HEARTBEAT]
            assert emcy, f"{d.name}: no heartbeat-loss EMCY 0x8130 after the host died"
            delay = emcy[0].t - last
            limit = 2 * d.canopen.heartbeat_consumer_ms / 1000.0
            assert delay <= limit, f"{d.name}: reacted {1e3 * delay:.0f} ms after the host's last heartbeat " \
                                   f"(limit {1e3 * limit:.0f} ms)"


def test_five_percent_frame_loss_sdos_retried_and_the_run_completes_or_aborts_safely(udp_link, tmp_path):
    bench = ready()
    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path, faults={"drop_rate": 0.05},
                       per_device=relaxed(bench), seed=11, timeout_s=40)
    with run.unless_frames_were_dropped():
        assert run.rc in (0, 1), run.describe()
        configured = run.events_of("canopen_configured")
        assert sum(e["sdo_retries"] for e in configured) > 0, "5 % loss and not one SDO retried?"
        if run.rc == 1:
            assert any(e.get("type") == "safe_stop" for e in run.events)
            assert run.summary["devices_after_stop"], run.describe()


def test_following_error_emcy_aborts_the_run_with_the_fault_named(udp_link, tmp_path):
    bench = ready()
    rod = drives(bench)[0]
    table = dict(load_bench(bench).source.data["devices"][rod.index]["canopen"])
    table["following_error_window_m"] = 1e-6          # 2 increments: the first move trips it
    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", bench, udp_link, tmp_path,
                       per_device=relaxed(bench, {rod.name: {"canopen": table}}), timeout_s=30)
    with run.unless_frames_were_dropped():
        assert run.rc == 1, run.describe()
        assert "FOLLOWING_ERROR" in run.summary["reason"] and rod.name in run.summary["reason"]
        emcy = [e for e in run.events if e.get("type") == "emcy" and e.get("device") == rod.name]
        assert emcy and emcy[0]["fault"] == "FOLLOWING_ERROR" and emcy[0]["emcy_code"] == "0x8611"
