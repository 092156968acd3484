"""`vsbench hil` with the OptiTrack bench: the host and `vsbench sim` as two processes, the tracker over NatNet on
127.0.0.1 UDP (Motive's default ports 1510/1511, so one such run at a time), register_tracker and a tendon pull in
real time.  Opt-in (VSBENCH_TRACKER_HIL=1): on a loaded 2-core machine a real-time host can miss its 100 ms
watchdog whatever its tracker (the native bench's run aborts the same way there); the stream between processes is
shown in CI by test_natnet_process.py and the run itself by the embedded tests."""
from __future__ import annotations

import json
import os

import pytest
from trackerrun import bench_variant, read_csv, write_sequence

pytestmark = [pytest.mark.realtime,
              pytest.mark.skipif(not os.environ.get("VSBENCH_TRACKER_HIL"), reason="opt-in: VSBENCH_TRACKER_HIL=1")]

STEPS = """
[[steps]]
type = "tare"
name = "tare"

[[steps]]
type = "register_tracker"
name = "register"

[[steps]]
type = "move"
name = "pull-tendon-1"
setpoints = { "tendon:1" = 0.001 }
settle_s = 0.25
"""


def test_hil_run_with_the_natnet_tracker_completes(tmp_path):
    from host.cli.main import main

    bench = bench_variant(tmp_path)       # a loaded PC pauses the simulator's process for > 3 frame periods:
    bench.write_text(bench.read_text().replace("lost_after_periods = 3.0", "lost_after_periods = 20.0"))
    seq = write_sequence(tmp_path, bench, STEPS, name="optitrack-hil")
    code = main(["hil", str(seq), "--out", str(tmp_path / "hil"), "--timeout", "120"])
    summary = json.loads((tmp_path / "hil" / "run" / "summary.json").read_text())
    assert code == 0, summary["reason"]
    reg = summary["steps"][1]["result"]
    assert reg["angle_deg"] == pytest.approx(30.0, abs=0.5)
    rows = read_csv(tmp_path / "hil" / "run" / "tracker.csv")
    assert rows and {r["body"] for r in rows} == {"1", "2"}
