"""Every stiffness and pose a run measures carries its standard error (host.control.uncertainty): the
closed forms on synthetic samples, the error of a real measurement against the tracker's known noise, and
the seed-to-seed spread of 4 seeds (sensor noise only) within 2 standard errors."""
from __future__ import annotations

import json
import math
import random
import statistics
import tomllib
from pathlib import Path

import pytest

from host.control.uncertainty import mean_and_se, mean_se, ratio_with_se, stiffness_with_se
from host.run.stiffness_metrics import stiffness_tables

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benches" / "yang-sma.toml"


def test_mean_and_se_is_the_sample_std_over_root_n():
    samples = [[1.0, 10.0], [2.0, 10.0], [3.0, 13.0], [6.0, 11.0]]
    mean, se = mean_and_se(samples)
    assert mean == [3.0, 11.0]
    assert se[0] == pytest.approx(statistics.stdev([1, 2, 3, 6]) / 2.0)
    assert se[1] == pytest.approx(statistics.stdev([10, 10, 13, 11]) / 2.0)
    assert all(math.isnan(v) for v in mean_and_se([[1.0, 2.0]])[1])       # one sample: unknown, not 0


def test_stiffness_se_matches_a_monte_carlo_of_the_same_measurement():
    """K = F/d from two noisy windows: the propagated se(K) against the spread of 600 simulated repeats."""
    rng = random.Random(7)
    noise, n, force, true_d = 1.4e-3, 25, [-1.0, 0.0, 0.0], -0.024
    ks, ses = [], []
    for _ in range(600):
        before = [[rng.gauss(0, noise) for _ in range(3)] for _ in range(n)]
        after = [[true_d + rng.gauss(0, noise), rng.gauss(0, noise), rng.gauss(0, noise)] for _ in range(n)]
        (b, sb), (a, sa) = mean_and_se(before), mean_and_se(after)
        k, se, _, _ = stiffness_with_se(force, [-1.0, 0.0, 0.0], b, sb, a, sa)
        ks.append(k)
        ses.append(se)
    assert statistics.median(ses) == pytest.approx(statistics.stdev(ks), rel=0.1)
    assert statistics.median(ses) == pytest.approx((1 / 0.024) * noise * math.sqrt(2 / n) / 0.024, rel=0.1)


def test_ratio_and_mean_errors_and_the_tables_beside_each_value():
    r, se = ratio_with_se(30.0, 0.6, 10.0, 0.1)
    assert r == 3.0 and se == pytest.approx(3.0 * math.hypot(0.02, 0.01))
    assert mean_se([0.3, 0.4]) == pytest.approx(0.25)
    recs = [{"bindings": {"current": c}, "stiffness_n_per_m": k, "stiffness_se_n_per_m": s, "name": f"m{c}"}
            for c, k, s in ((0.0, 10.0, 0.1), (2.0, 30.0, 0.6), (2.0, 32.0, 0.8))]
    m = stiffness_tables(recs, lambda rec: rec["name"])
    assert m["stiffness_n_per_m_by_current"] == {"0": 10.0, "2": 31.0}
    assert m["stiffness_se_n_per_m_by_current"]["2"] == pytest.approx(0.5)
    assert m["stiffness_ratio_reference_by_current"] == "0"
    assert m["stiffness_ratio_by_current"] == {"0": 1.0, "2": 3.1}
    assert m["stiffness_ratio_se_by_current"]["0"] == 0.0
    assert m["stiffness_ratio_se_by_current"]["2"] == pytest.approx(3.1 * math.hypot(0.5 / 31, 0.01))


SEQUENCE = f"""
[sequence]
name = "k-seeds"
bench = "{BENCH.as_posix()}"

[[steps]]
type = "measure_pose"
name = "rest"
average_s = 0.3

[[steps]]
type = "measure_stiffness"
name = "tip-1N"
force_n = [-1.0, 0.0, 0.0]
settle_s = 1.0
average_s = 0.5
marker = 0
"""


def test_four_seeds_spread_within_two_standard_errors(tmp_path):
    """The same cheap measurement (0 A, D = 0, 1 N tip load) on 4 seeds: only the tracker noise differs.
    The reported se(K) must describe that spread: sample std of the 4 values <= 2 x the mean se, and not
    far below it either (an overstated error would hide real effects); the deflection's se matches the
    bench's tracker noise (1.4 mm per fix per axis) over sqrt(n) for both windows."""
    pytest.importorskip("firmware_sim.simulator")
    from host.cli.main import main

    seq = tmp_path / "k.toml"
    seq.write_text(SEQUENCE)
    noise = next(d for d in tomllib.loads(BENCH.read_text())["devices"] if d["class"] == "tracker")["model"]["noise_m"]
    ks, ses = [], []
    for seed in range(4):
        out = tmp_path / f"run{seed}"
        assert main(["run", str(seq), "--out", str(out), "--quiet", "--no-plots", "--seed", str(seed)]) == 0
        m = json.loads((out / "summary.json").read_text())["metrics"]
        rec = m["stiffness"][0]
        n0, n1 = rec["samples"]
        assert rec["deflection_along_se_m"] == pytest.approx(noise * math.sqrt(1 / n0 + 1 / n1), rel=0.35)
        assert m["stiffness_se_n_per_m_by_step"]["tip-1N"] == rec["stiffness_se_n_per_m"]
        pose = m["poses"][0]
        assert all(s == pytest.approx(noise / math.sqrt(pose["samples"]), rel=0.5) for s in pose["tip_se_m"])
        ks.append(rec["stiffness_n_per_m"])
        ses.append(rec["stiffness_se_n_per_m"])
    spread, se = statistics.stdev(ks), statistics.mean(ses)
    assert spread <= 2.0 * se, (ks, ses)
    assert spread >= se / 5.0, (ks, ses)
