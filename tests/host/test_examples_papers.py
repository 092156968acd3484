"""The paper 001, 003 and 004 examples on the embedded simulator: they complete, their frames.blf decodes
with python-can + cantools and matches the reported count, and their results follow the bench's own
models (the simulator's plants solve them; see each bench's [plant] table)."""
from __future__ import annotations

import math

import pytest
from examplerun import ROOT, blf_frame_count, run_example

from protocol.bench_file import load_bench

pytest.importorskip("firmware_sim.simulator")


def test_sun_erem_locked_against_unlocked(tmp_path):
    s = run_example("sun-erem-locking", tmp_path / "run", "--no-plots")
    assert blf_frame_count(tmp_path / "run") == s["frames"]
    k = s["metrics"]["stiffness_n_per_m_by_step"]
    assert k["case1-locked"] == pytest.approx(47.38, rel=0.02)      # Table 4 experiment, case 1
    assert k["case1-unlocked"] == pytest.approx(25.77, rel=0.02)
    for case in ("case1", "case3"):
        assert k[f"{case}-locked"] > 1.5 * k[f"{case}-unlocked"]     # Table 4: +46..+84 % locked
    lengths = next(st for st in s["steps"] if st["name"] == "case1-lengths")["result"]
    assert all(lengths["converged"].values())
    assert lengths["lengths_m"]["pressure:1"] == pytest.approx(0.2206, abs=2e-4)   # within the 0.2 mm sensor
    assert min(lengths["lock_cycles"].values()) >= 1                                # it locked to get there


def test_twin_pivot_tension_and_payload(tmp_path):
    s = run_example("twin-pivot-payload", tmp_path / "run", "--no-plots")
    assert blf_frame_count(tmp_path / "run") == s["frames"]
    tensions = [st["result"]["tensions_n"]["cabletension:1"] for st in s["steps"] if st["name"] == "tensions"]
    assert tensions == [pytest.approx(2.0, abs=0.1), pytest.approx(5.0, abs=0.1)]
    from models.twin_pivot import TwinPivotInputs, preset, solve

    robot = preset(load_bench(ROOT / "benches" / "twin-pivot.toml").plant["model_preset"])
    free = [solve(robot, TwinPivotInputs((0.0, 0.0, 0.0), tip_force_n=(f, 0.0, 0.0), friction="none")).tip_position[0]
            for f in (0.0, -0.1962)]
    k_free = -0.1962 / (free[1] - free[0])          # the arm's own joints, cables slack
    ks = s["metrics"]["stiffness_n_per_m_by_t1"]
    assert all(k > k_free for k in ks.values())     # the held cables stiffen the arm
    tips = s["metrics"]["tip_m_by_step"]
    drop = tips["tip-loaded t1=2 payload=-0.1962"][0] - tips["tip-unloaded t1=2"][0]
    assert drop == pytest.approx(-0.1962 / ks["2"], rel=0.05)


def test_pam_pressure_combinations_and_fixed_shape(tmp_path):
    s = run_example("pam-cocontraction", tmp_path / "run", "--no-plots")
    assert blf_frame_count(tmp_path / "run") == s["frames"]
    tips = s["metrics"]["tip_m_by_step"]
    x = [tips[f"tip pci={p}"][0] for p in (20000, 45000, 70000)]
    assert x[0] < x[1] < x[2]                    # more PCI, more bending
    before, after = tips["tip pci=70000"], tips["tip-after-co-contraction"]
    assert math.dist(before, after) < 0.005      # co-contraction keeps the shape (within 5 mm)
    k = s["metrics"]["stiffness_n_per_m_by_step"]
    se = s["metrics"]["stiffness_se_n_per_m_by_step"]
    assert set(k) == {"soft", "stiff"} and all(v > 0 for v in k.values())
    # co-contraction must stiffen the arm, by more than the two measurements' combined noise (3 se)
    assert k["stiff"] - k["soft"] > 3.0 * math.hypot(se["stiff"], se["soft"]), (k, se)


def test_every_example_validates_against_its_bench():
    from host.sequence import load_sequence

    names = sorted(p.stem for p in (ROOT / "examples").glob("*.toml"))
    assert {"yang-sma-stiffening", "sun-erem-locking", "isbister-tension-combinations", "twin-pivot-payload",
            "pam-cocontraction"} <= set(names)
    for name in names:
        seq, bench = load_sequence(ROOT / "examples" / f"{name}.toml")
        assert seq.steps and bench.devices


def test_embedded_runs_are_deterministic_per_seed(tmp_path):
    import hashlib

    def digest(out):
        return hashlib.sha256((out / "frames.blf").read_bytes() + (out / "signals.csv").read_bytes()).hexdigest()
    for name, seed in (("a", "1"), ("b", "1"), ("c", "2")):
        run_example("pam-cocontraction", tmp_path / name, "--no-plots", "--seed", seed)
    assert digest(tmp_path / "a") == digest(tmp_path / "b")
    assert digest(tmp_path / "a") != digest(tmp_path / "c")      # the seed drives the simulated sensor noise
