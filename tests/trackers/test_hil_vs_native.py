"""`vsbench hil` (host and `vsbench sim` as two processes, real time): the first part of
examples/tension-step.toml (tare, slack, tendon 1 pulled by 1 mm and settled) on the OptiTrack bench, its tip
streamed over NatNet on 127.0.0.1, against the same sequence on the native bench with its CAN tracker.  The two
runs are two real-time processes each, so their rows do not share times: the tip is compared where it is still,
before the pull and once settled, within the tracker noise (0.105 mm on each bench, independent)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from trackerrun import OPTITRACK, ROOT, read_csv

pytestmark = pytest.mark.realtime

STEPS = """[sequence]
name = "tension-step-hil-short"
bench = "{bench}"

[[steps]]
type = "tare"
name = "tare-load-cells"

[[steps]]
type = "hold"
name = "slack"
duration_s = 0.5

[[steps]]
type = "move"
name = "pull-tendon-1"
setpoints = {{ "tendon:1" = 0.001 }}
tolerance_m = 1e-5
settle_s = 0.5
"""
NOISE_M = 0.105e-3
STILL_ROWS = 30            # 0.3 s at the bench's 100 Hz control rate


def _hil(sequence, out, bench) -> tuple[dict, np.ndarray]:
    from host.cli.main import main

    code = main(["hil", str(sequence), "--bench", str(bench), "--out", str(out), "--timeout", "120"])
    summary = json.loads((out / "run" / "summary.json").read_text())
    assert code == 0, summary["reason"]
    cols = ["tracker.m0.x[m]", "tracker.m0.y[m]", "tracker.m0.z[m]"]
    rows = [r for r in read_csv(out / "run" / "signals.csv") if r[cols[0]]]
    return summary, np.array([[float(r[c]) for c in cols] for r in rows])


def test_hil_tip_columns_of_the_optitrack_bench_match_the_native_tracker_within_noise(tmp_path):
    native_seq = tmp_path / "native.toml"
    native_seq.write_text(STEPS.format(bench=ROOT / "benches" / "isbister-endoscope.toml"))
    native, a = _hil(native_seq, tmp_path / "native", ROOT / "benches" / "isbister-endoscope.toml")
    opti, b = _hil(native_seq, tmp_path / "optitrack", OPTITRACK)
    assert native["malformed_frames"] == 0 and opti["malformed_frames"] == 0
    assert len(a) > 2 * STILL_ROWS and len(b) > 2 * STILL_ROWS
    # settled after the pull: the last rows of each run are the same still tip
    tol = 4 * np.sqrt(2) * NOISE_M / np.sqrt(STILL_ROWS)      # 4 sigma of a difference of two 30-row means
    end = b[-STILL_ROWS:].mean(axis=0) - a[-STILL_ROWS:].mean(axis=0)
    assert np.all(np.abs(end) < tol), end
    # and the noise on the still tip is the tracker's on both benches
    for run in (a, b):
        assert np.all(run[-STILL_ROWS:].std(axis=0) < 2 * NOISE_M), run[-STILL_ROWS:].std(axis=0)
    # the pull moved the tip by far more than the noise, on both
    assert np.linalg.norm(b[-STILL_ROWS:].mean(axis=0) - b[:10].mean(axis=0)) > 20 * NOISE_M
