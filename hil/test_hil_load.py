"""Tip loads in HIL: the simulator process plays the operator who hangs the weight, over the load channel
(``protocol.load_channel``), so a stiffness measured across two processes means what it means embedded.

In CI: one co-contracted bend of the PAM manipulator on its CANopen bench (CiA 401 regulators), a 9.81 N
tip load, `vsbench run` against `vsbench sim` in real time over udp_multicast.  Its stiffness must agree
within 5 % with the same sequence on the embedded simulator (simulated clock, in-process).  Without the
load on the far plant the tracker sees only noise, and the stiffness is tens of kN/m instead of about
60 N/m.

Opt-in (``VSBENCH_CANOPEN_FULL=1``, about 5 minutes per link): the two full examples of the CANopen
acceptance, `yang-sma-stiffening` on `yang-sma-canopen` and `pam-cocontraction` on
`pam-manipulator-canopen`.  Each runs in HIL on both benches and is compared with the native bench's
embedded run: no malformed frame, and every stiffness within 5 % or, where its own noise is larger,
within three combined standard errors (``NOISE_SIGMAS``).  They run over udp_multicast and over
SocketCAN vcan0, which skips with the kernel's reason where there is none.  Both tests give the
project-protocol devices a 0.5 s watchdog and every device a 0.2 s heartbeat (see ``relaxed_watchdogs``).
"""
from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import pytest

from hil.conftest import need_bench, need_runner, need_simulator
from hil.harness import EXAMPLES, open_link
from hil.scenario import run_scenario
from protocol.bench_file import load_bench

pytestmark = pytest.mark.realtime   # wall clock, processes, real sockets: run serially
FULL = pytest.mark.skipif(os.environ.get("VSBENCH_CANOPEN_FULL") != "1",
                          reason="set VSBENCH_CANOPEN_FULL=1 for the full CANopen examples in HIL (~5 min per link)")
REL = 0.05
# The full examples' stiffest level (yang-sma-stiffening at 2 A: 23 mm of deflection, about 2 % standard error
# per measurement) moves by 3 % with the simulator's seed alone; there 5 % is within the noise, so the full
# test also accepts a difference within this many combined standard errors.
NOISE_SIGMAS = 3.0
RELAXED_WATCHDOG_S = 0.5
RELAXED_HEARTBEAT_S = 0.2
PAM_BEND = """[sequence]
name = "pam-bend-load"
bench = "{bench}"
description = "one co-contracted bend of the PAM manipulator, stiffness under a 9.81 N tip load"
[[steps]]
type = "set_pressures"
name = "bend"
pressures = {{ "pam:e" = 10000.0, "pam:c1" = 70000.0, "pam:c2" = 15000.0, "pam:c3" = 15000.0 }}
settle_s = 0.5
[[steps]]
type = "measure_stiffness"
name = "tip-9.81N"
force_n = [0.0, 0.0, 9.81]
settle_s = 1.0
"""


