"""The CANopen benches on the embedded simulator: the same sequences as on the native benches, no frame
malformed, every frame of frames.blf named, stiffness within 5 % of the native bench's.

CI runs shortened variants (one configuration, one load); ``VSBENCH_CANOPEN_FULL=1`` runs the two full
examples of the acceptance (about a minute of simulated time each bench).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHES = ROOT / "benches"
YANG_SHORT = """[sequence]
name = "yang-short"
bench = "{bench}"
description = "Conf 1.1 of paper 000, stiffness at 0 A under a 1 N tip load"
[[steps]]
type = "move"
name = "conf-1.1"
tolerance_m = 2e-4
timeout_s = 10.0
settle_s = 0.5
[steps.setpoints]
"rod:1:1" = 0.004
"rod:1:2" = -0.002
"rod:1:3" = -0.002
"rod:2:1" = 0.002
"rod:2:2" = -0.004
"rod:2:3" = 0.002
[[steps]]
type = "measure_stiffness"
name = "tip-1N"
force_n = [-1.0, 0.0, 0.0]
settle_s = 1.5
average_s = 0.3
marker = 0
"""
PAM_SHORT = """[sequence]
name = "pam-short"
bench = "{bench}"
description = "one co-contracted bend of paper 004, stiffness under 9.81 N"
[[steps]]
type = "set_pressures"
name = "bend"
pressures = {{ "pam:e" = 10000.0, "pam:c1" = 70000.0, "pam:c2" = 15000.0, "pam:c3" = 15000.0 }}
settle_s = 1.0
[[steps]]
type = "measure_stiffness"
name = "soft"
force_n = [0.0, 0.0, 9.81]
settle_s = 1.0
"""


def run(sequence: Path, bench: Path, out: Path) -> dict:
    from host.cli.main import main

    code = main(["run", str(sequence), "--bench", str(bench), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary.get("reason")
    return summary


def stiffnesses(summary: dict) -> list[float]:
    return [r["stiffness_n_per_m"] for r in summary["metrics"]["stiffness"]]


def check_log(out: Path, bench_path: Path, summary: dict) -> set:
    from protocol.bench_file import load_bench
    from protocol.canopen_decode import CanopenDecoder
    from protocol.trafficlog import decode_log

    rows = list(decode_log(out / "frames.blf", canopen=CanopenDecoder(load_bench(bench_path))))
    assert len(rows) == summary["frames"]
    undecodable = [(hex(m.arbitration_id), str(e)) for m, f, e in rows if f is None]
    assert undecodable == []
    return {f.name for _, f, _ in rows}


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    pytest.importorskip("firmware_sim.simulator")
    base = tmp_path_factory.mktemp("canopen-runs")
    out = {}
    for key, text, native, canopen in (("yang", YANG_SHORT, "yang-sma", "yang-sma-canopen"),
                                       ("pam", PAM_SHORT, "pam-manipulator", "pam-manipulator-canopen")):
        seq = base / f"{key}.toml"
        seq.write_text(text.format(bench=BENCHES / f"{native}.toml"))
        out[key] = {"native": run(seq, BENCHES / f"{native}.toml", base / f"{key}-native"),
                    "canopen": run(seq, BENCHES / f"{canopen}.toml", base / f"{key}-canopen"),
                    "dir": base / f"{key}-canopen", "bench": BENCHES / f"{canopen}.toml"}
    return out


@pytest.mark.parametrize("key", ["yang", "pam"])
def test_canopen_bench_runs_the_native_sequence_with_the_same_stiffness(short_runs, key):
    r = short_runs[key]
    co, nat = r["canopen"], r["native"]
    assert co["completed"] and co["malformed_frames"] == 0 and nat["completed"]
    assert co["bench"].endswith("-canopen")
    assert stiffnesses(co) == pytest.approx(stiffnesses(nat), rel=0.05)
    names = check_log(r["dir"], r["bench"], co)
    assert {"NMT", "HOST_CIA301_HEARTBEAT", "CANOPEN10_SDO_RX" if key == "pam" else "CANOPEN1_SDO_RX"} <= names
    if key == "yang":      # CSP: SYNC each cycle, drive PDOs both ways, the module's force inputs
        assert {"SYNC", "CANOPEN1_RPDO1", "CANOPEN6_TPDO1", "CANOPEN6_TPDO2", "CANOPEN7_TPDO2", "SMA0_COMMAND"} <= names
    else:
        assert {"CANOPEN10_RPDO2", "CANOPEN10_TPDO2", "TRACKER0_STATUS"} <= names


@pytest.mark.skipif(os.environ.get("VSBENCH_CANOPEN_FULL") != "1", reason="set VSBENCH_CANOPEN_FULL=1 (~2 min)")
@pytest.mark.parametrize(
    "example,native,canopen",
    [
        ("yang-sma-stiffening", "yang-sma", "yang-sma-canopen"),
        ("pam-cocontraction", "pam-manipulator", "pam-manipulator-canopen"),
    ],
)
def test_full_examples_on_the_canopen_benches(tmp_path, example, native, canopen):
    seq = ROOT / "examples" / f"{example}.toml"
    nat = run(seq, BENCHES / f"{native}.toml", tmp_path / "native")
    co = run(seq, BENCHES / f"{canopen}.toml", tmp_path / "canopen")
    assert co["completed"] and co["malformed_frames"] == 0
    assert stiffnesses(co) == pytest.approx(stiffnesses(nat), rel=0.05)
    check_log(tmp_path / "canopen", BENCHES / f"{canopen}.toml", co)
