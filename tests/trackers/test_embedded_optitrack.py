"""`vsbench run SEQ --bench benches/isbister-endoscope-optitrack.toml` on the embedded simulator: the NatNet
tracker, registered by the bench's fixed frame, gives the same tip columns in signals.csv as the native bench's
CAN tracker (same seed, same plant), within the OptiTrack's noise.  SEQ is the first part of
examples/tension-step.toml (tare, slack, one tendon pulled: the tip moves); VSBENCH_TRACKER_FULL=1 runs the
whole example (~30 s more).
"""
from __future__ import annotations

import json
import os

import numpy as np
from trackerrun import OPTITRACK, ROOT, read_csv

SHORT = """[sequence]
name = "tension-step-short"
bench = "{bench}"

[[steps]]
type = "tare"
name = "tare-load-cells"

[[steps]]
type = "hold"
name = "slack"
duration_s = 0.2

[[steps]]
type = "move"
name = "pull-tendon-1"
setpoints = {{ "tendon:1" = 0.001 }}
tolerance_m = 1e-5
settle_s = 0.3
"""

NOISE_M = 0.105e-3           # both benches' tracker noise_m


def _run(sequence, out, *extra) -> dict:
    from host.cli.main import main

    code = main(["run", str(sequence), "--out", str(out), "--quiet", "--no-plots", *extra])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary["reason"]
    return summary


def _tip_columns(out) -> dict[float, np.ndarray]:
    rows = read_csv(out / "signals.csv")
    cols = ["tracker.m0.x[m]", "tracker.m0.y[m]", "tracker.m0.z[m]"]
    return {round(float(r["t_s"]), 6): np.array([float(r[c]) for c in cols]) for r in rows if r[cols[0]]}


def test_tension_step_with_optitrack_matches_the_native_tracker_within_noise(tmp_path):
    if os.environ.get("VSBENCH_TRACKER_FULL"):
        sequence = ROOT / "examples" / "tension-step.toml"
    else:
        sequence = tmp_path / "tension-step-short.toml"
        sequence.write_text(SHORT.format(bench=ROOT / "benches" / "isbister-endoscope.toml"))
    native = _run(sequence, tmp_path / "native")
    opti = _run(sequence, tmp_path / "optitrack", "--bench", str(OPTITRACK))
    assert opti["bench"] == "isbister-endoscope-optitrack" and native["bench"] == "isbister-endoscope"
    a, b = _tip_columns(tmp_path / "native"), _tip_columns(tmp_path / "optitrack")
    common = sorted(set(a) & set(b))
    assert len(common) > 0.9 * len(a)
    diff = np.array([b[t] - a[t] for t in common])
    # two independent noises of 0.105 mm per axis: the difference has sigma 0.148 mm.  Its mean is the bias:
    # while the tip moves, Motive's 4 ms latency lags the optical pose (0.13 mm in y measured), within the noise
    assert np.all(np.abs(diff.mean(axis=0)) < 2 * NOISE_M), diff.mean(axis=0)
    assert np.all(diff.std(axis=0) < 1.5 * np.sqrt(2) * NOISE_M), diff.std(axis=0)
    assert np.all(np.abs(diff[-20:].mean(axis=0)) < 3 * np.sqrt(2) * NOISE_M / np.sqrt(20))   # settled: no bias
    # the tracker log beside frames.blf: one row per body and frame at 100 Hz, on the run's clock
    rows = read_csv(tmp_path / "optitrack" / "tracker.csv")
    tips = [r for r in rows if r["body"] == "1"]
    span = float(tips[-1]["t_run_s"]) - float(tips[0]["t_run_s"])
    assert len(tips) == round(span / 0.01) + 1
    assert {round(float(r["latency_s"]), 6) for r in tips} == {0.004}
    assert all(r["t_blf_s"] == r["t_clock_s"] for r in tips)          # simulated clock: frames.blf's clock