def embedded(sequence: Path, bench: Path, out: Path) -> dict:
    """The sequence on the embedded simulator (simulated clock, in-process): its summary."""
    from host.cli.main import main

    code = main(["run", str(sequence), "--bench", str(bench), "--out", str(out), "--quiet", "--no-plots"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary.get("reason")
    return summary


def stiffnesses(summary: dict) -> list[float]:
    return [r["stiffness_n_per_m"] for r in summary["metrics"]["stiffness"]]


def with_se(summary: dict) -> list[tuple[float, float]]:
    """(stiffness, its standard error) of every measurement, N/m."""
    return [(r["stiffness_n_per_m"], r["stiffness_se_n_per_m"]) for r in summary["metrics"]["stiffness"]]


def relaxed_watchdogs(bench: Path) -> dict:
    """per_device overrides: every device's watchdog on the host 0.5 s instead of 0.1 s (CANopen: heartbeat
    consumer time 0x1016) and its heartbeat every 0.2 s (CANopen: producer time 0x1017), so the host's loss
    limit is 0.6 s.  A loaded 2-core machine stalls a process for 0.1-0.3 s.  Watchdogs and heartbeats are
    not this test's subject and do not enter a stiffness."""
    b = load_bench(bench)
    out = {}
    for d in b.devices:
        if d.driver == "vsbench":
            out[d.name] = {"watchdog_timeout_s": RELAXED_WATCHDOG_S, "heartbeat_period_s": RELAXED_HEARTBEAT_S}
        elif d.canopen is not None:
            table = dict(b.source.data["devices"][d.index]["canopen"])
            table["heartbeat_producer_ms"] = round(1000 * RELAXED_HEARTBEAT_S)
            table["heartbeat_consumer_ms"] = round(1000 * RELAXED_WATCHDOG_S)     # the node's host watchdog
            out[d.name] = {"canopen": table}
    return out


def hil(sequence: Path, bench: Path, interface: str, tmp: Path, timeout_s: float):
    with open_link(interface) as link:
        run = run_scenario(sequence, bench, link, tmp, timeout_s=timeout_s, per_device=relaxed_watchdogs(bench))
    with run.unless_frames_were_dropped():
        assert run.rc == 0, run.describe()
        assert run.summary["malformed_frames"] == 0
        assert "load channel" in run.sim_stderr, run.sim_stderr
    return run


def test_hil_stiffness_under_a_tip_load_agrees_with_the_embedded_run(tmp_path):
    need_simulator()
    need_runner()
    bench = need_bench("pam-manipulator-canopen")
    seq = tmp_path / "pam-bend-load.toml"
    seq.write_text(PAM_BEND.format(bench=bench))
    reference = stiffnesses(embedded(seq, bench, tmp_path / "embedded"))
    run = hil(seq, bench, "udp_multicast", tmp_path / "hil", timeout_s=60)
    asked = [e["force_n"] for e in run.events_of("load")]
    set_by_sim = re.findall(r"load channel: tip load (\[[^]]*\]) N set", run.sim_stderr)
    with run.unless_frames_were_dropped():
        assert asked == [[0.0, 0.0, 9.81], [0.0, 0.0, 0.0]], run.describe()
        assert [json.loads(f) for f in set_by_sim] == asked, run.sim_stderr
        measured = stiffnesses(run.summary)
        assert len(measured) == len(reference) == 1
        assert measured == pytest.approx(reference, rel=REL), \
            f"HIL {measured} N/m vs embedded {reference} N/m: the tip load did not reach the simulator's plant?"


@FULL
@pytest.mark.parametrize("interface", ["udp_multicast", "socketcan"])
@pytest.mark.parametrize(
    "example,native,canopen",
    [
        ("yang-sma-stiffening", "yang-sma", "yang-sma-canopen"),
        ("pam-cocontraction", "pam-manipulator", "pam-manipulator-canopen"),
    ],
)
def test_full_example_in_hil_on_both_benches_matches_the_native_embedded_run(tmp_path, interface, example, native,
                                                                             canopen):
    need_simulator()
    need_runner()
    if interface == "socketcan":
        open_link("socketcan").close()        # LinkUnavailable -> skipped with the kernel's reason
    seq = EXAMPLES / f"{example}.toml"
    reference = with_se(embedded(seq, need_bench(native), tmp_path / "embedded-native"))
    rows = {}
    for bench in (native, canopen):
        run = hil(seq, need_bench(bench), interface, tmp_path / f"hil-{bench}", timeout_s=400)
        rows[bench] = with_se(run.summary)
    print(f"\n{example} over {interface}: embedded {native} {reference}; " +
          "; ".join(f"HIL {b} {v}" for b, v in rows.items()))
    for bench, measured in rows.items():
        assert len(measured) == len(reference)
        for (k, se), (k0, se0) in zip(measured, reference):
            tol = max(REL * k0, NOISE_SIGMAS * math.hypot(se, se0))
            assert abs(k - k0) <= tol, f"HIL on {bench}: {k:.3f} +- {se:.2f} vs embedded {k0:.3f} +- {se0:.2f} N/m " \
                                       f"(tolerance {tol:.3f})"
